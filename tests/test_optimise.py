"""Deployment-law optimisation: laws, parametrisations, objectives, gradients, the loop.

Compiles are the cost here (tens of seconds each for a value-and-gradient through the
flexible model), so the default suite compiles one: the robust (vmapped over two
uncertain systems) forward-mode value and gradient of a short deployment, shared by the
gradient check, the vmap check and the optimiser tests (plus its value-only twin for the
differences, and the notebook's own kernel). The per-law gradient checks of the plain
objective and the reverse-mode cross-check are marked slow.
"""

import json
import os
import pathlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxtether as jt
from jaxtether import optimise as jo
from jaxtether.optimise import config as configuration

# Central differences with step H = 1e-5 on O(1) parameters (log-ratios, Chebyshev
# coefficients). Their truncation error H^2 |third derivative| / 6 is not small for these
# objectives: the active tension floor follows the axial ringing excited at the switches.
# At H = 1e-4 it was 1.4e-5 of the gradient norm (robust objective, c component) and
# 5e-6 (fixed-end), falling as H^2 (7e-7 and 4e-7 at 3e-5); at H = 1e-5 it is ~1e-7, and
# the integration noise of the differences (rtol 1e-11 / H ~ 1e-6 at worst) measured
# below 1e-7. Forward mode then agrees with them to 3e-8 (robust), 4e-8 (fixed-end),
# 9e-9 (free combination) and 5e-8 (Chebyshev) of the gradient norm, so the issue's
# 1e-5 holds for every objective with a margin of 100. (Before the switch times moved
# the integration's time variable, jaxtether/simulate.py, the fixed-end gradient was
# off by 2.2e-3 at any rtol; docs/optimisation.md.)
FD_STEP = 1e-5
PLAIN_RTOL = 1e-5
ROBUST_RTOL = 1e-5
TEST_RTOL = 1e-11

ORBIT = jt.KeplerOrbit.circular(220e3)
# A scaled-down combination law whose two switches (262 s, 800 s) both fall inside the
# 900 s run, so that every parameter moves the trajectory.
SHORT = dict(initial=1e3, rate=1e-3, first=1.3e3, second=2.0e3, duration=900.0)


def short_objective() -> jo.Objective:
    # Every kind of term, active at the start point except the reel bounds (the tension
    # floor 0.7 N is above the 0.6 N at 1 km; L(880 s) = 2.10 km and L(900 s) = 2.12 km
    # miss the length targets), so the gradient check covers their derivatives. The
    # reel bounds stay inactive on purpose: L_ddot jumps at the switches, so an active
    # acceleration penalty on the saves jumps when a switch crosses a save (0.9 s from
    # t2 here), which central differences would see as a spike.
    return jo.Objective(
        (
            jo.PitchPeak(1.0, sharpness=8.0),
            jo.ModePeak(0.05, sharpness=8.0, mode=1),
            jo.ModeMeanSquare(0.01, mode=None),
            jo.PitchMeanSquare(0.01),
            jo.TerminalLibration(0.1),
            jo.TensionFloor(0.7, weight=10.0),
            jo.ReelSpeedLimit(2.0, weight=10.0),
            jo.ReelAccelerationLimit(2e-3, weight=10.0),
            jo.FinalLength(2.2e3, weight=10.0),
            jo.Deadline(2.2e3, 880.0, weight=10.0),
        )
    )


def short_problem(parametrisation, mode="forward", num_modes=2) -> jo.DeploymentProblem:
    return jo.DeploymentProblem(
        jt.TetherSystem.shuttle_subsatellite(num_modes=num_modes),
        ORBIT,
        parametrisation,
        short_objective(),
        SHORT["duration"],
        rtol=TEST_RTOL,
        num_saves=120,
        max_steps=20_000,
        mode=mode,
    )


def uncertain_systems():
    # Subsatellite mass uncertain by +-10 % about the paper's 150 kg.
    return jo.stack_systems(
        [jt.TetherSystem.shuttle_subsatellite(num_modes=2, subsatellite_mass=m) for m in (135, 165)]
    )


def central_differences(function, parameters):
    gradient = []
    for k in range(parameters.shape[0]):
        step = jnp.zeros_like(parameters).at[k].set(FD_STEP)
        gradient.append((function(parameters + step) - function(parameters - step)) / (2 * FD_STEP))
    return np.asarray(gradient)


def assert_gradient_matches(gradient, reference, name, tolerance):
    gradient, reference = np.asarray(gradient), np.asarray(reference)
    # Relative to the gradient's norm, so that a component that is zero by physics
    # (none here) would not demand an impossible relative accuracy.
    error = np.abs(gradient - reference) / np.linalg.norm(reference)
    print(f"{name}: gradient {gradient}, differences {reference}, relative errors {error}")
    assert np.all(error < tolerance), (
        f"{name}: gradient {gradient} vs central differences {reference}, relative "
        f"errors {error} (tolerance {tolerance})"
    )


# -- laws and parametrisations (no simulation) -------------------------------------------


@jax.jit
def derivatives(law, t):
    rate = jax.grad(lambda s: law(s).length)(t)
    acceleration = jax.grad(lambda s: law(s).rate)(t)
    return rate, acceleration, law(t)


def test_chebyshev_law_reaches_final_length_at_deadline_and_is_consistent():
    law = jo.ChebyshevRateLaw(1e3, 1e5, 25_000.0, jnp.array([0.7, -0.4, 0.2]))
    # L(T) = L_f by construction: only the round-off of exp(log) remains.
    np.testing.assert_allclose(float(law(25_000.0).length), 1e5, rtol=1e-13)
    np.testing.assert_allclose(float(law(0.0).length), 1e3, rtol=1e-13)
    # Rate and acceleration are the time derivatives of the quadrature-based length:
    # they differ only by the Gauss-Legendre error of G (32 nodes on a smooth g, round-off).
    for t in (100.0, 7_000.0, 24_000.0):
        rate, acceleration, history = derivatives(law, t)
        np.testing.assert_allclose(float(history.rate), float(rate), rtol=1e-10)
        np.testing.assert_allclose(float(history.acceleration), float(acceleration), rtol=1e-9)
    # All-zero coefficients are the exponential law from 1 km to 100 km in T (eq. 12b).
    flat = jo.ChebyshevRateLaw(1e3, 1e5, 25_000.0, jnp.zeros(2))
    reference = jt.ExponentialLaw(1e3, np.log(100.0) / 25_000.0, 1e5)
    for t in (0.0, 9_000.0, 24_999.0):
        np.testing.assert_allclose(float(flat(t).length), float(reference(t).length), rtol=1e-12)
    # After the deadline the reel stops, and the deadline is a switch time.
    assert float(law(30_000.0).rate) == 0.0
    np.testing.assert_allclose(np.asarray(law.switch_times), [25_000.0])


# One compilation for every law of the same structure (eager calls are slow).
length_at = jax.jit(lambda law, t: law(t).length)


def test_fixed_end_combination_keeps_final_length_and_t99_for_any_parameter():
    deadline = configuration.paper_deadline()
    # The paper's law reaches 99 % of 100 km at 25 210 s (design note in the issue).
    np.testing.assert_allclose(deadline, 25_210.34, atol=0.01)
    parametrisation = jo.FixedEndCombination(1e3, 1e5, deadline)
    paper = parametrisation.law(parametrisation.parameters_of(10e3))
    # The inverse map returns the paper's law: c = 5e-4 to round-off.
    np.testing.assert_allclose(float(paper.rate), 5e-4, rtol=1e-12)
    for z in (-6.0, -1.0, 0.0, 2.0, 6.0):
        law = parametrisation.law(jnp.array([z]))
        first, second = float(law.first_switch_length), float(law.second_switch_length)
        assert 1e3 < first < second, f"z = {z}: ordering lost, L1 = {first}, L2 = {second}"
        np.testing.assert_allclose(first + second, 1e5, rtol=1e-14)
        # The time at which L = 0.99 L_f, from the law itself (a root of L(t) - 0.99 L_f
        # by bisection), equals the deadline to the bisection's resolution.
        low, high = 0.0, 2 * deadline
        for _ in range(60):
            middle = 0.5 * (low + high)
            below = float(length_at(law, middle)) < 0.99e5
            low, high = (middle, high) if below else (low, middle)
        np.testing.assert_allclose(low, deadline, rtol=1e-10)


def test_combination_parametrisation_orders_and_inverts():
    parametrisation = jo.CombinationParametrisation(1e3)
    z = parametrisation.parameters_of(5e-4, 10e3, 90e3)
    law = parametrisation.law(z)
    np.testing.assert_allclose(
        [float(law.rate), float(law.first_switch_length), float(law.second_switch_length)],
        [5e-4, 10e3, 90e3],
        rtol=1e-13,
    )
    # Wild parameters still give a valid deployment: positivity and order by construction.
    for raw in ([-5.0, -8.0, -8.0], [3.0, 6.0, 4.0]):
        law = parametrisation.law(jnp.array(raw))
        assert float(law.rate) > 0
        assert 1e3 < float(law.first_switch_length) < float(law.second_switch_length)


def test_smooth_peak_bounds_and_limit():
    x = jnp.sin(jnp.linspace(0.0, 6.0, 2001)) * 3.0
    true = float(jnp.max(jnp.abs(x)))
    previous = 0.0
    for p in (2.0, 8.0, 32.0, 256.0):
        value = float(jo.smooth_peak(x, p))
        # A power mean of |x| is below the maximum and increases with p.
        assert previous < value <= true
        previous = value
    # At p = 256 the power mean of a sine is within 5 % of its amplitude
    # (mean |sin|^p ~ sqrt(2 / (pi p)), so the ratio is about 0.99).
    assert previous > 0.95 * true
    # An all-zero signal has peak 0 and a zero, finite gradient (no 0/0).
    gradient = jax.grad(lambda y: jo.smooth_peak(y, 8.0))(jnp.zeros(5))
    assert np.all(np.asarray(gradient) == 0.0)


# -- bad configurations are reported before any compile ----------------------------------


def test_negative_weight_is_rejected():
    with pytest.raises(ValueError, match="PitchPeak.weight"):
        jo.PitchPeak(-1.0)
    with pytest.raises(ValueError, match="weights must be finite and >= 0"):
        configuration.build({"law": {"kind": "chebyshev"}, "objective": {"b1_peak": -0.1}})


def test_impossible_deadline_is_rejected_before_compiling():
    # 99 km at 3 m/s needs 33 000 s; a deadline of 25 210 s cannot be met.
    config = {
        "law": {"kind": "fixed-end-combination"},
        "constraints": {"max_reel_speed_m_s": 3.0},
    }
    with pytest.raises(ValueError, match="shorter than physically possible"):
        configuration.build(config)
    with pytest.raises(ValueError, match="shorter than physically possible"):
        jo.DeploymentProblem(
            jt.TetherSystem.shuttle_subsatellite(num_modes=2),
            ORBIT,
            jo.CombinationParametrisation(1e3),
            jo.Objective((jo.PitchPeak(), jo.Deadline(1e5, 1e4), jo.ReelSpeedLimit(5.0))),
            2e4,
        )
    with pytest.raises(ValueError, match="unknown keys"):
        configuration.build({"law": {"kind": "chebyshev", "deadline": 1.0}})


def test_command_line_reports_bad_config(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text('[law]\nkind = "chebyshev"\n[objective]\npitch_peak = -2.0\n')
    # Exit status 2 and a message naming the key, with nothing traced.
    assert jo.main([str(path), "--out", str(tmp_path / "out")]) == 2
    assert "pitch_peak = -2.0" in capsys.readouterr().err


# -- gradients through the simulation -----------------------------------------------------


@pytest.fixture(scope="module")
def robust():
    parametrisation = jo.CombinationParametrisation(SHORT["initial"], SHORT["rate"])
    problem = short_problem(parametrisation)
    start = parametrisation.parameters_of(SHORT["rate"], SHORT["first"], SHORT["second"])
    systems = uncertain_systems()
    value, gradient, details = jo.value_and_grad(problem, start, systems)
    return problem, start, systems, value, gradient, details


def test_robust_gradient_matches_central_differences(robust):
    problem, start, systems, value, gradient, details = robust
    assert bool(jnp.isfinite(value)) and float(details["succeeded"]) == 1.0

    def objective(p):
        # Values only: one forward run per point (a second, cheaper compilation).
        return jo.objective_value(problem, p, systems)[0]

    reference = central_differences(objective, start)
    assert_gradient_matches(gradient, reference, "robust combination (c, L1, L2)", ROBUST_RTOL)


def test_robust_objective_is_the_mean_over_the_batch(robust):
    problem, start, systems, value, _, _ = robust

    # A batch that repeats one member gives that member's objective, with the same
    # compiled function (same batch size).
    def repeated(i):
        return jax.tree.map(lambda x: jnp.stack([x[i], x[i]]), systems)

    members = [jo.objective_value(problem, start, repeated(i))[0] for i in range(2)]
    # vmap and the loop compute the same sums: round-off only.
    np.testing.assert_allclose(float(value), float(np.mean(members)), rtol=1e-10)
    # The two masses differ by 20 %: the members differ, so the mean is not trivial.
    assert abs(float(members[0]) - float(members[1])) > 1e-3 * abs(float(value))


def test_optimiser_decreases_and_resumes(robust, tmp_path):
    problem, start, systems, value, _, _ = robust
    history = tmp_path / "history.jsonl"
    first = jo.optimise(
        problem, start, iterations=2, systems=systems, history=history, callback=None
    )
    records = jo.read_history(history)
    assert [r["iteration"] for r in records] == [0, 1, 2]
    # The Armijo line search accepts only decreasing steps.
    values = [r["value"] for r in records]
    assert values[0] > values[1] > values[2], values
    np.testing.assert_allclose(values[0], float(value), rtol=1e-12)
    # Simulate a kill in the middle of writing the next record, then resume.
    with open(history, "a") as file:
        file.write('{"iteration": 3, "val')
    resumed = jo.optimise(
        problem, start, iterations=3, systems=systems, history=history, callback=None
    )
    lines = [json.loads(line) for line in history.read_text().splitlines()]
    # The resumed run drops the torn line, starts from the stored point without
    # re-evaluating it and adds exactly one iteration, continuing the decrease.
    assert [r["iteration"] for r in lines] == [0, 1, 2, 3]
    assert lines[:3] == records
    assert resumed.evaluations <= 9  # one iteration: at most 1 + max_backtracks trials
    assert resumed.value < first.value


@pytest.mark.slow
@pytest.mark.parametrize(
    "kind",
    # Fixed-end moves both switch times with its one parameter, the case that exposed
    # the derivative through moving switches (2.2e-3 before; jaxtether/simulate.py).
    ["combination", "fixed-end", "chebyshev"],
)
def test_plain_gradient_matches_central_differences(kind):
    if kind == "combination":
        parametrisation = jo.CombinationParametrisation(SHORT["initial"], SHORT["rate"])
        start = parametrisation.parameters_of(SHORT["rate"], SHORT["first"], SHORT["second"])
    elif kind == "fixed-end":
        # c = 1.25e-3 1/s, so c^2 L1 = 1.8e-3 m/s^2 stays under the acceleration bound
        # (an active bound would make the penalty jump as a switch crosses a save);
        # L1 = 1.125 km puts both switches mid-way between saves.
        parametrisation = jo.FixedEndCombination(1e3, 2.4e3, 880.0, 0.8)
        start = parametrisation.parameters_of(1.125e3)
    else:
        parametrisation = jo.ChebyshevParametrisation(1e3, 2.2e3, 880.0, 3)
        start = jnp.array([0.3, -0.2, 0.1])
    problem = short_problem(parametrisation)
    value, gradient, _ = jo.value_and_grad(problem, start)

    def objective(p):
        return jo.objective_value(problem, p)[0]

    assert_gradient_matches(gradient, central_differences(objective, start), kind, PLAIN_RTOL)


@pytest.mark.slow
def test_reverse_mode_agrees_with_forward_mode():
    parametrisation = jo.ChebyshevParametrisation(1e3, 2.2e3, 880.0, 3)
    start = jnp.array([0.3, -0.2, 0.1])
    forward = jo.value_and_grad(short_problem(parametrisation, "forward"), start)
    reverse = jo.value_and_grad(short_problem(parametrisation, "reverse"), start)
    # Both differentiate the same discrete solve: agreement to round-off amplified by
    # the adaptive steps (1e-8).
    np.testing.assert_allclose(float(forward[0]), float(reverse[0]), rtol=1e-12)
    np.testing.assert_allclose(np.asarray(forward[1]), np.asarray(reverse[1]), rtol=1e-8)


def test_notebook_runs():
    # About 40 s: a fresh kernel compiles the small problem's simulation again.
    nbclient = pytest.importorskip("nbclient")
    import nbformat

    path = (
        pathlib.Path(__file__).resolve().parent.parent / "notebooks" / "optimise_deployment.ipynb"
    )
    notebook = nbformat.read(path, as_version=4)
    os.environ["JAXTETHER_NOTEBOOK_SMALL"] = "1"
    client = nbclient.NotebookClient(notebook, timeout=600, kernel_name="python3")
    client.execute(cwd=str(path.parent))
    # The last code cell prints the before/after peak pitch; the optimum is lower.
    outputs = [o for cell in notebook.cells if cell.cell_type == "code" for o in cell.outputs]
    text = "".join(o.get("text", "") for o in outputs if o.get("output_type") == "stream")
    before, after = (float(x) for x in text.split("peak pitch (deg):")[-1].split()[:2])
    assert after < before, text
