"""What `jaxtether.solve(..., jacobi_every=K)` saves on a densely saved run.

The shipped Monte Carlo study (`experiments/montecarlo_fig2a.toml`: Fig. 2(a), N = 2,
6 orbits, Dopri8 at rtol = atol = 1e-8) saves 24 001 points per run for its summaries
(`summary_subdivisions = 100`) and keeps the Jacobi integral at every 100th. This script
solves its nominal run at 24 001 saves with `jacobi_every` 1 and 100, interleaved in one
process (best of `--repeats` after compilation), and prints XLA's floating-point count
of the outputs at those saves both ways.

Run: `python benchmarks/jacobi_every.py [--repeats 3]` (about a minute).
"""

import argparse
import os
import time

import jax
import jax.numpy as jnp

import jaxtether as jt
from jaxtether import cases
from jaxtether.io import with_overrides

jax.config.update("jax_enable_x64", True)

NUM_SAVES = 24_001
EVERY = 100


def _outputs_flops(model, times, states, every) -> float:
    """XLA's count of the floating-point operations of the outputs at the saves."""
    from jaxtether.simulate import _result

    class _Solution:
        def __init__(self, ts, ys):
            self.ts, self.ys, self.result = ts, ys, 0
            self.stats = dict(num_steps=0, num_accepted_steps=0, num_rejected_steps=0)

    def outputs(ts, ys):
        result = _result(model, _Solution(ts, ys), 0.0, every)
        return result.tension_shuttle, result.tension_subsatellite, result.jacobi

    analysis = jax.jit(outputs).lower(times, states).compile().cost_analysis()
    if isinstance(analysis, list):
        analysis = analysis[0]
    return float(analysis["flops"])


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    arguments = parser.parse_args(argv)
    mission = with_overrides(cases.mission("fig2a"), {"system.num_modes": 2})
    model, state = mission.model, mission.initial_state
    duration = 6.0 * float(model.orbit.period)

    def solver(every):
        return jax.jit(
            lambda d: jt.solve(
                model, state, d, num_saves=NUM_SAVES, rtol=1e-8, atol=1e-8, jacobi_every=every
            )
        )

    solves = {1: solver(1), EVERY: solver(EVERY)}
    for solve in solves.values():
        jax.block_until_ready(solve(duration).pitch)
    best = {every: float("inf") for every in solves}
    for _ in range(arguments.repeats):
        for every, solve in solves.items():
            start = time.perf_counter()
            jax.block_until_ready(solve(duration).pitch)
            best[every] = min(best[every], time.perf_counter() - start)
    result = solves[1](duration)
    states = jax.vmap(model.initial_state)(result.coordinates, result.velocities)
    flops = {every: _outputs_flops(model, result.time, states, every) for every in solves}
    print(f"load average {os.getloadavg()[0]:.1f}; {int(result.num_steps)} steps")
    print("| jacobi_every | solve, best (s) | outputs (MFLOP) |")
    print("|---:|---:|---:|")
    for every in solves:
        print(f"| {every} | {best[every]:.3f} | {flops[every] / 1e6:.1f} |")
    ratio = best[EVERY] / best[1]
    print(f"\njacobi_every = {EVERY} / 1: {ratio:.2f} of the wall time")
    assert bool(jnp.isfinite(solves[EVERY](duration).jacobi[::EVERY]).all())


if __name__ == "__main__":
    main()
