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

# The module's fixtures are computed once: its tests share one pytest-xdist worker
# (`--dist loadgroup`, pyproject.toml).
pytestmark = pytest.mark.xdist_group("optimise")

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
            # The quiet-end terms over the last 300 s, and a hard bound on the true
            # peak of B1 that the start point violates (its peak is about 0.8 m).
            jo.Residual(0.5, "pitch", "peak", sharpness=8.0, window=300.0),
            jo.Residual(0.5, "B1", "oscillation", sharpness=8.0, window=300.0),
            jo.PeakBound("B1", 0.5, weight=10.0),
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


def central_differences(function, parameters, step=FD_STEP):
    gradient = []
    for k in range(parameters.shape[0]):
        shift = jnp.zeros_like(parameters).at[k].set(step)
        gradient.append(
            float(function(parameters + shift) - function(parameters - shift)) / (2 * step)
        )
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


def test_smooth_stop_law_comes_to_rest_and_its_parameter_derivatives_are_right():
    coefficients = jnp.array([0.7, -0.4, 0.2, 0.1])
    law = jo.ChebyshevRateLaw(1e3, 1e5, 25_000.0, coefficients, end_order=2)
    np.testing.assert_allclose(float(law(25_000.0).length), 1e5, rtol=1e-13)
    for t in (100.0, 7_000.0, 24_000.0):
        rate, acceleration, history = derivatives(law, t)
        # Same Gauss-Legendre argument as above: the window (1 - tau)^2 is a polynomial.
        np.testing.assert_allclose(float(history.rate), float(rate), rtol=1e-10)
        np.testing.assert_allclose(float(history.acceleration), float(acceleration), rtol=1e-9)
    # Rate ~ (1 - tau)^2 and acceleration ~ (1 - tau) vanish at the deadline: from 1000 s
    # to 1 s before it the window falls by 1e-6 (rate) and 1e-3 (acceleration); the
    # smooth factor exp(series) L changes by far less than 2x over those 1000 s.
    near, far = law(25_000.0 - 1.0), law(25_000.0 - 1_000.0)
    assert 0 < float(near.rate) < 2e-6 * float(far.rate)
    assert abs(float(near.acceleration)) < 2e-3 * abs(float(far.acceleration))
    # Derivatives of L(t) with respect to the coefficients (forward mode, as the
    # optimiser takes them) against central differences with step 1e-6: truncation
    # error ~ 1e-12 relative, round-off ~ 1e-16 / 1e-6 = 1e-10 relative.
    for t in (3_000.0, 15_000.0):

        def length(c, t=t):
            return jo.ChebyshevRateLaw(1e3, 1e5, 25_000.0, c, end_order=2)(t).length

        gradient = np.asarray(jax.jacfwd(length)(coefficients))
        reference = central_differences(length, coefficients, step=1e-6)
        np.testing.assert_allclose(gradient, reference, rtol=1e-7, atol=1e-7 * abs(gradient).max())
    with pytest.raises(ValueError, match="end_order = 1"):
        jo.ChebyshevRateLaw(1e3, 1e5, 25_000.0, coefficients, end_order=1)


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


FIG2A_DESIGN = {"mission": "fig2a", "law": {"family": "fixed_end_combination"}}


def test_negative_weight_is_rejected():
    with pytest.raises(ValueError, match="PitchPeak.weight"):
        jo.PitchPeak(-1.0)
    with pytest.raises(ValueError, match="objective.peak_b1 = -0.1"):
        configuration.build({**FIG2A_DESIGN, "objective": {"peak_b1": -0.1}})
    with pytest.raises(ValueError, match="objective.peak_pitch = 'heavy': expected a number"):
        configuration.build({**FIG2A_DESIGN, "objective": {"peak_pitch": "heavy"}})


def test_impossible_deadline_is_rejected_before_compiling():
    # 99 km at 3 m/s needs 33 000 s; the paper's t99 of 25 210 s cannot be met.
    config = {**FIG2A_DESIGN, "constraints": {"max_reel_speed_m_per_s": 3.0}}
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
    with pytest.raises(ValueError, match="law.deadline: unknown key"):
        configuration.build({**FIG2A_DESIGN, "law": {"deadline": 1.0}})


def test_config_takes_the_mission_and_its_law_defaults():
    built = configuration.build({"mission": "fig2a", "law": {"num_coefficients": 3}})
    law = built.problem.parametrisation
    # Final length L1 + L2 and t99 of the paper's law, in closed form (eq. 15).
    np.testing.assert_allclose(float(law.final_length), 1e5, rtol=1e-15)
    np.testing.assert_allclose(float(law.deadline), configuration.paper_deadline(), rtol=1e-15)
    assert law.end_order == 2 and law.num_coefficients == 3
    # Design at N = 2, verification at N = 4 and rtol 1e-10 (the defaults).
    assert built.problem.system.num_modes == 2
    assert built.verify_mission.system.num_modes == 4
    assert built.verify_mission.simulation["rtol"] == 1e-10
    # The duration is the mission's 6 orbits.
    np.testing.assert_allclose(float(built.problem.duration), 6 * float(ORBIT.period), rtol=1e-12)


@pytest.mark.parametrize(
    "config, message",
    [
        ({"law": {}}, "mission: missing"),
        ({"mission": "nowhere.toml"}, "no file nowhere.toml and no shipped case"),
        ({"mission": "fig2a", "case": {"altitude_m": 2e5}}, r"\[case\]: this section is gone"),
        ({"mission": "fig2a", "law": {"kind": "chebyshev"}}, "law.kind: renamed; use law.family"),
        ({"mission": "fig2a", "objective": {"b1_peak": 1.0}}, "use objective.peak_b1"),
        (
            {"mission": "fig2a", "constraints": {"max_reel_speed_m_s": 3.0}},
            "use constraints.max_reel_speed_m_per_s",
        ),
        ({"mission": "fig2a", "optimiser": {"history": "../victim.txt"}}, "plain file name"),
        ({"mission": "fig2a", "optimiser": {"history": "/tmp/victim.txt"}}, "plain file name"),
        ({"mission": "fig2a", "design": {"rtol": float("nan")}}, "design.rtol = nan"),
        ({"mission": "fig2a", "design": {"num_modes": 1}}, "design.num_modes = 1"),
        ({"mission": "fig2a", "law": {"deadline_s": 1e6}}, "not before the end of the mission"),
        ({"mission": "fig2a", "front": {"peak_b1_m": [50.0, -1.0]}}, "front.peak_b1_m"),
        ({"mission": "fig2a", "robust": {"num_samples": 4}}, "robust.uncertain: give at least"),
        (
            {
                "mission": "fig2a",
                "robust": {
                    "uncertain": {
                        "density_scale": {"distribution": "uniform", "low": 0.5, "high": 1.5}
                    }
                },
            },
            "needs drag",
        ),
        ({"mission": "fig2a", "objective": {"peak_pitch": 0.0}}, "every weight is zero"),
    ],
)
def test_bad_configs_name_the_key_and_the_fix(config, message):
    with pytest.raises(configuration.ConfigError, match=message):
        configuration.build(config)


def test_command_line_reports_bad_input_before_writing(tmp_path, capsys):
    from jaxtether.cli import main

    path = tmp_path / "bad.toml"
    path.write_text('mission = "fig2a"\n[objective]\npeak_pitch = -2.0\n')
    out = tmp_path / "out"
    # Exit status 2 and a message naming the key, with nothing traced or written.
    assert main(["optimise", str(path), "--out", str(out)]) == 2
    assert "objective.peak_pitch = -2.0" in capsys.readouterr().err
    assert not out.exists()
    good = tmp_path / "good.toml"
    good.write_text('mission = "fig2a"\n')
    assert main(["optimise", str(good), "--out", str(out), "--iterations", "-1"]) == 2
    assert "--iterations -1" in capsys.readouterr().err and not out.exists()
    afile = tmp_path / "afile"
    afile.write_text("")
    for target in (afile, afile / "below"):
        assert main(["optimise", str(good), "--out", str(target)]) == 2
        assert "is a file" in capsys.readouterr().err
    (tmp_path / "bytes.toml").write_bytes(b'mission = "\xff"\n')
    assert main(["optimise", str(tmp_path / "bytes.toml"), "--out", str(out)]) == 2
    assert "not UTF-8" in capsys.readouterr().err


def test_resume_refuses_another_design_and_a_damaged_history(tmp_path, capsys):
    from jaxtether.cli import main
    from jaxtether.optimise import command

    first = tmp_path / "first.toml"
    first.write_text('mission = "fig2a"\n[objective]\npeak_b1 = 0.05\n')
    other = tmp_path / "other.toml"
    other.write_text('mission = "fig2a"\n[objective]\npeak_b1 = 5.0\n')
    out = tmp_path / "out"
    out.mkdir()
    built = configuration.build(configuration.load(first), first)
    (out / command.RECORD).write_text(json.dumps({"fingerprint": built.fingerprint}))
    record = {"iteration": 0, "parameters": [0.0] * 6, "gradient": [0.0] * 6, "value": 1.0}
    (out / "history.jsonl").write_text(json.dumps(record) + "\n")
    # A different objective weight is a different design: refused before anything runs.
    assert main(["optimise", str(other), "--out", str(out)]) == 2
    assert "history of a different design" in capsys.readouterr().err
    # No record of the design at all: refused too.
    (out / command.RECORD).unlink()
    assert main(["optimise", str(first), "--out", str(out)]) == 2
    assert "no readable design.json" in capsys.readouterr().err
    # A damaged line in the middle of the history is reported, not dropped silently.
    (out / "history.jsonl").write_text(
        json.dumps(record) + "\n{damaged\n" + json.dumps(record) + "\n"
    )
    with pytest.raises(jo.HistoryError, match="line 2 of 3 is not a valid record"):
        jo.read_history(out / "history.jsonl")
    # A record with the wrong number of parameters (another law family) is refused.
    (out / "history.jsonl").write_text(json.dumps(record) + "\n")
    problem = configuration.build({"mission": "fig2a", "law": {"num_coefficients": 4}}).problem
    with pytest.raises(jo.HistoryError, match="6 parameters, the problem 4"):
        jo.optimise(problem, jnp.zeros(4), iterations=1, history=out / "history.jsonl")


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


@pytest.mark.slow  # two minutes; tests/test_design.py runs the loop from the command line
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
    ["combination", "fixed-end", "chebyshev", "chebyshev-smooth-stop"],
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
        end_order = 2 if kind == "chebyshev-smooth-stop" else 0
        parametrisation = jo.ChebyshevParametrisation(1e3, 2.2e3, 880.0, 3, end_order)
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


@pytest.mark.slow  # 70-140 s on two cores: a fresh kernel compiles the simulation again
def test_notebook_runs():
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
