"""Side-by-side measurements; writes docs/benchmarks.md.

Usage (from the repository root, after `python -m pip install ".[test]"`):

    python benchmarks/run.py                 # every section
    python benchmarks/run.py solvers scipy   # some sections

Each section stores its numbers in `benchmarks/results/SECTION.json`; the page
`docs/benchmarks.md` is rebuilt from all stored sections, so one section can be re-run
alone. Wall times are medians (or, where a section says so, the best) of repeated runs
after compilation, in one process on one machine (named on the page, with its load
average when the section started); compare ratios, not absolute times, across machines.

Sections: solvers, scipy, rhs, compile, batch, gradient (runs `gradient_modes.py`),
montecarlo (runs `montecarlo_throughput.py`, the longest: about 6 minutes on 2 cores).
All of them take about 15 minutes on the 2-core machine.
"""

import argparse
import json
import os
import pathlib
import platform
import re
import statistics
import sys
import time

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import rhs_speed

import jaxtether as jt
from jaxtether import cases
from jaxtether.simulate import DEFAULT_RTOL

ROOT = pathlib.Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
PAGE = ROOT / "docs" / "benchmarks.md"
NUM_SAVES = 1201


def machine() -> str:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return (
        f"{platform.machine()} {platform.processor() or ''} {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, jax {jax.__version__}, "
        f"diffrax {diffrax.__version__}; load average {load:.1f}"
    )


def timed(function, repeats=3):
    """Median wall time (s) of `function()` after one warm-up call, and its last value."""
    value = function()
    jax.block_until_ready(value)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        value = function()
        jax.block_until_ready(value)
        times.append(time.perf_counter() - start)
    return statistics.median(times), value


def best_of(function, repeats=5):
    """Shortest wall time (s) of `function()` over `repeats` calls after a warm-up."""
    value = jax.block_until_ready(function())
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        value = jax.block_until_ready(function())
        best = min(best, time.perf_counter() - start)
    return best, value


def fig2a_setup(num_modes=4):
    case = cases.fig2a(num_modes=num_modes)
    model = jt.ModalModel(case.system, case.orbit, case.law)
    duration = case.orbits * float(case.orbit.period)
    return case, model, duration


def run_solve(model, state, duration, solver, rtol, num_saves=NUM_SAVES, max_steps=400_000):
    return jt.solve(
        model,
        state,
        duration,
        num_saves=num_saves,
        solver=solver,
        rtol=rtol,
        atol=rtol,
        max_steps=max_steps,
    )


def reference_fig2a():
    case, model, duration = fig2a_setup()
    return run_solve(model, case.initial_state, duration, diffrax.Dopri8(), 1e-12)


def errors(result, reference):
    pitch = float(np.max(np.abs(np.asarray(result.pitch_deg) - np.asarray(reference.pitch_deg))))
    b1 = float(np.max(np.abs(np.asarray(result.in_plane[:, 0] - reference.in_plane[:, 0]))))
    return pitch, b1


# -- sections -----------------------------------------------------------------------------


def section_solvers():
    """diffrax solvers on Fig. 2(a), N = 4, against a Dopri8 rtol = 1e-12 reference."""
    case, model, duration = fig2a_setup()
    reference = reference_fig2a()
    rows = []
    candidates = [
        ("Tsit5", diffrax.Tsit5()),
        ("Dopri5", diffrax.Dopri5()),
        ("Dopri8", diffrax.Dopri8()),
        ("Kvaerno5 (implicit)", diffrax.Kvaerno5()),
    ]
    tolerances = {
        "Tsit5": (1e-6, 1e-8),
        "Dopri5": (1e-6, 1e-8),
        "Dopri8": (1e-5, 1e-6, 1e-8, 1e-10),
        # Implicit: each step solves a nonlinear system with a Jacobian of the full RHS.
        "Kvaerno5 (implicit)": (1e-6,),
    }
    for name, solver in candidates:
        for rtol in tolerances[name]:
            wall, result = timed(
                lambda: run_solve(model, case.initial_state, duration, solver, rtol), repeats=2
            )
            pitch_error, b1_error = errors(result, reference)
            steps = int(result.num_steps)
            rows.append(
                dict(
                    solver=name,
                    rtol=rtol,
                    steps=steps,
                    rejected=int(result.num_rejected_steps),
                    wall_s=wall,
                    us_per_step=wall / steps * 1e6,
                    pitch_error_deg=pitch_error,
                    b1_error_m=b1_error,
                    succeeded=bool(result.succeeded),
                )
            )
            print(rows[-1], flush=True)
    return dict(rows=rows)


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


SCIPY_RUNS = (
    ("DOP853", 1e-3),
    ("DOP853", 1e-4),
    ("DOP853", 1e-5),
    ("DOP853", 1e-6),
    ("DOP853", 1e-8),
    ("LSODA", 1e-8),
)
DIFFRAX_RTOLS = (1e-3, 1e-4, 1e-5, 1e-6, 1e-8)


def _scipy_case(model, initial_state, duration, scipy_runs, diffrax_rtols):
    """Rows of SciPy and diffrax (Dopri8) runs with their pitch errors, one setting."""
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
    for rtol in diffrax_rtols:
        wall, result = timed(
            lambda: run_solve(model, initial_state, duration, diffrax.Dopri8(), rtol)
        )
        rows.append(
            dict(
                library="diffrax",
                method="Dopri8",
                rtol=rtol,
                # 12 evaluations per step (13 stages, first same as last).
                evaluations=12 * int(result.num_steps),
                wall_s=wall,
                pitch_error_deg=errors(result, reference)[0],
            )
        )
        print(rows[-1], flush=True)
    return rows


def section_scipy():
    """SciPy solve_ivp on the same equations, at a sweep of tolerances, with and without drag."""
    case, model, duration = fig2a_setup()
    no_drag = _scipy_case(model, case.initial_state, duration, SCIPY_RUNS, DIFFRAX_RTOLS)
    mission = cases.mission("fig2c")
    drag_model = jt.ModalModel(mission.system, mission.orbit, mission.law, mission.forces)
    drag_duration = float(mission.simulation["orbits"]) * float(mission.orbit.period)
    drag = _scipy_case(
        drag_model, mission.initial_state, drag_duration, (("DOP853", 1e-6),), (1e-6,)
    )
    return dict(cases={"Fig. 2(a), no drag": no_drag, "Fig. 2(c), with drag": drag})


def section_batch(sizes=(1, 16, 64, 256)):
    """vmapped batch throughput: runs per second at batch sizes 1, 16, 64, 256."""
    case, model, _ = fig2a_setup()
    duration = float(case.orbit.period)  # one orbit per run keeps 256 runs affordable

    @eqx.filter_jit
    def batch(model, pitches):
        def one(pitch):
            state = jt.TetherState(model.system.num_modes, pitch=pitch)
            return jt.solve(model, state, duration, num_saves=101).pitch

        return jax.vmap(one)(pitches)

    rows = []
    for size in sizes:
        pitches = jnp.linspace(-0.02, 0.02, size)
        wall, _ = timed(lambda: batch(model, pitches), repeats=1 if size >= 64 else 3)
        rows.append(dict(batch=size, wall_s=wall, runs_per_s=size / wall))
        print(rows[-1], flush=True)
    return dict(rows=rows, orbits=1.0, rtol=DEFAULT_RTOL)


def kernel_count(function, *arguments) -> int:
    """Kernels XLA launches per call of `function`: top-level ops of the compiled entry.

    Fusions, dots, custom calls and calls each run as one kernel on the CPU backend;
    parameters, constants, tuples and bitcasts cost nothing.
    """
    text = jax.jit(function).lower(*arguments).compile().as_text()
    entry = text[text.index("\nENTRY") :]
    return len(re.findall(r"= \S+ (?:fusion|dot|custom-call|call|while|convolution)\(", entry))


def kernel_floor(length=31, links=60, loops=2000):
    """Wall time per kernel (us) of a chain of tiny dependent fused kernels.

    Each link `y - 1e-3 sum(y^2)` on 31 float64s compiles to one fused kernel (the
    reduction fuses with its producer below 32 elements); the time per kernel is the
    launch cost of the CPU backend, the floor under any right-hand side made of kernels.
    """

    def chain(y):
        for _ in range(links):
            y = y - 1e-3 * jnp.sum(y * y)
        return y

    @jax.jit
    def repeated(y):
        return jax.lax.fori_loop(0, loops, lambda i, y_: chain(y_), y)

    y = jnp.linspace(0.0, 1.0, length)
    kernels = kernel_count(chain, y)
    wall = min(timed(lambda: repeated(y), repeats=1)[0] for _ in range(5))
    return dict(kernels_per_chain=kernels, us_per_kernel=wall / loops / kernels * 1e6)


def section_rhs():
    """One vector-field evaluation inside XLA (closed form and autodiff reference), its
    kernel count, and the time per step, against N."""
    case = cases.fig2a()
    rows = []
    for num_modes in (1, 2, 4, 8, 16):
        system = jt.TetherSystem.shuttle_subsatellite(num_modes=num_modes)
        model = jt.ModalModel(system, case.orbit, case.law)
        evaluation = rhs_speed.measure(num_modes, evaluations=2000, repeats=5)
        y = rhs_speed._state(model)
        kernels = kernel_count(lambda t, y_: model.vector_field(t, y_), jnp.asarray(3000.0), y)
        duration = 0.5 * float(case.orbit.period)
        # Best of 5: these runs take 0.1-0.3 s, and a shared machine's noise only adds.
        step_wall, result = best_of(
            lambda: run_solve(
                model, jt.TetherState(num_modes), duration, diffrax.Dopri8(), 1e-8, num_saves=11
            ),
            repeats=5,
        )
        rows.append(
            dict(
                num_modes=num_modes,
                rhs_us=evaluation["fast"],
                reference_rhs_us=evaluation["reference"],
                kernels=kernels,
                step_us=step_wall / int(result.num_steps) * 1e6,
                steps=int(result.num_steps),
            )
        )
        print(rows[-1], flush=True)
    floor = kernel_floor()
    print(floor, flush=True)
    return dict(rows=rows, floor=floor)


_COMPILE_PROBE = """
import json, sys, time
from jaxtether import runtime
runtime.configure(directory=sys.argv[1])  # before equinox is imported
import diffrax, jax, jax.numpy as jnp
import jaxtether as jt
from jaxtether import cases
case = cases.fig2a()
model = jt.ModalModel(case.system, case.orbit, case.law)
duration = 0.2 * float(case.orbit.period)
def forward():
    return jt.solve(model, case.initial_state, duration, num_saves=11).pitch
def objective(parameters):
    law = jt.CombinationLaw(1e3, parameters[0], parameters[1], parameters[2])
    result = jt.solve(jt.ModalModel(case.system, case.orbit, law), case.initial_state,
                      duration, num_saves=11, adjoint=diffrax.ForwardMode())
    return jnp.sum(result.pitch ** 2)
gradient = jax.jit(jax.jacfwd(objective))
parameters = jnp.array([5e-4, 10e3, 90e3])
out = {}
for name, call in (("forward", forward), ("gradient", lambda: gradient(parameters))):
    start = time.perf_counter(); jax.block_until_ready(call()); first = time.perf_counter() - start
    start = time.perf_counter(); jax.block_until_ready(call()); second = time.perf_counter() - start
    out[name] = first - second
print(json.dumps(out))
"""


def section_compile():
    """Compile time of the forward solve and of its gradient: cold, then warm cache."""
    import subprocess
    import tempfile

    rows = []
    with tempfile.TemporaryDirectory() as cache:
        for label in ("cold (empty cache)", "warm (persistent cache)"):
            completed = subprocess.run(
                [sys.executable, "-c", _COMPILE_PROBE, cache], capture_output=True, text=True
            )
            if completed.returncode != 0:
                raise RuntimeError(f"compile probe failed:\n{completed.stderr[-4000:]}")
            times = json.loads(completed.stdout.strip().splitlines()[-1])
            rows.append(dict(cache=label, forward_s=times["forward"], gradient_s=times["gradient"]))
            print(rows[-1], flush=True)
    return dict(rows=rows)


def _script_section(script, *options):
    """Run another benchmark script in a fresh process; return the JSON it writes."""
    import subprocess
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        path = pathlib.Path(folder) / "out.json"
        subprocess.run(
            [sys.executable, str(ROOT / "benchmarks" / script), *options, "--json", str(path)],
            check=True,
        )
        return json.loads(path.read_text())


def section_gradient():
    """Value-and-gradient for (c, L1, L2) by each route, as a multiple of a forward run."""
    return _script_section("gradient_modes.py")


def section_montecarlo():
    """Monte Carlo throughput: vmapped batch vs jit loop vs SciPy loop (N = 2, 4)."""
    return _script_section("montecarlo_throughput.py")


SECTIONS = {
    "solvers": section_solvers,
    "scipy": section_scipy,
    "rhs": section_rhs,
    "compile": section_compile,
    "batch": section_batch,
    "gradient": section_gradient,
    "montecarlo": section_montecarlo,
}


# -- the page -----------------------------------------------------------------------------


def _fastest_below(rows, threshold=1e-3):
    accurate = [row for row in rows if row["pitch_error_deg"] < threshold]
    return min(accurate, key=lambda row: row["wall_s"]) if accurate else None


def _targets(stored) -> list[str]:
    """The issue's targets against what the stored sections measured."""
    rows = []
    scipy = stored.get("scipy", {}).get("cases", {}).get("Fig. 2(a), no drag")
    if scipy:
        ours = _fastest_below([r for r in scipy if r["library"] == "diffrax"])
        theirs = _fastest_below([r for r in scipy if r["method"] == "DOP853"])
        if ours and theirs:
            rows.append(
                (
                    "Fig. 2(a) forward, N = 4, pitch error < 1e-3 deg: wall after compile",
                    "< 0.1 s",
                    f"{ours['wall_s']:.3f} s (Dopri8, rtol {ours['rtol']:.0e})",
                )
            )
            rows.append(
                (
                    "same, against SciPy DOP853 at equal accuracy (each at its fastest "
                    "setting below 1e-3 deg)",
                    ">= 30x",
                    f"{theirs['wall_s'] / ours['wall_s']:.0f}x ({theirs['wall_s']:.2f} s at "
                    f"rtol {theirs['rtol']:.0e})",
                )
            )
    if "rhs" in stored:
        by_modes = {row["num_modes"]: row for row in stored["rhs"]["rows"]}
        if 4 in by_modes:
            floor = stored["rhs"].get("floor")
            floor_text = (
                f"; {by_modes[4]['kernels']} kernels x {floor['us_per_kernel']:.2f} us floor"
                if floor and "kernels" in by_modes[4]
                else ""
            )
            rows.append(
                (
                    "one RHS evaluation in XLA, N = 4",
                    "<= 3 us",
                    f"{by_modes[4]['rhs_us']:.1f} us" + floor_text,
                )
            )
        if 1 in by_modes and 16 in by_modes:
            growth = by_modes[16]["step_us"] / by_modes[1]["step_us"]
            rows.append(
                (
                    "time per step, N = 1 to 16",
                    "no faster than N^2 (256x)",
                    f"{growth:.1f}x",
                )
            )
    if "gradient" in stored:
        forward = [
            row
            for name, row in stored["gradient"]["rows"].items()
            if name.startswith("forward mode")
        ]
        if forward:
            rows.append(
                (
                    "value-and-gradient for (c, L1, L2)",
                    "<= 5x a forward run",
                    f"{forward[0]['ratio']:.2f}x (forward mode)",
                )
            )
    if "compile" in stored:
        cold, warm = stored["compile"]["rows"][0], stored["compile"]["rows"][1]
        rows.append(
            (
                "cold compile, forward / gradient",
                "< 5 s / < 15 s",
                f"{cold['forward_s']:.1f} s / {cold['gradient_s']:.1f} s",
            )
        )
        rows.append(
            (
                "warm cache, forward / gradient",
                "< 1 s each",
                f"{warm['forward_s']:.1f} s / {warm['gradient_s']:.1f} s",
            )
        )
    if "montecarlo" in stored:
        for row in stored["montecarlo"]["rows"]:
            scipy = row["scipy_loop"]["runs_per_s"]
            measured = f"{row['vmap']['runs_per_s'] / scipy:.0f}x (one process)"
            if row.get("dask"):
                measured += f", {row['dask']['runs_per_s'] / scipy:.0f}x (Dask, 2 processes)"
            rows.append(
                (
                    f"Monte Carlo throughput, N = {row['num_modes']}, vs a SciPy loop",
                    ">= 50x",
                    measured,
                )
            )
    if not rows:
        return []
    lines = ["## Targets", "", "| target | aim | measured |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    return lines + [""]


def render() -> str:
    stored = {p.stem: json.loads(p.read_text()) for p in sorted(RESULTS.glob("*.json"))}
    lines = [
        "# Benchmarks",
        "",
        "Measured by `python benchmarks/run.py` (see its docstring); every number on this "
        "page comes from `benchmarks/results/*.json`, written by that script. Each section "
        "names the machine and its load average when the section started: the machine is "
        "shared, so compare ratios measured in one section, not absolute times across "
        "sections.",
        "",
    ]
    lines += _targets(stored)
    if "solvers" in stored:
        data = stored["solvers"]
        lines += [
            "## Solver choice: Fig. 2(a), N = 4, 6 orbits",
            "",
            f"Machine: {data['machine']}.",
            "",
            "Error: the largest difference over the 1201 saved points from a Dopri8 "
            "rtol = atol = 1e-12 run (pitch in deg, B1 in m). Wall time: median after "
            "compilation. `rtol = atol` on the scaled state (docs/physics.md, state scaling).",
            "",
            "| solver | rtol | steps | rejected | wall (s) | us / step | pitch error (deg) "
            "| B1 error (m) |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for row in data["rows"]:
            lines.append(
                f"| {row['solver']} | {row['rtol']:.0e} | {row['steps']} | {row['rejected']} | "
                f"{row['wall_s']:.2f} | {row['us_per_step']:.0f} | {row['pitch_error_deg']:.1e} "
                f"| {row['b1_error_m']:.1e} |"
            )
        best = _fastest_below(data["rows"])
        if best:
            lines += [
                "",
                f"Fastest with pitch error below 1e-3 deg: **{best['solver']} at rtol = "
                f"{best['rtol']:.0e}** ({best['wall_s']:.2f} s, {best['steps']} steps). "
                "The step count barely falls as the tolerance loosens: the axial and "
                "transverse modes are fast oscillations that bound an explicit method's "
                "step by stability, and an implicit method, which could step over them, "
                "pays a Jacobian and a linear solve per step that cost more here.",
                "",
            ]
    if "scipy" in stored:
        data = stored["scipy"]
        lines += [
            "## Against SciPy `solve_ivp` on the same equations",
            "",
            f"Machine: {data['machine']}.",
            "",
            "SciPy drives the same jitted vector field (one Python call per evaluation), "
            "restarted at the law's switch times; diffrax runs Dopri8 with the same "
            "tolerances on the same scaled state. Error: largest pitch difference over the "
            f"{NUM_SAVES} saved points from a Dopri8 rtol = 1e-12 run. Evaluations for "
            "diffrax: 12 per step. The ratio compares each row with the diffrax run at the "
            "same rtol.",
            "",
        ]
        for name, rows in data["cases"].items():
            ours = {row["rtol"]: row for row in rows if row["library"] == "diffrax"}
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
            best_ours = _fastest_below([r for r in rows if r["library"] == "diffrax"])
            best_theirs = _fastest_below([r for r in rows if r["method"] == "DOP853"])
            if best_ours and best_theirs:
                lines += [
                    "",
                    f"At equal accuracy (each library at its fastest setting with pitch "
                    f"error below 1e-3 deg): diffrax {best_ours['wall_s']:.3f} s, SciPy "
                    f"DOP853 {best_theirs['wall_s']:.2f} s, a ratio of "
                    f"**{best_theirs['wall_s'] / best_ours['wall_s']:.0f}x**.",
                ]
            lines.append("")
    if "rhs" in stored:
        data = stored["rhs"]
        floor = data.get("floor")
        lines += [
            "## Right-hand side cost against N",
            "",
            f"Machine: {data['machine']}.",
            "",
            "One vector-field evaluation inside XLA (`benchmarks/rhs_speed.py`: a jitted "
            "loop of 2000 dependent evaluations, divided; best of 5, the closed form and "
            "the autodiff reference interleaved), the number of kernels XLA launches per "
            "evaluation, and the wall time per Dopri8 step over half an orbit of Fig. 2(a) "
            "(best of 5).",
            "",
            "| N per plane | coordinates | closed form us | autodiff reference us | "
            "kernels | us / step | step time / N = 1 |",
            "|---|---|---|---|---|---|---|",
        ]
        first = data["rows"][0]["step_us"]
        for row in data["rows"]:
            lines.append(
                f"| {row['num_modes']} | {3 + 2 * row['num_modes']} | {row['rhs_us']:.2f} | "
                f"{row.get('reference_rhs_us', float('nan')):.2f} | {row.get('kernels', '-')} | "
                f"{row['step_us']:.0f} | {row['step_us'] / first:.1f} |"
            )
        if floor:
            lines += [
                "",
                f"The floor: a chain of tiny dependent fused kernels costs "
                f"{floor['us_per_kernel']:.2f} us per kernel on this machine "
                "(`kernel_floor` in `benchmarks/run.py`), whatever the arithmetic inside. "
                "The right-hand side at N = 4 is a few microseconds of kernel launches; a "
                "3 us evaluation would need fewer than about "
                f"{int(3.0 / floor['us_per_kernel'])} kernels in all, where the equations' "
                "chain of sums over the tether (momentum, first moment, gravity, mass matrix, "
                "modal projections, the Schur complement) already orders a few dozen.",
            ]
        lines.append("")
    if "compile" in stored:
        data = stored["compile"]
        lines += [
            "## Compile time",
            "",
            f"Machine: {data['machine']}.",
            "",
            "Fig. 2(a), N = 4, each in a fresh process: time of the first call minus that "
            "of the second (tracing and XLA compilation, plus cache look-up when warm). "
            "Gradient: forward-mode `jax.jacfwd` with respect to (c, L1, L2). The command "
            "line enables the cache (`jaxtether/cli.py`); equinox's runtime checks are host "
            "callbacks, which JAX never caches, so the command line turns them into NaN "
            "results (`EQX_ON_ERROR=nan`) that `simulate` reports as errors. A warm call "
            "still traces the Python program (diffrax, equinox) before it can look the "
            "compilation up; that tracing is what remains.",
            "",
            "| cache | forward (s) | gradient (s) |",
            "|---|---|---|",
        ]
        for row in data["rows"]:
            lines.append(f"| {row['cache']} | {row['forward_s']:.1f} | {row['gradient_s']:.1f} |")
        lines.append("")
    if "batch" in stored:
        data = stored["batch"]
        lines += [
            "## vmapped batch throughput",
            "",
            f"Machine: {data['machine']}.",
            "",
            f"Fig. 2(a), N = 4, {data['orbits']:g} orbit per run, Dopri8 at rtol = "
            f"{data['rtol']:.0e}, initial pitch spread over +-0.02 rad; one jitted `vmap` "
            "of `jaxtether.solve` per batch, after compilation.",
            "",
            "| batch | wall (s) | runs / s | runs / s relative to batch 1 |",
            "|---|---|---|---|",
        ]
        single = data["rows"][0]["runs_per_s"]
        for row in data["rows"]:
            lines.append(
                f"| {row['batch']} | {row['wall_s']:.2f} | {row['runs_per_s']:.2f} | "
                f"{row['runs_per_s'] / single:.1f} |"
            )
        lines.append("")
    if "gradient" in stored:
        data = stored["gradient"]
        arguments = data["arguments"]
        lines += [
            "## Value and gradient",
            "",
            f"Machine: {data['machine']}.",
            "",
            f"`benchmarks/gradient_modes.py`: the optimisation objective for the "
            f"{arguments['law']} law's parameters, N = {arguments['num_modes']}, "
            f"{arguments['orbits']:g} orbit(s), rtol = {arguments['rtol']:g}, Dopri8; "
            f"best of {arguments['repeats']} calls after compilation.",
            "",
            "| evaluation | best (s) | x forward run | compile + first call (s) | "
            "max rel. gradient difference vs forward mode |",
            "|---|---|---|---|---|",
        ]
        for name, row in data["rows"].items():
            lines.append(
                f"| {name} | {row['best_s']:.3f} | {row['ratio']:.2f} | "
                f"{row['compile_and_first_s']:.1f} | {row['gradient_difference']} |"
            )
        lines += ["", "`jaxtether.optimise` uses forward mode (docs/optimisation.md).", ""]
    if "montecarlo" in stored:
        data = stored["montecarlo"]
        arguments = data["arguments"]
        lines += [
            "## Monte Carlo throughput",
            "",
            f"Machine: {data['machine']}.",
            "",
            f"`benchmarks/montecarlo_throughput.py`: Fig. 2(a), {arguments['orbits']:g} "
            f"orbits, Dopri8 at rtol = atol = 1e-8, a batch of {arguments['batch']} runs "
            "with uncertain initial pitch; runs per second (higher is better). The SciPy "
            "loop is `solve_ivp` (DOP853, same tolerances) calling the jitted vector field.",
            "",
            "| N | vmap batch, 1 process | vmap, 2 host devices | Dask, 2 worker processes "
            "| jit loop | SciPy loop | vmap / SciPy | Dask / SciPy | vmap / jit loop |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for row in data["rows"]:
            two, dask = row["two_devices"], row.get("dask")
            scipy = row["scipy_loop"]["runs_per_s"]
            lines.append(
                f"| {row['num_modes']} | {row['vmap']['runs_per_s']:.3f} | "
                f"{'-' if two is None else format(two['runs_per_s'], '.3f')} | "
                f"{'-' if dask is None else format(dask['runs_per_s'], '.3f')} | "
                f"{row['jit_loop']['runs_per_s']:.3f} | {scipy:.4f} | "
                f"{row['vmap']['runs_per_s'] / scipy:.0f}x | "
                f"{'-' if dask is None else format(dask['runs_per_s'] / scipy, '.0f') + 'x'} | "
                f"{row['vmap']['runs_per_s'] / row['jit_loop']['runs_per_s']:.2f}x |"
            )
        lines += [
            "",
            "The Dask figure is a LocalCluster of two single-threaded worker processes on "
            "this 2-core machine, each running whole vmapped chunks (compile excluded: each "
            "worker ran one chunk first). Two host devices in one process are slower; see "
            "docs/montecarlo.md.",
            "",
        ]
    # A hand-measured section (benchmarks/batch_throughput.py), kept as written.
    lines += ["", (ROOT / "benchmarks" / "batched_rhs.md").read_text().rstrip()]
    return "\n".join(lines) + "\n"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sections", nargs="*", choices=[*SECTIONS, []], default=[])
    parser.add_argument("--render-only", action="store_true", help="rebuild the page only")
    arguments = parser.parse_args(argv)
    RESULTS.mkdir(parents=True, exist_ok=True)
    if not arguments.render_only:
        for name in arguments.sections or list(SECTIONS):
            print(f"== {name}", flush=True)
            described = machine()  # at the start: the load average before this section
            data = SECTIONS[name]()
            data["machine"] = data.get("machine", described)
            path = RESULTS / f"{name}.json"
            path.write_text(json.dumps(data, indent=2) + "\n")
    PAGE.write_text(render())
    print(f"wrote {PAGE}")


if __name__ == "__main__":
    sys.exit(main())
