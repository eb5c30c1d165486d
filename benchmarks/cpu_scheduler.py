"""What XLA's `--xla_cpu_enable_concurrency_optimized_scheduler=false` does to a run.

XLA's CPU backend schedules a program's independent operations for concurrency and runs
them on a pool of threads. A solve is a long chain of small dependent kernels, and some
programs (the closed-loop vector field among them) then keep a second core busy and
run slower in wall time. This script measures the commands' setting (the fusion-emitter
flag of `jaxtether.runtime`) with and without the scheduler flag, each in a fresh
Python process (no compilation cache), the settings alternating over `--rounds` rounds.
Each process runs, through the public `jaxtether.simulate` (the path of `jaxtether run`),
the shipped open-loop optimum of Fig. 2(a) (`experiments/deploy_fig2a_optimised.toml`),
its closed-loop tracking (`experiments/deploy_fig2a_closed_loop.toml`) and Fig. 2(c)
with drag, all at N = 4 over their 6 orbits; and a `jax.vmap` of `jaxtether.solve` over
16 initial pitches of Fig. 2(a), 1 orbit. For each: the first call (trace and compile)
and, over `--repeats` calls after it, the best wall time and the CPU time of that call
(`time.process_time`, all threads of the process). The parent prints both settings side
by side and the largest pitch difference between them.

Run: `python benchmarks/cpu_scheduler.py [--rounds 2] [--repeats 3]` (about ten minutes).
"""

import argparse
import json
import os
import pathlib

from fresh_processes import alternating

FAST_COMPILE = "--xla_cpu_use_fusion_emitters=false"
SCHEDULER = "--xla_cpu_enable_concurrency_optimized_scheduler=false"
EXPERIMENTS = pathlib.Path(__file__).resolve().parent.parent / "experiments"


def _workloads():
    """name -> a function of no arguments that runs it and returns the pitch (rad)."""
    import equinox as eqx
    import jax
    import jax.numpy as jnp

    import jaxtether as jt
    from jaxtether import io

    def simulated(mission):
        options = mission.simulate_options()

        def run():
            result = jt.simulate(
                mission.system, mission.orbit, mission.law, mission.initial_state, **options
            )
            return result.pitch

        return run

    workloads = {
        "fig2a open loop": simulated(io.load_mission(EXPERIMENTS / "deploy_fig2a_optimised.toml")),
        "fig2a closed loop": simulated(
            io.load_mission(EXPERIMENTS / "deploy_fig2a_closed_loop.toml")
        ),
        "fig2c (drag)": simulated(io.resolve_mission("fig2c")),
    }
    mission = io.resolve_mission("fig2a")
    model, state = mission.model, mission.initial_state
    duration = float(mission.orbit.period)
    pitches = state.pitch + jnp.linspace(-0.02, 0.02, 16)

    @eqx.filter_jit
    def batch(pitches):
        def one(pitch):
            start = eqx.tree_at(lambda s: s.pitch, state, pitch)
            return jt.solve(model, start, duration, num_saves=101).pitch

        return jax.vmap(one)(pitches)

    workloads["vmap of 16 solves, 1 orbit"] = lambda: batch(pitches)
    return workloads


def _child(repeats: int) -> None:
    import time

    import jax

    jax.config.update("jax_enable_x64", True)
    records = {}
    for name, run in _workloads().items():
        start = time.perf_counter()
        pitch = jax.block_until_ready(run())
        first = time.perf_counter() - start
        best = (float("inf"), 0.0)
        for _ in range(repeats):
            wall, cpu = time.perf_counter(), time.process_time()
            jax.block_until_ready(run())
            wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
            best = min(best, (wall, cpu))
        records[name] = dict(
            first_s=first, wall_s=best[0], cpu_s=best[1], pitch=[float(x) for x in pitch.ravel()]
        )
    print(json.dumps(records))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    arguments = parser.parse_args(argv)
    if arguments.child:
        _child(arguments.repeats)
        return
    settings = {
        "commands' flag": FAST_COMPILE,
        "and the scheduler flag": f"{FAST_COMPILE} {SCHEDULER}",
    }
    measured = alternating(__file__, settings, arguments.rounds, arguments.repeats)
    print(f"load average {os.getloadavg()[0]:.1f}")
    print("| workload | XLA_FLAGS | first call (s) | run, best (s) | CPU of that run (s) |")
    print("|---|---|---:|---:|---:|")
    workloads = list(measured[next(iter(settings))][0])
    for workload in workloads:
        for name, flags in settings.items():
            for record in measured[name]:
                entry = record[workload]
                print(
                    f"| {workload} | `{flags}` | {entry['first_s']:.1f} | {entry['wall_s']:.3f} |"
                    f" {entry['cpu_s']:.3f} |"
                )
    first, second = (measured[name][0] for name in settings)
    for workload in workloads:
        difference = max(
            abs(a - b) for a, b in zip(first[workload]["pitch"], second[workload]["pitch"])
        )
        ratio = min(r[workload]["wall_s"] for r in measured["and the scheduler flag"]) / min(
            r[workload]["wall_s"] for r in measured["commands' flag"]
        )
        print(
            f"{workload}: best run with / without the scheduler flag {ratio:.2f};"
            f" largest pitch difference {difference:.3g} rad"
        )


if __name__ == "__main__":
    main()
