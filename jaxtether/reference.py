"""The reference (equilibrium) state with drag: paper eqs. (10)-(11).

The steady attitude of the non-deploying, non-vibrating system on the circular orbit
of radius $R_0 = a$: a straight rigid tether of length $L$ at rest in the orbital frame,
where the gravity-gradient and centrifugal torques balance the drag torque. The
equations are re-derived in the project's convention (pitch $\\alpha$ and roll
$\\gamma$ as deviations from the downward vertical; `docs/drag.md`, eqs. D11-D15):

- eq. (11), air rotation neglected ($\\sigma = 0$, as the paper does): $\\gamma_0 = 0$
  and $\\cos\\alpha_0\\,[3\\sin\\alpha_0 - D(\\alpha_0) / I_S] = 0$, solved by
  bisection on $[0, \\pi/2]$, where the bracket is increasing; if it is still
  negative at $\\pi/2$ (eq. 11g, drag wins) the tether lies horizontal,
  $\\alpha_0 = \\pi/2$.
- eq. (10), with the rotating air at a given argument of latitude $\\psi$: both
  balances solved by Newton's method from the eq. (11) solution.

The result serves as the initial state of a simulation (`ReferenceState.initial_state`)
and as the linearisation point of the linearised model.
"""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import optimistix as optx
from jaxtyping import Array, ArrayLike, Bool, Float

from . import _validation
from .atmosphere import geodetic_altitude
from .frames import orbital_to_inertial, tether_basis
from .models.modal.drag import AerodynamicDrag
from .orbit import KeplerOrbit
from .state import TetherState
from .system import TetherSystem

# Gauss-Legendre nodes for the tether integral J of eq. (D13). The integrand is
# rho0 exp(k y) y with |k L| <= L / h0 ~ 15 for a 100 km tether: 64 nodes integrate it to
# round-off (the error bound falls like (|k| L / 2)^128 / 128!).
_TETHER_NODES = 64
_BISECTION = optx.Bisection(rtol=1e-14, atol=1e-13)
_NEWTON = optx.Newton(rtol=1e-13, atol=1e-13)


class ReferenceState(eqx.Module):
    """Equilibrium pitch and roll of the non-deploying system with drag.

    **Fields:**

    - `pitch`: $\\alpha_0$ (rad), deviation from the downward local vertical, positive
      with the subsatellite trailing.
    - `roll`: $\\gamma_0$ (rad).
    - `horizontal`: true where eq. (11g) holds and the tether lies horizontal
      ($\\alpha_0 = \\pi/2$).
    - `length`: $L$ (m) for which it was computed.
    """

    pitch: Float[Array, ""]
    roll: Float[Array, ""]
    horizontal: Bool[Array, ""]
    length: Float[Array, ""]

    def initial_state(self, num_modes: int) -> TetherState:
        """A `TetherState` at rest in the orbital frame at this attitude, no vibration."""
        return TetherState(num_modes, pitch=self.pitch, roll=self.roll)


class _Balance(eqx.Module):
    """Torques on the rigid tether at rest, eqs. (D11)-(D14); all SI units."""

    system: TetherSystem
    drag: AerodynamicDrag
    length: Float[Array, ""]
    radius: Float[Array, ""]
    mean_motion: Float[Array, ""]
    inclination: Float[Array, ""]
    argument_of_latitude: Float[Array, ""]
    rotation_rate: Float[Array, ""]

    @property
    def centre_offset(self):
        """$y_S$ (m): distance of S from the Shuttle along the tether, eq. (1a)."""
        system, length = self.system, self.length
        first_moment = system.subsatellite_mass * length + 0.5 * system.line_density * length**2
        return first_moment / system.total_mass

    @property
    def inertia(self):
        """$I_S = \\rho_c L^3/3 + m_b L^2 - m y_S^2$ (kg m^2), about S (eq. D11)."""
        system, length = self.system, self.length
        about_shuttle = system.line_density * length**3 / 3.0 + system.subsatellite_mass * length**2
        return about_shuttle - system.total_mass * self.centre_offset**2

    def centre_altitude(self):
        """Geodetic altitude of S (m) at the argument of latitude $\\psi$."""
        rotation = orbital_to_inertial(self.argument_of_latitude, self.inclination)
        return geodetic_altitude(rotation[:, 1] * self.radius)

    def wind(self):
        """Eq. (7a) on the circular orbit: $V$ in orbital components (m/s)."""
        sigma = self.rotation_rate
        return jnp.stack(
            [
                self.radius
                * sigma
                * jnp.cos(self.argument_of_latitude)
                * jnp.sin(self.inclination),
                jnp.zeros_like(self.radius),
                self.radius * (self.mean_motion - sigma * jnp.cos(self.inclination)),
            ]
        )

    def drag_lever(self, pitch, roll):
        """$G$ (kg m/s): the drag moment per unit wind speed, eq. (D13).

        $Q_\\alpha = -\\cos\\gamma\\,G\\,V_k$ and $Q_\\gamma = -G\\,V_i$ with
        $G = \\tfrac12[C_{d,c} d_c |V_n| J + C_{d,b} A_b \\rho_B |V| (L - y_S)
        - C_{d,a} A_a \\rho_A |V| y_S]$, $J = \\int_0^L \\rho(y)(y - y_S)\\,dy$.
        Returns `(G, V_i, V_k)` with $V$ in the tether basis.
        """
        system, drag, length = self.system, self.drag, self.length
        wind = tether_basis(pitch, roll) @ self.wind()
        speed = jnp.sqrt(jnp.sum(wind**2))
        normal_speed = jnp.sqrt(wind[0] ** 2 + wind[2] ** 2)
        offset = self.centre_offset
        # Altitude along the tether: the radial offset of y j_c is -(y - y_S) cos(roll)
        # cos(pitch); the Earth's curvature over the tether's span is neglected, as in
        # the paper's eqs. (11e)-(11f).
        vertical = jnp.cos(roll) * jnp.cos(pitch)
        centre = self.centre_altitude()

        def density(y):
            return drag.atmosphere.density_at_altitude(centre - (y - offset) * vertical)

        unit_nodes, unit_weights = np.polynomial.legendre.leggauss(_TETHER_NODES)
        y = 0.5 * (unit_nodes + 1.0) * length
        integral = 0.5 * length * jnp.sum(unit_weights * density(y) * (y - offset))
        lever = 0.5 * (
            drag.tether_drag_coefficient * system.tether_diameter * normal_speed * integral
            + drag.subsatellite_drag_coefficient
            * system.subsatellite_drag_area
            * density(length)
            * speed
            * (length - offset)
            - drag.shuttle_drag_coefficient
            * drag.shuttle_drag_area
            * density(jnp.zeros_like(length))
            * speed
            * offset
        )
        return lever, wind[0], wind[2]

    def residuals(self, pitch, roll):
        """Eq. (10) in the project's convention, divided by $\\Omega^2 I_S$ (eq. D14)."""
        stiffness = self.mean_motion**2 * self.inertia
        lever, wind_i, wind_k = self.drag_lever(pitch, roll)
        cos_pitch, sin_pitch = jnp.cos(pitch), jnp.sin(pitch)
        cos_roll, sin_roll = jnp.cos(roll), jnp.sin(roll)
        pitch_balance = (
            -3.0 * stiffness * cos_roll**2 * sin_pitch * cos_pitch - cos_roll * lever * wind_k
        )
        roll_balance = (
            -stiffness * sin_roll * cos_roll * (3.0 * cos_pitch**2 + 1.0) - lever * wind_i
        )
        return jnp.stack([pitch_balance, roll_balance]) / stiffness

    def pitch_bracket(self, pitch):
        """$3\\sin\\alpha - D(\\alpha)/I_S$, the bracket of eq. (11c) (eq. D15)."""
        lever, _, wind_k = self.drag_lever(pitch, jnp.zeros_like(pitch))
        # On the circular orbit without air rotation V_k = -cos(pitch) R0 Omega, so the
        # pitch balance of eq. (D14) is cos(pitch) times this bracket.
        speed = self.radius * self.mean_motion
        return 3.0 * jnp.sin(pitch) - lever * speed / (self.mean_motion**2 * self.inertia)


def reference_state(
    system: TetherSystem,
    orbit: KeplerOrbit,
    drag: AerodynamicDrag,
    length: ArrayLike,
    argument_of_latitude: ArrayLike | None = None,
) -> ReferenceState:
    """Equilibrium attitude of the non-deploying system with drag, eqs. (10)-(11).

    **Arguments:**

    - `system`: the `TetherSystem` (masses, tether diameter, subsatellite area).
    - `orbit`: its circular counterpart is used, $R_0 = a$, $\\dot\\theta = \\Omega$
      (the paper's reference for a slightly eccentric orbit).
    - `drag`: the `AerodynamicDrag` whose atmosphere and coefficients apply.
    - `length`: unstretched tether length $L$ (m), $> 0$.
    - `argument_of_latitude`: $\\psi$ (rad). `None` solves eq. (11): the air's rotation
      is neglected ($\\sigma \\ll \\Omega$), the roll is zero and S sits at $\\psi = 0$
      (over the equator, at the ascending node). A value solves eq. (10) with the
      drag's rotation rate $\\sigma$ at that point of the orbit.

    **Returns:** a `ReferenceState`.
    """
    length = jnp.asarray(length, dtype=float)
    _validation.require_positive("length", length, "m")
    if argument_of_latitude is not None:
        _validation.require_finite("argument_of_latitude", argument_of_latitude)
    psi = jnp.asarray(0.0 if argument_of_latitude is None else argument_of_latitude, float)
    balance = _Balance(
        system=system,
        drag=drag,
        length=length,
        radius=orbit.semi_major_axis,
        mean_motion=orbit.mean_motion,
        inclination=orbit.inclination,
        argument_of_latitude=psi,
        rotation_rate=jnp.zeros_like(drag.rotation_rate),
    )
    # Eq. (11): the bracket rises monotonically on [0, pi/2] (the subsatellite climbs
    # into thinner air as the pitch grows), so it has one root there, or none (11g).
    quarter = jnp.asarray(0.5 * np.pi)
    at_horizontal = balance.pitch_bracket(quarter)
    at_vertical = balance.pitch_bracket(jnp.asarray(0.0))
    horizontal = at_horizontal <= 0.0
    has_root = jnp.logical_not(horizontal) & (at_vertical < 0.0)

    def bracket(pitch, _):
        # Where no root lies inside (horizontal, or no drag), bisect a stand-in with
        # one, since the solver requires a sign change; its result is discarded below.
        return jnp.where(has_root, balance.pitch_bracket(pitch), pitch - 0.25 * quarter)

    solution = optx.root_find(
        bracket,
        _BISECTION,
        0.25 * quarter,
        options=dict(lower=0.0, upper=quarter),
        max_steps=256,
        throw=False,
    )
    pitch = jnp.where(horizontal, quarter, jnp.where(at_vertical >= 0.0, 0.0, solution.value))
    roll = jnp.asarray(0.0)
    if argument_of_latitude is not None:
        rotating = eqx.tree_at(lambda b: b.rotation_rate, balance, drag.rotation_rate)
        solution = optx.root_find(
            lambda angles, _: rotating.residuals(angles[0], angles[1]),
            _NEWTON,
            jnp.stack([pitch, roll]),
            max_steps=64,
            throw=False,
        )
        solution = eqx.error_if(
            solution.value,
            solution.result != optx.RESULTS.successful,
            "reference_state: Newton's method on eq. (10) did not converge; the drag may "
            "dominate gravity gradient (check eq. 11g) or the inputs be extreme.",
        )
        pitch, roll = solution[0], solution[1]
    return ReferenceState(pitch=pitch, roll=roll, horizontal=horizontal, length=length)
