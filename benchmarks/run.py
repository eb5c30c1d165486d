"""Side-by-side measurements; writes docs/benchmarks.md.

Usage (from the repository root, after `python -m pip install ".[test]"`):

    python benchmarks/run.py                 # every section
    python benchmarks/run.py solvers scipy   # some sections

Each section stores its numbers in `benchmarks/results/SECTION.json`; the page
`docs/benchmarks.md` is rebuilt from all stored sections, so one section can be re-run
alone. Wall times are medians of repeated runs after compilation, in one process on one
machine (named on the page); compare ratios, not absolute times, across machines.
"""

import argparse
import json
import os
import pathlib
import platform
import statistics
import sys
import time

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

import jaxtether as jt
from jaxtether import cases
from jaxtether.simulate import DEFAULT_RTOL, default_solver

ROOT = pathlib.Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
PAGE = ROOT / "docs" / "benchmarks.md"
NUM_SAVES = 1201


def machine() -> str:
    return (
        f"{platform.machine()} {platform.processor() or ''} {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, jax {jax.__version__}, diffrax {diffrax.__version__}"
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


def section_scipy():
    """SciPy solve_ivp on the same equations (the jitted vector field called from SciPy)."""
    from scipy.integrate import solve_ivp

    case, model, duration = fig2a_setup()
    reference = reference_fig2a()
    field = jax.jit(lambda t, y: model.vector_field(t, y))
    strain = model.static_strain(0.0)
    y0 = np.asarray(
        model.pack(case.initial_state.coordinates(strain), case.initial_state.velocities())
    )
    save_times = np.linspace(0.0, duration, NUM_SAVES)
    field(0.0, y0).block_until_ready()

    def numpy_field(t, y):
        return np.asarray(field(t, y))

    switches = [0.0, *np.asarray(case.law.switch_times), duration]
    rows = []
    for method, rtol in (("DOP853", 1e-6), ("DOP853", 1e-8), ("LSODA", 1e-8)):
        start = time.perf_counter()
        pieces, evaluations = [], 0
        state = y0
        # Restart at the law's switches, as diffrax steps onto them (jump_ts).
        for left, right in zip(switches[:-1], switches[1:]):
            last = right >= duration
            inside = save_times[(save_times >= left) & ((save_times < right) | last)]
            # Also evaluate at the switch itself, to restart from the state there.
            evaluate = inside if last else np.append(inside, right)
            solution = solve_ivp(
                numpy_field,
                (left, right),
                state,
                method=method,
                rtol=rtol,
                atol=rtol,
                t_eval=evaluate,
            )
            evaluations += solution.nfev
            state = solution.y[:, -1]
            pieces.append(solution.y[:, : len(inside)])
        wall = time.perf_counter() - start
        ys = np.concatenate(pieces, axis=1).T
        pitch = np.rad2deg(ys[:, 0])
        pitch_error = float(np.max(np.abs(pitch - np.asarray(reference.pitch_deg))))
        rows.append(
            dict(
                method=method,
                rtol=rtol,
                evaluations=int(evaluations),
                wall_s=wall,
                pitch_error_deg=pitch_error,
            )
        )
        print(rows[-1], flush=True)
    diffrax_wall, result = timed(
        lambda: run_solve(model, case.initial_state, duration, default_solver(), DEFAULT_RTOL)
    )
    pitch_error, _ = errors(result, reference)
    return dict(
        rows=rows,
        diffrax=dict(wall_s=diffrax_wall, pitch_error_deg=pitch_error, steps=int(result.num_steps)),
    )


def section_rhs():
    """One vector-field evaluation inside XLA, and the time per step, against N."""
    case = cases.fig2a()
    rows = []
    for num_modes in (1, 2, 4, 8, 16):
        system = jt.TetherSystem.shuttle_subsatellite(num_modes=num_modes)
        model = jt.ModalModel(system, case.orbit, case.law)
        n = system.num_coordinates
        count = 2000

        @eqx.filter_jit
        def repeated(model, y):
            # A data dependence between iterations keeps XLA from hoisting the call.
            def body(i, total):
                return total + 1e-9 * model.vector_field(1000.0 + i, y + 1e-12 * total)

            return jax.lax.fori_loop(0, count, body, jnp.zeros_like(y))

        y = jnp.full(2 * n, 1e-3)
        wall, _ = timed(lambda: repeated(model, y))
        duration = 0.5 * float(case.orbit.period)
        step_wall, result = timed(
            lambda: run_solve(
                model, jt.TetherState(num_modes), duration, diffrax.Dopri8(), 1e-8, num_saves=11
            ),
            repeats=2,
        )
        rows.append(
            dict(
                num_modes=num_modes,
                rhs_us=wall / count * 1e6,
                step_us=step_wall / int(result.num_steps) * 1e6,
                steps=int(result.num_steps),
            )
        )
        print(rows[-1], flush=True)
    return dict(rows=rows)


_COMPILE_PROBE = """
import json, sys, time
import diffrax, jax, jax.numpy as jnp
from jaxtether.cli import enable_compilation_cache, errors_as_nan
errors_as_nan()
enable_compilation_cache(sys.argv[1])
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
                [sys.executable, "-c", _COMPILE_PROBE, cache],
                capture_output=True,
                text=True,
                check=True,
            )
            times = json.loads(completed.stdout.strip().splitlines()[-1])
            rows.append(dict(cache=label, forward_s=times["forward"], gradient_s=times["gradient"]))
            print(rows[-1], flush=True)
    return dict(rows=rows)


SECTIONS = {
    "solvers": section_solvers,
    "scipy": section_scipy,
    "rhs": section_rhs,
    "compile": section_compile,
}


# -- the page -----------------------------------------------------------------------------


def render() -> str:
    stored = {p.stem: json.loads(p.read_text()) for p in sorted(RESULTS.glob("*.json"))}
    lines = [
        "# Benchmarks",
        "",
        "Measured by `python benchmarks/run.py` (see its docstring); every number on this "
        "page comes from `benchmarks/results/*.json`, written by that script.",
        "",
    ]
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
        accurate = [row for row in data["rows"] if row["pitch_error_deg"] < 1e-3]
        if accurate:
            best = min(accurate, key=lambda row: row["wall_s"])
            lines += [
                "",
                f"Fastest with pitch error below 1e-3 deg: **{best['solver']} at rtol = "
                f"{best['rtol']:.0e}** ({best['wall_s']:.2f} s, {best['steps']} steps). "
                "The transverse and axial modes are oscillatory, not stiff in the "
                "dissipative sense, so an implicit method buys no larger steps here.",
                "",
            ]
    if "scipy" in stored:
        data = stored["scipy"]
        base = data["diffrax"]
        lines += [
            "## Against SciPy `solve_ivp` on the same equations",
            "",
            f"Machine: {data['machine']}.",
            "",
            "SciPy drives the same jitted vector field (one Python call per evaluation), "
            "restarted at the law's switch times. The default diffrax solve "
            f"(Dopri8, rtol = atol = 1e-8) took {base['wall_s']:.2f} s with pitch error "
            f"{base['pitch_error_deg']:.1e} deg.",
            "",
            "| SciPy method | rtol | evaluations | wall (s) | pitch error (deg) | "
            "wall / diffrax default |",
            "|---|---|---|---|---|---|",
        ]
        for row in data["rows"]:
            lines.append(
                f"| {row['method']} | {row['rtol']:.0e} | {row['evaluations']} | "
                f"{row['wall_s']:.2f} | {row['pitch_error_deg']:.1e} | "
                f"{row['wall_s'] / base['wall_s']:.1f} |"
            )
        lines.append("")
    if "rhs" in stored:
        data = stored["rhs"]
        lines += [
            "## Right-hand side cost against N",
            "",
            f"Machine: {data['machine']}.",
            "",
            "One vector-field evaluation inside XLA (a jitted loop of 2000 dependent "
            "evaluations, divided), and the wall time per Dopri8 step over half an orbit of "
            "Fig. 2(a).",
            "",
            "| N per plane | coordinates | us / evaluation | us / step | ratio to N = 1 |",
            "|---|---|---|---|---|",
        ]
        first = data["rows"][0]["rhs_us"]
        for row in data["rows"]:
            lines.append(
                f"| {row['num_modes']} | {3 + 2 * row['num_modes']} | {row['rhs_us']:.1f} | "
                f"{row['step_us']:.0f} | {row['rhs_us'] / first:.1f} |"
            )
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
            "results (`EQX_ON_ERROR=nan`) that `simulate` reports as errors.",
            "",
            "| cache | forward (s) | gradient (s) |",
            "|---|---|---|",
        ]
        for row in data["rows"]:
            lines.append(f"| {row['cache']} | {row['forward_s']:.1f} | {row['gradient_s']:.1f} |")
        lines.append("")
    lines += OTHER_SCRIPTS
    return "\n".join(lines) + "\n"


OTHER_SCRIPTS = """## Other benchmark scripts

These print their own Markdown tables; the figures below are from their last runs on
this 2-core x86_64 machine while other jobs shared it (load average 3-10), so only the
ratios within a row are meaningful.

`python benchmarks/rhs_speed.py`: the closed-form right-hand side that the model uses
(`jaxtether/models/modal/fast.py`) against the autodiff reference, interleaved in one
process, best of 7:

| N | reference us | closed form us | ratio |
|---|---|---|---|
| 1 | 19.9 | 6.17 | 3.2 |
| 2 | 25.4 | 8.18 | 3.1 |
| 4 | 28.4 | 8.27 | 3.4 |
| 8 | 60.0 | 10.14 | 5.9 |
| 16 | 122.2 | 15.22 | 8.0 |

From N = 1 to 16 the closed form's cost grows 2.5x, well below N^2; at N = 4 it is about
78 small XLA kernels whose launch cost dominates.

`python benchmarks/gradient_modes.py`: one value-and-gradient with respect to the law
parameters as a multiple of one forward run (1 orbit, Chebyshev law with K = 3):
forward mode (`jax.jacfwd`, diffrax `ForwardMode`) 2.90x; reverse mode with recursive
checkpointing 3.14x; vmapped central differences (7 runs) 2.34x but accurate only to
~5e-7. `jaxtether.optimise` uses forward mode (docs/optimisation.md).

`python benchmarks/montecarlo_throughput.py`: Fig. 2(a), 6 orbits, runs per second
(batch of 16; measured before the closed-form right-hand side was switched on):

| N | vmap | 2 host devices | jit loop | SciPy loop | vmap / SciPy |
|---|---|---|---|---|---|
| 2 | 0.589 | 0.227 | 0.317 | 0.0225 | 26x |
| 4 | 0.367 | 0.212 | 0.266 | 0.0169 | 22x |

Splitting the batch over two host devices is slower on 2 cores (docs/montecarlo.md).
"""
OTHER_SCRIPTS = OTHER_SCRIPTS.splitlines()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sections", nargs="*", choices=[*SECTIONS, []], default=[])
    parser.add_argument("--render-only", action="store_true", help="rebuild the page only")
    arguments = parser.parse_args(argv)
    RESULTS.mkdir(parents=True, exist_ok=True)
    if not arguments.render_only:
        for name in arguments.sections or list(SECTIONS):
            print(f"== {name}", flush=True)
            data = SECTIONS[name]()
            data["machine"] = machine()
            path = RESULTS / f"{name}.json"
            path.write_text(json.dumps(data, indent=2) + "\n")
    PAGE.write_text(render())
    print(f"wrote {PAGE}")


if __name__ == "__main__":
    sys.exit(main())
