"""Kinematic controllers per DOF: PI (eq. 4), SM (eq. 7), AFSM (eq. 7 + 10-12), AFSM-AW."""

from hil.controllers.base import NAMES, DofController, DofOutput, DofSample, make

__all__ = ["NAMES", "DofController", "DofOutput", "DofSample", "make"]
