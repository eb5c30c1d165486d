"""Static equilibrium of a fixed-length tether under steady drag and tidal loads.

A first-principles check that shares no code with the modal or the lumped model
(docs/drag.md, section 10, eqs. D17-D22): the tether is an extensible string with the
local tension $T(s)$, at rest in the orbital frame of a circular equatorial orbit, loaded
by exact inverse-square gravity relative to the centre of mass S, the centrifugal force
of the frame, the cross-flow drag of each element (paper eq. 8a, the wind of co-rotating
air) and the uniform acceleration that keeps S on its Keplerian orbit. The subsatellite
is a point mass at one end (a force boundary condition), the Shuttle a point mass at the
other, placed by the centre-of-mass condition (paper eq. 1a), as both dynamic models do.
The boundary-value problem is solved by shooting from the subsatellite: its position is
the unknown, the Shuttle's place the condition (`scipy.integrate.solve_ivp` inside
`scipy.optimize.root`).

Only NumPy and SciPy are used; the air density is the atmosphere model's own
`density_at_altitude` (the altitude of a point in the equatorial plane is its distance
from the Earth's centre minus the equatorial radius).

Coordinates: in-plane components in the orbital frame, $Y$ along the local vertical (up)
and $Z$ along the track (the second and third components of the models' orbital frame;
the first, the orbit normal, is zero here by symmetry).
"""

import dataclasses

import jax
import numpy as np
import scipy.integrate
import scipy.optimize

from ..constants import EARTH_EQUATORIAL_RADIUS


@dataclasses.dataclass(frozen=True)
class StaticDragEquilibrium:
    """The solved string (SI units, orbital-frame components $Y$ up, $Z$ along-track).

    **Fields:**

    - `arc_length`: unstretched arc length $s$ from the subsatellite (m), `(points,)`.
    - `position`: $(Y, Z)$ of the material point at $s$ relative to S (m),
      `(points, 2)`.
    - `tension`: $T(s)$ (N), `(points,)`.
    - `shuttle_position`: $(Y, Z)$ of the Shuttle (m).
    - `pitch`: of the chord Shuttle -> subsatellite from the downward vertical (rad,
      $> 0$: the subsatellite trails), the models' convention.
    - `max_deflection`: largest distance of the string from the chord (m).
    - `tension_shuttle`, `tension_subsatellite`: $T$ at the ends (N).
    - `residual`: largest mismatch of the Shuttle condition (m) after the root solve.
    """

    arc_length: np.ndarray
    position: np.ndarray
    tension: np.ndarray
    shuttle_position: np.ndarray
    pitch: float
    max_deflection: float
    tension_shuttle: float
    tension_subsatellite: float
    residual: float

    def tension_at(self, arc_length) -> np.ndarray:
        """$T$ (N) at unstretched arc length(s) from the subsatellite (m), linearly
        interpolated between the (dense) solution points."""
        return np.interp(arc_length, self.arc_length, self.tension)


def solve_static_drag(
    system,
    orbit,
    drag,
    length: float,
    num_points: int = 2001,
    rtol: float = 1e-11,
) -> StaticDragEquilibrium:
    """The static equilibrium of a tether of unstretched `length` (m), eqs. (D17)-(D22).

    **Arguments:**

    - `system`: a `TetherSystem` (masses, line density, $EA$, diameter, subsatellite
      area; the Shuttle's mass $m_a$ includes the whole tether, as in the models).
    - `orbit`: a `KeplerOrbit`; its semi-major axis and $\\mu$ define the circular
      equatorial orbit used (eccentricity and inclination must be 0).
    - `drag`: an `AerodynamicDrag` (atmosphere, coefficients, air rotation rate;
      cross-flow tether force) or None for no drag.
    - `length`: $L$ (m); `num_points`: output points along $s$; `rtol`: of the
      integration (the root solve follows it).

    **Returns:** a `StaticDragEquilibrium`.
    """
    if float(orbit.eccentricity) != 0.0 or float(orbit.inclination) != 0.0:
        raise ValueError(
            "orbit: the static check is for a circular equatorial orbit; give eccentricity "
            "= 0 and inclination = 0"
        )
    if drag is not None and getattr(drag, "tether_force", "crossflow") != "crossflow":
        raise ValueError("drag.tether_force: the static check uses the cross-flow force only")
    length = float(length)
    radius = float(orbit.semi_major_axis)
    mu = float(orbit.gravitational_parameter)
    rate = np.sqrt(mu / radius**3)
    line_density = float(system.line_density)
    stiffness = float(system.axial_stiffness)
    subsatellite_mass = float(system.subsatellite_mass)
    total_mass = float(system.total_mass)
    shuttle_mass = total_mass - subsatellite_mass - line_density * length
    diameter = float(system.tether_diameter)
    area = float(system.subsatellite_drag_area)
    if drag is None:
        air_rate, tether_cd, body_cd = 0.0, 0.0, 0.0
    else:
        air_rate = float(drag.rotation_rate)
        tether_cd = float(drag.tether_drag_coefficient)
        body_cd = float(drag.subsatellite_drag_coefficient)

    # One compiled density call per point of the integration (a traced call costs ms).
    atmosphere = None
    if drag is not None:
        model = drag.atmosphere
        atmosphere = jax.jit(lambda altitude: model.density_at_altitude(altitude))

    def density(points):
        if atmosphere is None:
            return np.zeros(len(points))
        altitude = np.hypot(radius + points[:, 0], points[:, 1]) - EARTH_EQUATORIAL_RADIUS
        return np.asarray(atmosphere(altitude), dtype=float)

    def field(points):
        """Per unit mass: relative gravity plus centrifugal (D17), m/s^2."""
        absolute = points + np.array([radius, 0.0])
        distance = np.linalg.norm(absolute, axis=-1, keepdims=True)
        gravity = -mu * absolute / distance**3 + np.array([mu / radius**2, 0.0])
        return gravity + rate**2 * points

    def wind(points):
        """Velocity of the material relative to the air (m/s), eq. (D18)."""
        absolute = points + np.array([radius, 0.0])
        return (rate - air_rate) * np.stack([-absolute[:, 1], absolute[:, 0]], axis=-1)

    def body_drag(point):
        velocity = wind(point[None])[0]
        return -0.5 * body_cd * area * density(point[None])[0] * np.linalg.norm(velocity) * velocity

    def shoot(subsatellite, uniform):
        """Integrate eqs. (D19)-(D20) from the subsatellite to the Shuttle end."""
        pull = -(subsatellite_mass * (field(subsatellite[None])[0] + uniform))
        pull = pull - body_drag(subsatellite)

        def rhs(_, state):
            point, force = state[0:2], state[2:4]
            tension = np.linalg.norm(force)
            tangent = force / tension
            stretch = 1.0 + tension / stiffness
            velocity = wind(point[None])[0]
            normal = velocity - (velocity @ tangent) * tangent
            # Cross-flow drag per unstretched length (D18): per stretched length times
            # the stretch.
            tether_drag = (
                -0.5
                * tether_cd
                * density(point[None])[0]
                * diameter
                * np.linalg.norm(normal)
                * normal
                * stretch
            )
            load = line_density * (field(point[None])[0] + uniform) + tether_drag
            return np.concatenate(
                [stretch * tangent, -load, point, line_density * field(point[None])[0], tether_drag]
            )

        start = np.concatenate([subsatellite, pull, np.zeros(6)])
        solution = scipy.integrate.solve_ivp(
            rhs,
            (0.0, length),
            start,
            method="DOP853",
            rtol=rtol,
            atol=1e-12 * length,
            dense_output=True,
        )
        if not solution.success:
            raise RuntimeError(f"static drag: integration failed: {solution.message}")
        return solution

    def shuttle_place(solution, subsatellite):
        # Centre-of-mass condition (D21): m_A R_A + m_b R_B + rho int R ds = 0.
        moment = line_density * solution.y[4:6, -1]
        return -(moment + subsatellite_mass * subsatellite) / shuttle_mass

    # First guess: hanging straight down, stretched by the tidal strain.
    tidal_strain = 3.0 * rate**2 * length * (subsatellite_mass + 0.5 * line_density * length)
    guess = np.array([-(1.0 + tidal_strain / stiffness) * length, 0.0])
    uniform = np.zeros(2)
    for _ in range(3):
        # Fixed point on the uniform acceleration (D22), of relative size 1e-5 here:
        # three passes leave it converged to round-off.
        def residual(unknown, uniform=uniform):
            solution = shoot(unknown, uniform)
            return (solution.y[0:2, -1] - shuttle_place(solution, unknown)) / length

        root = scipy.optimize.root(residual, guess, method="hybr", options={"xtol": 1e-13})
        guess = root.x
        solution = shoot(guess, uniform)
        shuttle = shuttle_place(solution, guess)
        net = (
            subsatellite_mass * field(guess[None])[0]
            + shuttle_mass * field(shuttle[None])[0]
            + solution.y[6:8, -1]
            + solution.y[8:10, -1]
            + body_drag(guess)
        )
        uniform = -net / total_mass

    solution = shoot(guess, uniform)
    shuttle = shuttle_place(solution, guess)
    mismatch = float(np.max(np.abs(solution.y[0:2, -1] - shuttle)))
    s = np.linspace(0.0, length, num_points)
    states = solution.sol(s)
    position = states[0:2].T
    tension = np.linalg.norm(states[2:4], axis=0)
    chord = guess - shuttle
    direction = chord / np.linalg.norm(chord)
    relative = position - shuttle
    deflection = np.abs(relative[:, 0] * direction[1] - relative[:, 1] * direction[0])
    # Pitch of the chord from the downward vertical, positive trailing (-Z), as the
    # models' arctan2(-Z, -Y).
    pitch = float(np.arctan2(-chord[1], -chord[0]))
    return StaticDragEquilibrium(
        arc_length=s,
        position=position,
        tension=tension,
        shuttle_position=shuttle,
        pitch=pitch,
        max_deflection=float(np.max(deflection)),
        tension_shuttle=float(tension[-1]),
        tension_subsatellite=float(tension[0]),
        residual=mismatch,
    )
