"""What every controller may know: its constants (Tables 5-9), the nominal model, the lever arm."""

from __future__ import annotations

from dataclasses import dataclass

from hil.config import ControllersConfig, NominalModel


@dataclass(frozen=True)
class ControllerContext:
    cfg: ControllersConfig
    nominal: NominalModel
    lever_arm_m: float
