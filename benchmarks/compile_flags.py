"""What XLA's `--xla_cpu_use_fusion_emitters=false` does to compiling and running a solve.

The test suite's time is mostly XLA compiling solves; `tests/conftest.py` sets this flag
(XLA's elemental emitter for fusions instead of the MLIR fusion emitters) for the test
processes. This script measures it the way the tests meet it: each setting in a fresh
Python process (no compilation cache), the settings alternating over `--rounds` rounds.
Each process compiles `jaxtether.solve` for Fig. 2(a) at N = 2 over 600 s (61 saves,
Dopri8, rtol = atol = 1e-8), then runs it `--repeats` times (best after compilation),
and prints the pitch series, which the parent compares between the settings.

Run: `python benchmarks/compile_flags.py [--rounds 2] [--repeats 5]` (about two minutes).
"""

import argparse
import json
import os

from fresh_processes import alternating

FLAG = "--xla_cpu_use_fusion_emitters=false"


def _child(repeats: int) -> None:
    import time

    import jax

    jax.config.update("jax_enable_x64", True)
    import jaxtether as jt
    from jaxtether import cases
    from jaxtether.io import with_overrides

    mission = with_overrides(cases.mission("fig2a"), {"system.num_modes": 2})
    model, state = mission.model, mission.initial_state
    solve = jax.jit(lambda d: jt.solve(model, state, d, num_saves=61, rtol=1e-8, atol=1e-8))
    start = time.perf_counter()
    lowered = solve.lower(600.0)
    traced = time.perf_counter()
    compiled = lowered.compile()
    done = time.perf_counter()
    best = float("inf")
    for _ in range(repeats):
        begin = time.perf_counter()
        result = jax.block_until_ready(compiled(600.0))
        best = min(best, time.perf_counter() - begin)
    print(
        json.dumps(
            dict(
                trace_s=traced - start,
                compile_s=done - traced,
                run_s=best,
                steps=int(result.num_steps),
                pitch=[float(x) for x in result.pitch],
            )
        )
    )


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    arguments = parser.parse_args(argv)
    if arguments.child:
        _child(arguments.repeats)
        return
    settings = {"default": "", "flag": FLAG}
    measured = alternating(__file__, settings, arguments.rounds, arguments.repeats)
    difference = max(
        abs(a - b) for a, b in zip(measured["default"][0]["pitch"], measured["flag"][0]["pitch"])
    )
    print(f"load average {os.getloadavg()[0]:.1f}; {measured['default'][0]['steps']} steps")
    print("| XLA_FLAGS | trace (s) | compile (s) | run, best (s) |")
    print("|---|---:|---:|---:|")
    for name, flags in settings.items():
        for record in measured[name]:
            print(
                f"| `{flags or '(none)'}` | {record['trace_s']:.2f} | {record['compile_s']:.2f} |"
                f" {record['run_s']:.4f} |"
            )
    ratio = min(r["compile_s"] for r in measured["flag"]) / min(
        r["compile_s"] for r in measured["default"]
    )
    print(f"compile, best flag / best default: {ratio:.2f}")
    print(f"largest pitch difference between the settings: {difference:.3g} rad")


if __name__ == "__main__":
    main()
