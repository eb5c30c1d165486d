"""Monte Carlo at looser tolerances: the cost per run and what it does to the statistics.

The runs are the first `--runs` of the shipped study `experiments/montecarlo_fig2a.toml`
(Fig. 2(a), N = 2, 6 orbits, 241 saved points, its seven uncertain inputs, batches of
16; the summaries over the saved points only, `summary_subdivisions = 1`, unless
`--summary-subdivisions K` takes them over K times finer points as the shipped study
does with 100), each
integrated at every fidelity of `FIDELITIES` (solver, rtol = atol on the scaled state)
through `jaxtether.montecarlo`'s runner (`simulate_runs`, what
`jaxtether montecarlo` runs for each chunk). For each fidelity it prints

- the median solver steps per run and the evaluations of the vector field per run
  (steps x `common.EVALUATIONS_PER_STEP`), the machine-independent cost, and its ratio
  to the reference fidelity (Dopri8 at 1e-8, the shipped study's);
- the runs per second, the best of `--rounds` rounds after compilation (the machine may
  be shared: compare the evaluations);
- the largest difference over the runs from the reference in three summary columns,
  peak |pitch| (deg), peak |B1| (m) and the smallest end tension (N), beside their
  spread (standard deviation) over the same runs, and the runs whose smallest end
  tension falls below 0 N (slack) beside the reference's count.

Run: `python benchmarks/montecarlo_tolerance.py [--runs 32] [--rounds 2] [--devices 1]
[--summary-subdivisions 1]` (about 5 minutes on a 2-core machine). The tables and their
reading: docs/montecarlo.md, section "Throughput".
"""

import argparse
import dataclasses
import time

import numpy as np
from common import EVALUATIONS_PER_STEP, ROOT, machine

FIDELITIES = (
    ("dopri8", 1e-8),
    ("dopri8", 1e-6),
    ("dopri8", 1e-5),
    ("dopri8", 1e-3),
    ("rk4", 1e-3),
    ("rk4", 1e-2),
)
COLUMNS = ("peak_pitch_deg", "peak_B1_m", "min_tension_N")
STUDY = ROOT / "experiments" / "montecarlo_fig2a.toml"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=32, help="a multiple of 16")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--devices", type=int, default=1)
    parser.add_argument("--summary-subdivisions", type=int, default=1)
    arguments = parser.parse_args(argv)
    described = machine()

    from jaxtether.io import with_overrides
    from jaxtether.montecarlo import load_config
    from jaxtether.montecarlo.runner import local_mesh, simulate_runs

    study = load_config(STUDY)
    runs = np.arange(arguments.runs)
    mesh = local_mesh(arguments.devices)
    configs = {}
    for solver, tolerance in FIDELITIES:
        mission = with_overrides(
            study.mission,
            {
                "simulation.solver": solver,
                "simulation.rtol": tolerance,
                "simulation.atol": tolerance,
            },
        )
        # By default the summaries over the 241 saved points only, as the first table of
        # docs/montecarlo.md was measured (the shipped study takes them over 100 times
        # finer points).
        configs[solver, tolerance] = dataclasses.replace(
            study,
            mission=mission,
            solver=None,
            num_runs=arguments.runs,
            summary_subdivisions=arguments.summary_subdivisions,
        )
        simulate_runs(configs[solver, tolerance], runs[: study.batch_size], mesh=mesh)  # compile
    summaries, rates = {}, {}
    for _ in range(arguments.rounds):
        for key, config in configs.items():
            start = time.perf_counter()
            summary, _, _ = simulate_runs(config, runs, mesh=mesh)
            rate = arguments.runs / (time.perf_counter() - start)
            assert summary["succeeded"].all(), f"a run at {key} failed"
            summaries[key], rates[key] = summary, max(rates.get(key, 0.0), rate)

    reference_key = FIDELITIES[0]
    reference = summaries[reference_key]
    reference_evaluations = reference["num_steps"].median() * EVALUATIONS_PER_STEP["dopri8"]
    print(f"Machine: {described}.")
    print(
        f"The first {arguments.runs} runs of {STUDY.name}, {arguments.devices} device(s); "
        f"runs/s the best of {arguments.rounds} rounds; errors: the largest over the runs "
        f"from {reference_key[0]} at {reference_key[1]:g}; summaries over "
        f"{study.num_saves} saved points x {arguments.summary_subdivisions}."
    )
    print()
    print(
        "| solver | rtol = atol | steps (median) | evaluations per run | reference / this "
        "| runs/s | peak pitch error (deg) | peak B1 error (m) | min tension error (N) "
        "| slack runs |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for (solver, tolerance), summary in summaries.items():
        steps = summary["num_steps"].median()
        evaluations = steps * EVALUATIONS_PER_STEP[solver]
        differences = [
            "-"
            if (solver, tolerance) == reference_key
            else f"{float(np.max(np.abs(summary[column] - reference[column]))):.1e}"
            for column in COLUMNS
        ]
        print(
            f"| {solver} | {tolerance:g} | {steps:.0f} | {evaluations:.0f} | "
            f"{reference_evaluations / evaluations:.2f} | {rates[solver, tolerance]:.2f} | "
            + " | ".join(differences)
            + f" | {int((summary['min_tension_N'] < 0).sum())} |"
        )
    spread = ", ".join(f"{column} {float(reference[column].std()):.3g}" for column in COLUMNS)
    print()
    print(f"Spread (standard deviation over the runs) at the reference: {spread}.")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
