"""Closed-form degenerate-case librations against the integrated degenerate model."""

import numpy as np
import pytest

import jaxtether as jt
from jaxtether import analytic

OMEGA = 1.1779772273141492e-3  # rad/s, 220 km circular orbit
CASES = [
    ("exponential deploy", jt.ExponentialLaw.from_orbits(1e3, 20e3, 3.0, OMEGA)),
    ("exponential retrieve", jt.ExponentialLaw.from_orbits(20e3, 4e3, 3.0, OMEGA)),
    ("uniform deploy", jt.UniformLaw.from_orbits(1e3, 20e3, 3.0, OMEGA)),
    ("uniform retrieve", jt.UniformLaw.from_orbits(20e3, 4e3, 3.0, OMEGA)),
]
INITIAL = np.array([np.deg2rad(2.0), np.deg2rad(-3.0), 2e-4, -1e-4])


@pytest.mark.parametrize("name, law", CASES, ids=[c[0] for c in CASES])
def test_closed_forms_match_integration(name, law):
    duration = 2.99 * 2 * np.pi / OMEGA  # inside the law, before the reel stops
    times, states = analytic.simulate_degenerate(law, OMEGA, duration, INITIAL, linear=True)
    rate = float(law.rate)
    family = "exponential" if "exponential" in name else "uniform"
    pitch = getattr(analytic, f"{family}_pitch")(times, rate, OMEGA, INITIAL[0], INITIAL[2])
    roll = getattr(analytic, f"{family}_roll")(times, rate, OMEGA, INITIAL[1], INITIAL[3])
    # The 1e-6 rad; the integration at rtol 1e-12 is good to ~1e-11 rad, so
    # this tests the derivation, not the integrator.
    np.testing.assert_allclose(pitch, states[:, 0], atol=1e-6, rtol=0)
    np.testing.assert_allclose(roll, states[:, 1], atol=1e-6, rtol=0)
    # Retrieval pumps the libration, deployment damps it (the sign of -2 L_dot / L).
    growth = np.max(np.abs(states[-60:, 1])) / abs(INITIAL[1])
    assert (growth > 1.5) if "retrieve" in name else (growth < 0.7)


def test_degenerate_model_is_the_rigid_limit_of_the_full_model():
    # A light tether (rho L / m_b = 1e-5), stiff (EA x 100), N = 0: the full model's
    # pitch should follow the nonlinear degenerate equation up to the exact-gravity
    # correction, O(L / R0) = 3e-3 of the torque at 20 km: 0.05 deg bound.
    law = jt.ExponentialLaw.from_orbits(1e3, 20e3, 3.0, OMEGA)
    system = jt.TetherSystem.shuttle_subsatellite(
        num_modes=0, line_density=1e-8, axial_stiffness=5e6
    )
    orbit = jt.KeplerOrbit.circular(220e3)
    result = jt.simulate(system, orbit, law, orbits=2.9, num_saves=200)
    times, states = analytic.simulate_degenerate(
        law, float(orbit.mean_motion), float(result.time[-1]), np.zeros(4), linear=False
    )
    difference = np.rad2deg(np.max(np.abs(np.asarray(result.pitch) - np.asarray(states[:, 0]))))
    assert difference < 0.05, difference
