"""The compiled AFSM call (hil/kernel/afsm_law.py): its fuzzy basis is bit-identical to
FuzzyBasis.zeta, and it never modifies theta in place. The whole call against eq. 7 and the plain
adaptation steps on random inputs: tests/test_controllers.py (within 1e-12)."""

from __future__ import annotations

import numpy as np
import pytest

from hil.config import DOFS, load_controllers, load_vehicle
from hil.controllers.afsm import AfsmController
from hil.controllers.context import ControllerContext
from hil.fuzzy import basis_for
from hil.kernel.afsm_law import pack_basis, zeta

CFG = load_controllers()
CTX = ControllerContext(CFG, load_vehicle().nominal, 0.19)


@pytest.mark.parametrize("dof", DOFS)
@pytest.mark.parametrize("est", ["f", "g"])
def test_kernel_fuzzy_basis_is_bit_identical_to_fuzzybasis_zeta(dof, est):
    basis = basis_for(CFG, dof, est)
    packed = pack_basis(basis)
    rng = np.random.default_rng(1)
    for _ in range(500):
        xi = tuple(float(x) for x in rng.uniform(-1.0, 1.0, 4))
        assert np.array_equal(zeta(packed, *xi), basis.zeta(xi))


def test_kernel_afsm_step_does_not_modify_theta_in_place():
    c = AfsmController("yaw", CTX)
    tf, tg = c.theta_f, c.theta_g
    tf0, tg0 = tf.copy(), tg.copy()
    c.step(0.3, -0.2, 0.1, (0.1, 0.0, 0.0, 0.2), 50.0, 0.1)
    assert np.array_equal(tf, tf0) and np.array_equal(tg, tg0)
    assert c.theta_f is not tf and not np.array_equal(c.theta_f, tf0)
