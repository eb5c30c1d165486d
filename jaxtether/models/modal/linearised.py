"""The paper's comparison mode: the modal model linearised about a reference state.

Modi & Misra integrate "the linearized, coupled, non-autonomous equations of motion"
about a reference state: the equilibrium pitch $\\alpha_{c0}$, zero roll and zero
modes (paper, after eq. 5; `docs/reproduction.md`, "Linearised model"). jaxtether
derives that system automatically from the nonlinear one: with the scaled state $y$ of
`ModalModel` and the reference $y_r(t)$,

$$ \\dot y = f(t, y_r(t)) + \\frac{\\partial f}{\\partial y}(t, y_r(t))\\,(y - y_r(t)), $$

evaluated exactly by one `jax.jvp`. The reference strain follows the length: it is the
quasi-static strain of the straight tether at the reference pitch (one Newton step from
the gravity-gradient estimate, eq. P15), so the string stiffness $EA\\epsilon_r$ of the
linear modes is right. About a reference with zero roll and zero out-of-plane modes the
in-plane and out-of-plane motions decouple, as the paper notes.
"""

import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from ...deployment import AbstractDeploymentLaw
from ...orbit import KeplerOrbit
from ...system import TetherSystem
from ..strain import gravity_gradient_strain
from .base import AbstractModalModel
from .forces import AbstractGeneralisedForce
from .model import ModalModel


class LinearisedModel(AbstractModalModel):
    """The modal equations linearised about $(\\alpha_r, 0, \\epsilon_r(t), 0, ..)$.

    **Fields:**

    - `system`, `orbit`, `law`, `forces`: as `ModalModel`; the equations linearised
      are the nonlinear ones of `AbstractModalModel`, which also gives the outputs
      (tensions, Jacobi integral, static strain) from the nonlinear expressions.
    - `reference_pitch`: $\\alpha_r$ (rad), deviation from the local vertical; 0 without
      drag, the drag equilibrium otherwise.

    Build one from a `ModalModel`: `LinearisedModel(modal_model, reference_pitch)`.
    """

    system: TetherSystem
    orbit: KeplerOrbit
    law: AbstractDeploymentLaw
    forces: tuple[AbstractGeneralisedForce, ...]
    reference_pitch: Float[Array, ""]

    def __init__(self, nonlinear: ModalModel, reference_pitch: ArrayLike = 0.0):
        self.system = nonlinear.system
        self.orbit = nonlinear.orbit
        self.law = nonlinear.law
        self.forces = nonlinear.forces
        self.reference_pitch = jnp.asarray(reference_pitch, dtype=float)

    def reference_strain(self, t) -> Float[Array, ""]:
        """Quasi-static strain of the straight tether at the reference pitch (eq. P15)."""
        n = self.system.num_coordinates
        values, _ = self.prescribed(t)
        estimate = gravity_gradient_strain(
            self.system, self.orbit.mean_motion, values.length, along="mean"
        )

        def axial(strain):
            q = jnp.zeros(n).at[0].set(self.reference_pitch).at[2].set(strain)
            return self.accelerations(t, q, jnp.zeros(n))[2]

        # The axial acceleration is affine in the strain up to O(strain^2): one Newton
        # step from the estimate lands within round-off of the root for |strain| < 1e-2.
        # (One step, not `static_strain`'s eight: this runs in every vector-field call.)
        value, slope = jax.jvp(axial, (estimate,), (jnp.ones_like(estimate),))
        return estimate - value / slope

    def reference_state(self, t) -> Float[Array, " state"]:
        n = self.system.num_coordinates
        q = jnp.zeros(n).at[0].set(self.reference_pitch).at[2].set(self.reference_strain(t))
        return self.pack(q, jnp.zeros(n))

    def vector_field(self, t, y, args=None) -> Float[Array, " state"]:
        reference = self.reference_state(t)
        value, tangent = jax.jvp(
            lambda state: self.nonlinear_vector_field(t, state), (reference,), (y - reference,)
        )
        return value + tangent
