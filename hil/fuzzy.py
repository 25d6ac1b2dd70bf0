"""Sugeno fuzzy basis with Gaussian membership functions (Section 3.3.1, eq. 10-11, Tables 7-8).

    zeta_j(xi) = prod_i mu_ij(xi_i) / sum_j prod_i mu_ij(xi_i)       # eq. 10
    f_hat = theta_f^T zeta(xi),  g_hat = theta_g^T zeta(xi)           # eq. 11

Inputs are clipped to the outermost centres of their set, so no membership underflows and
zeta is never 0/0 (issue 2). Pure: no state besides the fixed centres.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hil.config import ControllersConfig, MembershipSet

# Fuzzy input variables, by the name of the first word of a membership set
VARIABLES = ("surge", "sway", "heave", "yaw")


@dataclass(frozen=True)
class GaussianSet:
    """One variable's Gaussian membership functions: mu_k(x) = exp(-(x - c_k)^2 / (2 sigma^2))."""

    variable: str
    centres: tuple[float, ...]
    sigma: float

    def memberships(self, x: float) -> list[float]:
        lo, hi = self.centres[0], self.centres[-1]
        x = lo if x < lo else (hi if x > hi else x)
        k = -0.5 / (self.sigma * self.sigma)
        return [math.exp(k * (x - c) * (x - c)) for c in self.centres]


class FuzzyBasis:
    """Product rule base over one or more Gaussian sets (rules = product of set sizes)."""

    def __init__(self, sets: tuple[GaussianSet, ...]):
        self.sets = sets
        self.variables = tuple(s.variable for s in sets)
        self.n_rules = int(np.prod([len(s.centres) for s in sets]))
        self._index = tuple(VARIABLES.index(v) for v in self.variables)
        # (input index, lo, hi, -1/(2 sigma^2), centres) per set, for the hot path of zeta
        self._fast = tuple((i, s.centres[0], s.centres[-1], -0.5 / (s.sigma * s.sigma), s.centres)
                           for s, i in zip(sets, self._index))

    def zeta(self, xi: tuple[float, ...]) -> np.ndarray:
        """Normalised firing strengths (sum 1) for xi = (u m/s, v m/s, w m/s, r rad/s).

        Same arithmetic as the straightforward version (memberships, outer products in C order,
        numpy's sum, one division per rule), so the results are bit-identical; it only avoids
        numpy calls on tiny arrays: products and small sums in Python, one array at the end.
        """
        exp = math.exp
        z: list[float] | None = None
        for i, lo, hi, k, centres in self._fast:
            x = xi[i]
            x = lo if x < lo else (hi if x > hi else x)
            mu = [exp(k * (x - c) * (x - c)) for c in centres]
            z = mu if z is None else [a * b for a in z for b in mu]
        assert z is not None
        n = len(z)
        if n < 8:
            # numpy's sum of fewer than 8 float64 is the plain left-to-right sum
            total = 0.0
            for a in z:
                total += a
            return np.fromiter([a / total for a in z], float, n)
        arr = np.fromiter(z, float, n)
        return arr / _add_reduce(arr)


_add_reduce = np.add.reduce


def gaussian_set(name: str, spec: MembershipSet) -> GaussianSet:
    variable = name.rstrip("0123456789")
    if variable not in VARIABLES:
        raise ValueError(f"membership set '{name}' must start with one of {VARIABLES}")
    return GaussianSet(variable, tuple(spec.centres), spec.sigma)


def basis_for(cfg: ControllersConfig, dof: str, estimator: str) -> FuzzyBasis:
    """Table 7's rule base for f or g of a DOF."""
    names = cfg.rules[f"{dof}_{estimator}"]
    return FuzzyBasis(tuple(gaussian_set(n, cfg.membership[n]) for n in names))
