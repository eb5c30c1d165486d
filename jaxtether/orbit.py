"""Keplerian orbit of the system's centre of mass (paper eq. 2 and 13c).

The librations and vibrations have a negligible effect on the orbit (paper, after
eq. 1e), so the centre of mass S follows a fixed Keplerian ellipse. Time `t` is measured
in seconds from the start of the simulation, when the true anomaly is
`initial_true_anomaly`. Derivation: `docs/physics.md`, section "Orbit".
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from . import _validation
from .constants import EARTH_EQUATORIAL_RADIUS, EARTH_GRAVITATIONAL_PARAMETER

# Kepler's equation is solved without iteration by Markley's method (F. L. Markley,
# "Kepler equation solver", Celestial Mechanics and Dynamical Astronomy 63, 101-111,
# 1995): a cubic starter from a Pade approximant of sin E, then one fifth-order
# correction (docs/physics.md, eqs. O1-O3). No loop and a fixed count of operations, so
# that it vectorises; one sine-cosine pair where six Newton steps needed six; round-off
# (tests/test_orbit.py checks the residual |E - e sin E - M| < 1e-14 rad for e = 0 ..
# 0.9999, where the Newton steps left 5e-7 rad at e = 0.99).


class OrbitState(eqx.Module):
    """Orbital quantities at one instant.

    **Fields:**

    - `radius`: $R_0$, distance of S from the Earth's centre (m).
    - `radius_rate`: $\\dot R_0$ (m/s).
    - `true_anomaly`: $\\theta$, unwrapped, so it grows by $2\\pi$ each orbit (rad).
    - `anomaly_rate`: $\\dot\\theta$, the orbital frame's angular velocity about the orbit
      normal $x_0$ (rad/s).
    - `anomaly_acceleration`: $\\ddot\\theta$ (rad/s^2).
    """

    radius: Float[Array, ""]
    radius_rate: Float[Array, ""]
    true_anomaly: Float[Array, ""]
    anomaly_rate: Float[Array, ""]
    anomaly_acceleration: Float[Array, ""]


def _solve_kepler(mean_anomaly, eccentricity):
    """Eccentric anomaly E from E - e sin E = M, for |M| <= pi, differentiable in M and e.

    Markley's starter and fifth-order correction (eqs. O1-O3) run on stopped gradients;
    one final Newton step on live values makes the derivatives those of the implicit
    function, dE/dM = 1 / (1 - e cos E). For a circular orbit every step returns E = M
    exactly.
    """
    m = jax.lax.stop_gradient(mean_anomaly)
    e = jax.lax.stop_gradient(eccentricity)
    # (O1): the starter, a root of the cubic from the Pade form of sin E.
    alpha = (3.0 * jnp.pi**2 + 1.6 * jnp.pi * (jnp.pi - jnp.abs(m)) / (1.0 + e)) / (jnp.pi**2 - 6.0)
    d = 3.0 * (1.0 - e) + alpha * e
    q = 2.0 * alpha * d * (1.0 - e) - m**2
    r = 3.0 * alpha * d * (d - 1.0 + e) * m + m**3
    w = (jnp.abs(r) + jnp.sqrt(q**3 + r**2)) ** (2.0 / 3.0)
    anomaly = (2.0 * r * w / (w**2 + w * q + q**2) + m) / d
    # (O2): the correction of fifth order, from the derivatives f0 .. f4 of
    # f(E) = E - e sin E - M at the starter (f4 = -f2).
    f2 = e * jnp.sin(anomaly)
    f3 = e * jnp.cos(anomaly)
    f0 = anomaly - f2 - m
    f1 = 1.0 - f3
    delta3 = -f0 / (f1 - 0.5 * f0 * f2 / f1)
    delta4 = -f0 / (f1 + 0.5 * delta3 * f2 + delta3**2 * f3 / 6.0)
    delta5 = -f0 / (f1 + 0.5 * delta4 * f2 + delta4**2 * f3 / 6.0 - delta4**3 * f2 / 24.0)
    anomaly = jax.lax.stop_gradient(anomaly + delta5)
    # (O3): one Newton step on live values, for the derivatives.
    residual = anomaly - eccentricity * jnp.sin(anomaly) - mean_anomaly
    return anomaly - residual / (1.0 - eccentricity * jnp.cos(anomaly))


def true_from_eccentric(eccentric_anomaly, eccentricity):
    """True anomaly (rad) from the eccentric anomaly, on the same branch."""
    half = 0.5 * eccentric_anomaly
    return 2.0 * jnp.arctan2(
        jnp.sqrt(1.0 + eccentricity) * jnp.sin(half),
        jnp.sqrt(1.0 - eccentricity) * jnp.cos(half),
    )


def mean_anomaly_from_true(true_anomaly, eccentricity):
    """$H(\\theta)$ of paper eq. (13c): the mean anomaly as a function of the true one.

    Unwrapped: $H(\\theta + 2\\pi) = H(\\theta) + 2\\pi$, so that
    $(c/\\Omega)\\{H(\\theta) - H(\\theta_i)\\} = c (t - t_i)$ holds over many orbits.
    For a circular orbit $H(\\theta) = \\theta$.
    """
    turns = jnp.round(true_anomaly / (2.0 * jnp.pi))
    reduced = true_anomaly - 2.0 * jnp.pi * turns
    half = 0.5 * reduced
    eccentric = 2.0 * jnp.arctan2(
        jnp.sqrt(1.0 - eccentricity) * jnp.sin(half),
        jnp.sqrt(1.0 + eccentricity) * jnp.cos(half),
    )
    return eccentric - eccentricity * jnp.sin(eccentric) + 2.0 * jnp.pi * turns


class KeplerOrbit(eqx.Module):
    """A Keplerian ellipse for the centre of mass S.

    **Fields:**

    - `semi_major_axis`: $a$ (m).
    - `eccentricity`: $e$, $0 \\le e < 1$.
    - `inclination`: $i$, to the equatorial plane (rad).
    - `argument_of_perigee`: $\\theta_p$ (rad); $\\psi = \\theta + \\theta_p$ is the
      argument of latitude used by the drag model (paper eq. 7b).
    - `initial_true_anomaly`: $\\theta_i$, at $t = 0$ (rad).
    - `gravitational_parameter`: $\\mu_E$ (m^3/s^2).

    Build one with `KeplerOrbit.circular(altitude)` or
    `KeplerOrbit.from_perigee_altitude(...)`.
    """

    semi_major_axis: Float[Array, ""]
    eccentricity: Float[Array, ""]
    inclination: Float[Array, ""]
    argument_of_perigee: Float[Array, ""]
    initial_true_anomaly: Float[Array, ""]
    gravitational_parameter: Float[Array, ""]

    def __init__(
        self,
        semi_major_axis: ArrayLike,
        eccentricity: ArrayLike = 0.0,
        inclination: ArrayLike = 0.0,
        argument_of_perigee: ArrayLike = 0.0,
        initial_true_anomaly: ArrayLike = 0.0,
        gravitational_parameter: ArrayLike = EARTH_GRAVITATIONAL_PARAMETER,
    ):
        self.semi_major_axis = jnp.asarray(semi_major_axis, dtype=float)
        self.eccentricity = jnp.asarray(eccentricity, dtype=float)
        self.inclination = jnp.asarray(inclination, dtype=float)
        self.argument_of_perigee = jnp.asarray(argument_of_perigee, dtype=float)
        self.initial_true_anomaly = jnp.asarray(initial_true_anomaly, dtype=float)
        self.gravitational_parameter = jnp.asarray(gravitational_parameter, dtype=float)

    def __check_init__(self):
        _validation.require_positive("semi_major_axis", self.semi_major_axis, "m")
        _validation.require_positive(
            "gravitational_parameter", self.gravitational_parameter, "m^3/s^2"
        )
        for name in ("inclination", "argument_of_perigee", "initial_true_anomaly"):
            _validation.require_finite(name, getattr(self, name))
        eccentricity = _validation.concrete(self.eccentricity)
        _validation.require_finite("eccentricity", self.eccentricity)
        if eccentricity is not None and not np.all((0 <= eccentricity) & (eccentricity < 1)):
            raise ValueError(f"eccentricity = {eccentricity}; a closed orbit needs 0 <= e < 1.")
        semi_major_axis = _validation.concrete(self.semi_major_axis)
        if eccentricity is not None and semi_major_axis is not None:
            perigee = semi_major_axis * (1 - eccentricity)
            if not np.all(perigee > EARTH_EQUATORIAL_RADIUS):
                raise ValueError(
                    f"perigee radius a (1 - e) = {perigee} m is inside the Earth "
                    f"(equatorial radius {EARTH_EQUATORIAL_RADIUS} m); raise "
                    "semi_major_axis or lower eccentricity."
                )

    def __repr__(self):
        return _validation.describe(
            self,
            {
                "semi_major_axis": "m",
                "eccentricity": "",
                "inclination": "rad",
                "argument_of_perigee": "rad",
                "initial_true_anomaly": "rad",
            },
        )

    @classmethod
    def circular(cls, altitude: ArrayLike, inclination: ArrayLike = 0.0, **kwargs):
        """Circular orbit at `altitude` (m) above the equatorial radius."""
        return cls(
            semi_major_axis=EARTH_EQUATORIAL_RADIUS + jnp.asarray(altitude, float),
            eccentricity=0.0,
            inclination=inclination,
            **kwargs,
        )

    @classmethod
    def from_perigee_altitude(cls, perigee_altitude: ArrayLike, eccentricity: ArrayLike, **kwargs):
        """Orbit whose perigee lies `perigee_altitude` (m) above the equatorial radius."""
        perigee = EARTH_EQUATORIAL_RADIUS + jnp.asarray(perigee_altitude, float)
        return cls(
            semi_major_axis=perigee / (1.0 - jnp.asarray(eccentricity, float)),
            eccentricity=eccentricity,
            **kwargs,
        )

    @property
    def mean_motion(self) -> Float[Array, ""]:
        """$\\Omega = \\sqrt{\\mu_E / a^3}$, the mean orbital rate (rad/s)."""
        return jnp.sqrt(self.gravitational_parameter / self.semi_major_axis**3)

    @property
    def period(self) -> Float[Array, ""]:
        """Orbital period $2\\pi / \\Omega$ (s)."""
        return 2.0 * jnp.pi / self.mean_motion

    @property
    def specific_angular_momentum(self) -> Float[Array, ""]:
        """$h = \\sqrt{\\mu_E a (1 - e^2)}$ of paper eq. (2) (m^2/s)."""
        return jnp.sqrt(
            self.gravitational_parameter * self.semi_major_axis * (1.0 - self.eccentricity**2)
        )

    def state(self, t: ArrayLike) -> OrbitState:
        """The orbit at time `t` (s from the start); differentiable in `t` and fields."""
        e = self.eccentricity
        initial_mean = mean_anomaly_from_true(self.initial_true_anomaly, e)
        mean = initial_mean + self.mean_motion * t
        # Solve Kepler's equation on the principal branch, then add back whole turns so
        # the true anomaly is continuous over many orbits.
        turns = jnp.round(jax.lax.stop_gradient(mean) / (2.0 * jnp.pi))
        reduced = mean - 2.0 * jnp.pi * turns
        eccentric = _solve_kepler(reduced, e)
        # One sine and one cosine of E / 2 serve the true anomaly (on the branch of
        # `true_from_eccentric`), cos E = 1 - 2 sin^2(E/2) and sin E = 2 sin(E/2) cos(E/2).
        sin_half, cos_half = jnp.sin(0.5 * eccentric), jnp.cos(0.5 * eccentric)
        true_anomaly = (
            2.0 * jnp.arctan2(jnp.sqrt(1.0 + e) * sin_half, jnp.sqrt(1.0 - e) * cos_half)
            + 2.0 * jnp.pi * turns
        )
        cos_eccentric = 1.0 - 2.0 * sin_half**2
        radius = self.semi_major_axis * (1.0 - e * cos_eccentric)
        h = self.specific_angular_momentum
        anomaly_rate = h / radius**2  # eq. (2b)
        # sin(theta) = sqrt(1 - e^2) sin E / (1 - e cos E), and R0_dot = mu e sin(theta) / h.
        sin_true = jnp.sqrt(1.0 - e**2) * (2.0 * sin_half * cos_half) / (1.0 - e * cos_eccentric)
        radius_rate = self.gravitational_parameter * e * sin_true / h
        anomaly_acceleration = -2.0 * anomaly_rate * radius_rate / radius
        return OrbitState(
            radius=radius,
            radius_rate=radius_rate,
            true_anomaly=true_anomaly,
            anomaly_rate=anomaly_rate,
            anomaly_acceleration=anomaly_acceleration,
        )
