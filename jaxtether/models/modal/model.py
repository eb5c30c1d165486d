"""The nonlinear modal model (docs/physics.md, eq. P12)."""

from jaxtyping import Array, Float

from ...deployment import AbstractDeploymentLaw
from ...orbit import KeplerOrbit
from ...system import TetherSystem
from .base import AbstractModalModel, coordinate_scales
from .forces import AbstractGeneralisedForce

__all__ = ["ModalModel", "coordinate_scales"]


class ModalModel(AbstractModalModel):
    """The nonlinear modal model: system, orbit, deployment law and external forces.

    This is the fixed description (the "model"); the evolving state is a flat vector
    $y = [q / s, \\dot q / (\\Omega s)]$ with $q$ ordered as in eq. (P1):
    pitch, roll (rad), strain, $A_1..A_N$, $B_1..B_N$ (m). The equations and outputs
    are those of `AbstractModalModel`; the integrated vector field is the nonlinear one.

    **Fields:** `system`, `orbit`, `law`, `forces` (a tuple of
    `AbstractGeneralisedForce`).
    """

    system: TetherSystem
    orbit: KeplerOrbit
    law: AbstractDeploymentLaw
    forces: tuple[AbstractGeneralisedForce, ...] = ()

    def vector_field(self, t, y, args=None) -> Float[Array, " state"]:
        """diffrax vector field $dy/dt$ for the scaled state (eq. P12)."""
        return self.nonlinear_vector_field(t, y)
