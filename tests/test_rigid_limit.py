"""Rigid limit (N = 0, stiff tether) against the angular-momentum equation.

Reference, integrated here with SciPy, independently of the package (READING-NOTES.md,
"Checks from first principles"): for a rigid tether and m_a >> m_b in a circular orbit,
d/dt[I (Omega + alpha_dot)] = torque, I = m_b L^2 + rho L^3 / 3, with the material that
leaves the reel carrying no angular momentum about the Shuttle. The torque is that of
exact inverse-square gravity on the line, by Gauss-Legendre quadrature: the notes'
gravity-gradient form -3 Omega^2 I sin(alpha) cos(alpha) misses an O(L / R0) = 1.5 %
term at 100 km, which alone moves the pitch by 0.4 deg over the Fig. 2(a) deployment.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import jaxtether as jt

ORBIT = jt.KeplerOrbit.circular(220e3)
OMEGA = float(ORBIT.mean_motion)
RADIUS = float(ORBIT.semi_major_axis)
MU = float(ORBIT.gravitational_parameter)
MASS_B = 150.0
DENSITY = 1.5e-3
_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(48)
_NODES, _WEIGHTS = 0.5 * (_NODES + 1.0), 0.5 * _WEIGHTS


def gravity_torque(pitch, length):
    """Torque (N m) about the orbit normal of exact gravity on the line, about A."""
    positions = np.append(_NODES * length, length)
    masses = np.append(DENSITY * length * _WEIGHTS, MASS_B)
    # The line points down (-y0) rotated by pitch toward -z0 for pitch > 0.
    radial, along = -positions * np.cos(pitch), -positions * np.sin(pitch)
    cube = ((RADIUS + radial) ** 2 + along**2) ** 1.5
    # Gravity relative to the free-falling attachment point A.
    force_radial = -MU * ((RADIUS + radial) / cube - 1.0 / RADIUS**2)
    force_along = -MU * along / cube
    return np.sum(masses * (radial * force_along - along * force_radial))


def rigid_pitch(law, times, pitch0):
    def rhs(t, y):
        history = law(t)
        length, rate = float(history.length), float(history.rate)
        inertia = MASS_B * length**2 + DENSITY * length**3 / 3.0
        inertia_rate = (2.0 * MASS_B * length + DENSITY * length**2) * rate
        pitch, pitch_rate = y
        return [
            pitch_rate,
            (gravity_torque(pitch, length) - inertia_rate * (OMEGA + pitch_rate)) / inertia,
        ]

    solution = solve_ivp(
        rhs,
        (0.0, times[-1]),
        [pitch0, 0.0],
        t_eval=times,
        method="DOP853",
        rtol=1e-11,
        atol=1e-12,
        max_step=200.0,
    )
    return solution.y[0]


def _run(law, orbits, pitch0=0.0, stiffness=5e4):
    system = jt.TetherSystem.shuttle_subsatellite(num_modes=0, axial_stiffness=stiffness)
    result = jt.simulate(
        system, ORBIT, law, jt.TetherState(0, pitch=pitch0), orbits=orbits, num_saves=1500
    )
    times = np.asarray(result.time)
    return times, np.asarray(result.pitch), rigid_pitch(law, times, pitch0)


@pytest.mark.parametrize(
    "stiffness, bound",
    # The stiffer tether's run takes a minute (more steps); the paper's EA is kept.
    [pytest.param(5e5, 0.1, marks=pytest.mark.slow), (5e4, 0.1)],
)
def test_combination_deployment_matches_rigid_equation(stiffness, bound):
    law = jt.CombinationLaw(1e3, 5e-4, 10e3, 90e3)
    _, pitch, reference = _run(law, 6.0, stiffness=stiffness)
    difference = np.rad2deg(np.max(np.abs(pitch - reference)))
    # The 0.1 deg over the whole deployment. The residual is the stretch: the
    # strain (up to 1.2e-3 at EA = 5e4 N) lengthens the tether and raises its inertia;
    # measured 0.032 deg at EA = 5e4 N and 0.0038 deg at 5e5 N, scaling as 1 / EA.
    assert difference < bound, difference
    assert np.rad2deg(np.max(np.abs(pitch))) > 20.0  # the case has a real swing


def test_exponential_deployment_settles_to_steady_pitch():
    # Rigid, m_b-dominated, exponential law L_dot = c L: the steady pitch has
    # sin(2 alpha) = -(2 / 3) (I_dot / I) / Omega, I_dot / I = c (2 m_b + rho L) /
    # (m_b + rho L / 3). From alpha = 0 the libration about it decays as ~ L_i / L.
    law = jt.ExponentialLaw.from_orbits(1e3, 20e3, 3.0, OMEGA)
    times, pitch, _ = _run(law, 3.0)
    lengths = np.array([float(law(t).length) for t in times])
    ratio = float(law.rate) * (2 * MASS_B + DENSITY * lengths) / (MASS_B + DENSITY * lengths / 3)
    steady = -0.5 * np.arcsin(2.0 * ratio / (3.0 * OMEGA))
    offset = np.rad2deg(np.abs(pitch - steady))
    # The libration about the steady pitch decays as I^(-1/2) ~ L_i / L (the adiabatic
    # invariant of the rigid equation), from the initial offset |alpha_s| ~ 6 deg:
    # over the last orbit, offset * L / L_i stays within 10 % of the initial offset
    # (the tether's own mass makes I grow slightly faster than L^2), and the offset
    # itself has fallen below 15 % of the initial one.
    last_orbit = times > 2.0 * times[-1] / 3.0
    scaled = offset[last_orbit] * lengths[last_orbit] / lengths[0]
    assert np.max(scaled) < 1.1 * offset[0], (np.max(scaled), offset[0])
    assert np.max(offset[last_orbit]) < 0.15 * offset[0]


def test_retrieval_is_unstable():
    # Exponential retrieval 20 km -> 5 km over 2 orbits from 1 deg: the shrinking
    # inertia pumps the libration (negative damping -I_dot / I in the rigid equation).
    law = jt.ExponentialLaw.from_orbits(20e3, 5e3, 2.0, OMEGA)
    times, pitch, reference = _run(law, 2.0, pitch0=np.deg2rad(1.0))
    late = times > times[-1] / 2.0
    assert np.rad2deg(np.max(np.abs(pitch[late]))) > 5.0
    # The model follows the rigid equation through the growth: 0.1 deg, as above.
    assert np.rad2deg(np.max(np.abs(pitch - reference))) < 0.1
