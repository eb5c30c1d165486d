"""The classical Runge-Kutta method and its error estimate (docs/integrators.md, I1-I5)."""

import diffrax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxtether as jt
from jaxtether.io.mission import shipped_mission, with_overrides
from jaxtether.montecarlo import MonteCarloConfig
from jaxtether.solvers import SOLVERS, ClassicalRungeKutta, solver_named


def _exact(t):
    # y' = y cos t, y(0) = 1: non-autonomous, so the stage times c enter the error.
    return jnp.exp(jnp.sin(t))


_TERM = diffrax.ODETerm(lambda t, y, args: y * jnp.cos(t))


def _fixed_step_error(step):
    solution = diffrax.diffeqsolve(
        _TERM,
        ClassicalRungeKutta(),
        t0=0.0,
        t1=2.0,
        dt0=step,
        y0=jnp.array(1.0),
        stepsize_controller=diffrax.ConstantStepSize(),
        saveat=diffrax.SaveAt(t1=True),
    )
    return abs(float(solution.ys[-1] - _exact(2.0)))


def test_global_error_is_fourth_order():
    # Halving a fixed step divides a fourth-order method's global error by 2^4 = 16,
    # up to the next term of the error expansion: at h = 0.1 .. 0.025 on [0, 2] the
    # observed orders are 4.02, 4.01; 0.1 allows that term and rejects order 3 or 5.
    errors = [_fixed_step_error(step) for step in (0.1, 0.05, 0.025)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(orders - 4.0) < 0.1), orders


def _one_step_estimate(step):
    solver = ClassicalRungeKutta()
    y0 = jnp.array(1.0)
    state = solver.init(_TERM, 0.0, step, y0, None)
    y1, error, _, _, _ = solver.step(_TERM, 0.0, step, y0, None, state, made_jump=False)
    return float(y1), abs(float(error))


def test_error_estimate_is_fourth_order_in_the_step():
    # (I4): y1 - y1_hat = h (k4 - k5) / 6 = O(h^4) for a third-order companion, so
    # halving h divides it by 16 (measured orders 3.98, 4.00); 0.15 in the order covers
    # the next term at h = 0.2-0.05, and a companion of order 2 or 4 would be off by 1.
    estimates = [_one_step_estimate(step)[1] for step in (0.2, 0.1, 0.05)]
    orders = np.log2(np.array(estimates[:-1]) / np.array(estimates[1:]))
    assert np.all(np.abs(orders - 4.0) < 0.15), orders
    # The estimate bounds the companion's local error, which is larger than the
    # method's own (O(h^4) against O(h^5)): the accepted value is within it.
    y1, estimate = _one_step_estimate(0.1)
    assert abs(y1 - float(_exact(0.1))) < estimate


@pytest.mark.parametrize("scaled_step", [2.8, 2.9])
def test_amplification_on_the_imaginary_axis_is_eq_i5(scaled_step):
    # One step of a rotation at angular rate omega multiplies |y| by |R(i h omega)|,
    # (I5): sqrt(1 - y^6/72 + y^8/576), which is below 1 up to 2 sqrt 2 = 2.83 and above
    # it after. The comparison is to round-off (1e-13 of a number of order 1).
    omega = 0.3
    term = diffrax.ODETerm(lambda t, y, args: omega * jnp.array([y[1], -y[0]]))
    step = scaled_step / omega
    solution = diffrax.diffeqsolve(
        term,
        ClassicalRungeKutta(),
        t0=0.0,
        t1=step,
        dt0=step,
        y0=jnp.array([1.0, 0.0]),
        stepsize_controller=diffrax.ConstantStepSize(),
    )
    amplification = float(jnp.linalg.norm(solution.ys[-1]))
    y = scaled_step
    expected = np.sqrt(1.0 - y**6 / 72.0 + y**8 / 576.0)
    assert abs(amplification - expected) < 1e-13
    assert (amplification < 1.0) == (scaled_step < 2.0 * np.sqrt(2.0))


def test_fig2a_with_rk4_from_the_mission_file_matches_dopri8():
    # Half an orbit of Fig. 2(a) as a mission names it (simulation.solver = "rk4") at
    # rtol 1e-4, against Dopri8 at 1e-10. The controller holds each step's error to the
    # tolerance on the scaled state (pitch: 1 rad), so the run's error is well below
    # rtol x pitch peak (1e-4 x 25 deg = 2.5e-3 deg); measured 6.8e-8 deg. The bound,
    # 1e-5 deg, is 150x the measurement (room for other machines' round-off and step
    # sequences) and 250x inside the tolerance-level error.
    base = shipped_mission("fig2a")

    def run(solver, rtol):
        overrides = {
            "simulation.solver": solver,
            "simulation.rtol": rtol,
            "simulation.atol": rtol,
            "simulation.orbits": 0.5,
            "simulation.num_saves": 51,
        }
        mission = with_overrides(base, overrides)
        options = mission.simulate_options()
        assert isinstance(options["solver"], SOLVERS[solver])
        return jt.simulate(
            mission.system, mission.orbit, mission.law, mission.initial_state, **options
        )

    reference = run("dopri8", 1e-10)
    result = run("rk4", 1e-4)
    error = float(jnp.max(jnp.abs(jnp.degrees(result.pitch - reference.pitch))))
    assert error < 1e-5, error


def test_solver_names_are_checked_everywhere():
    with pytest.raises(ValueError, match="solver = 'euler'; use one of dopri8, rk4"):
        solver_named("euler")
    with pytest.raises(ValueError, match="solver = 'euler'"):
        MonteCarloConfig(mission="fig2a", num_runs=1, batch_size=1, chunk_size=1, solver="euler")
    # A study's solver replaces the mission's, and is part of the study's identity.
    study = MonteCarloConfig(mission="fig2a", num_runs=1, batch_size=1, chunk_size=1, solver="rk4")
    assert study.nominal.simulation["solver"] == "rk4"
    kept = MonteCarloConfig(mission="fig2a", num_runs=1, batch_size=1, chunk_size=1)
    assert kept.solver == "dopri8"
    assert study.fingerprint() != kept.fingerprint()
