"""A richer deployment law for design: a smooth relative-rate profile.

The combination law of paper eqs. (15)-(16) has three numbers. To let an optimiser shape
the whole deployment, this law prescribes the relative reel rate
$r(t) = \\dot L / L = d \\ln L / dt$ as the exponential of a Chebyshev series, optionally
times an end window that brings the reel to rest smoothly, normalised so that the tether
reaches the final length exactly at the deadline (docs/optimisation.md, eqs. O1-O3).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .. import _validation
from .base import AbstractDeploymentLaw, LengthHistory


def chebyshev_series(x: ArrayLike, coefficients: Float[Array, " K"]) -> Float[Array, ""]:
    """$\\sum_{k=1}^{K} a_k T_k(x)$ for $x \\in [-1, 1]$ (no constant term).

    The three-term recurrence $T_{k+1} = 2 x T_k - T_{k-1}$ stays smooth at $x = \\pm 1$,
    where $\\cos(k \\arccos x)$ would have an infinite derivative.
    """
    previous, current = jnp.ones_like(x), x
    total = jnp.zeros_like(x)
    for k in range(coefficients.shape[0]):
        total = total + coefficients[k] * current
        previous, current = current, 2.0 * x * current - previous
    return total


class ChebyshevRateLaw(AbstractDeploymentLaw):
    """$\\dot L / L = \\ln(L_f / L_i)\\, g(\\tau) / (T \\int_0^1 g)$, $\\tau = t / T$ (eq. O1).

    with $g(\\tau) = \\tau^q \\exp\\big(\\sum_{k=1}^{K} a_k T_k(2\\tau - 1)\\big)
    \\,(1 - \\tau)^p$, so that $L(t) = L_i \\exp\\big(\\ln(L_f/L_i)\\, G(\\tau) / G(1)\\big)$,
    $G(\\tau) = \\int_0^\\tau g$, and $L(T) = L_f$ exactly for every coefficient vector:
    the final length and the deadline hold by construction (eq. O2). The constant term
    $a_0$ is left out because the normalisation cancels it. All $a_k = 0$ with $p = 0$
    is the exponential law (eq. 12b) from $L_i$ to $L_f$ in time $T$.

    The end window $(1 - \\tau)^p$ (`end_order` $p$) brings the reel to rest smoothly:
    for $p = 0$ the reel stops abruptly at $T$ ($\\dot L$ jumps from $r(T) L_f$ to zero,
    which leaves the tether ringing after the stop); for $p \\ge 2$ both $\\dot L$ and
    $\\ddot L$ go continuously to zero at $T$ (eq. O3), so the stop excites nothing.
    The start window $\\tau^q$ (`start_order` $q$, default 0: none) does the same at
    $t = 0$: the reel starts from rest and the Coriolis torque $2\\dot L\\Omega$ on the
    pitch grows smoothly instead of in a step (used by the closed-loop retrieval).

    $G$ comes from Gauss-Legendre quadrature on $[0, \\tau]$ (nodes scaled with $\\tau$, so
    $L$ is smooth in $t$); $\\dot L = r L$ and $\\ddot L = (\\dot r + r^2) L$, with
    $\\dot r$ from forward-mode differentiation of $g$. After the deadline $L = L_f$; $T$
    is the law's switch time.

    **Fields:**

    - `initial_length`: $L_i$ (m).
    - `final_length`: $L_f$ (m), reached at the deadline.
    - `deadline`: $T$ (s).
    - `coefficients`: $a_1..a_K$ (dimensionless), shape `(K,)`.
    - `end_order`: $p$, the order of the end window (static; 0 = abrupt stop).
    - `start_order`: $q$, the order of the start window (static; 0 = abrupt start).
    - `quadrature_points`: Gauss-Legendre nodes for $G$ (static).
    """

    initial_length: Float[Array, ""]
    final_length: Float[Array, ""]
    deadline: Float[Array, ""]
    coefficients: Float[Array, " K"]
    end_order: int = eqx.field(static=True)
    quadrature_points: int = eqx.field(static=True)
    start_order: int = eqx.field(static=True)

    def __init__(
        self,
        initial_length: ArrayLike,
        final_length: ArrayLike,
        deadline: ArrayLike,
        coefficients: ArrayLike,
        end_order: int = 0,
        quadrature_points: int = 32,
        start_order: int = 0,
    ):
        self.initial_length = jnp.asarray(initial_length, dtype=float)
        self.final_length = jnp.asarray(final_length, dtype=float)
        self.deadline = jnp.asarray(deadline, dtype=float)
        self.coefficients = jnp.asarray(coefficients, dtype=float)
        self.end_order = int(end_order)
        self.quadrature_points = int(quadrature_points)
        self.start_order = int(start_order)

    def __check_init__(self):
        _validation.require_positive("initial_length", self.initial_length, "m")
        _validation.require_positive("final_length", self.final_length, "m")
        _validation.require_positive("deadline", self.deadline, "s")
        _validation.require_finite("coefficients", self.coefficients)
        if self.coefficients.ndim != 1 or self.coefficients.shape[0] < 1:
            raise ValueError(
                f"coefficients has shape {self.coefficients.shape}; give a 1-D array of "
                "K >= 1 Chebyshev coefficients a_1..a_K."
            )
        if self.end_order not in (0, 2, 3, 4):
            raise ValueError(
                f"end_order = {self.end_order}; use 0 (the reel stops abruptly) or 2, 3, 4 "
                "(rate and acceleration go smoothly to zero at the deadline)."
            )
        if self.start_order not in (0, 2, 3, 4):
            raise ValueError(
                f"start_order = {self.start_order}; use 0 (the reel starts abruptly) or 2, 3, "
                "4 (rate and acceleration grow smoothly from zero at the start)."
            )
        if self.quadrature_points < 4:
            raise ValueError(
                f"quadrature_points = {self.quadrature_points}; use at least 4 (default 32)."
            )

    def log_shape(self, tau: ArrayLike) -> Float[Array, ""]:
        """$\\ln g(\\tau)$ without the end window (dimensionless)."""
        return chebyshev_series(2.0 * tau - 1.0, self.coefficients)

    def shape(self, tau: ArrayLike) -> Float[Array, ""]:
        """$g(\\tau)$, window included (dimensionless)."""
        g = jnp.exp(self.log_shape(tau))
        if self.end_order:
            g = g * (1.0 - tau) ** self.end_order
        if self.start_order:
            g = g * tau**self.start_order
        return g

    def _cumulative(self, tau):
        # G(tau) = tau * sum_i w_i g(tau (1 + x_i) / 2) / 2: Gauss-Legendre on [0, tau].
        nodes, weights = np.polynomial.legendre.leggauss(self.quadrature_points)
        points = 0.5 * tau * (1.0 + jnp.asarray(nodes))
        values = jax.vmap(self.shape)(points)
        return 0.5 * tau * jnp.sum(jnp.asarray(weights) * values)

    @property
    def switch_times(self) -> Float[Array, " 1"]:
        return jnp.reshape(self.deadline, (1,))

    def relative_rate(self, t: ArrayLike) -> Float[Array, ""]:
        """$r = \\dot L / L$ (1/s) while deploying, $t < T$."""
        tau = jnp.clip(t / self.deadline, 0.0, 1.0)
        scale = jnp.log(self.final_length / self.initial_length) / (
            self.deadline * self._cumulative(jnp.asarray(1.0))
        )
        return scale * self.shape(tau)

    def __call__(self, t: ArrayLike) -> LengthHistory:
        t = jnp.asarray(t, dtype=float)
        tau = jnp.clip(t / self.deadline, 0.0, 1.0)
        total = self._cumulative(jnp.asarray(1.0))
        log_ratio = jnp.log(self.final_length / self.initial_length)
        length = self.initial_length * jnp.exp(log_ratio * self._cumulative(tau) / total)
        # g(tau) and dg/dtau by one forward-mode pass through the series and the window.
        g, dg = jax.jvp(self.shape, (tau,), (jnp.ones_like(tau),))
        rate_relative = log_ratio * g / (self.deadline * total)
        rate_relative_dot = log_ratio * dg / (self.deadline**2 * total)
        moving = t < self.deadline
        rate = jnp.where(moving, rate_relative * length, 0.0)
        acceleration = jnp.where(moving, (rate_relative_dot + rate_relative**2) * length, 0.0)
        return LengthHistory(length, rate, acceleration)

    def __repr__(self):
        units = {
            "initial_length": "m",
            "final_length": "m",
            "deadline": "s",
            "coefficients": "",
            "end_order": "",
        }
        if self.start_order:
            units["start_order"] = ""
        return _validation.describe(self, units)
