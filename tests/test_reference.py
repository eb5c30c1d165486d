"""The reference state with drag, paper eqs. (10)-(11) (docs/drag.md eqs. D11-D15)."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxtether as jt
from jaxtether.atmosphere import ExponentialAtmosphere, ScaledAtmosphere
from jaxtether.constants import EARTH_EQUATORIAL_RADIUS, EARTH_ROTATION_RATE
from jaxtether.models.modal import ModalModel
from jaxtether.models.modal.drag import AerodynamicDrag
from jaxtether.reference import reference_state

# Eq. (6b) near the paper's orbit (220 km), fitted to the standard table over 120-140 km
# (docs/drag.md, parameter table); the exact values do not matter to these tests.
ATMOSPHERE = ExponentialAtmosphere(2.283e-8, 10.83e3, reference_altitude=120e3)
ORBIT = jt.KeplerOrbit.circular(220e3)
SYSTEM = jt.TetherSystem.shuttle_subsatellite(0)


def _closed_form(system, orbit, drag, length, pitch, roll, sigma=0.0, psi=0.0):
    """Eqs. (10)-(11) for the exponential atmosphere, written out independently.

    Returns the pitch and roll balances divided by Omega^2 I_S, and the eq. (11c)
    bracket 3 sin(pitch) - D / I_S. The tether integral J = int rho (y - y_S) dy of
    eq. (11d) is done in closed form: rho = rho_S exp(k s), s = y - y_S,
    k = cos(roll) cos(pitch) / h0, int e^{ks} s ds = e^{ks} (s/k - 1/k^2).
    """
    m_b, rho_c = float(system.subsatellite_mass), float(system.line_density)
    m = float(system.total_mass)
    y_s = (m_b * length + 0.5 * rho_c * length**2) / m
    inertia = rho_c * length**3 / 3.0 + m_b * length**2 - m * y_s**2
    radius, omega = float(orbit.semi_major_axis), float(orbit.mean_motion)
    incl = float(orbit.inclination)
    h0 = float(drag.atmosphere.scale_height)
    rho_s = float(drag.atmosphere.reference_density) * np.exp(
        -(radius - EARTH_EQUATORIAL_RADIUS - float(drag.atmosphere.reference_altitude)) / h0
    )
    k = np.cos(roll) * np.cos(pitch) / h0

    def antiderivative(s):
        return np.exp(k * s) * (s / k - 1.0 / k**2)

    integral = rho_s * (antiderivative(length - y_s) - antiderivative(-y_s))
    wind_orbital = np.array(
        [radius * sigma * np.cos(psi) * np.sin(incl), 0.0, radius * (omega - sigma * np.cos(incl))]
    )
    sa, ca, sg, cg = np.sin(pitch), np.cos(pitch), np.sin(roll), np.cos(roll)
    basis = np.array([[cg, sg * ca, sg * sa], [sg, -cg * ca, -cg * sa], [0.0, sa, -ca]])
    v_i, _, v_k = basis @ wind_orbital
    speed = np.linalg.norm(wind_orbital)
    normal_speed = np.hypot(v_i, v_k)
    lever = 0.5 * (
        float(drag.tether_drag_coefficient * system.tether_diameter) * normal_speed * integral
        + float(drag.subsatellite_drag_coefficient * system.subsatellite_drag_area)
        * rho_s
        * np.exp(k * (length - y_s))
        * speed
        * (length - y_s)
        - float(drag.shuttle_drag_coefficient * drag.shuttle_drag_area)
        * rho_s
        * np.exp(-k * y_s)
        * speed
        * y_s
    )
    stiffness = omega**2 * inertia
    pitch_balance = (-3.0 * stiffness * cg**2 * sa * ca - cg * lever * v_k) / stiffness
    roll_balance = (-stiffness * sg * cg * (3.0 * ca**2 + 1.0) - lever * v_i) / stiffness
    bracket = 3.0 * sa - lever * radius * omega / (omega**2 * inertia)
    return pitch_balance, roll_balance, bracket, inertia, rho_s, y_s


@pytest.mark.parametrize("length, shuttle_area", [(5e3, 0.0), (50e3, 300.0), (100e3, 0.0)])
def test_eq_11_is_satisfied(length, shuttle_area):
    drag = AerodynamicDrag(ATMOSPHERE, shuttle_drag_area=shuttle_area)
    reference = reference_state(SYSTEM, ORBIT, drag, length)
    pitch = float(reference.pitch)
    _, _, bracket, _, _, _ = _closed_form(SYSTEM, ORBIT, drag, length, pitch, 0.0)
    # The issue's 1e-10 on eq. (11c)'s bracket (dimensionless, order 1); the solver's
    # 64-node quadrature of J is exact to round-off for |k L| <= 10.
    assert abs(bracket) < 1e-10
    assert 0.0 < pitch < 0.5 * np.pi and not bool(reference.horizontal)
    assert float(reference.roll) == 0.0  # eq. (11a)


def test_horizontal_solution_when_eq_11g_holds():
    # A light, draggy subsatellite low down: eq. (11g), 3 I_S < (1/2) Cd R0^2 rho_S A_b
    # (L - y_S), holds, the bracket of (11c) cannot vanish and cos(alpha_0) = 0.
    orbit = jt.KeplerOrbit.circular(150e3)
    atmosphere = ExponentialAtmosphere(2.07e-9, 22.5e3, reference_altitude=150e3)
    drag = AerodynamicDrag(atmosphere)
    length = 10e3

    def case(area):
        system = jt.TetherSystem.shuttle_subsatellite(
            0, subsatellite_mass=10.0, subsatellite_drag_area=area
        )
        _, _, _, inertia, rho_s, y_s = _closed_form(system, orbit, drag, length, 0.5 * np.pi, 0.0)
        drag_side = 0.5 * 2.2 * float(orbit.semi_major_axis) ** 2 * rho_s * area * (length - y_s)
        return reference_state(system, orbit, drag, length), 3.0 * inertia, drag_side

    reference, gravity_side, drag_side = case(10.0)
    assert gravity_side < drag_side  # (11g) holds
    assert bool(reference.horizontal)
    assert float(reference.pitch) == 0.5 * np.pi
    # Just on the other side of (11g), the root lies below pi/2 and tends to it.
    threshold_area = 10.0 * gravity_side / drag_side
    near, gravity_side, drag_side = case(0.98 * threshold_area)
    assert gravity_side > drag_side and not bool(near.horizontal)
    assert 1.2 < float(near.pitch) < 0.5 * np.pi


def test_eq_10_with_rotating_air():
    drag = AerodynamicDrag(ATMOSPHERE)
    orbit = jt.KeplerOrbit.circular(220e3, inclination=0.5 * np.pi)
    # psi = 0: S over the equator (at the node), where the geodetic altitude is
    # R0 - a as the closed form assumes, and the cross wind sigma R0 cos(psi) sin(i)
    # of eq. (7) is largest.
    length, psi = 60e3, 0.0
    reference = reference_state(SYSTEM, orbit, drag, length, argument_of_latitude=psi)
    pitch_balance, roll_balance, _, _, _, _ = _closed_form(
        SYSTEM,
        orbit,
        drag,
        length,
        float(reference.pitch),
        float(reference.roll),
        sigma=EARTH_ROTATION_RATE,
        psi=psi,
    )
    # The 1e-10 on both dimensionless balances of eq. (10).
    assert abs(pitch_balance) < 1e-10 and abs(roll_balance) < 1e-10
    # The air moves east, -x0, under a polar orbit at the node: the wind is +x0 and
    # drag rolls the subsatellite toward -x0; the tilt is about sigma/Omega times the
    # pitch (a fraction of a degree), not zero.
    assert -0.05 < float(reference.roll) < -1e-4
    # Without rotation the roll vanishes (eq. 11a) and the pitch is eq. (11)'s.
    still = reference_state(
        SYSTEM, orbit, AerodynamicDrag(ATMOSPHERE, rotation_rate=0.0), length, psi
    )
    plain = reference_state(SYSTEM, orbit, drag, length)
    assert abs(float(still.roll)) < 1e-12
    np.testing.assert_allclose(float(still.pitch), float(plain.pitch), rtol=1e-12)


def test_reference_state_is_an_equilibrium_of_the_full_model():
    """The rigid (N = 0) full model at rest at the eq. (11) state barely accelerates."""

    # The paper's approximations: wind of eq. (7) at S, no air rotation.
    drag = AerodynamicDrag(ATMOSPHERE, wind="centre_of_mass", rotation_rate=0.0)

    @eqx.filter_jit
    def at_rest(length):
        reference = reference_state(SYSTEM, ORBIT, drag, length)
        model = ModalModel(SYSTEM, ORBIT, jt.FixedLength(length), (drag,))
        # Unstretched: the strain (~6e-5 at 5 km) changes the torques by that fraction,
        # far below the bound, and a straight tether's mass matrix does not couple the
        # strain's acceleration into the pitch's.
        q = reference.initial_state(0).coordinates(jnp.asarray(0.0))
        return reference, model.accelerations(jnp.asarray(0.0), q, jnp.zeros_like(q))

    for length in [5e3, 20e3]:
        reference, accelerations = at_rest(jnp.asarray(length))
        pitch = float(reference.pitch)
        scale = 3.0 * float(ORBIT.mean_motion) ** 2 * np.sin(pitch) * np.cos(pitch)
        # Eq. (11) linearises gravity about S and measures altitude along the local
        # vertical; the full model is exact, so the torques differ by O(L / R0): about
        # 2 L / R0 measured, 3 L / R0 allowed.
        bound = 3.0 * length / float(ORBIT.semi_major_axis)
        assert abs(float(accelerations[0])) < bound * scale, (length, accelerations)
        assert float(accelerations[1]) == 0.0  # in-plane: no roll acceleration


def test_pitch_grows_with_density_and_is_differentiable():
    length = 80e3

    def pitch(scale):
        drag = AerodynamicDrag(ScaledAtmosphere(ATMOSPHERE, scale))
        return reference_state(SYSTEM, ORBIT, drag, length).pitch

    slope = float(jax.grad(pitch)(jnp.asarray(1.0)))
    step = 1e-4
    difference = (float(pitch(1.0 + step)) - float(pitch(1.0 - step))) / (2.0 * step)
    # Implicit differentiation through the root against central differences:
    # truncation ~ step^2 relative, root tolerance 1e-13 / step ~ 1e-9 rad per unit.
    np.testing.assert_allclose(slope, difference, rtol=1e-6)
    assert slope > 0.0  # more drag, more trailing pitch


def test_bad_length_raises():
    with pytest.raises(ValueError, match="length"):
        reference_state(SYSTEM, ORBIT, AerodynamicDrag(ATMOSPHERE), -5.0)
    with pytest.raises(ValueError, match="argument_of_latitude"):
        reference_state(
            SYSTEM, ORBIT, AerodynamicDrag(ATMOSPHERE), 5e3, argument_of_latitude=float("nan")
        )
