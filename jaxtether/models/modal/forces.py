"""The interface through which external forces (drag, control) enter the modal model."""

import abc

import equinox as eqx
from jaxtyping import Array, Float

from ...deployment import LengthHistory
from ...orbit import OrbitState
from ...system import TetherSystem


class PointKinematics(eqx.Module):
    """Positions and velocities of every point, as the equations of motion found them.

    Rows: the tether's quadrature nodes (from the Shuttle), the subsatellite, the
    Shuttle's attachment point A. Tether-basis components $(i_c, j_c, k_c)$
    (docs/physics.md, eqs. P4-P7).

    **Fields:**

    - `positions`: relative to the centre of mass S (m).
    - `velocities`: inertial velocities relative to S (m/s), the frame's rotation
      included (eq. P6).
    """

    positions: Float[Array, "points 3"]
    velocities: Float[Array, "points 3"]


class ForceContext(eqx.Module):
    """What a force model may read at one instant besides the coordinates.

    **Fields:**

    - `system`: the `TetherSystem`.
    - `orbit`: the `OrbitState` of the centre of mass at this time.
    - `length`: the `LengthHistory` ($L$, $\\dot L$, $\\ddot L$) at this time.
    - `inclination`, `argument_of_perigee`: of the orbit (rad), for the rotating air.
    - `points`: the `PointKinematics` at $(q, \\dot q)$ when the caller has them (the
      closed-form equations do), so that a force need not evaluate them again; `None`
      otherwise.
    """

    system: TetherSystem
    orbit: OrbitState
    length: LengthHistory
    inclination: Float[Array, ""]
    argument_of_perigee: Float[Array, ""]
    points: PointKinematics | None = None


class AbstractGeneralisedForce(eqx.Module):
    """A generalised force $Q_i$ on the coordinates $q$ (paper eq. 5 and 8b).

    Concrete forces return, for coordinates ordered as in `docs/physics.md` eq. (P1)
    (pitch, roll, strain, $A_1..A_N$, $B_1..B_N$), the virtual-work coefficients
    $Q_i = \\sum F \\cdot \\partial R / \\partial q_i$: N m for the angles and the strain,
    N for the modal amplitudes.
    """

    @abc.abstractmethod
    def __call__(
        self,
        t: Float[Array, ""],
        coordinates: Float[Array, " coordinates"],
        velocities: Float[Array, " coordinates"],
        context: ForceContext,
    ) -> Float[Array, " coordinates"]:
        """$Q(t, q, \\dot q)$."""
