"""Section `scipy`: SciPy `solve_ivp` on the same jitted equations, against diffrax."""

import time

import diffrax
import jax
import numpy as np
from common import (
    EVALUATIONS_PER_STEP,
    NUM_SAVES,
    errors,
    fastest_below,
    fig2a_setup,
    run_solve,
    timed,
)

import jaxtether as jt
from jaxtether import cases
from jaxtether.solvers import solver_named

SCIPY_RUNS = (
    ("DOP853", 1e-2),
    ("DOP853", 1e-3),
    ("DOP853", 1e-4),
    ("DOP853", 1e-5),
    ("DOP853", 1e-6),
    ("DOP853", 1e-8),
    ("LSODA", 1e-8),
)
DIFFRAX_RUNS = (
    ("Dopri8", 1e-2),
    ("Dopri8", 1e-3),
    ("Dopri8", 1e-4),
    ("Dopri8", 1e-5),
    ("Dopri8", 1e-6),
    ("Dopri8", 1e-8),
    ("rk4", 1e-2),
    ("rk4", 1e-3),
)
# The drag case's runs: the tolerance of the paper's comparisons, and the loose ones at
# which the step is bounded by stability (docs/integrators.md).
DRAG_SCIPY_RUNS = (("DOP853", 1e-3), ("DOP853", 1e-6))
DRAG_DIFFRAX_RUNS = (("Dopri8", 1e-2), ("Dopri8", 1e-3), ("Dopri8", 1e-6), ("rk4", 1e-2))


def scipy_problem(model, initial_state):
    """The jitted vector field of `model` as a NumPy function (compiled), and y(0)."""
    field = jax.jit(lambda t, y: model.vector_field(t, y))
    strain = model.static_strain(0.0, initial_state.pitch, initial_state.roll)
    state = np.asarray(model.pack(initial_state.coordinates(strain), initial_state.velocities()))

    def numpy_field(t, y):
        return np.asarray(field(t, y))

    numpy_field(0.0, state)
    numpy_field(np.float64(0.0), state)  # SciPy passes NumPy scalars: compile that too
    return numpy_field, state


def scipy_solve(numpy_field, state, switch_times, duration, method, rtol, save_times):
    """SciPy `solve_ivp` from `state` over `duration`: (saved states, evaluations).

    Restarted at the law's switches, as diffrax steps onto them (`jump_ts`); the state at
    each switch is evaluated to restart from it.
    """
    # Imported here: the page writer imports this module only to render its section.
    from scipy.integrate import solve_ivp

    inside_run = [float(t) for t in np.asarray(switch_times) if 0.0 < t < duration]
    switches = [0.0, *inside_run, duration]
    pieces, evaluations = [], 0
    for left, right in zip(switches[:-1], switches[1:]):
        last = right >= duration
        inside = save_times[(save_times >= left) & ((save_times < right) | last)]
        evaluate = inside if last else np.append(inside, right)
        solution = solve_ivp(
            numpy_field, (left, right), state, method=method, rtol=rtol, atol=rtol, t_eval=evaluate
        )
        assert solution.success, solution.message
        evaluations += solution.nfev
        state = solution.y[:, -1]
        pieces.append(solution.y[:, : len(inside)])
    return np.concatenate(pieces, axis=1).T, evaluations


def _scipy_case(model, initial_state, duration, scipy_runs, diffrax_runs):
    """Rows of SciPy and diffrax runs with their pitch errors, one setting."""
    save_times = np.linspace(0.0, duration, NUM_SAVES)
    reference = run_solve(model, initial_state, duration, diffrax.Dopri8(), 1e-12)
    reference_pitch = np.asarray(reference.pitch_deg)
    numpy_field, state = scipy_problem(model, initial_state)
    rows = []
    for method, rtol in scipy_runs:
        start = time.perf_counter()
        ys, evaluations = scipy_solve(
            numpy_field, state, model.law.switch_times, duration, method, rtol, save_times
        )
        wall = time.perf_counter() - start
        error = float(np.max(np.abs(np.rad2deg(ys[:, 0]) - reference_pitch)))
        rows.append(
            dict(
                library="SciPy",
                method=method,
                rtol=rtol,
                evaluations=int(evaluations),
                wall_s=wall,
                pitch_error_deg=error,
            )
        )
        print(rows[-1], flush=True)
    for method, rtol in diffrax_runs:
        solver = solver_named(method.lower())
        wall, result = timed(lambda: run_solve(model, initial_state, duration, solver, rtol))
        rows.append(
            dict(
                library="diffrax",
                method=method,
                rtol=rtol,
                evaluations=EVALUATIONS_PER_STEP[method.lower()] * int(result.num_steps),
                wall_s=wall,
                pitch_error_deg=errors(result, reference)[0],
            )
        )
        print(rows[-1], flush=True)
    return rows


def measure() -> dict:
    """SciPy solve_ivp on the same equations, at a sweep of tolerances, with and without drag."""
    case, model, duration = fig2a_setup()
    no_drag = _scipy_case(model, case.initial_state, duration, SCIPY_RUNS, DIFFRAX_RUNS)
    mission = cases.mission("fig2c")
    drag_model = jt.ModalModel(mission.system, mission.orbit, mission.law, mission.forces)
    drag_duration = float(mission.simulation["orbits"]) * float(mission.orbit.period)
    drag = _scipy_case(
        drag_model, mission.initial_state, drag_duration, DRAG_SCIPY_RUNS, DRAG_DIFFRAX_RUNS
    )
    return dict(cases={"Fig. 2(a), no drag": no_drag, "Fig. 2(c), with drag": drag})


def render(data) -> list[str]:
    """The section's lines on the page, ending with a blank line."""
    lines = [
        "## Against SciPy `solve_ivp` on the same equations",
        "",
        f"Machine: {data['machine']}.",
        "",
        "SciPy drives the same jitted vector field (one Python call per evaluation), "
        "restarted at the law's switch times; diffrax runs Dopri8, and the classical "
        "Runge-Kutta pair `rk4` (docs/integrators.md) at loose tolerances, on the same "
        "scaled state. Error: largest pitch difference over the "
        f"{NUM_SAVES} saved points from a Dopri8 rtol = 1e-12 run. Evaluations for "
        "diffrax: 13 per Dopri8 step, 4 per rk4 step. The ratio compares each SciPy row "
        "with the Dopri8 run at the same rtol.",
        "",
    ]
    for name, rows in data["cases"].items():
        ours = {row["rtol"]: row for row in rows if row["method"] == "Dopri8"}
        lines += [
            f"### {name}",
            "",
            "| library | method | rtol | evaluations | wall (s) | pitch error (deg) | "
            "SciPy wall / diffrax wall at this rtol |",
            "|---|---|---|---|---|---|---|",
        ]
        for row in rows:
            match = ours.get(row["rtol"])
            ratio = (
                f"{row['wall_s'] / match['wall_s']:.0f}x"
                if row["library"] == "SciPy" and match
                else "-"
            )
            lines.append(
                f"| {row['library']} | {row['method']} | {row['rtol']:.0e} | "
                f"{row['evaluations']} | {row['wall_s']:.3f} | "
                f"{row['pitch_error_deg']:.1e} | {ratio} |"
            )
        best_ours = fastest_below([r for r in rows if r["library"] == "diffrax"])
        best_theirs = fastest_below([r for r in rows if r["method"] == "DOP853"])
        if best_ours and best_theirs:
            lines += [
                "",
                f"At equal accuracy (each library at its fastest setting with pitch "
                f"error below 1e-3 deg): diffrax {best_ours['wall_s']:.3f} s "
                f"({best_ours['method']}, rtol {best_ours['rtol']:.0e}), SciPy "
                f"DOP853 {best_theirs['wall_s']:.2f} s, a ratio of "
                f"**{best_theirs['wall_s'] / best_ours['wall_s']:.0f}x**.",
            ]
        lines.append("")
    return lines
