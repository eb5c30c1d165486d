"""Value-and-gradient of the optimisation objective: forward mode vs reverse vs differences.

Usage (from the repository root):

    python benchmarks/gradient_modes.py                       # combination law, K = 3
    python benchmarks/gradient_modes.py --law chebyshev -K 6  # the richer law
    python benchmarks/gradient_modes.py --orbits 6 --json out.json

For one objective through the nonlinear flexible model (N modes, Fig. 2(a) setting) it
times, after compilation, the best of several calls (`--repeats`) of:

- one forward simulation with the objective (the unit);
- forward mode: `jax.jacfwd` through `diffrax.ForwardMode` (K tangents, vmapped);
- reverse mode: `jax.grad` through `diffrax.RecursiveCheckpointAdjoint`;
- central differences: 2K + 1 simulations batched with `jax.vmap`.

and prints a Markdown table of each as a multiple of the forward run, with the machine
named, plus the compile times and the largest relative difference of each gradient
from the forward-mode one. Compare ratios, not absolute times, across machines.

The repeats are interleaved (one call of each evaluation per round): this machine's speed
drifts by up to 2-3x over minutes, and timing all the calls of one evaluation before the
next would put the drift into the ratios.
"""

import argparse
import json
import os
import platform
import time

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

import jaxtether as jt
from jaxtether import optimise as jo
from jaxtether.optimise.config import PAPER_LAW, paper_deadline


def machine() -> str:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return (
        f"{platform.machine()} {platform.processor() or ''} {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, jax {jax.__version__}, "
        f"diffrax {diffrax.__version__}; load average {load:.1f} at the start"
    )


def _call(function):
    start = time.perf_counter()
    value = jax.block_until_ready(function())
    return time.perf_counter() - start, value


def timed(functions, repeats):
    """`{name: (best, first, value)}`: the first call of each (compilation included),
    then `repeats` rounds that call every function once, in turn."""
    first = {name: _call(function) for name, function in functions.items()}
    for name, (seconds, _) in first.items():
        print(f"{name}: first call {seconds:.1f} s", flush=True)
    best = {name: float("inf") for name in functions}
    values = {name: value for name, (_, value) in first.items()}
    for _ in range(repeats):
        for name, function in functions.items():
            seconds, values[name] = _call(function)
            # The best, not the median: the machine may be shared, and noise only adds time.
            best[name] = min(best[name], seconds)
    return {name: (best[name], first[name][0], values[name]) for name in functions}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--law", choices=("combination", "chebyshev"), default="combination")
    parser.add_argument("-K", type=int, default=6, help="Chebyshev coefficients")
    parser.add_argument("--num-modes", type=int, default=2)
    parser.add_argument("--orbits", type=float, default=1.0)
    parser.add_argument("--rtol", type=float, default=1e-7)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--json", help="also write the numbers to this file")
    arguments = parser.parse_args(argv)
    described = machine()  # before the runs load the machine

    orbit = jt.KeplerOrbit.circular(220e3)
    initial, final = PAPER_LAW["initial_length"], PAPER_LAW["first"] + PAPER_LAW["second"]
    if arguments.law == "combination":
        parametrisation = jo.CombinationParametrisation(initial, PAPER_LAW["rate"])
        start = parametrisation.parameters_of(
            PAPER_LAW["rate"], PAPER_LAW["first"], PAPER_LAW["second"]
        )
    else:
        parametrisation = jo.ChebyshevParametrisation(initial, final, paper_deadline(), arguments.K)
        start = 0.1 * jnp.ones(arguments.K)
    duration = arguments.orbits * float(orbit.period)
    objective = jo.Objective(
        (jo.PitchPeak(1.0), jo.ModePeak(0.05, mode=1), jo.ReelSpeedLimit(30.0))
    )

    def problem(mode):
        return jo.DeploymentProblem(
            jt.TetherSystem.shuttle_subsatellite(num_modes=arguments.num_modes),
            orbit,
            parametrisation,
            objective,
            min(duration, 0.999 * paper_deadline()) if arguments.law == "chebyshev" else duration,
            rtol=arguments.rtol,
            num_saves=600,
            max_steps=100_000,
            mode=mode,
        )

    forward_problem, reverse_problem = problem("forward"), problem("reverse")
    if arguments.law == "chebyshev" and duration > paper_deadline():
        raise SystemExit("use --orbits < 4.7 for the Chebyshev law (deadline inside the run)")
    k = start.shape[0]
    step = 1e-5

    @eqx.filter_jit
    def differences(problem, parameters):
        # Central differences: 2K + 1 simulations in one vmapped batch.
        shifts = jnp.concatenate([jnp.zeros((1, k)), step * jnp.eye(k), -step * jnp.eye(k)])
        values = jax.vmap(lambda p: problem.value(p)[0])(parameters + shifts)
        return values[0], (values[1 : k + 1] - values[k + 1 :]) / (2 * step)

    cases = {
        "forward run (objective only)": lambda: jo.objective_value(forward_problem, start)[0],
        "forward mode (jacfwd, ForwardMode)": lambda: jo.value_and_grad(forward_problem, start)[:2],
        "reverse mode (grad, RecursiveCheckpointAdjoint)": lambda: jo.value_and_grad(
            reverse_problem, start
        )[:2],
        f"central differences ({2 * k + 1} runs, vmapped)": lambda: differences(
            forward_problem, start
        ),
    }
    rows = {
        name: dict(best_s=best, compile_and_first_s=first, value=value)
        for name, (best, first, value) in timed(cases, arguments.repeats).items()
    }

    unit = rows["forward run (objective only)"]["best_s"]
    reference = np.asarray(rows["forward mode (jacfwd, ForwardMode)"]["value"][1])
    lines = [
        f"Machine: {described}.",
        f"Problem: {arguments.law} law, K = {k} parameters, N = {arguments.num_modes}, "
        f"{arguments.orbits:g} orbits, rtol = {arguments.rtol:g}, Dopri8.",
        "",
        "| evaluation | best (s) | x forward run | compile + first call (s) | "
        "max rel. gradient difference vs forward mode |",
        "|---|---|---|---|---|",
    ]
    record = dict(machine=described, arguments=vars(arguments), rows={})
    for name, row in rows.items():
        if name.startswith("forward run"):
            difference = "-"
        else:
            gradient = np.asarray(row["value"][1])
            difference = f"{np.max(np.abs(gradient - reference)) / np.linalg.norm(reference):.1e}"
        lines.append(
            f"| {name} | {row['best_s']:.3f} | {row['best_s'] / unit:.2f} | "
            f"{row['compile_and_first_s']:.1f} | {difference} |"
        )
        record["rows"][name] = dict(
            best_s=row["best_s"],
            ratio=row["best_s"] / unit,
            compile_and_first_s=row["compile_and_first_s"],
            gradient_difference=difference,
        )
    print("\n".join(lines))
    if arguments.json:
        with open(arguments.json, "w") as file:
            json.dump(record, file, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
