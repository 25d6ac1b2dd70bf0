"""Sugeno fuzzy basis with Gaussian membership functions (Section 3.3.1, eq. 10-11, Tables 7-8).

    zeta_j(xi) = prod_i mu_ij(xi_i) / sum_j prod_i mu_ij(xi_i)       # eq. 10
    f_hat = theta_f^T zeta(xi),  g_hat = theta_g^T zeta(xi)           # eq. 11

Inputs are clipped to the outermost centres of their set, so no membership underflows and
zeta is never 0/0 (issue 2). Pure: no state besides the fixed centres.

The clear version of the basis (the vehicle's control call runs the compiled one of
hil/kernel/afsm_law.py, checked bit for bit against this; afsm-aw and the estimators' users run
this one): per rule base, a straight-line Python function of xi is generated once (memberships,
then the products in C order, the operands of every operation
those of the loop version), so zeta costs no loops and no intermediate lists; numpy's sum
stays for 8 or more rules. tests/test_fuzzy.py checks it bit for bit against numpy's outer products.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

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
        self._fast = tuple(
            (i, s.centres[0], s.centres[-1], -0.5 / (s.sigma * s.sigma), s.centres) for s, i in zip(sets, self._index)
        )
        self._products = _compile_products(self._fast)
        self._normalised = _compile_normalised(self._fast, self.n_rules) if self.n_rules < 8 else None

    def zeta(self, xi: tuple[float, ...]) -> np.ndarray:
        """Normalised firing strengths (sum 1) for xi = (u m/s, v m/s, w m/s, r rad/s).

        Same arithmetic as the straightforward version (memberships, outer products in C order,
        numpy's sum, one division per rule), so the results are bit-identical; it only avoids
        numpy calls on tiny arrays: products and small sums in Python, one array at the end.
        """
        n = self.n_rules
        if self._normalised is not None:
            return _fromiter(self._normalised(xi), float, n)
        arr = _fromiter(self._products(xi), float, n)
        return arr / float(_add_reduce(arr))  # numpy's (pairwise) sum; float(): same value


def _membership_lines(fast: tuple, ns: dict) -> list[str]:
    """Source lines computing m{j}_{k} = exp(k_j (x - c_jk) (x - c_jk)) for every set j, centre k.

    Constants are bound by name in ns (never printed), so every operation and operand is the
    one of GaussianSet.memberships: clip x to [lo, hi], then exp((k * (x - c)) * (x - c)).
    """
    lines = []
    for j, (i, lo, hi, k, centres) in enumerate(fast):
        ns[f"lo{j}"], ns[f"hi{j}"], ns[f"k{j}"] = lo, hi, k
        lines.append(f"    x = xi[{i}]")
        lines.append(f"    x = lo{j} if x < lo{j} else (hi{j} if x > hi{j} else x)")
        for m, c in enumerate(centres):
            ns[f"c{j}_{m}"] = c
            lines.append(f"    d = x - c{j}_{m}")
            lines.append(f"    m{j}_{m} = exp(k{j} * d * d)")
    return lines


def _rule_terms(fast: tuple, body: list[str]) -> list[str]:
    """Per rule, in C order (last set fastest), the expression of its product ((m0 * m1) * m2)...

    Partial products of all but the last set go to named temporaries (appended to body), so
    each one is computed once, as in the loop over the sets.
    """
    terms = [f"m0_{m}" for m in range(len(fast[0][4]))]
    for j in range(1, len(fast)):
        if j > 1:
            for r, t in enumerate(terms):
                body.append(f"    p{j}_{r} = {t}")
            terms = [f"p{j}_{r}" for r in range(len(terms))]
        terms = [f"{t} * m{j}_{m}" for t in terms for m in range(len(fast[j][4]))]
    return terms


def _compile(name: str, body: list[str], ns: dict):
    """Define `name(xi)` from body, with the constants in ns as its globals."""
    src = f"def {name}(xi):\n" + "\n".join(body) + "\n"
    ns["exp"] = math.exp
    exec(compile(src, f"<fuzzy {name}>", "exec"), ns)
    return ns[name]


@lru_cache(maxsize=64)  # per rule base (fast is hashable): compiled once per process
def _compile_products(fast: tuple):
    """xi -> list of the un-normalised rule firings, unrolled for this rule base.

    Bit-identical to the loop `z = mu if z is None else [a * b for a in z for b in mu]` over the
    sets: the same products in the same order (tests/test_fuzzy.py checks it against numpy's
    outer products), without the loops and the intermediate lists.
    """
    ns: dict = {}
    body = _membership_lines(fast, ns)
    body.append("    return [" + ", ".join(_rule_terms(fast, body)) + "]")
    return _compile("products", body, ns)


@lru_cache(maxsize=64)
def _compile_normalised(fast: tuple, n: int):
    """xi -> list of zeta for a rule base of fewer than 8 rules: numpy's sum of fewer than 8
    float64 is the plain left-to-right sum from 0.0, then one division per rule."""
    ns: dict = {}
    body = _membership_lines(fast, ns)
    terms = _rule_terms(fast, body)
    body += [f"    z{r} = {t}" for r, t in enumerate(terms)]
    body.append("    total = 0.0")
    body += [f"    total += z{r}" for r in range(n)]
    body.append("    return [" + ", ".join(f"z{r} / total" for r in range(n)) + "]")
    return _compile("normalised", body, ns)


_add_reduce = np.add.reduce
_fromiter = np.fromiter


def gaussian_set(name: str, spec: MembershipSet) -> GaussianSet:
    variable = name.rstrip("0123456789")
    if variable not in VARIABLES:
        raise ValueError(f"membership set '{name}' must start with one of {VARIABLES}")
    return GaussianSet(variable, tuple(spec.centres), spec.sigma)


def basis_for(cfg: ControllersConfig, dof: str, estimator: str) -> FuzzyBasis:
    """Table 7's rule base for f or g of a DOF."""
    names = cfg.rules[f"{dof}_{estimator}"]
    return FuzzyBasis(tuple(gaussian_set(n, cfg.membership[n]) for n in names))
