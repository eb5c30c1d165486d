"""Issue 14: jaxtether (diffrax) against SciPy `solve_ivp` with a NumPy and a Numba RHS.

`benchmarks/run.py scipy` gives SciPy the jitted JAX vector field, called from Python at
80-100 us a call; that is not what a capable SciPy user would write. Here SciPy gets the
same equations (eq. P12, closed form) ported to NumPy and to Numba
(`benchmarks/numpy_equations.py`, checked against `ModalModel.vector_field` to < 1e-12
relative), on Fig. 2(a): N = 4, circular 220 km orbit, combination law
(1 km, 5e-4 1/s, 10 km, 90 km), 6 orbits, from the state `jaxtether.simulate` starts
from (pitch 0, quasi-static strain, zero rates). All runs share one process.

- diffrax: the public `jaxtether.simulate(..., rtol=r, atol=r)` (Dopri8, jump_ts at the
  law's switches), median of 3 after a warm-up call (compile excluded). Its wall time
  includes what `simulate` does besides the solve (argument checks, the outputs at the
  saves: tensions, Jacobi integral); the "simulate, fixed cost" line measures that.
- SciPy: `solve_ivp(method="DOP853")`, restarted at the law's switch times (the RHS
  jumps there, L'' is discontinuous), saves by `t_eval` (dense output). Numba RHS with
  its parameters bound as compile-time constants, compiled before timing. Median of 3
  runs, or 1 run where one takes longer than `--single-above` seconds.
- Accuracy: largest pitch difference (deg) over the 1201 saves from a diffrax Dopri8
  reference at rtol = atol = 1e-12.

Run: `python benchmarks/scipy_baselines.py [--json PATH] [--rtols ...] [--numpy-rtols ...]
[--heyoka]` (needs `pip install numba`; `--heyoka` also `pip install heyoka`).
"""

import argparse
import json
import os
import platform
import statistics
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import diffrax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import scipy  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

import jaxtether as jt  # noqa: E402
from jaxtether.solvers import ClassicalRungeKutta  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import numpy_equations  # noqa: E402
from common import EVALUATIONS_PER_STEP  # noqa: E402
from rhs_speed import _looped, _state  # noqa: E402

ORBITS = 6
NUM_SAVES = 1201
RTOLS = (1e-3, 1e-5, 1e-8)
REFERENCE_RTOL = 1e-12
ACCURACY_DEG = 1e-3  # "equal accuracy": pitch error below this (deg)


def load() -> float:
    """One-minute load average (the machine is shared)."""
    return os.getloadavg()[0]


def problem():
    """System, orbit, law, model, duration (s), save times (s) and y(0) of Fig. 2(a)."""
    system = jt.TetherSystem.shuttle_subsatellite(num_modes=4)
    orbit = jt.KeplerOrbit.circular(220e3)
    law = jt.CombinationLaw(1e3, 5e-4, 10e3, 90e3)
    model = jt.ModalModel(system, orbit, law)
    duration = ORBITS * 2.0 * np.pi / float(orbit.mean_motion)
    save_times = np.linspace(0.0, duration, NUM_SAVES)
    # As jaxtether.simulate: TetherState() is pitch = roll = 0, the quasi-static strain
    # of eq. (P15) at t = 0, all modes and rates zero.
    n = system.num_coordinates
    q0 = jnp.zeros(n).at[2].set(model.static_strain(0.0))
    y0 = np.asarray(model.pack(q0, jnp.zeros(n)))
    return system, orbit, law, model, duration, save_times, y0


def simulate(system, orbit, law, rtol, solver=None):
    return jt.simulate(
        system, orbit, law, orbits=ORBITS, num_saves=NUM_SAVES, rtol=rtol, atol=rtol, solver=solver
    )


def median_wall(function, repeats=3, warm_up=True, single_above=np.inf):
    """Median wall time (s) of `function()` and its last value; after a warm-up call if
    `warm_up`; a single timed call if it took more than `single_above` s."""
    if warm_up:
        jax.block_until_ready(function())
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        value = jax.block_until_ready(function())
        times.append(time.perf_counter() - start)
        if times[-1] > single_above:
            break
    return statistics.median(times), value, len(times)


def scipy_solve(field, y0, switch_times, duration, rtol, save_times):
    """DOP853 from `y0` over `duration` (s), restarted at the switches: (saves, nfev).

    Each piece ends on its switch (saved too, to restart from); the saves in [left,
    right) belong to it, the last piece takes the end time as well.
    """
    switches = [0.0, *(t for t in switch_times if 0.0 < t < duration), duration]
    pieces, evaluations, state = [], 0, y0
    for left, right in zip(switches[:-1], switches[1:]):
        last = right >= duration
        inside = save_times[(save_times >= left) & ((save_times < right) | last)]
        evaluate = inside if last else np.append(inside, right)
        solution = solve_ivp(
            field, (left, right), state, method="DOP853", rtol=rtol, atol=rtol, t_eval=evaluate
        )
        if not solution.success:
            raise RuntimeError(f"solve_ivp failed at rtol = {rtol:g}: {solution.message}")
        evaluations += solution.nfev
        state = solution.y[:, -1]
        pieces.append(solution.y[:, : len(inside)])
    return np.concatenate(pieces, axis=1).T, evaluations


def heyoka_solve(integrator, phases, y0, switch_times, duration, save_times):
    """heyoka from `y0` over `duration` (s), one law phase at a time: (saves, steps).

    Each phase sets the law's parameters and integrates to its end with dense output
    (`c_output`), evaluated at the phase's saves.
    """
    import heyoka as hy

    switches = [0.0, *switch_times, duration]
    pieces, steps, state = [], 0, y0
    for phase, (left, right) in enumerate(zip(switches[:-1], switches[1:])):
        last = right >= duration
        inside = save_times[(save_times >= left) & ((save_times < right) | last)]
        integrator.time = left
        integrator.state[:] = state
        integrator.pars[:] = phases[phase]
        outcome, _, _, count, dense, _ = integrator.propagate_until(right, c_output=True)
        if outcome != hy.taylor_outcome.time_limit:  # time_limit: reached `right`
            raise RuntimeError(f"heyoka stopped early: {outcome}")
        steps += count
        pieces.append(np.atleast_2d(dense(inside)))
        state = integrator.state.copy()
    return np.concatenate(pieces), steps


def heyoka_rows(params, y0, switch_times, duration, save_times, reference_deg, rtols, record):
    """heyoka Taylor integrator (compact mode) on the same equations, one tolerance each."""
    import heyoka as hy

    system, phases = numpy_equations.heyoka_system(params)
    # The expressions against the NumPy RHS, once per phase, through a compiled function.
    check = hy.cfunc([rate for _, rate in system], [v for v, _ in system], compact_mode=True)
    times = [0.5 * switch_times[0], 0.5 * sum(switch_times), switch_times[1] + 5000.0]
    gap = max(
        float(
            np.linalg.norm(check(y0, pars=phases[i], time=t) - numpy_equations.rhs(t, y0, params))
            / np.linalg.norm(numpy_equations.rhs(t, y0, params))
        )
        for i, t in enumerate(times)
    )
    print(f"heyoka expressions vs NumPy RHS at y(0), three phases: {gap:.1e} relative")
    for rtol in rtols:
        start = time.perf_counter()
        # Compact mode: the full (unrolled) mode took 51 s to compile at tol 1e-3 and
        # 146 s at 1e-5 here, and ran no faster at 1e-5.
        integrator = hy.taylor_adaptive(system, y0, tol=rtol, compact_mode=True, pars=phases[0])
        compile_s = time.perf_counter() - start
        wall, (ys, steps), runs = median_wall(
            lambda integrator=integrator: heyoka_solve(
                integrator, phases, y0, switch_times, duration, save_times
            )
        )
        record(
            dict(
                library="heyoka (Taylor, compact mode)",
                rhs=f"expressions, order {integrator.order}",
                method="Taylor",
                rtol=rtol,
                evaluations=None,
                steps=int(steps),
                wall_s=wall,
                runs=runs,
                pitch_error_deg=pitch_error(ys[:, 0], reference_deg),
                compile_s=compile_s,
            )
        )


def pitch_error(pitch_rad, reference_deg) -> float:
    return float(np.max(np.abs(np.rad2deg(pitch_rad) - reference_deg)))


def microbenchmarks(model, params, bound, evaluations=2000, repeats=5):
    """Microseconds per RHS evaluation: from Python (Numba, NumPy) and inside a compiled
    loop of dependent evaluations (Numba, XLA), best of `repeats`."""
    import numba

    t = 3000.0  # the uniform phase
    y = np.asarray(_state(model))
    kernel = numpy_equations.numba_rhs()

    @numba.njit
    def numba_loop(t0, y0, p, count):
        # The same dependent chain as rhs_speed.py's fori_loop.
        y_ = y0
        for i in range(count):
            y_ = y_ + 1e-9 * kernel(t0 + 1e-3 * i, y_, p)
        return y_

    def per_call(function, count):
        best = np.inf
        for _ in range(repeats):
            start = time.perf_counter()
            function(count)
            best = min(best, (time.perf_counter() - start) / count)
        return 1e6 * best

    def python_loop(field):
        def run(count):
            for _ in range(count):
                field(t, y)

        return run

    numba_loop(t, y, params, 2)  # compile
    xla = _looped(lambda model_, t_, y_: model_.vector_field(t_, y_), evaluations)
    jax.block_until_ready(xla(model, jnp.asarray(t), jnp.asarray(y)))  # compile
    xla_best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(xla(model, jnp.asarray(t), jnp.asarray(y)))
        xla_best = min(xla_best, time.perf_counter() - start)
    return {
        "numba_from_python_bound_us": per_call(python_loop(bound), 10000),
        "numba_from_python_params_us": per_call(
            python_loop(lambda t_, y_: kernel(t_, y_, params)), 10000
        ),
        "numpy_from_python_us": per_call(
            python_loop(lambda t_, y_: numpy_equations.rhs(t_, y_, params)), evaluations
        ),
        "numba_in_numba_loop_us": per_call(lambda n: numba_loop(t, y, params, n), evaluations),
        "jax_in_xla_loop_us": 1e6 * xla_best / evaluations,
    }


def fastest_below(rows, threshold=ACCURACY_DEG):
    good = [row for row in rows if row["pitch_error_deg"] < threshold]
    return min(good, key=lambda row: row["wall_s"]) if good else None


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", metavar="PATH", help="also write the results as JSON here")
    parser.add_argument(
        "--rtols",
        type=float,
        nargs="+",
        default=list(RTOLS),
        help="tolerances (rtol = atol) for diffrax and SciPy + Numba (default: %(default)s)",
    )
    parser.add_argument(
        "--rk4-rtols",
        type=float,
        nargs="*",
        default=[1e-2, 1e-3],
        help="tolerances for jaxtether with solver rk4 (default: %(default)s)",
    )
    parser.add_argument(
        "--numpy-rtols",
        type=float,
        nargs="+",
        default=list(RTOLS),
        help="tolerances for SciPy with the NumPy RHS (default: %(default)s)",
    )
    parser.add_argument(
        "--single-above",
        type=float,
        default=20.0,
        help="time a SciPy run once if one run takes longer than this (s)",
    )
    parser.add_argument(
        "--heyoka",
        action="store_true",
        help="also run heyoka's Taylor integrator (pip install heyoka)",
    )
    arguments = parser.parse_args(argv)
    if numpy_equations.numba is None:
        raise SystemExit("scipy_baselines.py needs numba (a benchmark extra): pip install numba")
    import numba

    started = load()
    system, orbit, law, model, duration, save_times, y0 = problem()
    params = numpy_equations.parameters(model)
    bound = numpy_equations.bound_numba_rhs(params)
    bound(0.0, y0)  # compile outside the timings
    switch_times = [float(t) for t in np.asarray(law.switch_times)]

    start = time.perf_counter()
    reference = simulate(system, orbit, law, REFERENCE_RTOL, solver=diffrax.Dopri8())
    reference_wall = time.perf_counter() - start
    reference_deg = np.asarray(reference.pitch_deg)
    strain_gap = abs(float(reference.coordinates[0, 2]) - y0[2] * 1e-3)

    rows = []

    def record(row):
        row["load"] = load()
        rows.append(row)
        print(row, flush=True)

    rtols = sorted(arguments.rtols, reverse=True)
    # Dopri8 (the default), then the classical pair (`simulation.solver = "rk4"`).
    runs_of_ours = [("Dopri8", None, rtol) for rtol in rtols] + [
        ("rk4", ClassicalRungeKutta(), rtol) for rtol in sorted(arguments.rk4_rtols)[::-1]
    ]
    for method, solver, rtol in runs_of_ours:
        wall, result, runs = median_wall(
            lambda rtol=rtol, solver=solver: simulate(system, orbit, law, rtol, solver=solver)
        )
        record(
            dict(
                library=f"diffrax (jaxtether.simulate, {method})",
                rhs="JAX (XLA)",
                method=method,
                rtol=rtol,
                evaluations=EVALUATIONS_PER_STEP[method.lower()] * int(result.num_steps),
                steps=int(result.num_steps),
                wall_s=wall,
                runs=runs,
                pitch_error_deg=pitch_error(np.asarray(result.pitch), reference_deg),
            )
        )
    # What one simulate call costs besides the integration: a run of 1e-3 orbit.
    fixed, _, _ = median_wall(
        lambda: jt.simulate(system, orbit, law, orbits=1e-3, num_saves=NUM_SAVES, rtol=1e-3)
    )

    fields = {
        "NumPy": (
            lambda t, y: numpy_equations.rhs(t, y, params),
            sorted(arguments.numpy_rtols, reverse=True),
        ),
        "Numba": (bound, rtols),
    }
    for name, (field, rtols) in fields.items():
        for rtol in rtols:
            wall, (ys, evaluations), runs = median_wall(
                lambda field=field, rtol=rtol: scipy_solve(
                    field, y0, switch_times, duration, rtol, save_times
                ),
                warm_up=False,
                single_above=arguments.single_above,
            )
            record(
                dict(
                    library="SciPy solve_ivp",
                    rhs=name,
                    method="DOP853",
                    rtol=rtol,
                    evaluations=int(evaluations),
                    steps=None,
                    wall_s=wall,
                    runs=runs,
                    pitch_error_deg=pitch_error(ys[:, 0], reference_deg),
                )
            )

    if arguments.heyoka:
        heyoka_rows(params, y0, switch_times, duration, save_times, reference_deg, rtols, record)

    micro = microbenchmarks(model, params, bound)
    finished = load()

    print()
    print(
        f"Machine: {platform.machine()}, {os.cpu_count()} CPUs; Python "
        f"{platform.python_version()}, jax {jax.__version__}, diffrax {diffrax.__version__}, "
        f"SciPy {scipy.__version__}, NumPy {np.__version__}, Numba {numba.__version__}; "
        f"load average {started:.2f} at start, {finished:.2f} at end."
    )
    print(
        f"Fig. 2(a), N = 4, {ORBITS} orbits ({duration:.1f} s), {NUM_SAVES} saves; law switches "
        f"at {switch_times[0]:.1f} s and {switch_times[1]:.1f} s. Reference: diffrax Dopri8, "
        f"rtol = atol = {REFERENCE_RTOL:g} via jaxtether.simulate ({int(reference.num_steps)} "
        f"steps, {reference_wall:.1f} s with compile). Initial strain: ours and simulate's "
        f"differ by {strain_gap:.1e}."
    )
    print()
    print(
        "| library | RHS | rtol = atol | RHS evaluations | steps | wall (s) | runs "
        "| pitch error (deg) | load |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for row in rows:
        print(
            f"| {row['library']} | {row['rhs']} | {row['rtol']:.0e} | "
            f"{'-' if row['evaluations'] is None else row['evaluations']} | "
            f"{'-' if row['steps'] is None else row['steps']} | "
            f"{row['wall_s']:.3f} | {row['runs']} | {row['pitch_error_deg']:.2e} | "
            f"{row['load']:.2f} |"
        )
    print()
    for row in rows:
        if "compile_s" in row:
            print(f"heyoka compile at tol {row['rtol']:.0e}: {row['compile_s']:.1f} s (not timed)")
    print(f"jaxtether.simulate fixed cost (1e-3 orbit, rtol 1e-3, median of 3): {fixed:.3f} s")
    print()
    ours = fastest_below([row for row in rows if row["library"].startswith("diffrax")])
    comparisons = []
    for name in fields:
        theirs = fastest_below([row for row in rows if row["rhs"] == name])
        if ours is None or theirs is None:
            print(
                f"At equal accuracy (< {ACCURACY_DEG:g} deg): SciPy + {name}: no setting qualifies"
            )
            continue
        ratio = theirs["wall_s"] / ours["wall_s"]
        comparisons.append(
            dict(rhs=name, scipy=theirs, diffrax=ours, ratio_scipy_over_diffrax=ratio)
        )
        print(
            f"At equal accuracy (pitch error < {ACCURACY_DEG:g} deg): SciPy + {name} at rtol "
            f"{theirs['rtol']:.0e} ({theirs['wall_s']:.3f} s, {theirs['pitch_error_deg']:.1e} deg)"
            f" vs diffrax {ours['method']} at rtol {ours['rtol']:.0e} ({ours['wall_s']:.3f} s, "
            f"{ours['pitch_error_deg']:.1e} deg): ratio SciPy / diffrax = {ratio:.2f}"
        )
    print()
    print("One RHS evaluation (us), best of 5:")
    bound_us, params_us = micro["numba_from_python_bound_us"], micro["numba_from_python_params_us"]
    print(f"- Numba, called from Python, parameters bound: {bound_us:.2f}")
    print(f"- Numba, called from Python, parameters passed: {params_us:.2f}")
    print(f"- NumPy, called from Python: {micro['numpy_from_python_us']:.1f}")
    print(
        "- Numba, inside a Numba loop of 2000 dependent calls: "
        f"{micro['numba_in_numba_loop_us']:.2f}"
    )
    print(
        f"- JAX, inside an XLA fori_loop of 2000 dependent calls: {micro['jax_in_xla_loop_us']:.2f}"
    )

    if arguments.json:
        with open(arguments.json, "w") as file:
            json.dump(
                dict(
                    problem=dict(
                        case="Fig. 2(a)",
                        num_modes=4,
                        orbits=ORBITS,
                        duration_s=duration,
                        num_saves=NUM_SAVES,
                        switch_times_s=switch_times,
                        reference=f"diffrax Dopri8 rtol = atol = {REFERENCE_RTOL:g}",
                    ),
                    machine=dict(
                        machine=platform.machine(),
                        cpus=os.cpu_count(),
                        load_start=started,
                        load_end=finished,
                        versions=dict(
                            jax=jax.__version__,
                            diffrax=diffrax.__version__,
                            scipy=scipy.__version__,
                            numpy=np.__version__,
                            numba=numba.__version__,
                        ),
                    ),
                    rows=rows,
                    simulate_fixed_cost_s=fixed,
                    equal_accuracy=comparisons,
                    microbenchmarks_us=micro,
                ),
                file,
                indent=2,
            )


if __name__ == "__main__":
    main()
