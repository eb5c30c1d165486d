"""Atmosphere models (paper eq. 6b, docs/drag.md eqs. D2-D4)."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxtether.atmosphere import (
    VALLADO_TABLE,
    ExponentialAtmosphere,
    PiecewiseExponentialAtmosphere,
    ScaledAtmosphere,
    fit_exponential,
    geodetic_altitude,
)
from jaxtether.constants import EARTH_EQUATORIAL_RADIUS, EARTH_FLATTENING

# Fits and evaluations of exp and log in float64: a few ulps per operation.
EXACT_RTOL = 1e-12


def _surface_point_plus_normal(latitude, longitude, altitude):
    """ECEF point at geodetic (latitude, longitude, altitude), the textbook closed form."""
    e2 = EARTH_FLATTENING * (2.0 - EARTH_FLATTENING)
    normal_radius = EARTH_EQUATORIAL_RADIUS / np.sqrt(1.0 - e2 * np.sin(latitude) ** 2)
    p = (normal_radius + altitude) * np.cos(latitude)
    return np.stack(
        [
            p * np.cos(longitude),
            p * np.sin(longitude),
            (normal_radius * (1.0 - e2) + altitude) * np.sin(latitude),
        ],
        axis=-1,
    )


def test_geodetic_altitude_inverts_the_closed_form():
    rng = np.random.default_rng(1)
    latitude = rng.uniform(-0.5 * np.pi, 0.5 * np.pi, 200)
    latitude[:3] = [0.0, 0.5 * np.pi, -0.5 * np.pi]  # equator and both poles
    longitude = rng.uniform(-np.pi, np.pi, 200)
    altitude = rng.uniform(0.0, 1.0e6, 200)
    recovered = geodetic_altitude(_surface_point_plus_normal(latitude, longitude, altitude))
    # The issue asks for 100 m at LEO; the iteration converges to round-off of the
    # 7e6 m coordinates (~1e-9 m); 1e-6 m leaves margin and is 1e8 times tighter.
    np.testing.assert_allclose(np.asarray(recovered), altitude, rtol=0, atol=1e-6)


def test_oblateness_raises_polar_altitude_by_a_minus_b():
    # At a fixed distance from the centre the pole is a - b = a f (21.4 km) higher than
    # the equator: the ellipsoid's flattening, not a sphere.
    radius = EARTH_EQUATORIAL_RADIUS + 220e3
    equator = geodetic_altitude(jnp.array([radius, 0.0, 0.0]))
    pole = geodetic_altitude(jnp.array([0.0, 0.0, radius]))
    expected = EARTH_EQUATORIAL_RADIUS * EARTH_FLATTENING
    np.testing.assert_allclose(float(pole - equator), expected, rtol=EXACT_RTOL)


def test_geodetic_gradient_is_the_ellipsoid_normal_on_the_pole():
    # On the spin axis the outward normal is the axis itself: a finite, exact gradient
    # despite p = 0 there (the 1e-30 m^2 floor).
    gradient = jax.grad(geodetic_altitude)(jnp.array([0.0, 0.0, 6.4e6]))
    np.testing.assert_allclose(np.asarray(gradient), [0.0, 0.0, 1.0], atol=1e-12)


def test_exponential_model_is_eq_6b():
    model = ExponentialAtmosphere(2.0e-8, 9.0e3, reference_altitude=120e3)
    altitudes = jnp.array([120e3, 129e3, 150e3])
    expected = 2.0e-8 * np.exp(-(np.asarray(altitudes) - 120e3) / 9.0e3)
    np.testing.assert_allclose(
        np.asarray(model.density_at_altitude(altitudes)), expected, rtol=EXACT_RTOL
    )
    # d rho / dh = -rho / h0, by automatic differentiation under jit.
    slope = jax.jit(jax.grad(model.density_at_altitude))(jnp.asarray(130e3))
    np.testing.assert_allclose(
        float(slope), -float(model.density_at_altitude(130e3)) / 9.0e3, rtol=EXACT_RTOL
    )


def test_piecewise_model_reproduces_the_table_and_is_continuous():
    model = PiecewiseExponentialAtmosphere.standard()
    edges = VALLADO_TABLE[:, 0] * 1e3
    np.testing.assert_allclose(
        np.asarray(model.density_at_altitude(jnp.asarray(edges))),
        VALLADO_TABLE[:, 1],
        rtol=EXACT_RTOL,
    )
    # Continuity: 1 mm either side of each inner edge the density changes by
    # 1e-3 m / H < 1e-6 relative (H >= 5 km); a tabulated-H jump would be ~1e-4.
    below = np.asarray(model.density_at_altitude(jnp.asarray(edges[1:] - 1e-3)))
    above = np.asarray(model.density_at_altitude(jnp.asarray(edges[1:] + 1e-3)))
    np.testing.assert_allclose(below, above, rtol=1e-6)
    # The derived scale heights (eq. D3) agree with the published ones to the table's
    # 4-5 significant figures (largest difference 4e-4, in the 0-25 km band): a check
    # that the table was transcribed correctly.
    np.testing.assert_allclose(
        np.asarray(model.scale_heights) / 1e3, VALLADO_TABLE[:, 2], rtol=5e-4
    )


def test_fit_recovers_exponential_parameters():
    truth = ExponentialAtmosphere(3.0e-9, 11.5e3, reference_altitude=130e3)
    fitted = fit_exponential(truth, 120e3, 160e3, reference_altitude=130e3)
    # The model is exactly log-linear: least squares returns it up to round-off.
    np.testing.assert_allclose(float(fitted.reference_density), 3.0e-9, rtol=1e-10)
    np.testing.assert_allclose(float(fitted.scale_height), 11.5e3, rtol=1e-10)
    # Within one band of the table the fit returns that band's base density and
    # scale height (the model is exactly exponential there).
    table = PiecewiseExponentialAtmosphere.standard()
    band = fit_exponential(table, 120e3, 130e3)
    np.testing.assert_allclose(float(band.reference_density), 2.438e-8, rtol=1e-10)
    np.testing.assert_allclose(float(band.scale_height), float(table.scale_heights[11]), rtol=1e-10)


def test_scale_factor_multiplies_density_under_vmap():
    base = PiecewiseExponentialAtmosphere.standard()
    scales = jnp.array([0.0, 0.5, 1.0, 2.5])

    def density(scale):
        return ScaledAtmosphere(base, scale).density_at_altitude(jnp.asarray(200e3))

    values = jax.vmap(density)(scales)
    np.testing.assert_allclose(np.asarray(values), np.asarray(scales) * 2.789e-10, rtol=EXACT_RTOL)


def test_density_from_position_uses_geodetic_altitude():
    model = PiecewiseExponentialAtmosphere.standard()
    position = _surface_point_plus_normal(0.7, 1.3, 180e3)
    # Exactly the base of the 180 km band, reached through the ellipsoid.
    np.testing.assert_allclose(float(model.density(jnp.asarray(position))), 5.464e-10, rtol=1e-9)


@pytest.mark.parametrize(
    "build, match",
    [
        (lambda: ExponentialAtmosphere(-1e-9, 8e3), "reference_density"),
        (lambda: ExponentialAtmosphere(1e-9, -8e3), "scale_height"),
        (lambda: ExponentialAtmosphere(float("nan"), 8e3), "not finite"),
        (lambda: ScaledAtmosphere(PiecewiseExponentialAtmosphere.standard(), -0.5), "scale"),
        (lambda: PiecewiseExponentialAtmosphere([0.0, 1e3], [1.0, -1.0], 7e3), "base_densities"),
        (lambda: PiecewiseExponentialAtmosphere([0.0, 0.0], [1.0, 0.5], 7e3), "increase"),
    ],
)
def test_bad_parameters_raise(build, match):
    with pytest.raises(ValueError, match=match):
        build()


def test_bad_altitudes_raise():
    model = PiecewiseExponentialAtmosphere.standard()
    with pytest.raises(ValueError, match="below the ellipsoid surface"):
        model.density_at_altitude(-10.0)
    with pytest.raises(ValueError, match="NaN"):
        model.density_at_altitude(float("nan"))
    # Inside the Earth, through a position (concrete: ValueError).
    with pytest.raises(ValueError, match="below the ellipsoid surface"):
        model.density(jnp.array([6.0e6, 0.0, 0.0]))
    # Traced (inside jit): an Equinox runtime error with the same message.
    with pytest.raises(eqx.EquinoxRuntimeError, match="below the ellipsoid surface"):
        eqx.filter_jit(model.density_at_altitude)(jnp.asarray(-10.0))
