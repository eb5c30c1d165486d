"""Kinetic and potential energy of the deploying tethered system (docs/physics.md).

Everything here is written in the tether frame's right-handed unit basis
$(i_c, j_c, k_c)$: $j_c$ points along the nominal tether line from the Shuttle (A) to
the subsatellite (B), $k_c$ is the in-plane normal and $i_c$ the out-of-plane normal
(`docs/physics.md`, eq. P2). Vectors are arrays of components `[.., (i, j, k)]`.
"""

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from ...system import TetherSystem
from .quadrature import axial_quadrature, modal_quadrature


class Prescribed(eqx.Module):
    """The explicitly time-dependent quantities of the Lagrangian.

    The Lagrangian depends on time only through these; their time derivatives
    (another `Prescribed`, see `ModalModel.prescribed`) give the explicit part of
    $d/dt(\\partial \\mathcal{L} / \\partial \\dot q)$.

    **Fields:** `length` $L$ (m), `length_rate` $\\dot L$ (m/s), `radius` $R_0$ (m),
    `anomaly_rate` $\\dot\\theta$ (rad/s), `gravitational_parameter` $\\mu_E$ (m^3/s^2).
    """

    length: Float[Array, ""]
    length_rate: Float[Array, ""]
    radius: Float[Array, ""]
    anomaly_rate: Float[Array, ""]
    gravitational_parameter: Float[Array, ""]


def split_coordinates(q, num_modes: int):
    """(pitch, roll, strain, A, B) from the coordinate vector (eq. P1)."""
    return q[0], q[1], q[2], q[3 : 3 + num_modes], q[3 + num_modes :]


def _stable_inverse_distance_remainder(z):
    """$g(z) = (1 + z)^{-1/2} - 1 + z / 2$ without cancellation (eq. P9)."""
    root = jnp.sqrt(1.0 + z)
    return z**2 * (1.0 / (1.0 + root) + 1.0) / (2.0 * root * (1.0 + root))


def local_strain(strain, slope_squared):
    """$e = \\sqrt{(1 + \\epsilon)^2 + u_y^2 + v_y^2} - 1$, without cancellation (eq. P10)."""
    stretched = (1.0 + strain) ** 2 + slope_squared
    return (2.0 * strain + strain**2 + slope_squared) / (jnp.sqrt(stretched) + 1.0)


class TetherKinematics(eqx.Module):
    """Positions relative to S and inertial velocities of every mass in the system.

    **Fields** (all components in the $(i_c, j_c, k_c)$ basis):

    - `node_positions`, `node_velocities`: tether material at the quadrature nodes,
      shape `(nodes, 3)` (m, m/s). Positions are relative to S; velocities are inertial
      velocities relative to the attachment point A (orbital rotation included,
      eq. P6). The velocity of A relative to S is $-P/m$ with $P$ the momentum sum of
      eq. (P8); `kinetic_energy` accounts for it, and drag adds it back.
    - `node_masses`: $\\rho_c L w_k$ (kg).
    - `subsatellite_position`, `subsatellite_velocity`: shape `(3,)`, same frames.
    - `attachment_position`: the Shuttle attachment point A, shape `(3,)`.
    - `attachment_mass`: $m_a - \\rho_c L$ (kg).
    - `local_vertical`: $y_0$ in the tether basis, shape `(3,)`.
    - `strain_local`: local axial strain at the nodes (eq. P10).
    """

    node_positions: Float[Array, "nodes 3"]
    node_velocities: Float[Array, "nodes 3"]
    node_masses: Float[Array, " nodes"]
    subsatellite_position: Float[Array, " 3"]
    subsatellite_velocity: Float[Array, " 3"]
    attachment_position: Float[Array, " 3"]
    attachment_mass: Float[Array, ""]
    local_vertical: Float[Array, " 3"]
    strain_local: Float[Array, " nodes"]


def kinematics(
    system: TetherSystem,
    q,
    qdot,
    prescribed: Prescribed,
    axial=None,
    axial_rates=None,
    axial_strain=None,
) -> TetherKinematics:
    """Evaluate eqs. (P4)-(P7) of `docs/physics.md`.

    `axial`, `axial_rates` (m, m/s): amplitudes $C_m$ of the axial displacement
    $w = \\sum_m C_m \\psi_m(\\xi)$ and their rates (eq. P20), which move the nodes
    along $j_c$; `axial_strain` (m): the amplitudes that enter the local strain (eq.
    P21). `None` is zero. The model's own equations use $C = 0$ in the positions and the
    quasi-static $C^*$ in the strain (eq. P22); the reference differentiates through
    both at $C = 0$ to obtain the loads on the shapes.
    """
    num_modes = system.num_modes
    nodes, weights, shapes, slopes = modal_quadrature(num_modes, system.quadrature_points)
    pitch, roll, strain, out_modes, in_modes = split_coordinates(q, num_modes)
    pitch_rate, roll_rate, strain_rate, out_rates, in_rates = split_coordinates(qdot, num_modes)
    length = prescribed.length
    length_rate = prescribed.length_rate
    sin_pitch, cos_pitch = jnp.sin(pitch), jnp.cos(pitch)
    sin_roll, cos_roll = jnp.sin(roll), jnp.cos(roll)

    # Deflections u (along i_c) and v (along k_c) and their xi-derivatives, eq. (P4).
    out_deflection = shapes @ out_modes
    in_deflection = shapes @ in_modes
    out_rate = shapes @ out_rates
    in_rate = shapes @ in_rates
    out_slope = slopes @ out_modes
    in_slope = slopes @ in_modes

    along = nodes * length * (1.0 + strain)
    # The axial displacement w (eq. P20) and its xi-slope; w vanishes at both ends.
    if axial is not None or axial_strain is not None:
        axial_strains, axial_shapes, _ = axial_quadrature(num_modes, system.quadrature_points)
    axial_slope = 0.0
    if axial is not None:
        along = along + axial_shapes @ axial
        axial_slope = axial_strains @ axial
    positions = jnp.stack([out_deflection, along, in_deflection], axis=-1)

    # Material points move out along the tether: xi_dot = (1 - xi) L_dot / L, eq. (P5).
    flow = (1.0 - nodes) * length_rate / length
    # Relative velocity in the orbital frame, with the tether frame's rotation
    # (d j_c/d pitch = cos(roll) k_c, d j_c/d roll = i_c, ...; eq. P6).
    velocity_i = (
        along * roll_rate + out_rate + flow * out_slope + in_deflection * sin_roll * pitch_rate
    )
    velocity_j = (
        nodes * length * strain_rate
        + length_rate * (1.0 + strain)
        - out_deflection * roll_rate
        - in_deflection * cos_roll * pitch_rate
    )
    if axial is not None:
        velocity_j = velocity_j + flow * axial_slope
    if axial_rates is not None:
        velocity_j = velocity_j + axial_shapes @ axial_rates
    velocity_k = (
        along * cos_roll * pitch_rate
        - out_deflection * sin_roll * pitch_rate
        + in_rate
        + flow * in_slope
    )
    relative_velocities = jnp.stack([velocity_i, velocity_j, velocity_k], axis=-1)
    # The orbital frame turns at theta_dot about the orbit normal x0, which has the
    # components (cos roll, sin roll, 0) in the tether basis.
    orbit_normal = jnp.stack([cos_roll, sin_roll, jnp.zeros_like(roll)])
    angular_velocity = prescribed.anomaly_rate * orbit_normal

    def inertial(position, velocity):
        return velocity + jnp.cross(angular_velocity, position)

    node_velocities = inertial(positions, relative_velocities)

    tip_along = length * (1.0 + strain)
    tip_position = jnp.stack([jnp.zeros_like(tip_along), tip_along, jnp.zeros_like(tip_along)])
    tip_relative = jnp.stack(
        [
            tip_along * roll_rate,
            length * strain_rate + length_rate * (1.0 + strain),
            tip_along * cos_roll * pitch_rate,
        ]
    )
    tip_velocity = inertial(tip_position, tip_relative)

    node_masses = system.line_density * length * weights
    # Centre-of-mass condition, paper eq. (1a): the whole system's first moment about
    # S vanishes; the stowed tether sits at A with the Shuttle (eq. P3).
    first_moment = node_masses @ positions + system.subsatellite_mass * tip_position
    attachment = -first_moment / system.total_mass

    local_vertical = jnp.stack([sin_roll * cos_pitch, -cos_roll * cos_pitch, sin_pitch])
    slope_squared = (out_slope**2 + in_slope**2) / length**2
    # The local stretch 1 + epsilon + w'/L (eq. P21).
    node_strain = strain * jnp.ones_like(nodes)
    if axial_strain is not None:
        node_strain = node_strain + (axial_strains @ axial_strain) / length
    return TetherKinematics(
        node_positions=positions + attachment,
        node_velocities=node_velocities,
        node_masses=node_masses,
        subsatellite_position=tip_position + attachment,
        subsatellite_velocity=tip_velocity,
        attachment_position=attachment,
        attachment_mass=system.shuttle_mass - system.line_density * length,
        local_vertical=local_vertical,
        strain_local=local_strain(node_strain, slope_squared),
    )


def kinetic_energy(system: TetherSystem, kin: TetherKinematics) -> Float[Array, ""]:
    """Kinetic energy of the motion relative to S, eq. (P8) (J).

    With velocities $w$ relative to the attachment point A (which the Shuttle and the
    stowed tether share), $T = \\tfrac12 \\sum m w^2 - |\\sum m w|^2 / (2 m)$: the
    two-body reduction for a finite Shuttle mass.
    """
    node_term = kin.node_masses @ jnp.sum(kin.node_velocities**2, axis=-1)
    tip_term = system.subsatellite_mass * jnp.sum(kin.subsatellite_velocity**2)
    momentum = kin.node_masses @ kin.node_velocities + (
        system.subsatellite_mass * kin.subsatellite_velocity
    )
    return 0.5 * (node_term + tip_term) - 0.5 * jnp.sum(momentum**2) / system.total_mass


def gravitational_energy(
    system: TetherSystem, kin: TetherKinematics, prescribed: Prescribed
) -> Float[Array, ""]:
    """Exact inverse-square potential relative to that of S, eq. (P9) (J).

    Each point mass contributes $(\\mu m / R_0)[s^2/2 - g(z)]$ with
    $z = 2 (y_0 \\cdot R)/R_0 + |R|^2/R_0^2$; the term linear in $R$ is dropped
    because it sums to zero over the system (eq. 1a).
    """
    radius = prescribed.radius

    def point(mass, position):
        radial = position @ kin.local_vertical / radius
        squared = jnp.sum(position**2, axis=-1) / radius**2
        z = 2.0 * radial + squared
        return mass * (0.5 * squared - _stable_inverse_distance_remainder(z))

    total = (
        jnp.sum(point(kin.node_masses, kin.node_positions))
        + point(system.subsatellite_mass, kin.subsatellite_position)
        + point(kin.attachment_mass, kin.attachment_position)
    )
    return prescribed.gravitational_parameter / radius * total


def elastic_energy(
    system: TetherSystem, kin: TetherKinematics, prescribed: Prescribed
) -> Float[Array, ""]:
    """$\\tfrac12 EA \\int_0^L e^2 dy$ with the local strain $e$ of eq. (P10) (J).

    With `tension_only` the tether cannot push: $e$ is replaced by $\\max(e, 0)$.
    """
    strain = kin.strain_local
    if system.tension_only:
        strain = jnp.maximum(strain, 0.0)
    _, weights, _, _ = modal_quadrature(system.num_modes, system.quadrature_points)
    return 0.5 * system.axial_stiffness * prescribed.length * (weights @ strain**2)


def lagrangian(
    system: TetherSystem,
    q,
    qdot,
    prescribed: Prescribed,
    axial=None,
    axial_rates=None,
    axial_strain=None,
) -> Float[Array, ""]:
    """$\\mathcal{L} = T - U_g - U_e$, eq. (P11) (J); the axial arguments as in `kinematics`."""
    kin = kinematics(system, q, qdot, prescribed, axial, axial_rates, axial_strain)
    return (
        kinetic_energy(system, kin)
        - gravitational_energy(system, kin, prescribed)
        - elastic_energy(system, kin, prescribed)
    )
