"""Equations of motion of the lumped-mass (bead) tether model.

`docs/validation.md`, section "Lumped-mass model", eqs. (V1)-(V9). State: Cartesian
positions $R_k$ of the subsatellite (node 0) and beads (nodes $1..K$) relative to the
centre of mass S, with components in the orbital frame ($x_0$ orbit normal, $y_0$ local
vertical, up, $z_0 = x_0 \\times y_0$ along-track), and the rates $W_k = \\dot R_k$ of
those components (velocities seen in the rotating orbital frame). The Shuttle A is not
integrated: the centre-of-mass condition places it (eq. V3), as in the modal model.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float, Int

from ... import _validation
from ...deployment import AbstractDeploymentLaw
from ...frames import LOCAL_VERTICAL, orbital_to_inertial, relative_wind, tether_basis
from ...orbit import KeplerOrbit
from ...system import TetherSystem
from ..modal.lagrangian import _stable_inverse_distance_remainder
from . import reel

_ORBIT_NORMAL = np.array([1.0, 0.0, 0.0])


def relative_gravity(positions, radius, gravitational_parameter):
    """Exact inverse-square gravity minus that at S, per unit mass (m/s^2), eq. (V5).

    With $z = 2 (y_0\\cdot R)/R_0 + |R|^2/R_0^2$,
    $g(R_0 y_0 + R) - g(R_0 y_0) = -(\\mu/R_0^3)[R (1+z)^{-3/2} + R_0 y_0 f(z)]$,
    $f(z) = (1+z)^{-3/2} - 1$ evaluated as `expm1(-1.5 log1p(z))`, free of the
    cancellation that a direct difference suffers for $|R| \\ll R_0$.
    """
    radial = positions @ LOCAL_VERTICAL / radius
    squared = jnp.sum(positions**2, axis=-1) / radius**2
    remainder = jnp.expm1(-1.5 * jnp.log1p(2.0 * radial + squared))
    return -(gravitational_parameter / radius**3) * (
        positions * (1.0 + remainder)[..., None] + radius * remainder[..., None] * LOCAL_VERTICAL
    )


def _potential(masses, positions, radius, gravitational_parameter):
    """Gravitational potential energy relative to S (J), as modal eq. (P9)."""
    radial = positions @ LOCAL_VERTICAL / radius
    squared = jnp.sum(positions**2, axis=-1) / radius**2
    z = 2.0 * radial + squared
    per_mass = 0.5 * squared - _stable_inverse_distance_remainder(z)
    return gravitational_parameter / radius * jnp.sum(masses * per_mass)


def _safe_norm(vectors, active):
    """Length of each vector; 1 where `active` is false (avoids 0/0 in masked slots)."""
    squared = jnp.sum(vectors**2, axis=-1)
    return jnp.sqrt(jnp.where(active, squared, 1.0))


class LumpedModel(eqx.Module):
    """Point masses joined by tension-only Kelvin-Voigt springs, paid out from a reel.

    Shares `TetherSystem`, `KeplerOrbit` and the deployment law with the modal model.
    The tether is always tension-only here (a bead chain cannot push), whatever
    `system.tension_only` says.

    **Fields:**

    - `system`, `orbit`, `law`: as for `ModalModel`.
    - `segment_length`: $\\ell$, unstretched length of a released segment (m).
    - `material_damping`: $c$ in $T = EA\\,e + c\\,\\dot e$ (N s), Kelvin-Voigt
      damping of each segment's strain $e$; 0 for none.
    - `max_beads`: $K$, beads that the state can hold (static: it fixes shapes).
    - `drag`: `None`, or a `jaxtether.models.modal.drag.AerodynamicDrag`, whose
      atmosphere, coefficients, air rotation and wind option the chain uses (eq. V16).
    """

    system: TetherSystem
    orbit: KeplerOrbit
    law: AbstractDeploymentLaw
    segment_length: Float[Array, ""]
    material_damping: Float[Array, ""]
    max_beads: int = eqx.field(static=True)
    drag: eqx.Module | None = None

    def __init__(
        self,
        system: TetherSystem,
        orbit: KeplerOrbit,
        law: AbstractDeploymentLaw,
        segment_length: ArrayLike,
        max_beads: int,
        material_damping: ArrayLike = 0.0,
        drag: eqx.Module | None = None,
    ):
        self.system = system
        self.orbit = orbit
        self.law = law
        self.segment_length = jnp.asarray(segment_length, dtype=float)
        self.material_damping = jnp.asarray(material_damping, dtype=float)
        if not isinstance(max_beads, (int, np.integer)) or max_beads < 0:
            raise ValueError(f"max_beads = {max_beads!r}; give a whole number of beads >= 0.")
        self.max_beads = int(max_beads)
        self.drag = drag

    def __check_init__(self):
        _validation.require_positive("segment_length", self.segment_length, "m")
        _validation.require_nonnegative("material_damping", self.material_damping, "N s")

    @property
    def num_nodes(self) -> int:
        """Subsatellite plus beads: $K + 1$."""
        return self.max_beads + 1

    # -- reel bookkeeping ---------------------------------------------------------
    def reel(self, t, num_released):
        """$(s, \\dot s, m_k, m_A)$ at `t` with `num_released` beads out (eqs. V1-V2)."""
        history = self.law(t)
        reel_length = history.length - num_released.astype(float) * self.segment_length
        masses = reel.node_masses(
            self.system, self.segment_length, num_released, reel_length, self.max_beads
        )
        return reel_length, history.rate, masses, reel.shuttle_lump_mass(self.system, masses)

    def shuttle(self, t, y, num_released):
        """Position and rate of the Shuttle attachment point A (m, m/s), eq. (V3)."""
        positions, velocities = y
        reel_length, reel_rate, masses, shuttle_mass = self.reel(t, num_released)
        mass_flow = 0.5 * self.system.line_density * reel_rate
        return reel.shuttle_state(
            masses, shuttle_mass, positions, velocities, num_released, mass_flow
        )

    def _tension(self, chord, chord_rate, unstretched, unstretched_rate, active):
        """Tension-only Kelvin-Voigt tension (N) and strain of segments, eq. (V4)."""
        distance = _safe_norm(chord, active)
        strain = distance / unstretched - 1.0
        strain_rate = jnp.sum(chord * chord_rate, axis=-1) / (distance * unstretched) - (
            distance * unstretched_rate / unstretched**2
        )
        tension = self.system.axial_stiffness * strain + self.material_damping * strain_rate
        tension = jnp.where(active & (strain > 0.0), jnp.maximum(tension, 0.0), 0.0)
        return tension, strain, distance

    def segment_tensions(self, t, y, num_released):
        """Tensions (N) of segments $0..K-1$ (node $k$ to $k+1$) and of the reel segment."""
        positions, velocities = y
        reel_length, reel_rate, _, _ = self.reel(t, num_released)
        shuttle_position, shuttle_rate = self.shuttle(t, y, num_released)
        index = jnp.arange(self.max_beads)
        active = index < num_released
        chords = positions[1:] - positions[:-1]
        tensions, _, _ = self._tension(
            chords, velocities[1:] - velocities[:-1], self.segment_length, 0.0, active
        )
        reel_chord = shuttle_position - positions[num_released]
        reel_tension, _, _ = self._tension(
            reel_chord[None],
            (shuttle_rate - velocities[num_released])[None],
            reel_length,
            reel_rate,
            jnp.array([True]),
        )
        return tensions, reel_tension[0]

    def drag_forces(self, t, positions, inertial, shuttle_position, shuttle_velocity, n):
        """Aerodynamic forces (N) on the nodes and on the Shuttle lump, eq. (V16).

        Each segment (and the reel segment) takes the cross-flow drag of paper eq. (8a)
        at its midpoint, $F = -\\tfrac12 C_{d,c}\\rho\\,d_c\\,|d|\\,|V_n|\\,V_n$, with $V_n$
        the wind normal to its chord (or, with `tether_force="wind"`, along the whole
        wind), shared equally by its end nodes; the reel segment's half at A and the
        Shuttle's own drag go to the Shuttle lump. The subsatellite takes
        $-\\tfrac12 C_{d,b} A_b \\rho |V| V$ (paper eq. 6a). Winds come from
        `relative_wind` (eqs. D6-D7; the modal drag model evaluates the same equations in
        tether-basis components) and densities from the modal drag model's atmosphere, so
        both models see the same air. `inertial` are inertial velocities relative to S.
        """
        drag = self.drag
        system = self.system
        orbit = self.orbit.state(t)
        inclination = self.orbit.inclination
        perigee = self.orbit.argument_of_perigee
        nodes = jnp.arange(self.max_beads)
        active = jnp.concatenate([nodes < n, jnp.array([True])])
        starts = jnp.concatenate([positions[:-1], positions[n][None]])
        ends = jnp.concatenate([positions[1:], shuttle_position[None]])
        start_velocity = jnp.concatenate([inertial[:-1], inertial[n][None]])
        end_velocity = jnp.concatenate([inertial[1:], shuttle_velocity[None]])
        points = jnp.concatenate([0.5 * (starts + ends), positions[:1], shuttle_position[None]])
        velocities = jnp.concatenate(
            [0.5 * (start_velocity + end_velocity), inertial[:1], shuttle_velocity[None]]
        )
        winds = relative_wind(
            orbit,
            inclination,
            perigee,
            points,
            velocities,
            drag.rotation_rate,
            centre_of_mass_only=drag.wind == "centre_of_mass",
        )
        rotation = orbital_to_inertial(orbit.true_anomaly + perigee, inclination)
        absolute = (points + orbit.radius * LOCAL_VERTICAL) @ rotation.T
        densities = drag.atmosphere.density(absolute, t)

        chords = ends - starts
        lengths = _safe_norm(chords, active)
        tangents = chords / lengths[:, None]
        segment_winds = winds[:-2]
        normal = segment_winds - jnp.sum(segment_winds * tangents, -1, keepdims=True) * tangents
        normal_speed = jnp.sqrt(jnp.sum(normal**2, axis=-1) + 1e-300)
        pushed = normal if drag.tether_force == "crossflow" else segment_winds
        segment_forces = (
            -0.5
            * drag.tether_drag_coefficient
            * densities[:-2, None]
            * system.tether_diameter
            * (lengths * normal_speed)[:, None]
            * pushed
        )
        segment_forces = jnp.where(active[:, None], segment_forces, 0.0)
        half = 0.5 * segment_forces

        def body(coefficient, area, index):
            wind = winds[index]
            speed = jnp.sqrt(jnp.sum(wind**2) + 1e-300)
            return -0.5 * coefficient * area * densities[index] * speed * wind

        forces = jnp.zeros_like(positions)
        forces = forces.at[:-1].add(half[:-1]).at[1:].add(half[:-1])
        forces = forces.at[n].add(half[-1])
        forces = forces.at[0].add(
            body(drag.subsatellite_drag_coefficient, system.subsatellite_drag_area, -2)
        )
        on_shuttle = half[-1] + body(drag.shuttle_drag_coefficient, drag.shuttle_drag_area, -1)
        return forces, on_shuttle

    def vector_field(self, t, y, num_released: Int[Array, ""]):
        """diffrax vector field $d(R, W)/dt$ at `t` (s) with `num_released` beads out.

        Newton's law for each node in the rotating orbital frame, eq. (V7):
        $\\dot W = a - 2\\omega\\times W - \\dot\\omega\\times R - \\omega\\times(\\omega\\times R)$
        with $\\omega = \\dot\\theta x_0$ and the inertial acceleration relative to S
        $a_k = g_{rel}(R_k) + (F_k + I_k)/m_k - \\sum_j m_j g_{rel}(R_j) / m$:
        spring forces $F_k$ (eq. V4), the reel's mass-flow impulse $I_n$ on the last node
        while paying out (eq. V6) and the uniform term that keeps the centre of mass on
        the Keplerian orbit (the Lagrange multiplier of the centre-of-mass constraint,
        eq. V7). Nodes in the
        reel do not move.
        """
        positions, velocities = y
        system = self.system
        orbit = self.orbit.state(t)
        reel_length, reel_rate, masses, shuttle_mass = self.reel(t, num_released)
        mass_flow = 0.5 * system.line_density * reel_rate
        shuttle_position, shuttle_rate = reel.shuttle_state(
            masses, shuttle_mass, positions, velocities, num_released, mass_flow
        )
        nodes = jnp.arange(self.num_nodes)
        active = nodes <= num_released

        # Released segments k -> k+1 (unstretched l) and the reel segment n -> A (s).
        chords = positions[1:] - positions[:-1]
        segment_active = nodes[:-1] < num_released
        tensions, _, lengths = self._tension(
            chords, velocities[1:] - velocities[:-1], self.segment_length, 0.0, segment_active
        )
        pulls = (tensions / lengths)[:, None] * chords
        forces = jnp.zeros_like(positions).at[:-1].add(pulls).at[1:].add(-pulls)
        last_position = positions[num_released]
        last_rate = velocities[num_released]
        reel_chord = shuttle_position - last_position
        reel_tension, _, reel_distance = self._tension(
            reel_chord[None],
            (shuttle_rate - last_rate)[None],
            reel_length,
            reel_rate,
            jnp.array([True]),
        )
        forces = forces.at[num_released].add(reel_tension[0] / reel_distance[0] * reel_chord)

        angular_velocity = orbit.anomaly_rate * _ORBIT_NORMAL
        angular_acceleration = orbit.anomaly_acceleration * _ORBIT_NORMAL
        # Donor-cell rule, eq. (V6): mass joining the last node while paying out comes
        # from the reel at the exit velocity v_exit = v_A + (s_dot / s)(R_n - R_A) and
        # pushes it by m_dot (v_exit - v_n); mass leaving it while reeling in leaves at
        # the node's own velocity and exerts no force. Inertial velocities.
        exit_minus_last = (
            shuttle_rate
            - last_rate
            + jnp.cross(angular_velocity, shuttle_position - last_position)
            + (reel_rate / reel_length) * (last_position - shuttle_position)
        )
        forces = forces.at[num_released].add(jnp.maximum(mass_flow, 0.0) * exit_minus_last)

        radius = orbit.radius
        mu = self.orbit.gravitational_parameter
        gravity = relative_gravity(positions, radius, mu)
        shuttle_gravity = relative_gravity(shuttle_position, radius, mu)
        net_force = jnp.where(active, masses, 0.0) @ gravity + shuttle_mass * shuttle_gravity
        if self.drag is not None:
            # Drag enters F_k, and its total (with the Shuttle's share) the uniform term:
            # the centre of mass stays Keplerian, as in the modal drag model.
            inertial = velocities + jnp.cross(angular_velocity, positions)
            shuttle_inertial = shuttle_rate + jnp.cross(angular_velocity, shuttle_position)
            drag, on_shuttle = self.drag_forces(
                t, positions, inertial, shuttle_position, shuttle_inertial, num_released
            )
            drag = jnp.where(active[:, None], drag, 0.0)
            forces = forces + drag
            net_force = net_force + jnp.sum(drag, axis=0) + on_shuttle
        uniform = -net_force / system.total_mass

        safe_masses = jnp.where(active, masses, 1.0)
        inertial_acceleration = gravity + forces / safe_masses[:, None] + uniform
        acceleration = (
            inertial_acceleration
            - 2.0 * jnp.cross(angular_velocity, velocities)
            - jnp.cross(angular_acceleration, positions)
            - jnp.cross(angular_velocity, jnp.cross(angular_velocity, positions))
        )
        mask = active[:, None]
        return jnp.where(mask, velocities, 0.0), jnp.where(mask, acceleration, 0.0)

    # -- outputs ------------------------------------------------------------------
    def jacobi_integral(self, t, y, num_released) -> Float[Array, ""]:
        """$J = T_{rot} - \\tfrac12\\sum m|\\omega\\times R|^2 + U_g + U_e$ (J), eq. (V10).

        Kinetic energy of the motion seen in the orbital frame, centrifugal and exact
        gravitational potential (relative to S) and the springs' strain energy
        $\\tfrac12 EA\\,\\ell_u\\,e^2$ for $e > 0$. Conserved in a circular orbit at fixed
        length without damping.
        """
        positions, velocities = y
        system = self.system
        orbit = self.orbit.state(t)
        reel_length, _, masses, shuttle_mass = self.reel(t, num_released)
        shuttle_position, shuttle_rate = self.shuttle(t, y, num_released)
        angular_velocity = orbit.anomaly_rate * _ORBIT_NORMAL
        all_masses = jnp.concatenate([masses, shuttle_mass[None]])
        all_positions = jnp.concatenate([positions, shuttle_position[None]])
        all_rates = jnp.concatenate([velocities, shuttle_rate[None]])
        kinetic = 0.5 * all_masses @ jnp.sum(all_rates**2, axis=-1)
        swirl = jnp.cross(angular_velocity, all_positions)
        centrifugal = -0.5 * all_masses @ jnp.sum(swirl**2, axis=-1)
        gravity = _potential(
            all_masses, all_positions, orbit.radius, self.orbit.gravitational_parameter
        )
        nodes = jnp.arange(self.max_beads)
        segment_active = nodes < num_released
        chords = positions[1:] - positions[:-1]
        strain = _safe_norm(chords, segment_active) / self.segment_length - 1.0
        strain = jnp.where(segment_active, jnp.maximum(strain, 0.0), 0.0)
        reel_strain = jnp.maximum(
            jnp.linalg.norm(shuttle_position - positions[num_released]) / reel_length - 1.0, 0.0
        )
        elastic = (
            0.5
            * system.axial_stiffness
            * (self.segment_length * jnp.sum(strain**2) + reel_length * reel_strain**2)
        )
        return kinetic + centrifugal + gravity + elastic

    def coordinates(self, t, y, num_released) -> Float[Array, " coordinates"]:
        """The modal model's coordinates measured on the bead chain, eq. (V11).

        Pitch and roll of the chord A->B (docs/physics.md sign conventions), chord strain
        $|R_B - R_A| / L - 1$, and the projections $A_n = \\int_0^1 u\\,\\phi_n\\,d\\xi$,
        $B_n = \\int_0^1 v\\,\\phi_n\\,d\\xi$ of the deflections $u = (R - R_A)\\cdot i_c$,
        $v = (R - R_A)\\cdot k_c$, interpolated linearly in the unstretched coordinate
        $\\xi$ between nodes (bead $k$ sits at $\\xi_k = 1 - k\\ell/L$) and integrated
        exactly.
        """
        positions, _ = y
        num_modes = self.system.num_modes
        length = self.law(t).length
        shuttle_position, _ = self.shuttle(t, y, num_released)
        chord = positions[0] - shuttle_position
        distance = jnp.linalg.norm(chord)
        direction = chord / distance
        roll = jnp.arcsin(jnp.clip(direction[0], -1.0, 1.0))
        pitch = jnp.arctan2(-direction[2], -direction[1])
        basis = tether_basis(pitch, roll)
        out_normal, in_normal = basis[0], basis[2]
        nodes = jnp.arange(self.num_nodes)
        active = nodes <= num_released
        relative = positions - shuttle_position
        # Node 0 (B) lies on the chord; its deflection is zero up to round-off.
        out_deflection = jnp.where(active & (nodes > 0), relative @ out_normal, 0.0)
        in_deflection = jnp.where(active & (nodes > 0), relative @ in_normal, 0.0)
        xi = jnp.where(active, 1.0 - nodes.astype(float) * self.segment_length / length, 0.0)
        # Append A (xi = 0, no deflection); waiting nodes collapse onto it.
        xi = jnp.concatenate([xi, jnp.zeros(1)])
        out_deflection = jnp.concatenate([out_deflection, jnp.zeros(1)])
        in_deflection = jnp.concatenate([in_deflection, jnp.zeros(1)])
        start, end = xi[1:], xi[:-1]
        width = end - start
        wide = width > 1e-12
        safe_width = jnp.where(wide, width, 1.0)

        def slope(deflection):
            return jnp.where(wide, (deflection[:-1] - deflection[1:]) / safe_width, 0.0)

        wavenumbers = jnp.pi * jnp.arange(1, num_modes + 1, dtype=float)
        # int_a^b f sqrt2 sin(w xi) for linear f: the boundary terms telescope to zero
        # (u = 0 at both ends), leaving sqrt2 f' [sin(w b) - sin(w a)] / w^2.
        kernel = (
            jnp.sqrt(2.0)
            * (jnp.sin(jnp.outer(end, wavenumbers)) - jnp.sin(jnp.outer(start, wavenumbers)))
            / wavenumbers**2
        )
        out_modes = slope(out_deflection) @ kernel
        in_modes = slope(in_deflection) @ kernel
        strain = distance / length - 1.0
        return jnp.concatenate([jnp.stack([pitch, roll, strain]), out_modes, in_modes])

    def outputs(self, t, y, num_released):
        """$(q, \\dot q, T_A, T_B, J)$ at one instant, in the modal model's convention."""

        def measure(time, state):
            return self.coordinates(time, state, num_released)

        rates = self.vector_field(t, y, num_released)
        coordinates, coordinate_rates = jax.jvp(measure, (t, y), (jnp.ones_like(t), rates))
        tensions, reel_tension = self.segment_tensions(t, y, num_released)
        subsatellite_tension = jnp.where(num_released >= 1, tensions[0], reel_tension)
        return (
            coordinates,
            coordinate_rates,
            reel_tension,
            subsatellite_tension,
            self.jacobi_integral(t, y, num_released),
        )
