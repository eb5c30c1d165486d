"""Shared geometry: the tether basis, the orbital and inertial frames, the relative wind.

Both the modal model (`models/modal/`) and the bead model (`models/lumped/`) resolve
vectors in the orbital frame at the centre of mass S, $(x_0, y_0, z_0)$ = (orbit normal,
local vertical, along-track) (docs/physics.md, eq. P2; docs/drag.md, eqs. D1-D7). The
functions here are the one definition of those frames and of the velocity relative to
the co-rotating air that both models use.
"""

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .constants import EARTH_ROTATION_RATE
from .orbit import OrbitState

LOCAL_VERTICAL = np.array([0.0, 1.0, 0.0])
"""$y_0$ in orbital-frame components: from the Earth's centre through S (outward)."""


def tether_basis(pitch, roll) -> Float[Array, "3 3"]:
    """Rows $i_c, j_c, k_c$ in orbital-frame components (docs/physics.md, eq. P2).

    $j_c = \\sin\\gamma\\,x_0 - \\cos\\gamma\\cos\\alpha\\,y_0 - \\cos\\gamma\\sin\\alpha\\,z_0$,
    $k_c = \\sin\\alpha\\,y_0 - \\cos\\alpha\\,z_0$,
    $i_c = \\cos\\gamma\\,x_0 + \\sin\\gamma\\cos\\alpha\\,y_0 + \\sin\\gamma\\sin\\alpha\\,z_0$.
    A row vector of tether-basis components `v` has orbital components `v @ basis`.
    """
    sin_pitch, cos_pitch = jnp.sin(pitch), jnp.cos(pitch)
    sin_roll, cos_roll = jnp.sin(roll), jnp.cos(roll)
    zero = jnp.zeros_like(pitch)
    return jnp.stack(
        [
            jnp.stack([cos_roll, sin_roll * cos_pitch, sin_roll * sin_pitch]),
            jnp.stack([sin_roll, -cos_roll * cos_pitch, -cos_roll * sin_pitch]),
            jnp.stack([zero, sin_pitch, -cos_pitch]),
        ]
    )


def orbital_to_inertial(argument_of_latitude, inclination) -> Float[Array, "3 3"]:
    """Columns $x_0, y_0, z_0$ in Earth-centred inertial components, eq. (D1).

    The inertial third axis is the Earth's spin axis and the first the ascending node
    (right ascension of the node zero: the atmosphere is axisymmetric, so the node's
    longitude changes nothing). With $\\psi$ = `argument_of_latitude` $= \\theta +
    \\theta_p$ (paper eq. 7b) and $i$ = `inclination`:
    $y_0 = (\\cos\\psi, \\sin\\psi\\cos i, \\sin\\psi\\sin i)$,
    $z_0 = (-\\sin\\psi, \\cos\\psi\\cos i, \\cos\\psi\\sin i)$,
    $x_0 = (0, -\\sin i, \\cos i)$. Orbital components `v` map to inertial `v @ M.T`.
    """
    sin_psi, cos_psi = jnp.sin(argument_of_latitude), jnp.cos(argument_of_latitude)
    sin_i, cos_i = jnp.sin(inclination), jnp.cos(inclination)
    zero = jnp.zeros_like(sin_psi * sin_i)
    normal = jnp.stack([zero, -sin_i + zero, cos_i + zero])
    vertical = jnp.stack([cos_psi + zero, sin_psi * cos_i, sin_psi * sin_i])
    horizontal = jnp.stack([-sin_psi + zero, cos_psi * cos_i, cos_psi * sin_i])
    return jnp.stack([normal, vertical, horizontal], axis=-1)


def earth_axis(argument_of_latitude, inclination) -> Float[Array, " 3"]:
    """The spin axis $k_E$ in orbital components, eq. (D5).

    $k_E = \\cos i\\,x_0 + \\sin i \\sin\\psi\\,y_0 + \\sin i\\cos\\psi\\,z_0$.
    """
    sin_i = jnp.sin(inclination)
    return jnp.stack(
        [
            jnp.cos(inclination) + jnp.zeros_like(argument_of_latitude),
            sin_i * jnp.sin(argument_of_latitude),
            sin_i * jnp.cos(argument_of_latitude),
        ]
    )


def relative_wind(
    orbit: OrbitState,
    inclination: ArrayLike,
    argument_of_perigee: ArrayLike,
    positions: Float[Array, "points 3"],
    velocities: Float[Array, "points 3"],
    rotation_rate: ArrayLike = EARTH_ROTATION_RATE,
    centre_of_mass_only: bool = False,
) -> Float[Array, "points 3"]:
    """Velocity of each point relative to the co-rotating air (m/s), eqs. (D6)-(D7).

    **Arguments:**

    - `orbit`: the `OrbitState` of S; `inclination`, `argument_of_perigee` (rad).
    - `positions`: points relative to S (m), orbital-frame components.
    - `velocities`: their inertial velocities relative to S (m/s), orbital components.
    - `rotation_rate`: $\\sigma$ (rad/s), the air's angular velocity about $k_E$.
    - `centre_of_mass_only`: the paper's eq. (7): every point is given the wind at S,
      $V = R_0\\sigma\\cos\\psi\\sin i\\,x_0 + \\dot R_0\\,y_0 + R_0(\\dot\\theta -
      \\sigma\\cos i)\\,z_0$; otherwise the exact wind
      $V = \\dot{\\mathbf R}_S + w - \\sigma k_E \\times (R_0 y_0 + R)$.

    **Returns:** $V$ in orbital components, shape `(points, 3)`.
    """
    psi = orbit.true_anomaly + jnp.asarray(argument_of_perigee, dtype=float)
    axis = earth_axis(psi, jnp.asarray(inclination, dtype=float))
    sigma = jnp.asarray(rotation_rate, dtype=float)
    zero = jnp.zeros_like(orbit.radius)
    centre_velocity = jnp.stack([zero, orbit.radius_rate, orbit.radius * orbit.anomaly_rate])
    centre_position = jnp.stack([zero, orbit.radius, zero])
    if centre_of_mass_only:
        wind = centre_velocity - sigma * jnp.cross(axis, centre_position)  # eq. (7a)
        return jnp.broadcast_to(wind, jnp.shape(positions))
    absolute = centre_position + positions
    return centre_velocity + velocities - sigma * jnp.cross(axis, absolute)
