"""The simulation entry points: jit, vmap, and readable failures."""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxtether as jt

ORBIT = jt.KeplerOrbit.circular(220e3)
SYSTEM = jt.TetherSystem.shuttle_subsatellite(num_modes=1)
DURATION = 600.0  # s: a few axial periods at 1 km, enough to separate the laws


def _law(rate):
    return jt.CombinationLaw(1e3, rate, 10e3, 90e3)


def test_vmap_over_laws_matches_loop():
    rates = jnp.linspace(3e-4, 7e-4, 8)
    state = jt.TetherState(1, pitch=0.01)

    @eqx.filter_jit
    def run(law):
        return jt.solve(jt.ModalModel(SYSTEM, ORBIT, law), state, DURATION, num_saves=50)

    batched = eqx.filter_vmap(run)(eqx.filter_vmap(_law)(rates))
    for k, rate in enumerate(rates):
        single = run(_law(rate))
        # Same per-law arithmetic, but vmap reorders floating-point operations, which
        # perturbs the adaptive step sizes at round-off; the results then agree far
        # inside the integration tolerance (1e-8 on the scaled state): measured 7e-12 m.
        np.testing.assert_allclose(
            batched.coordinates[k],
            single.coordinates,
            rtol=1e-8,
            atol=1e-10,
            err_msg=f"law {k}",
        )
    assert bool(jnp.all(batched.succeeded))
    # The laws differ, so the batch is not one run repeated.
    assert float(jnp.std(batched.pitch[:, -1])) > 1e-6


@pytest.mark.slow  # a minute; test_vmap_over_laws_matches_loop checks the same batching
def test_vmap_over_initial_states_matches_loop():
    pitches = jnp.linspace(-0.05, 0.05, 4)
    model = jt.ModalModel(SYSTEM, ORBIT, _law(5e-4))

    @eqx.filter_jit
    def run(pitch):
        return jt.solve(model, jt.TetherState(1, pitch=pitch), DURATION, num_saves=50)

    batched = jax.vmap(run)(pitches)
    for k, pitch in enumerate(pitches):
        # As above: far inside the integration tolerance.
        np.testing.assert_allclose(
            batched.coordinates[k], run(pitch).coordinates, rtol=1e-8, atol=1e-10
        )


def test_max_steps_raises_readable_error_and_solve_returns_it():
    with pytest.raises(jt.SimulationError, match="max_steps = 20 steps and reached only"):
        jt.simulate(SYSTEM, ORBIT, _law(5e-4), duration=DURATION, max_steps=20)
    # The pure entry point reports the same failure as a value instead.
    model = jt.ModalModel(SYSTEM, ORBIT, _law(5e-4))
    result = jt.solve(model, jt.TetherState(1), DURATION, max_steps=20)
    assert not bool(result.succeeded)
    assert result.result == diffrax.RESULTS.max_steps_reached


def test_jacobi_every_keeps_the_integral_at_its_saves_only():
    model = jt.ModalModel(SYSTEM, ORBIT, _law(5e-4))
    every = jt.solve(model, jt.TetherState(1), DURATION, num_saves=21, jacobi_every=5)
    full = jt.solve(model, jt.TetherState(1), DURATION, num_saves=21)
    # Both solved, and the kept integral is there (allclose would pass NaN against NaN).
    assert bool(every.succeeded) and bool(full.succeeded)
    assert np.all(np.isfinite(every.jacobi[::5]))
    # Saves 0, 5, 10, 15, 20 keep the integral: the same function of the same saved
    # states, evaluated in a narrower vmap, so equal to round-off (1e-12 relative).
    np.testing.assert_allclose(every.jacobi[::5], full.jacobi[::5], rtol=1e-12)
    between = np.delete(np.asarray(every.jacobi), np.arange(0, 21, 5))
    assert between.shape == (16,) and np.all(np.isnan(between))
    # The integration and the other outputs do not depend on it: the same steps and
    # functions, in programs that XLA may fuse differently, so equal to round-off.
    np.testing.assert_allclose(every.coordinates, full.coordinates, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(every.tension_shuttle, full.tension_shuttle, rtol=1e-12)
    assert int(every.num_steps) == int(full.num_steps)
    with pytest.raises(ValueError, match="jacobi_every = 0; give a whole number >= 1"):
        jt.solve(model, jt.TetherState(1), DURATION, jacobi_every=0)


@pytest.mark.parametrize("field", ["pitch", "roll_rate", "in_plane"])
def test_nan_initial_state_raises_before_solving(field):
    value = [float("nan")] if field == "in_plane" else float("nan")
    state = jt.TetherState(1, **{field: value})
    with pytest.raises(ValueError, match=f"initial_state.{field}"):
        jt.simulate(SYSTEM, ORBIT, _law(5e-4), state, duration=DURATION)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(duration=None, orbits=None), "exactly one"),
        (dict(duration=100.0, orbits=1.0), "exactly one"),
        (dict(duration=-5.0), "duration"),
        (dict(orbits=float("nan")), "orbits"),
        (dict(duration=100.0, num_saves=1), "num_saves"),
    ],
)
def test_bad_simulate_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        jt.simulate(SYSTEM, ORBIT, _law(5e-4), **kwargs)


def test_mismatched_state_and_retrieval_through_zero():
    with pytest.raises(ValueError, match="modes"):
        jt.simulate(SYSTEM, ORBIT, _law(5e-4), jt.TetherState(3), duration=10.0)
    light_shuttle = jt.TetherSystem.shuttle_subsatellite(num_modes=1, shuttle_mass=10.0)
    with pytest.raises(ValueError, match="shuttle_mass"):
        jt.simulate(light_shuttle, ORBIT, _law(5e-4), duration=3e4)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(shuttle_mass=-1.0), "shuttle_mass"),
        (dict(subsatellite_mass=0.0), "subsatellite_mass"),
        (dict(line_density=float("nan")), "line_density"),
        (dict(axial_stiffness=-5e4), "axial_stiffness"),
        (dict(tether_diameter=0.0), "tether_diameter"),
        (dict(subsatellite_drag_area=-1.0), "subsatellite_drag_area"),
        (dict(num_modes=-1), "num_modes"),
        (dict(num_modes=2.5), "num_modes"),
    ],
)
def test_invalid_system_raises(kwargs, match):
    with pytest.raises(ValueError, match=match):
        jt.TetherSystem.shuttle_subsatellite(**kwargs)


@pytest.mark.slow  # a minute: the progress meter compiles the solve a second time
def test_progress_bar_leaves_results_unchanged(capsys):
    # The bar is a host callback beside the solve; the numbers must not change.
    plain = jt.simulate(SYSTEM, ORBIT, _law(5e-4), duration=DURATION, num_saves=50)
    shown = jt.simulate(SYSTEM, ORBIT, _law(5e-4), duration=DURATION, num_saves=50, progress=True)
    np.testing.assert_array_equal(np.asarray(plain.coordinates), np.asarray(shown.coordinates))
    assert "100.00%" in capsys.readouterr().err


# A combination law scaled down so that both switches (t1 = 94 s, t2 = 200 s) fall early
# in a 400 s run: the jump of L_ddot at t2 (0 to -c^2 L1) rings the axial mode.
SWITCHING_RATE, FIRST_SWITCH, SECOND_SWITCH = 1.25e-3, 1.125e3, 1.275e3  # 1/s, m, m


@eqx.filter_jit
def _strain_history(second_switch_length, tolerance):
    law = jt.CombinationLaw(1e3, SWITCHING_RATE, FIRST_SWITCH, second_switch_length)
    model = jt.ModalModel(SYSTEM, ORBIT, law)
    result = jt.solve(
        model,
        jt.TetherState(1),
        400.0,
        num_saves=21,
        rtol=tolerance,
        atol=tolerance,
        adjoint=diffrax.ForwardMode(),
    )
    return result.strain


def test_forward_derivative_through_a_moving_switch_matches_differences():
    # L2 moves only the second switch, t2 = t1 + (L2 - L1) / (c L1), and the third phase
    # after it, so the strain history is flat in L2 before t2 and rings after it.
    second = jnp.asarray(SECOND_SWITCH)
    tangent_tolerance, difference_tolerance = jnp.asarray(1e-10), jnp.asarray(1e-12)
    _, tangent = eqx.filter_jit(
        lambda x: jax.jvp(lambda y: _strain_history(y, tangent_tolerance), (x,), (jnp.ones(()),))
    )(second)
    step = 1e-3  # m
    differences = (
        _strain_history(second + step, difference_tolerance)
        - _strain_history(second - step, difference_tolerance)
    ) / (2 * step)
    scale = float(jnp.max(jnp.abs(tangent)))
    assert scale > 1e-7  # per metre of L2: the switch's motion matters
    # Measured 8e-7 of the largest tangent: the differences' integration noise at rtol
    # 1e-12 over 2 mm (2e-5 at rtol 1e-10, hence the tighter runs for them), truncation
    # ~2e-8; the tangent at rtol 1e-10 is within 2e-8 of the one at 1e-12. Integrated in
    # t rather than in the switch-fixed time (jaxtether/simulate.py), the derivative at
    # the saves after t2 was off by 5e-5 at rtol 1e-10 (1e-3 at rtol 1e-8), not shrinking
    # with rtol: the bound 1e-5 passes the one by a factor of 12 and fails the other by 5.
    np.testing.assert_allclose(
        np.asarray(tangent), np.asarray(differences), rtol=0, atol=1e-5 * scale
    )
