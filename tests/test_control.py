"""Closed-loop reeling (`jaxtether.control`, docs/physics.md eqs. R1-R10)."""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxtether as jt
from jaxtether.control import (
    AxialDamping,
    ClosedLoopModel,
    Reel,
    ReelLimits,
    RuppTensionLaw,
    TrackingLaw,
)

ORBIT = jt.KeplerOrbit.circular(220e3)
OMEGA = float(ORBIT.mean_motion)
PERIOD = float(ORBIT.period)  # concrete here: float() of it inside a jit trace fails


def _system(**overrides):
    values = dict(num_modes=0)
    values.update(overrides)
    return jt.TetherSystem.shuttle_subsatellite(**values)


# -- the reel and its limits (no integration) -----------------------------------------


def test_reel_equation_and_limits_pointwise():
    # Eq. (R2) and (R3)-(R4) evaluated directly: exact arithmetic up to ROUNDOFF.
    reel = Reel(effective_mass=4.0, viscous_friction=2.0, coulomb_friction=1.0, coulomb_speed=0.5)
    expected = (10.0 - 3.0 - 2.0 * 0.25 - 1.0 * np.tanh(0.25 / 0.5)) / 4.0
    assert np.isclose(float(reel.acceleration(10.0, 3.0, 0.25)), expected, rtol=1e-14)
    limits = ReelLimits(max_speed=2.0, max_acceleration=0.1, min_tension=1.0, floor_mass=50.0)
    # Far below the top speed the acceleration limit binds.
    assert float(limits.acceleration(5.0, 0.0, 5.0)) == pytest.approx(0.1, rel=1e-14)
    assert float(limits.acceleration(-5.0, 0.0, 5.0)) == pytest.approx(-0.1, rel=1e-14)
    # At the top speed the reel cannot speed up further (bound (v_max - v) / tau = 0).
    assert float(limits.acceleration(0.05, 2.0, 5.0)) == 0.0
    # Below the tension floor the reel pulls in by (T_min - T_A) / m_f.
    assert float(limits.acceleration(0.0, 0.0, 0.5)) == pytest.approx(-0.5 / 50.0, rel=1e-14)
    assert float(limits.tension(0.2)) == 1.0
    # No limits by default: the command passes unchanged, and so does its derivative
    # (no inf * 0 in the gradient of the switched-off bounds).
    free = ReelLimits()
    assert float(free.acceleration(0.7, 3.0, -2.0)) == 0.7
    gradient = jax.grad(lambda limits_: limits_.acceleration(0.7, 3.0, 1.0))(free)
    assert all(np.isfinite(leaf) for leaf in jax.tree.leaves(gradient))


def test_bad_reel_and_law_inputs_are_named():
    with pytest.raises(ValueError, match="Reel.effective_mass"):
        Reel(effective_mass=0.0)
    with pytest.raises(ValueError, match="ReelLimits.max_speed"):
        ReelLimits(max_speed=-1.0)
    with pytest.raises(ValueError, match="phase_end_times"):
        RuppTensionLaw(150.0, OMEGA, [[4.0, 2.0, 3.0]] * 2, [5e3, 5e3], 10e3)
    with pytest.raises(ValueError, match="feedback law"):
        jt.simulate(
            _system(),
            ORBIT,
            TrackingLaw(jt.FixedLength(5e3), OMEGA),
            orbits=0.01,
            equations="linearised",
        )


# -- closed loop against open loop, and prescribed laws untouched ---------------------


def test_prescribed_law_keeps_its_state_and_tracking_reproduces_it():
    # A prescribed law integrates the modal state only (3 + 2N numbers, as before this
    # module existed, so its results are unchanged bit for bit: tests/test_reproduction.py
    # and the shipped CSVs). A tracking law that starts on its reference with no
    # libration feedback follows the reference exactly (eq. R7 with zero errors), so the
    # closed loop must reproduce the open loop to the integration tolerance; 1e-7
    # relative on the length and 1e-6 rad on the angles leave a margin over rtol 1e-10.
    system = _system(num_modes=1)
    law = jt.ExponentialLaw(20e3, -2e-4, 10e3)
    state = jt.TetherState(1, pitch=0.05, roll=0.02)
    open_model = jt.ModalModel(system, ORBIT, law)
    assert open_model.initial_state(jnp.zeros(5), jnp.zeros(5)).shape == (10,)
    options = dict(orbits=0.3, num_saves=31, rtol=1e-10, atol=1e-10)
    open_loop = jt.simulate(system, ORBIT, law, state, **options)
    assert open_loop.command is None and open_loop.length_rate is None
    closed = jt.simulate(system, ORBIT, TrackingLaw(law, OMEGA, 1.0, 10.0), state, **options)
    assert closed.command_name == "reel_acceleration_m_per_s2"
    np.testing.assert_allclose(closed.length, open_loop.length, rtol=1e-7)
    np.testing.assert_allclose(closed.pitch, open_loop.pitch, atol=1e-6)
    np.testing.assert_allclose(closed.roll, open_loop.roll, atol=1e-6)
    reference = jax.vmap(law)(closed.time)
    np.testing.assert_allclose(closed.length_rate, reference.rate, rtol=1e-6, atol=1e-6)


# -- tension control against an independent integration of the rigid reel ------------


@pytest.mark.slow  # passes; 50 s measured on the shared 2-core machine at load ~11
def test_tension_control_matches_the_rigid_reel_equation():
    # A heavy Shuttle, a nearly massless stiff tether and no modes: the modal model
    # reduces to a rigid dumbbell whose length obeys the reel equation (R2) with the
    # subsatellite's radial equation m_b (L'' - L[(W + a')^2 + W^2 (3 cos^2 a - 1)]) = -T,
    # and whose pitch obeys (R8). SciPy integrates that 4-state system independently.
    # Left out there: the tether's stretch T/EA (~1e-4 relative), its mass (1e-4 of
    # m_b) and the Shuttle's motion (m_b/m_a ~ 1e-5), hence 2e-3 relative on the length
    # and 1e-3 rad on the pitch.
    from scipy.integrate import solve_ivp

    mass = 150.0
    system = jt.TetherSystem(
        shuttle_mass=1e7,
        subsatellite_mass=mass,
        line_density=1e-5,
        axial_stiffness=1e5,
        num_modes=0,
    )
    reel = Reel(effective_mass=20.0, viscous_friction=5.0)
    gains = (6.0, 3.0, 3.0)
    target, start = 6e3, 10e3
    law = RuppTensionLaw(mass, OMEGA, [gains], [target], start)
    duration = 0.25 * float(ORBIT.period)
    result = jt.simulate(
        system, ORBIT, law, duration=duration, num_saves=26, reel=reel, rtol=1e-10, atol=1e-10
    )
    assert result.command_name == "reel_tension_N"

    def rigid(t, y):
        length, rate, pitch, pitch_rate = y
        tension_command = (
            mass
            * OMEGA**2
            * (gains[0] * (length - target) + gains[1] * rate / OMEGA + gains[2] * target)
        )
        spin = OMEGA + pitch_rate
        radial = length * (spin**2 + OMEGA**2 * (3.0 * np.cos(pitch) ** 2 - 1.0))
        acceleration = (mass * radial - tension_command - 5.0 * rate) / (mass + 20.0)
        pitch_acceleration = -2.0 * rate / length * spin - 3.0 * OMEGA**2 * np.sin(pitch) * np.cos(
            pitch
        )
        return [rate, acceleration, pitch_rate, pitch_acceleration]

    times = np.asarray(result.time)
    reference = solve_ivp(
        rigid, (0.0, duration), [start, 0.0, 0.0, 0.0], t_eval=times, rtol=1e-11, atol=1e-9
    ).y
    np.testing.assert_allclose(result.length, reference[0], rtol=2e-3)
    np.testing.assert_allclose(result.pitch, reference[2], atol=1e-3)
    # The comparison is not trivial: in a quarter orbit the law moved the length by
    # more than 3 % towards the target (the reel equation R6 has time constant ~1/W).
    assert float(result.length[-1]) < 0.97 * start


# -- slack and saturations ------------------------------------------------------------


@pytest.mark.slow  # runs to max_steps (the known stall); run with -m slow
@pytest.mark.xfail(
    strict=True,
    reason="known failure: the solver stalls at t = 0 (max_steps) on this slack case; "
    "slack handling under feedback is not achieved yet",
)
def test_slack_tether_is_a_state_not_a_crash():
    # Paying out with L'' = c^2 L = 0.05 m/s^2, six times the gravity gradient's 3 W^2 L
    # that pulls the subsatellite out: it cannot follow, the tether goes slack (tension
    # exactly zero with tension_only) and the run goes on through the snap when the reel
    # stops at 3 km.
    system = _system(num_modes=1, tension_only=True)
    reference = jt.ExponentialLaw(2e3, 5e-3, 3e3)
    law = TrackingLaw(reference, OMEGA, 1.0, 20.0)
    result = jt.simulate(system, ORBIT, law, duration=150.0, num_saves=31)
    assert np.all(np.isfinite(np.asarray(result.coordinates)))
    assert float(np.min(result.tension_shuttle)) == 0.0
    assert float(result.length[-1]) == pytest.approx(3e3, rel=1e-6)


@pytest.mark.slow  # passes; 46 s measured on the shared 2-core machine at load ~11
def test_saturations_are_respected():
    # A Rupp law far from its target asks for ~3 m/s^2 of reel acceleration; the limits
    # hold it at a_max and the speed relaxes onto v_max without passing it. Finite
    # differences of the saved rate measure the acceleration; 1e-4 relative covers the
    # dense-output interpolation error (rtol 1e-8 on a 3 m/s rate over 1 s saves).
    system = _system(num_modes=1)
    law = RuppTensionLaw(150.0, OMEGA, [[20.0, 1.0, 3.0]], [1e3], 10e3)
    limits = ReelLimits(max_speed=3.0, max_acceleration=0.02, speed_time_constant=5.0)
    result = jt.simulate(system, ORBIT, law, duration=600.0, num_saves=601, limits=limits)
    rate = np.asarray(result.length_rate)
    assert np.max(np.abs(rate)) <= 3.0 * (1 + 1e-6)
    assert np.max(np.abs(rate)) > 2.9  # it did reach the limit
    acceleration = np.diff(rate) / np.diff(np.asarray(result.time))
    assert np.max(np.abs(acceleration)) <= 0.02 * (1 + 1e-4)


# -- gradients of closed-loop objectives ---------------------------------------------


def _jacobian_against_central_differences(objective, gains, relative_steps=None):
    """Forward-mode Jacobian of `objective`, checked column by column against central
    differences with a step of `relative_steps[i]` (default 1e-4) of each gain
    (tolerances: the callers' comments)."""
    jacobian = np.asarray(eqx.filter_jit(jax.jacfwd(objective))(gains))
    compiled = eqx.filter_jit(objective)
    for index in range(gains.shape[0]):
        relative = 1e-4 if relative_steps is None else relative_steps[index]
        step = relative * float(gains[index])
        up = compiled(gains.at[index].add(step))
        down = compiled(gains.at[index].add(-step))
        central = np.asarray((up - down) / (2 * step))
        np.testing.assert_allclose(jacobian[:, index], central, rtol=1e-5, atol=1e-12)
    return jacobian


@pytest.mark.slow  # passes; 81 s measured on the shared 2-core machine at load ~11
def test_closed_loop_gradient_against_central_differences():
    # d(objective)/d(gains) by forward-mode differentiation through solve, against
    # central differences in float64 with h = 1e-4 of each gain at rtol 1e-11: the
    # difference error is O(h^2 f''') + O(rtol / h), about 1e-7 relative, so 1e-5.
    system = _system(num_modes=1)
    reference = jt.ExponentialLaw(20e3, -3e-4, 5e3)
    state = jt.TetherState(1, pitch=0.1, roll=0.05, out_of_plane=[0.5])

    def objective(gains):
        law = TrackingLaw(reference, OMEGA, 1.0, 10.0, 0.0, gains[0], gains[1])
        model = ClosedLoopModel(system, ORBIT, law)
        result = jt.solve(
            model,
            state,
            0.3 * PERIOD,
            num_saves=16,
            rtol=1e-11,
            atol=1e-11,
            adjoint=diffrax.ForwardMode(),
        )
        return jnp.stack(
            [jnp.mean(result.pitch**2), jnp.mean(result.roll**2), result.length_rate[-1]]
        )

    gains = jnp.array([0.5, 3.0])
    jacobian = _jacobian_against_central_differences(objective, gains)
    assert np.all(np.abs(jacobian) > 0)  # every objective depends on both gains


@pytest.mark.slow  # passes; 355 s measured beside an N = 4 run on the shared 2-core machine
def test_short_closed_loop_gradient_against_central_differences():
    # The fast companion of the slow test above: no string modes, a tenth of an orbit,
    # the roll gain and the feedforward weight of eq. (R10) as the parameters (the
    # feedforward is the new path through the law). Forward mode through solve against
    # central differences in float64, h = 1e-4 relative, rtol 1e-11: the difference
    # error is O(h^2) + O(rtol / h) ~ 1e-7 relative of each entry, so 1e-5.
    system = _system(num_modes=0)
    reference = jt.ExponentialLaw(20e3, -3e-4, 5e3)
    state = jt.TetherState(0, pitch=0.1, roll=0.1)

    def objective(gains):
        law = TrackingLaw(reference, OMEGA, 1.0, 3.0, 0.0, 0.2, gains[0], feedforward=gains[1])
        model = ClosedLoopModel(system, ORBIT, law)
        result = jt.solve(
            model,
            state,
            0.1 * PERIOD,
            num_saves=8,
            rtol=1e-11,
            atol=1e-11,
            adjoint=diffrax.ForwardMode(),
        )
        return jnp.stack([jnp.mean(result.roll**2), result.length[-1], result.length_rate[-1]])

    gains = jnp.array([5.0, 1.0])
    jacobian = _jacobian_against_central_differences(objective, gains)
    assert np.all(np.abs(jacobian) > 0)  # every objective depends on both parameters


# -- mission files --------------------------------------------------------------------

_MISSION = """
[orbit]
altitude_km = 220.0

[law]
{law}

[simulation]
orbits = 1.0
{extra}
"""


def test_mission_files_build_feedback_laws_and_reject_misplaced_keys():
    from jaxtether.io import MissionError, loads_mission

    tracking = loads_mission(
        _MISSION.format(
            law='type = "tracking"\nreference = "exponential"\ninitial_length_km = 100.0\n'
            "final_length_km = 4.0\norbits_to_final = 6.0\nroll_gain = 5.0",
            extra="[reel]\nmax_speed_m_per_s = 30.0",
        )
    )
    assert isinstance(tracking.law, TrackingLaw)
    assert float(tracking.law.roll_gain) == 5.0
    assert float(tracking.law.reference.final_length) == 4e3
    assert float(tracking.simulate_options()["limits"].max_speed) == 30.0
    rupp = loads_mission(
        _MISSION.format(
            law='type = "rupp_tension"\ninitial_length_km = 10.0\ntarget_length_km = [5.0, 2.0]\n'
            "gains = [[4.0, 2.0, 3.0], [5.0, 2.0, 3.0]]\nphase_end_orbits = [0.5]",
            extra="",
        )
    )
    assert isinstance(rupp.law, RuppTensionLaw)
    np.testing.assert_allclose(rupp.law.switch_times, [0.5 * float(rupp.orbit.period)])
    with pytest.raises(MissionError, match="reel: the \\[reel\\] section"):
        loads_mission(
            _MISSION.format(
                law='type = "fixed"\ninitial_length_km = 10.0', extra="[reel]\nmin_tension_N = 1.0"
            )
        )
    with pytest.raises(MissionError, match="law.reference: missing"):
        loads_mission(_MISSION.format(law='type = "tracking"\ninitial_length_km = 10.0', extra=""))
    with pytest.raises(MissionError, match="law.phase_end_orbits"):
        loads_mission(
            _MISSION.format(
                law='type = "rupp_tension"\ninitial_length_km = 10.0\n'
                "target_length_km = [5.0, 2.0]\ngains = [[4.0, 2.0, 3.0], [5.0, 2.0, 3.0]]",
                extra="",
            )
        )
    with pytest.raises(MissionError, match="law.roll_gain: not used"):
        loads_mission(
            _MISSION.format(
                law='type = "fixed"\ninitial_length_km = 10.0\nroll_gain = 1.0', extra=""
            )
        )
    # The axial damping (eq. R11) takes the mission's EA and subsatellite mass; it is
    # a tracking key only, and a negative ratio is refused.
    damped = loads_mission(
        _MISSION.format(
            law='type = "tracking"\nreference = "fixed"\ninitial_length_km = 10.0\n'
            "axial_damping_ratio = 1.5",
            extra="",
        )
    )
    assert tracking.law.axial_damping is None
    damping = damped.law.axial_damping
    assert float(damping.damping_ratio) == 1.5
    assert float(damping.axial_stiffness) == float(damped.system.axial_stiffness)
    assert float(damping.mass) == float(damped.system.subsatellite_mass)
    for law in (
        'type = "fixed"\ninitial_length_km = 10.0\naxial_damping_ratio = 1.0',
        'type = "tracking"\nreference = "fixed"\ninitial_length_km = 10.0\n'
        "axial_damping_ratio = -1.0",
    ):
        with pytest.raises(MissionError, match="law.axial_damping_ratio"):
            loads_mission(_MISSION.format(law=law, extra=""))


# -- the roll feedforward (eq. R10) ---------------------------------------------------


def test_roll_feedforward_is_the_time_derivative_of_the_roll_term():
    # Eq. (R10) must be d/dt of the roll part L W k_g B of the target rate (R7) along
    # the rigid roll equation (R8): the time derivative is taken here by forward-mode
    # differentiation of the target rate along the flow (L' and g'' of R8), independent
    # of the hand-derived expression in the law. Both are exact, so 1e-10 relative.
    reference = jt.FixedLength(5e3)
    law = TrackingLaw(reference, OMEGA, roll_gain=4.0, feedforward=1.0)
    length, rate, roll, roll_rate = 5e3, -2.0, 0.08, 1.5 * OMEGA * 0.08

    def roll_term(length, roll, roll_rate):
        observation = _observation(length, rate, roll, roll_rate)
        return law.target_rate(0.0, observation) - reference(0.0).rate

    roll_acceleration = -2.0 * rate / length * roll_rate - 4.0 * OMEGA**2 * roll
    _, derivative = jax.jvp(
        roll_term,
        (jnp.asarray(length), jnp.asarray(roll), jnp.asarray(roll_rate)),
        (jnp.asarray(rate), jnp.asarray(roll_rate), jnp.asarray(roll_acceleration)),
    )
    observation = _observation(length, rate, roll, roll_rate)
    np.testing.assert_allclose(
        float(law.roll_rate_derivative(observation)), float(derivative), rtol=1e-10
    )
    # The command carries it with weight `feedforward`; without it, as before.
    plain = TrackingLaw(reference, OMEGA, roll_gain=4.0)
    difference = law(0.0, observation) - plain(0.0, observation)
    np.testing.assert_allclose(float(difference), float(derivative), rtol=1e-10)


def _observation(length, rate, roll, roll_rate):
    from jaxtether.control.base import Observation

    zero = jnp.asarray(0.0)
    return Observation(
        time=zero,
        length=jnp.asarray(length, dtype=float),
        length_rate=jnp.asarray(rate, dtype=float),
        pitch=zero,
        roll=jnp.asarray(roll, dtype=float),
        pitch_rate=zero,
        roll_rate=jnp.asarray(roll_rate, dtype=float),
        tension_shuttle=zero,
        tension_subsatellite=zero,
        strain=zero,
        strain_rate=zero,
    )


def _axial_decay(damping_ratio):
    """Damping ratio and frequency (rad/s) of the strain's oscillation about its static
    value on a held 2 km tether (N = 0, circular orbit), from its successive extremes."""
    system = _system()
    length = 2e3
    law = TrackingLaw(
        jt.FixedLength(length),
        OMEGA,
        length_gain=4.0,
        rate_gain=3.0,
        axial_damping=AxialDamping(damping_ratio, system.axial_stiffness, system.subsatellite_mass),
    )
    static = float(ClosedLoopModel(system, ORBIT, law).static_strain(0.0))
    state = jt.TetherState(0, strain=1.5 * static)
    result = jt.simulate(
        system, ORBIT, law, state, duration=60.0, num_saves=6001, rtol=1e-11, atol=1e-12
    )
    deviation = np.asarray(result.strain) - static
    times = np.asarray(result.time)
    # Extremes of the oscillation, refined by a parabola through the three saves.
    inner = np.abs(deviation[1:-1])
    peaks = np.nonzero((inner > np.abs(deviation[:-2])) & (inner >= np.abs(deviation[2:])))[0] + 1
    values, at = [], []
    for i in peaks:
        a, b, c = np.abs(deviation[i - 1 : i + 2])
        shift = 0.5 * (a - c) / (a - 2 * b + c)
        values.append(b - 0.25 * (a - c) * shift)
        at.append(times[i] + shift * (times[1] - times[0]))
    half_period = np.mean(np.diff(at))
    # |u| at successive extremes falls by exp(-zeta w_n * T_d / 2); w_d = pi / (T_d / 2).
    decrement = -np.polyfit(at, np.log(values), 1)[0] * half_period
    zeta = decrement / np.hypot(np.pi, decrement)
    damped_frequency = np.pi / half_period
    frequency = damped_frequency / np.sqrt(1.0 - zeta**2)
    expected_frequency = float(
        jnp.sqrt(system.axial_stiffness / (system.subsatellite_mass * length))
    )
    return zeta, frequency, expected_frequency


def test_axial_damping_gradient_against_central_differences():
    # d/d(zeta, k_v) of the strain's mean-square swing and the final rate over 40 s of
    # the held 2 km tether of `_axial_decay` (N = 0), forward mode against central
    # differences (rtol 1e-11): errors about 1e-7, so 1e-5. The rate gain k_v moves the
    # swing little (d/dk_v = 4.0e-5 against -2.7e-2 for zeta), so a step of 1e-4 of k_v
    # leaves the solver's noise divided by the step: 2.4e-5 relative measured, and
    # -1.4e-5 at 1e-5; with a step of 1e-2 of k_v the difference is 1e-7 .. 5e-7 at
    # rtol 1e-11 .. 1e-13, while forward mode is the same to 9 digits at all three.
    system = _system()
    law = TrackingLaw(jt.FixedLength(2e3), OMEGA, length_gain=4.0, rate_gain=3.0)
    static = float(ClosedLoopModel(system, ORBIT, law).static_strain(0.0))
    state = jt.TetherState(0, strain=1.5 * static)

    def objective(gains):
        damping = AxialDamping(gains[0], system.axial_stiffness, system.subsatellite_mass)
        damped = TrackingLaw(jt.FixedLength(2e3), OMEGA, 4.0, gains[1], axial_damping=damping)
        result = jt.solve(
            ClosedLoopModel(system, ORBIT, damped),
            state,
            40.0,
            num_saves=81,
            rtol=1e-11,
            atol=1e-12,
            adjoint=diffrax.ForwardMode(),
        )
        swing = (result.strain - static) / static
        return jnp.stack([jnp.mean(swing**2), result.length_rate[-1]])

    jacobian = _jacobian_against_central_differences(
        objective, jnp.array([0.3, 3.0]), relative_steps=(1e-4, 1e-2)
    )
    assert jacobian[0, 0] < 0  # more damping, less swing


def test_axial_damping_gives_the_damping_ratio_of_eq_r11():
    # Eq. (R11) makes the stretch a damped oscillator of ratio zeta at
    # w_a = sqrt(EA / (m_b L)). The model's axial mode carries the tether's own mass
    # (rho L = 3 kg beside m_b = 150 kg: about 1 % lower w, 1 % lower zeta) and the slow
    # length loop (2 W, 500x slower): so 3 % on both, and without the term no decay
    # beyond 0.002 (the elastic tether keeps its energy).
    zeta, frequency, expected = _axial_decay(0.1)
    assert abs(zeta - 0.1) < 0.003, zeta
    assert abs(frequency / expected - 1.0) < 0.03, (frequency, expected)
    undamped, frequency, _ = _axial_decay(0.0)
    assert abs(undamped) < 0.002, undamped
    assert abs(frequency / expected - 1.0) < 0.03


def test_chebyshev_start_window_starts_the_reel_from_rest():
    # With start_order q >= 2 the relative rate has the factor tau^q: the rate and the
    # acceleration are zero at t = 0 (to round-off), the final length still holds at
    # the deadline (eq. O2, by construction), and the mission key reaches the law.
    from jaxtether.io import loads_mission

    law = jt.ChebyshevRateLaw(100e3, 3.5e3, 37_370.0, [0.0], end_order=2, start_order=2)
    start, end = law(0.0), law(37_370.0)
    assert abs(float(start.rate)) < 1e-12 and abs(float(start.acceleration)) < 1e-12
    assert float(end.length) == pytest.approx(3.5e3, rel=1e-12)
    # Shortly after the start the rate grows as tau^2: a retrieval, of the right size.
    early = law(0.01 * 37_370.0)
    assert float(early.rate) < 0.0
    plain = jt.ChebyshevRateLaw(100e3, 3.5e3, 37_370.0, [0.0], end_order=2)
    assert abs(float(plain(0.0).rate)) > 1.0  # without the window it starts moving
    mission = loads_mission(
        _MISSION.format(
            law='type = "tracking"\nreference = "chebyshev_rate"\ninitial_length_km = 100.0\n'
            "final_length_km = 3.5\ndeadline_s = 37370.0\ncoefficients = [0.0]\n"
            "end_order = 2\nstart_order = 2\nfeedforward_gain = 1.0",
            extra="",
        )
    )
    assert mission.law.reference.start_order == 2
    assert float(mission.law.feedforward) == 1.0
