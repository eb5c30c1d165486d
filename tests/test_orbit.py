"""Keplerian orbit: Kepler's equation, eq. (2) and H(theta) of eq. (13c)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxtether as jt
from jaxtether.orbit import _solve_kepler

# The module's fixtures are computed once: its tests share one pytest-xdist worker
# (`--dist loadgroup`, pyproject.toml).
pytestmark = pytest.mark.xdist_group("orbit")


@pytest.fixture(scope="module")
def eccentric_orbit():
    return jt.KeplerOrbit.from_perigee_altitude(
        220e3, 0.1, inclination=1.0, argument_of_perigee=0.3, initial_true_anomaly=2.5
    )


def test_circular_orbit_is_uniform():
    orbit = jt.KeplerOrbit.circular(220e3)
    times = jnp.linspace(0.0, 3 * float(orbit.period), 7)
    states = jax.vmap(orbit.state)(times)
    # A circular orbit has constant radius and rate; round-off only.
    np.testing.assert_allclose(states.radius, float(orbit.semi_major_axis), rtol=1e-14)
    np.testing.assert_allclose(states.true_anomaly, float(orbit.mean_motion) * times, atol=1e-9)
    np.testing.assert_allclose(states.radius_rate, 0.0, atol=1e-9)


def test_kepler_equation_and_eq2(eccentric_orbit):
    orbit = eccentric_orbit
    times = jnp.linspace(0.0, 2.5 * float(orbit.period), 41)
    states = jax.vmap(orbit.state)(times)
    e = float(orbit.eccentricity)
    h = float(orbit.specific_angular_momentum)
    mu = float(orbit.gravitational_parameter)
    # Eq. (2a): R0 = h^2 / (mu (1 + e cos theta)); round-off of a few ulps.
    np.testing.assert_allclose(
        states.radius, h**2 / (mu * (1 + e * np.cos(states.true_anomaly))), rtol=1e-12
    )
    # Eq. (2b): R0^2 theta_dot = h.
    np.testing.assert_allclose(states.radius**2 * states.anomaly_rate, h, rtol=1e-12)
    # Eq. (13c): H(theta) - H(theta_i) = Omega t, across several orbits (unwrapped).
    mean = jt.mean_anomaly_from_true(states.true_anomaly, e)
    initial = jt.mean_anomaly_from_true(orbit.initial_true_anomaly, e)
    np.testing.assert_allclose(mean - initial, float(orbit.mean_motion) * times, atol=1e-9)


def test_rates_are_time_derivatives(eccentric_orbit):
    # theta_dot, R0_dot and theta_ddot returned in closed form must equal the
    # automatic derivative of theta(t) and R0(t): checks the implicit Kepler solve too.
    orbit = eccentric_orbit
    for t in [0.0, 1234.5, 7000.0]:
        state = orbit.state(t)
        d_theta = jax.grad(lambda s: orbit.state(s).true_anomaly)(t)
        d_radius = jax.grad(lambda s: orbit.state(s).radius)(t)
        dd_theta = jax.grad(lambda s: orbit.state(s).anomaly_rate)(t)
        np.testing.assert_allclose(d_theta, state.anomaly_rate, rtol=1e-10)
        np.testing.assert_allclose(d_radius, state.radius_rate, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(dd_theta, state.anomaly_acceleration, rtol=1e-9)


def test_gradient_in_eccentricity_matches_finite_difference():
    def radius(e):
        return jt.KeplerOrbit(7.0e6, e).state(2000.0).radius

    e, step = 0.05, 1e-6
    central = (radius(e + step) - radius(e - step)) / (2 * step)
    # Central difference truncation O(step^2) on a smooth function: 1e-7 relative.
    np.testing.assert_allclose(jax.grad(radius)(e), central, rtol=1e-7)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(semi_major_axis=-7e6), "semi_major_axis"),
        (dict(semi_major_axis=7e6, eccentricity=1.2), "eccentricity"),
        (dict(semi_major_axis=6.5e6, eccentricity=0.5), "perigee"),
        (dict(semi_major_axis=float("nan")), "semi_major_axis"),
        (dict(semi_major_axis=7e6, inclination=float("nan")), "inclination"),
    ],
)
def test_invalid_orbit_raises(kwargs, match):
    with pytest.raises(ValueError, match=match):
        jt.KeplerOrbit(**kwargs)


@pytest.mark.parametrize("eccentricity", [0.0, 1e-3, 0.1, 0.5, 0.9, 0.99, 0.9999])
def test_kepler_solve_reaches_round_off(eccentricity):
    # The Kepler solve is closed form (Markley's starter and one fifth-order correction,
    # no loop, so that it vectorises); this is the accuracy it is claimed to reach: the
    # residual of E - e sin E = M at round-off of |E| <= pi (a few 1e-16 rad; bound
    # 1e-14), on a grid of M that includes the slow start near M = 0 of the eccentric
    # orbits. The six Newton steps used before left 5e-7 rad at e = 0.99 on this grid.
    mean = jnp.concatenate([jnp.linspace(-np.pi, np.pi, 2001), jnp.geomspace(1e-8, 1e-1, 50)])
    eccentric = jax.vmap(lambda m: _solve_kepler(m, jnp.asarray(eccentricity)))(mean)
    residual = eccentric - eccentricity * jnp.sin(eccentric) - mean
    assert float(jnp.max(jnp.abs(residual))) < 1e-14
    if eccentricity == 0.0:
        # A circular orbit needs no solve: the correction returns E = M exactly.
        np.testing.assert_array_equal(eccentric, mean)
