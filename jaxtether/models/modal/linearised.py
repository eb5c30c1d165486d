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

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from .model import ModalModel


class LinearisedModel(eqx.Module):
    """`ModalModel`'s equations linearised about $(\\alpha_r, 0, \\epsilon_r(t), 0, ..)$.

    **Fields:**

    - `nonlinear`: the `ModalModel` being linearised.
    - `reference_pitch`: $\\alpha_r$ (rad), deviation from the local vertical; 0 without
      drag, the drag equilibrium otherwise.

    It offers the same interface as `ModalModel` (`vector_field`, `pack`, `unpack`,
    outputs), so `solve` and `simulate` accept either.
    """

    nonlinear: ModalModel
    reference_pitch: Float[Array, ""]

    def __init__(self, nonlinear: ModalModel, reference_pitch: ArrayLike = 0.0):
        self.nonlinear = nonlinear
        self.reference_pitch = jnp.asarray(reference_pitch, dtype=float)

    # The simulation layer reads these from either model.
    @property
    def system(self):
        return self.nonlinear.system

    @property
    def orbit(self):
        return self.nonlinear.orbit

    @property
    def law(self):
        return self.nonlinear.law

    def pack(self, q, qdot):
        return self.nonlinear.pack(q, qdot)

    def unpack(self, y):
        return self.nonlinear.unpack(y)

    def reference_strain(self, t) -> Float[Array, ""]:
        """Quasi-static strain of the straight tether at the reference pitch (eq. P15)."""
        model = self.nonlinear
        n = model.system.num_coordinates
        values, _ = model.prescribed(t)
        system = model.system
        estimate = (
            3.0
            * model.orbit.mean_motion**2
            * values.length
            * (system.subsatellite_mass + system.line_density * values.length / 3.0)
            / system.axial_stiffness
        )

        def axial(strain):
            q = jnp.zeros(n).at[0].set(self.reference_pitch).at[2].set(strain)
            return model.accelerations(t, q, jnp.zeros(n))[2]

        # The axial acceleration is affine in the strain up to O(strain^2): one Newton
        # step from the estimate lands within round-off of the root for |strain| < 1e-2.
        value, slope = jax.jvp(axial, (estimate,), (jnp.ones_like(estimate),))
        return estimate - value / slope

    def reference_state(self, t) -> Float[Array, " state"]:
        n = self.nonlinear.system.num_coordinates
        q = jnp.zeros(n).at[0].set(self.reference_pitch).at[2].set(self.reference_strain(t))
        return self.nonlinear.pack(q, jnp.zeros(n))

    def vector_field(self, t, y, args=None) -> Float[Array, " state"]:
        reference = self.reference_state(t)
        value, tangent = jax.jvp(
            lambda state: self.nonlinear.vector_field(t, state), (reference,), (y - reference,)
        )
        return value + tangent

    def static_strain(self, t, pitch=0.0, roll=0.0):
        return self.nonlinear.static_strain(t, pitch, roll)

    def jacobi_integral(self, t, q, qdot):
        return self.nonlinear.jacobi_integral(t, q, qdot)

    def end_tensions(self, t, q):
        return self.nonlinear.end_tensions(t, q)
