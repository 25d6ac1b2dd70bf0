"""Fuzzy basis of eq. 10-11 with Table 7-8's rule bases."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.config import DOFS, load_controllers
from hil.fuzzy import basis_for

CFG = load_controllers()
BASES = {(d, e): basis_for(CFG, d, e) for d in DOFS for e in ("f", "g")}

big = st.floats(allow_nan=False, allow_infinity=True) | st.sampled_from(
    [1e300, -1e300, math.inf, -math.inf, 0.0, -0.0, 5e-324]
)
xis = st.tuples(big, big, big, big)


def _reference_zeta(basis, xi):
    """The straightforward numpy version of eq. 10 (the fast path must equal it bit for bit)."""
    mus = [np.array(s.memberships(xi[i])) for s, i in zip(basis.sets, basis._index)]
    z = mus[0]
    for m in mus[1:]:
        z = np.multiply.outer(z, m).ravel()
    return z / z.sum()


@pytest.mark.parametrize("dof,f_rules", [("surge", 45), ("heave", 5), ("yaw", 45)])
def test_rule_counts_are_table_7s_45_5_45_for_f_and_3_for_g(dof, f_rules):
    assert BASES[(dof, "f")].n_rules == f_rules
    assert BASES[(dof, "f")].zeta((0.1, 0.0, -0.1, 0.2)).shape == (f_rules,)
    assert BASES[(dof, "g")].n_rules == 3
    assert BASES[(dof, "g")].zeta((0.1, 0.0, -0.1, 0.2)).shape == (3,)


@settings(max_examples=300, deadline=None)
@given(xi=xis)
def test_zeta_sums_to_one_and_is_finite_and_positive_for_any_input(xi):
    for basis in BASES.values():
        z = basis.zeta(xi)
        assert np.all(np.isfinite(z)), (basis.variables, xi)
        assert np.all(z > 0.0)
        assert abs(float(z.sum()) - 1.0) <= 1e-12


@settings(max_examples=300, deadline=None)
@given(xi=st.tuples(*[st.floats(-2.0, 2.0)] * 4) | xis)
def test_fast_zeta_is_bit_identical_to_the_straightforward_numpy_version(xi):
    for basis in BASES.values():
        assert np.array_equal(basis.zeta(xi), _reference_zeta(basis, xi))


def test_inputs_beyond_the_outermost_centres_fire_like_the_outermost_centre():
    b = BASES[("yaw", "g")]  # yaw3: centres -0.7, 0, 0.7
    np.testing.assert_array_equal(b.zeta((0, 0, 0, 1e300)), b.zeta((0, 0, 0, 0.7)))
    np.testing.assert_array_equal(b.zeta((0, 0, 0, -math.inf)), b.zeta((0, 0, 0, -0.7)))
    z = b.zeta((0, 0, 0, 0.7))
    assert int(np.argmax(z)) == 2 and z[2] > 0.8


def test_estimate_at_a_centre_is_dominated_by_that_rule():
    b = BASES[("heave", "f")]  # heave5: centres -0.3 .. 0.3, sigma 0.075
    z = b.zeta((0.0, 0.0, 0.15, 0.0))
    assert int(np.argmax(z)) == 3
    # neighbours at 2 sigma: exp(-2) relative firing
    np.testing.assert_allclose(z[2] / z[3], math.exp(-2.0), rtol=1e-12)
