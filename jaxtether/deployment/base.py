"""The abstract deployment law: unstretched tether length as a function of time."""

import abc

import equinox as eqx
from jaxtyping import Array, ArrayLike, Float


class LengthHistory(eqx.Module):
    """Unstretched deployed length and its derivatives at one instant.

    **Fields:**

    - `length`: $L$ (m).
    - `rate`: $\\dot L$ (m/s); positive while deploying.
    - `acceleration`: $\\ddot L$ (m/s^2).
    """

    length: Float[Array, ""]
    rate: Float[Array, ""]
    acceleration: Float[Array, ""]


class AbstractDeploymentLaw(eqx.Module):
    """A prescribed deployment or retrieval law $L(t)$, $t$ in s from the start.

    Concrete laws give the length and its first two derivatives in closed form, and
    the times at which a derivative jumps (`switch_times`), so that the integrator can
    step onto them (diffrax `jump_ts`). All parameters are array fields, so a law is
    differentiable in them and can be batched with `jax.vmap`.
    """

    initial_length: eqx.AbstractVar[Float[Array, ""]]

    @abc.abstractmethod
    def __call__(self, t: ArrayLike) -> LengthHistory:
        """$L$, $\\dot L$, $\\ddot L$ at time `t` (s)."""

    @property
    @abc.abstractmethod
    def switch_times(self) -> Float[Array, " switches"]:
        """Times (s) where $\\dot L$ or $\\ddot L$ is discontinuous, in increasing order."""
