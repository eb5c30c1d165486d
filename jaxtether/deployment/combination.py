"""The combination law of paper eqs. (15)-(16), as the reading notes untangle it."""

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .. import _validation
from .base import AbstractDeploymentLaw, LengthHistory


class CombinationLaw(AbstractDeploymentLaw):
    """Exponential, then uniform, then exponential approach (eq. 15).

    Deployment ($c > 0$, $L_i < L_1 < L_2$), eq. (15)-(16):

    - $L_i \\le L \\le L_1$: $\\dot L = c L$;
    - $L_1 \\le L \\le L_2$: $\\dot L = c L_1$;
    - $L \\ge L_2$: $\\dot L = c (L_1 + L_2 - L)$, so
      $L = L_1 + L_2 - L_1 e^{-c (t - t_2)}$, tending to $L_1 + L_2$.

    Retrieval ($c < 0$, $L_i > L_1 > L_2 > 0$) runs the same first two phases downward;
    eq. (15)'s third phase would pass through zero length when reversed, so the third
    phase is instead $\\dot L = c (L_1 / L_2) L$, exponential decay with the rate
    continuous at $L_2$. This choice is ours; `docs/physics.md` records it.

    The rate $\\dot L$ is continuous at both switches $t_1$, $t_2$; $\\ddot L$ jumps.

    **Fields:**

    - `initial_length`: $L_i$ (m).
    - `rate`: $c$ (1/s).
    - `first_switch_length`: $L_1$ (m), end of the exponential phase.
    - `second_switch_length`: $L_2$ (m), end of the uniform phase.
    """

    initial_length: Float[Array, ""]
    rate: Float[Array, ""]
    first_switch_length: Float[Array, ""]
    second_switch_length: Float[Array, ""]

    def __init__(
        self,
        initial_length: ArrayLike,
        rate: ArrayLike,
        first_switch_length: ArrayLike,
        second_switch_length: ArrayLike,
    ):
        self.initial_length = jnp.asarray(initial_length, dtype=float)
        self.rate = jnp.asarray(rate, dtype=float)
        self.first_switch_length = jnp.asarray(first_switch_length, dtype=float)
        self.second_switch_length = jnp.asarray(second_switch_length, dtype=float)

    def __check_init__(self):
        _validation.require_finite("rate", self.rate)
        _validation.require_positive("initial_length", self.initial_length, "m")
        _validation.require_positive("first_switch_length (L1)", self.first_switch_length, "m")
        _validation.require_positive("second_switch_length (L2)", self.second_switch_length, "m")
        c = _validation.concrete(self.rate)
        li = _validation.concrete(self.initial_length)
        l1 = _validation.concrete(self.first_switch_length)
        l2 = _validation.concrete(self.second_switch_length)
        if c is None or li is None or l1 is None or l2 is None:
            return
        if np.any(c == 0):
            raise ValueError(
                "rate = 0 1/s gives no deployment; use c > 0 to deploy or c < 0 to retrieve."
            )
        if np.any(c > 0):
            if np.any(l2 <= l1):
                raise ValueError(
                    f"second_switch_length L2 = {l2} m <= first_switch_length L1 = "
                    f"{l1} m; a deployment needs L1 < L2."
                )
            if np.any(l1 <= li):
                raise ValueError(
                    f"first_switch_length L1 = {l1} m <= initial_length = {li} m; a "
                    "deployment needs initial_length < L1 < L2."
                )
        else:
            if np.any(l2 >= l1) or np.any(l1 >= li):
                raise ValueError(
                    f"retrieval (rate < 0) needs initial_length > L1 > L2 > 0; got "
                    f"initial_length = {li} m, L1 = {l1} m, L2 = {l2} m."
                )

    def __repr__(self):
        units = {
            "initial_length": "m",
            "rate": "1/s",
            "first_switch_length": "m",
            "second_switch_length": "m",
        }
        return _validation.describe(self, units)

    @property
    def switch_times(self) -> Float[Array, " 2"]:
        c = self.rate
        first = jnp.log(self.first_switch_length / self.initial_length) / c
        second = first + (self.second_switch_length - self.first_switch_length) / (
            c * self.first_switch_length
        )
        return jnp.stack([first, second])

    def __call__(self, t: ArrayLike) -> LengthHistory:
        c = self.rate
        l1 = self.first_switch_length
        l2 = self.second_switch_length
        first, second = self.switch_times[0], self.switch_times[1]
        # Each phase is evaluated at a time clipped into its own interval, so that the
        # inactive branches stay finite (and so do their gradients) for any t.
        exp_phase = self.initial_length * jnp.exp(c * jnp.minimum(t, first))
        uniform_phase = l1 + c * l1 * (jnp.clip(t, first, second) - first)
        late = jnp.maximum(t - second, 0.0)
        deploying = c > 0
        # Each third-phase branch decays for its own sign of c; the other branch's exponent
        # is zeroed so that it cannot overflow (and poison gradients through jnp.where).
        deploy_decay = jnp.exp(-jnp.where(deploying, c, 0.0) * late)
        retrieve_growth = jnp.where(deploying, 0.0, c * l1 / l2)
        retrieve_decay = jnp.exp(retrieve_growth * late)
        last_length = jnp.where(deploying, l1 + l2 - l1 * deploy_decay, l2 * retrieve_decay)
        last_rate = jnp.where(deploying, c * l1 * deploy_decay, c * l1 * retrieve_decay)
        last_acceleration = jnp.where(
            deploying,
            -(c**2) * l1 * deploy_decay,
            retrieve_growth * c * l1 * retrieve_decay,
        )
        in_first = t < first
        in_second = (t >= first) & (t < second)
        length = jnp.where(in_first, exp_phase, jnp.where(in_second, uniform_phase, last_length))
        rate = jnp.where(in_first, c * exp_phase, jnp.where(in_second, c * l1, last_rate))
        acceleration = jnp.where(
            in_first, c**2 * exp_phase, jnp.where(in_second, 0.0, last_acceleration)
        )
        return LengthHistory(length, rate, acceleration)
