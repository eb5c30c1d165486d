"""Batched throughput (issue 14): the right-hand side under `jax.vmap`, and batch-64 runs.

Measured, each the best of `--repeats` after compilation:

- `rhs`: one evaluation of `ModalModel.vector_field` at N = 4 (Fig. 2(a)'s system and
  law, state of `rhs_speed._state`), without and with `AerodynamicDrag` (standard
  piecewise-exponential atmosphere): unbatched (`rhs_speed`'s dependent loop of 2000
  evaluations) and under `jax.vmap` at B = 64 (a dependent loop of 100 batched
  evaluations), in us per evaluation and us per batch element.
- `solve`: Fig. 2(a), N = 4, one orbit, default solver and tolerances, 201 saves,
  `jax.jit(jax.vmap(one_run))` over initial pitches with `jaxtether.solve` inside, at
  batch 1 and batch 64 (runs per second).
- `montecarlo`: the same case through `jaxtether.montecarlo`'s runner
  (`simulate_runs`, pitch ~ N(0, 0.01 rad)), one chunk of 64 against 4 chunks of 1.

`--compare DIR` runs this script alternately on another source tree (e.g. `git archive
main | tar -x -C /tmp/main`) and on this one, `--rounds` times each, in fresh
processes, and prints the best of each with the ratios; the machine's load average is
printed with each round. Numbers and their reading: docs/benchmarks.md, section
"Batched right-hand side".

Run: `python benchmarks/batch_throughput.py [--compare DIR] [--rounds 2] [--repeats 3]
[--sections rhs solve montecarlo]`.
"""

import argparse
import json
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def _use_source(directory):
    """Import jaxtether from `directory` instead of the installed (editable) copy."""
    sys.meta_path[:] = [
        finder for finder in sys.meta_path if "editable" not in repr(finder).lower()
    ]
    sys.path.insert(0, os.path.abspath(directory))


def measure(repeats, sections=("rhs", "solve", "montecarlo")):
    import jax

    jax.config.update("jax_enable_x64", True)
    import equinox as eqx
    import jax.numpy as jnp
    import numpy as np

    import jaxtether as jt
    from jaxtether import cases

    sys.path.insert(0, HERE)
    import rhs_speed

    cpu = {}

    def best(function, key=None):
        """Shortest wall time (s); the shortest CPU time of this process goes to `cpu`."""
        jax.block_until_ready(function())
        times, cpu_times = [], []
        for _ in range(repeats):
            start, start_cpu = time.perf_counter(), time.process_time()
            jax.block_until_ready(function())
            times.append(time.perf_counter() - start)
            cpu_times.append(time.process_time() - start_cpu)
        if key:
            cpu[key] = min(cpu_times)
        return min(times)

    out = {"load_average": os.getloadavg()[0], "jaxtether": jt.__file__}
    case = cases.fig2a(num_modes=4)
    plain = jt.ModalModel(case.system, case.orbit, case.law)
    drag = jt.AerodynamicDrag(jt.PiecewiseExponentialAtmosphere.standard())
    dragged = jt.ModalModel(case.system, case.orbit, case.law, (drag,))
    batch = 64
    for name, model in (("plain", plain), ("drag", dragged)) if "rhs" in sections else ():
        y = rhs_speed._state(model)
        t = jnp.asarray(3000.0)
        ys = jnp.tile(y, (batch, 1)) * (1.0 + 1e-3 * jnp.arange(batch))[:, None]
        single = rhs_speed._looped(lambda m, t_, y_: m.vector_field(t_, y_), 2000)

        @eqx.filter_jit
        def batched(model, t, y):
            def body(i, y_):
                field = jax.vmap(lambda row: model.vector_field(t + 1e-3 * i, row))
                return y_ + 1e-9 * field(y_)

            return jax.lax.fori_loop(0, 100, body, y)

        out[f"rhs_{name}_us"] = 1e6 * best(lambda: single(model, t, y), "single") / 2000
        out[f"rhs_{name}_vmap_us_per_element"] = (
            1e6 * best(lambda: batched(model, t, ys), "batched") / (100 * batch)
        )
        out[f"rhs_{name}_cpu_us"] = 1e6 * cpu["single"] / 2000
        out[f"rhs_{name}_vmap_cpu_us_per_element"] = 1e6 * cpu["batched"] / (100 * batch)

    duration = float(case.orbit.period)

    @eqx.filter_jit
    def runs(model, pitches):
        def one(pitch):
            state = jt.TetherState(model.system.num_modes, pitch=pitch)
            return jt.solve(model, state, duration, num_saves=201).pitch

        return jax.vmap(one)(pitches)

    for size in (1, batch) if "solve" in sections else ():
        pitches = jnp.linspace(-0.02, 0.02, size)
        out[f"solve_batch{size}_runs_per_s"] = size / best(lambda: runs(plain, pitches))

    from jaxtether.io import with_overrides
    from jaxtether.montecarlo import MonteCarloConfig, Normal
    from jaxtether.montecarlo.runner import simulate_runs

    for size, count in ((1, 4), (batch, batch)) if "montecarlo" in sections else ():
        config = MonteCarloConfig(
            mission=with_overrides(cases.mission("fig2a"), {"simulation.orbits": 1.0}),
            num_modes=4,
            num_runs=count,
            batch_size=size,
            chunk_size=size,
            num_saves=201,
            trace_points=101,
            seed=0,
            uncertainties={"pitch_deg": Normal(0.0, float(np.degrees(0.01)))},
        )
        indices = np.arange(count)
        wall = best(lambda: simulate_runs(config, indices)[0]["succeeded"].to_numpy())
        out[f"montecarlo_batch{size}_runs_per_s"] = count / wall
    return out


def compare(directory, rounds, repeats, sections):
    rows = {"before": [], "after": []}
    for round_ in range(rounds):
        for label, source in (("before", directory), ("after", None)):
            command = [sys.executable, __file__, "--json-stdout", "--repeats", str(repeats)]
            command += ["--sections", *sections]
            if source:
                command += ["--source", source]
            text = subprocess.run(command, check=True, capture_output=True, text=True).stdout
            rows[label].append(json.loads(text.strip().splitlines()[-1]))
            print(f"round {round_ + 1} {label}: {rows[label][-1]}", flush=True)
    keys = [key for key in rows["after"][0] if key not in ("load_average", "jaxtether")]
    best = {}
    for label, values in rows.items():
        best[label] = {
            key: (max if "runs_per_s" in key else min)(row[key] for row in values) for key in keys
        }
    loads = [row["load_average"] for values in rows.values() for row in values]
    print(f"\nload average (1 min) during the rounds: {min(loads):.1f}-{max(loads):.1f}")
    print("\n| quantity | before | after | after / before |")
    print("|---|---:|---:|---:|")
    for key in keys:
        before, after = best["before"][key], best["after"][key]
        print(f"| {key} | {before:.3g} | {after:.3g} | {after / before:.2f} |")
    for label in rows if "solve" in sections else ():
        ratio = best[label]["solve_batch64_runs_per_s"] / best[label]["solve_batch1_runs_per_s"]
        print(f"{label}: batch 64 / batch 1 runs/s, jaxtether.solve under vmap: {ratio:.1f}x")
    for label in rows if "montecarlo" in sections else ():
        mc = best[label]["montecarlo_batch64_runs_per_s"]
        mc = mc / best[label]["montecarlo_batch1_runs_per_s"]
        print(f"{label}: batch 64 / batch 1 runs/s, Monte Carlo runner: {mc:.1f}x")
    return best


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--compare", metavar="DIR", help="another source tree, timed before")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--sections", nargs="+", default=["rhs", "solve", "montecarlo"], help="rhs solve montecarlo"
    )
    parser.add_argument("--source", help=argparse.SUPPRESS)
    parser.add_argument("--json-stdout", action="store_true", help=argparse.SUPPRESS)
    arguments = parser.parse_args()
    if arguments.compare:
        compare(arguments.compare, arguments.rounds, arguments.repeats, arguments.sections)
        return
    if arguments.source:
        _use_source(arguments.source)
    result = measure(arguments.repeats, arguments.sections)
    print(json.dumps(result) if arguments.json_stdout else json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
