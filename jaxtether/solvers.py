"""The integrators a simulation may name, and the one this package adds to diffrax's.

`ClassicalRungeKutta` is the classical fourth-order method with a third-order companion
that reuses its first-same-as-last stage for step control (docs/integrators.md, eqs.
I1-I4). It exists for the loose tolerances at which the modal system's step is bounded by
the stability of its fastest oscillation rather than by accuracy: per evaluation of the
vector field it steps 2.5x as far along the imaginary axis as Dopri8 (eq. I5), which
`docs/benchmarks.md` ("Solver choice") measures as the faster run at a pitch error below
1e-3 deg. At tight tolerances Dopri8's eighth order wins; it stays the default.
"""

from typing import ClassVar

import diffrax
import numpy as np
from diffrax import AbstractERK, ButcherTableau, ThirdOrderHermitePolynomialInterpolation

# Eq. (I1): the classical method's weights, and the row of its fifth stage, which is the
# next step's first (FSAL), so the companion costs no extra evaluation.
_WEIGHTS = np.array([1 / 6, 1 / 3, 1 / 3, 1 / 6])
# Eq. (I3): the third-order companion that replaces k4 by k5 (the derivative at the
# step's end) in the last weight; the error estimate is (I4), h (k4 - k5) / 6.
_COMPANION = np.array([1 / 6, 1 / 3, 1 / 3, 0.0, 1 / 6])

_TABLEAU = ButcherTableau(
    c=np.array([1 / 2, 1 / 2, 1.0, 1.0]),
    a_lower=(
        np.array([1 / 2]),
        np.array([0.0, 1 / 2]),
        np.array([0.0, 0.0, 1.0]),
        _WEIGHTS.copy(),
    ),
    b_sol=np.append(_WEIGHTS, 0.0),
    b_error=np.append(_WEIGHTS, 0.0) - _COMPANION,
)


class ClassicalRungeKutta(AbstractERK):
    """The classical fourth-order Runge-Kutta method with a third-order error estimate.

    Five stages, the fifth first-same-as-last: four evaluations of the vector field per
    step (docs/integrators.md, eqs. I1-I4). Stable on the imaginary axis up to
    $|h\\omega| = 2\\sqrt 2$ (eq. I5). Dense output (the saves) by third-order Hermite
    interpolation between the step ends, as diffrax's `Bosh3`.
    """

    tableau: ClassVar[ButcherTableau] = _TABLEAU
    interpolation_cls: ClassVar = ThirdOrderHermitePolynomialInterpolation.from_k

    def order(self, terms):
        del terms
        return 4


SOLVERS = {
    "dopri8": diffrax.Dopri8,
    "rk4": ClassicalRungeKutta,
    "tsit5": diffrax.Tsit5,
    "dopri5": diffrax.Dopri5,
}
"""The solver names a mission (`[simulation] solver`) or a study may give, to classes."""

DEFAULT_SOLVER = "dopri8"
"""Dopri8: the fewest steps at the default tolerances (`docs/benchmarks.md`)."""


def solver_named(name: str) -> diffrax.AbstractSolver:
    """A new solver of one of the `SOLVERS` names; `ValueError` naming them otherwise."""
    if name not in SOLVERS:
        raise ValueError(f"solver = {name!r}; use one of {', '.join(SOLVERS)}.")
    return SOLVERS[name]()
