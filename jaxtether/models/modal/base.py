"""What the nonlinear and the linearised modal models share (docs/physics.md, eqs. P1-P16).

Lagrange's equations with $L(t)$ and the orbit given (docs/physics.md, eq. P12):
$M(q, t)\\,\\ddot q = \\partial\\mathcal L/\\partial q + Q
- (\\partial^2 \\mathcal L / \\partial \\dot q\\,\\partial q)\\,\\dot q
- \\partial_t (\\partial \\mathcal L / \\partial \\dot q)$,
with $M = \\partial^2\\mathcal L / \\partial \\dot q^2$. `AbstractModalModel` holds the
system, the orbit, the deployment law and the external forces, and evaluates the
nonlinear equations (`accelerations`, closed form in `equations.py`; `reference_accelerations`,
automatic differentiation of eq. P11) and the outputs; its concrete subclasses differ only
in the vector field they integrate: `ModalModel` the nonlinear one, `LinearisedModel` its
linearisation about a reference state.
"""

import abc

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ...deployment import AbstractDeploymentLaw
from ...orbit import KeplerOrbit
from ...system import TetherSystem
from ..base import AbstractModel, ModelOutputs
from ..strain import gravity_gradient_strain
from .equations import (
    AXIAL_ITERATIONS,
    closed_form_accelerations,
    closed_form_axial_amplitudes,
)
from .forces import AbstractGeneralisedForce, ForceContext, PointKinematics
from .lagrangian import (
    Prescribed,
    elastic_energy,
    kinematics,
    lagrangian,
    local_strain,
    split_coordinates,
)
from .quadrature import axial_quadrature, end_slopes

_STRAIN_NEWTON_STEPS = 8
_EQUILIBRIUM_NEWTON_STEPS = 12


def coordinate_scales(num_modes: int) -> np.ndarray:
    """Scales that make the integrated state O(1): rad, rad, 1e-3, m, ..., m.

    The integrator's error control sees $q / s$ and $\\dot q / (\\Omega s)$, so one
    tolerance fits angles, a strain of order $10^{-3}$ and deflections in metres.
    """
    return np.concatenate([[1.0, 1.0, 1e-3], np.ones(2 * num_modes)])


class StaticEquilibrium(eqx.Module):
    """The static equilibrium of `AbstractModalModel.static_equilibrium` (eq. P16).

    **Fields:** `pitch`, `roll` (rad), `strain` (dimensionless), `out_of_plane` ($A_n$,
    m), `in_plane` ($B_n$, m), and `residual`: the largest remaining acceleration per
    $\\Omega^2$, in units of 1 rad, the gravity-gradient strain and the length (about
    1e-14 at a converged root).
    """

    pitch: Float[Array, ""]
    roll: Float[Array, ""]
    strain: Float[Array, ""]
    out_of_plane: Float[Array, " modes"]
    in_plane: Float[Array, " modes"]
    residual: Float[Array, ""]


class AbstractModalModel(AbstractModel):
    """A modal model: system, orbit, deployment law and external forces.

    This is the fixed description (the "model"); the evolving state is a flat vector
    $y = [q / s, \\dot q / (\\Omega s)]$ with $q$ ordered as in eq. (P1):
    pitch, roll (rad), strain, $A_1..A_N$, $B_1..B_N$ (m).

    **Fields:** `system` (`TetherSystem`), `orbit` (`KeplerOrbit`), `law`
    (`AbstractDeploymentLaw`), `forces` (a tuple of `AbstractGeneralisedForce`).
    Concrete subclasses implement `vector_field`.
    """

    system: eqx.AbstractVar[TetherSystem]
    orbit: eqx.AbstractVar[KeplerOrbit]
    law: eqx.AbstractVar[AbstractDeploymentLaw]
    forces: eqx.AbstractVar[tuple[AbstractGeneralisedForce, ...]]

    @abc.abstractmethod
    def vector_field(self, t, y, args=None) -> Float[Array, " state"]:
        """diffrax vector field $dy/dt$ for the scaled state."""

    # -- time-dependent data ------------------------------------------------------
    def prescribed(self, t) -> tuple[Prescribed, Prescribed]:
        """The prescribed quantities at `t` and their time derivatives."""
        orbit = self.orbit.state(t)
        length = self.law(t)
        values = Prescribed(
            length=length.length,
            length_rate=length.rate,
            radius=orbit.radius,
            anomaly_rate=orbit.anomaly_rate,
            gravitational_parameter=self.orbit.gravitational_parameter,
        )
        rates = Prescribed(
            length=length.rate,
            length_rate=length.acceleration,
            radius=orbit.radius_rate,
            anomaly_rate=orbit.anomaly_acceleration,
            gravitational_parameter=jnp.zeros_like(self.orbit.gravitational_parameter),
        )
        return values, rates

    def force_context(self, t, points: PointKinematics | None = None) -> ForceContext:
        return ForceContext(
            system=self.system,
            orbit=self.orbit.state(t),
            length=self.law(t),
            inclination=self.orbit.inclination,
            argument_of_perigee=self.orbit.argument_of_perigee,
            points=points,
        )

    # -- state packing ------------------------------------------------------------
    @property
    def scales(self) -> np.ndarray:
        return coordinate_scales(self.system.num_modes)

    def pack(self, q, qdot) -> Float[Array, " state"]:
        """State vector from coordinates (SI) and their rates (SI per second)."""
        scales = self.scales
        return jnp.concatenate([q / scales, qdot / (self.orbit.mean_motion * scales)])

    def unpack(self, y) -> tuple[Float[Array, " coordinates"], Float[Array, " coordinates"]]:
        """Coordinates and rates (SI) from a state vector."""
        scales = self.scales
        n = self.system.num_coordinates
        return y[:n] * scales, y[n:] * (self.orbit.mean_motion * scales)

    # -- mechanics ----------------------------------------------------------------
    def lagrangian(self, t, q, qdot) -> Float[Array, ""]:
        """$\\mathcal L(q, \\dot q, t)$ (J), eq. (P11)."""
        values, _ = self.prescribed(t)
        return lagrangian(self.system, q, qdot, values)

    def generalised_force(
        self, t, q, qdot, points: PointKinematics | None = None
    ) -> Float[Array, " loads"]:
        """Sum of the external generalised forces (zero without forces).

        One entry per coordinate (eq. P1), then, when the system has axial shapes, the
        loads on them (eq. P22): `system.num_coordinates + system.axial_shapes` entries.
        `points`: the `PointKinematics` at `(q, qdot)`, if the caller has them.
        """
        total = jnp.zeros(self.system.num_coordinates + self.system.axial_shapes, q.dtype)
        if self.forces:
            context = self.force_context(t, points)
            for force in self.forces:
                total = total + force(t, q, qdot, context)
        return total

    def accelerations(self, t, q, qdot) -> Float[Array, " coordinates"]:
        """$\\ddot q$ from Lagrange's equations (P12), in closed form (`equations.py`).

        `reference_accelerations` evaluates the same equations by automatic
        differentiation of the Lagrangian; `tests/test_equations.py` holds the two equal to
        1e-12 relative (measured 2e-15), and the closed form is 2.6-6x cheaper
        (`benchmarks/rhs_speed.py`).
        """
        return closed_form_accelerations(self, t, q, qdot)

    def reference_accelerations(self, t, q, qdot) -> Float[Array, " coordinates"]:
        """$\\ddot q$ from Lagrange's equations (P12) by automatic differentiation of (P11)."""
        values, rates = self.prescribed(t)
        system = self.system

        def momentum(q_, qdot_, values_):
            return jax.grad(lagrangian, argnums=2)(system, q_, qdot_, values_)

        mass_matrix = jax.jacfwd(momentum, argnums=1)(q, qdot, values)
        # d/dt of the momentum at fixed qddot: through q (velocity qdot) and through
        # the explicit time dependence (tangents = the prescribed rates).
        _, momentum_drift = jax.jvp(
            lambda q_, v_: momentum(q_, qdot, v_), (q, values), (qdot, rates)
        )
        # The elastic energy at the quasi-static axial amplitudes C* (eq. P22), held
        # fixed: the positions stay those of the uniform strain.
        axial_strain = self.reference_axial_amplitudes(t, q, qdot) if system.axial_shapes else None
        force = jax.grad(lagrangian, argnums=1)(system, q, qdot, values, axial_strain=axial_strain)
        force = force + self.generalised_force(t, q, qdot)[: system.num_coordinates]
        return jnp.linalg.solve(mass_matrix, force - momentum_drift)

    def reference_axial_amplitudes(self, t, q, qdot) -> Float[Array, " shapes"]:
        """$C^*$ of eq. (P22) (m) by automatic differentiation of the extended (P11).

        The Lagrangian with the axial displacement $w = \\sum C_m\\psi_m$ in the
        positions and in the strain gives the load on each shape at $C = \\dot C = 0$
        and $\\ddot q = 0$, $\\partial\\mathcal L/\\partial C + Q_C
        - d/dt(\\partial\\mathcal L/\\partial\\dot C)$; the iteration of eq. (P23) then
        adds back the elastic part at $C = 0$ and subtracts it at each iterate (the
        gradient of the elastic energy (P10) in the strain's amplitudes, positions fixed).
        """
        values, rates = self.prescribed(t)
        system = self.system
        zero = jnp.zeros(system.axial_shapes, q.dtype)

        def extended(q_, axial_, axial_rates_, values_):
            return lagrangian(system, q_, qdot, values_, axial_, axial_rates_, axial_)

        def axial_momentum(q_, axial_, values_):
            return jax.grad(extended, argnums=2)(q_, axial_, zero, values_)

        def elastic_load(axial_strain):
            def energy(amplitudes):
                kin = kinematics(system, q, qdot, values, axial_strain=amplitudes)
                return elastic_energy(system, kin, values)

            return jax.grad(energy)(axial_strain)

        _, drift = jax.jvp(axial_momentum, (q, zero, values), (qdot, zero, rates))
        load = jax.grad(extended, argnums=1)(q, zero, zero, values) - drift
        load = load + self.generalised_force(t, q, qdot)[system.num_coordinates :]
        load = load + elastic_load(zero)
        axial = zero
        for _ in range(AXIAL_ITERATIONS):
            axial = axial + values.length / system.axial_stiffness * (load - elastic_load(axial))
        return axial

    def nonlinear_vector_field(self, t, y) -> Float[Array, " state"]:
        """$dy/dt$ of the nonlinear equations (P12) for the scaled state."""
        q, qdot = self.unpack(y)
        qddot = self.accelerations(t, q, qdot)
        scales = self.scales
        return jnp.concatenate([qdot / scales, qddot / (self.orbit.mean_motion * scales)])

    # -- the simulation interface (`AbstractModel`) ------------------------------
    def initial_state(self, coordinates, velocities) -> Float[Array, " state"]:
        return self.pack(coordinates, velocities)

    @property
    def switch_times(self) -> Float[Array, " switches"]:
        return self.law.switch_times

    def outputs(self, t, y) -> ModelOutputs:
        q, qdot = self.unpack(y)
        tension_a, tension_b = self.end_tensions(t, q, qdot)
        return ModelOutputs(
            coordinates=q,
            velocities=qdot,
            length=self.law(t).length,
            tension_shuttle=tension_a,
            tension_subsatellite=tension_b,
            jacobi=self.jacobi_integral(t, q, qdot),
        )

    # -- outputs ------------------------------------------------------------------
    def jacobi_integral(self, t, q, qdot) -> Float[Array, ""]:
        """$h = \\dot q \\cdot \\partial\\mathcal L/\\partial\\dot q - \\mathcal L$ (J), eq. (P13).

        Conserved for a circular orbit, fixed length and no external forces.
        """
        value, momentum = jax.value_and_grad(self.lagrangian, argnums=2)(t, q, qdot)
        return qdot @ momentum - value

    def end_tensions(self, t, q, qdot) -> tuple[Float[Array, ""], Float[Array, ""]]:
        """Tension (N) at the Shuttle end and at the subsatellite end, eq. (P14).

        With axial shapes the local strain there includes $w'/L$ at the quasi-static
        amplitudes (eq. P23), which depend on the rates `qdot` as well.
        """
        system = self.system
        length = self.law(t).length
        _, _, strain, out_modes, in_modes = split_coordinates(q, system.num_modes)
        at_shuttle, at_subsatellite = end_slopes(system.num_modes)
        shuttle_strain = subsatellite_strain = strain
        if system.axial_shapes:
            axial = closed_form_axial_amplitudes(self, t, q, qdot) / length
            _, _, (shuttle_axial, subsatellite_axial) = axial_quadrature(
                system.num_modes, system.quadrature_points
            )
            shuttle_strain = strain + shuttle_axial @ axial
            subsatellite_strain = strain + subsatellite_axial @ axial

        def tension(slopes, node_strain):
            slope_squared = ((slopes @ out_modes) ** 2 + (slopes @ in_modes) ** 2) / length**2
            local = local_strain(node_strain, slope_squared)
            if system.tension_only:
                local = jnp.maximum(local, 0.0)
            return system.axial_stiffness * local

        return tension(at_shuttle, shuttle_strain), tension(at_subsatellite, subsatellite_strain)

    def static_strain(
        self, t: ArrayLike, pitch: ArrayLike = 0.0, roll: ArrayLike = 0.0
    ) -> Float[Array, ""]:
        """Strain at which the axial acceleration vanishes, all rates zero (eq. P15).

        The quasi-static stretch of a straight tether at `pitch`, `roll` (rad),
        including the reel's acceleration $\\ddot L$ at time `t`.
        """
        n = self.system.num_coordinates
        values, _ = self.prescribed(t)
        rough = gravity_gradient_strain(self.system, self.orbit.mean_motion, values.length)

        def residual(scaled_strain):
            q = jnp.zeros(n).at[0].set(pitch).at[1].set(roll).at[2].set(scaled_strain * rough)
            return self.accelerations(t, q, jnp.zeros(n))[2] / (self.orbit.mean_motion**2)

        def newton(_, scaled_strain):
            value, slope = jax.jvp(residual, (scaled_strain,), (jnp.ones_like(scaled_strain),))
            return scaled_strain - value / slope

        # Newton's method on the strain in units of the rough estimate (an O(1) number):
        # the residual is Hooke's law plus small geometric terms, nearly affine, so the
        # iteration converges quadratically from 1 and reaches round-off in 3-4 steps; 8
        # fixed steps leave a margin. A fixed count (no convergence test) compiles one
        # loop body and differentiates by unrolling, whose tangent converges with the
        # iterate (Newton's map has zero derivative at the root); measured equal to the
        # implicit-function derivative of a root finder to all printed digits.
        scaled = jax.lax.fori_loop(0, _STRAIN_NEWTON_STEPS, newton, jnp.asarray(1.0))
        return scaled * rough

    def static_equilibrium(self, t: ArrayLike, pitch: ArrayLike = 0.0) -> StaticEquilibrium:
        """The static equilibrium at time `t`, all rates zero (eq. P16).

        Pitch $\\alpha$, roll $\\gamma$, strain $\\epsilon$ and the modes $A_n$, $B_n$ at
        which every acceleration vanishes: the tidal, drag and reel-acceleration loads
        balanced by the tether's tension and its bow (in the orbital plane from the
        along-track wind, out of it from the rotating air's cross wind). `pitch` (rad)
        is the starting guess: the drag equilibrium of eqs. (10)-(11) of a straight rigid
        tether (`jaxtether.reference.reference_state`) is a good one.

        Newton's method with the Jacobian by forward-mode differentiation, a fixed
        number of steps (one compiled loop body; works under `jax.jit` and `jax.vmap`).
        Check `StaticEquilibrium.residual` before trusting the result: it is not small
        when there is no equilibrium near the guess (e.g. drag laying the tether flat).
        """
        system = self.system
        num_modes = system.num_modes
        n = system.num_coordinates
        values, _ = self.prescribed(t)
        rough = gravity_gradient_strain(system, self.orbit.mean_motion, values.length)
        # Unknowns in O(1) units: angles (rad), strain / rough estimate, A_n and B_n / L.
        one = jnp.ones_like(rough)
        units = jnp.concatenate(
            [jnp.stack([one, one, rough]), jnp.full(2 * num_modes, values.length)]
        )
        # Accelerations per Omega^2 in the same units.
        acceleration_units = units * self.orbit.mean_motion**2

        def residual(x):
            return self.accelerations(t, x * units, jnp.zeros(n)) / acceleration_units

        def newton(_, x):
            jacobian = jax.jacfwd(residual)(x)
            return x - jnp.linalg.solve(jacobian, residual(x))

        # From the guess, zero roll, the rough strain and a straight tether, Newton
        # converges quadratically: the Fig. 4 tether at 100 km under drag (N = 2: B_1 =
        # 288 m, B_2 = -335 m, A_1 = -17 m, A_2 = 20 m) reaches round-off in 5 steps;
        # 12 leave a margin.
        start = jnp.concatenate(
            [jnp.stack([jnp.asarray(pitch, float), 0.0 * one, one]), jnp.zeros(2 * num_modes)]
        )
        x = jax.lax.fori_loop(0, _EQUILIBRIUM_NEWTON_STEPS, newton, start)
        q = x * units
        return StaticEquilibrium(
            pitch=q[0],
            roll=q[1],
            strain=q[2],
            out_of_plane=q[3 : 3 + num_modes],
            in_plane=q[3 + num_modes :],
            residual=jnp.max(jnp.abs(residual(x))),
        )
