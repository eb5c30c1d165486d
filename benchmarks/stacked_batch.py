"""A Monte Carlo batch as one stacked ODE with one shared step, against `jax.vmap`.

Issue 14 asked whether integrating a chunk of B runs as a single ODE (the B states
stacked, one adaptive step for all, the vector field vmapped inside) beats what the
runner does, `jax.vmap` over `jaxtether.solve` (each run with its own steps, the batched
`while` loop running until the last run is done). Both integrate the same B runs: the
first B of the shipped study `experiments/montecarlo_fig2a.toml` (Fig. 2(a), N = 2,
6 orbits, its seven uncertain inputs), Dopri8 at rtol = atol = 1e-8 on the scaled state,
241 saves, the shipped PID coefficients. The stacked ODE is tried with two error norms:

- `max`: the largest of the runs' RMS errors, so that every run meets the tolerance as
  it does alone;
- `rms`: the RMS over the whole stack (diffrax's default), which lets the worst run's
  error exceed the tolerance when the others are smaller.

Prints the runs per second (best of `--repeats` after compilation, interleaved), the
steps, and the largest pitch difference of the stacked solutions from the vmapped ones.

Run: `python benchmarks/stacked_batch.py [--batch 16] [--repeats 3]` (about 3 minutes on
a 2-core machine). The result and its reading: docs/benchmarks.md, "Vmapped batch
throughput" (benchmarks/written/batched_rhs.md).
"""

import argparse
import dataclasses
import importlib
import time

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from common import ROOT, machine

from jaxtether.defaults import STEP_INTEGRAL_COEFFICIENT, STEP_PROPORTIONAL_COEFFICIENT
from jaxtether.montecarlo import load_config, runner
from jaxtether.montecarlo.sampling import sample

jax.config.update("jax_enable_x64", True)
simulate = importlib.import_module("jaxtether.simulate")

TOLERANCE = 1e-8
NUM_SAVES = 241


def _set_up(batch: int):
    study = load_config(ROOT / "experiments" / "montecarlo_fig2a.toml")
    study = dataclasses.replace(
        study, num_runs=batch, batch_size=batch, chunk_size=batch, series_runs=0
    )
    inputs = sample(study.uncertainties, study.seed, np.arange(batch))
    model, state, duration = runner.nominal_model(study)
    pitch_offset, (roll, out_of_plane, in_plane) = (
        runner.pitch_offset(study),
        runner.equilibrium_offsets(study),
    )

    def build(run_inputs):
        """One run's model, initial state and scaled initial state vector."""
        run_model, run_state = runner.apply_inputs(
            model,
            state,
            run_inputs,
            pitch_offset=pitch_offset,
            roll_offset=roll,
            out_of_plane_offset=out_of_plane,
            in_plane_offset=in_plane,
        )
        strain = run_state.strain
        if strain is None:
            strain = run_model.static_strain(0.0, run_state.pitch, run_state.roll)
        y0 = run_model.initial_state(run_state.coordinates(strain), run_state.velocities())
        return run_model, run_state, y0

    return inputs, build, float(duration)


def _largest_run_rms(error):
    """The largest of the stacked runs' RMS errors (rows: runs)."""
    return jnp.max(jnp.sqrt(jnp.mean(error**2, axis=-1)))


def _stack_rms(error):
    return jnp.sqrt(jnp.mean(error**2))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=16)
    parser.add_argument("--repeats", type=int, default=3)
    arguments = parser.parse_args(argv)
    described = machine()
    inputs, build, duration = _set_up(arguments.batch)

    @eqx.filter_jit
    def vmapped(inputs):
        def one(run_inputs):
            run_model, run_state, _ = build(run_inputs)
            result = simulate.solve(
                run_model,
                run_state,
                duration,
                num_saves=NUM_SAVES,
                rtol=TOLERANCE,
                atol=TOLERANCE,
                solver=diffrax.Dopri8(),
            )
            return result.pitch_deg, result.num_steps

        return jax.vmap(one)(inputs)

    def stacked_with(norm):
        @eqx.filter_jit
        def stacked(inputs):
            models, _, y0 = jax.vmap(build)(inputs)
            dynamic, static = eqx.partition(models, eqx.is_array)

            def field(t, y, args):
                def one(run_dynamic, run_y):
                    return eqx.combine(run_dynamic, static).vector_field(t, run_y)

                return jax.vmap(one)(dynamic, y)

            controller = diffrax.PIDController(
                rtol=TOLERANCE,
                atol=TOLERANCE,
                pcoeff=STEP_PROPORTIONAL_COEFFICIENT,
                icoeff=STEP_INTEGRAL_COEFFICIENT,
                norm=norm,
            )
            solution = diffrax.diffeqsolve(
                diffrax.ODETerm(field),
                diffrax.Dopri8(),
                0.0,
                duration,
                None,
                y0,
                saveat=diffrax.SaveAt(ts=jnp.linspace(0.0, duration, NUM_SAVES)),
                stepsize_controller=controller,
                max_steps=100_000,
            )

            def pitch(run_dynamic, run_ys):
                outputs = jax.vmap(eqx.combine(run_dynamic, static).outputs)(solution.ts, run_ys)
                return jnp.degrees(outputs.coordinates[:, 0])

            return jax.vmap(pitch, in_axes=(0, 1))(dynamic, solution.ys), solution.stats[
                "num_steps"
            ]

        return stacked

    ways = {
        "vmap over solve": vmapped,
        "stacked, max norm": stacked_with(_largest_run_rms),
        "stacked, rms norm": stacked_with(_stack_rms),
    }
    outputs = {name: jax.block_until_ready(way(inputs)) for name, way in ways.items()}
    best = dict.fromkeys(ways, float("inf"))
    for _ in range(arguments.repeats):
        for name, way in ways.items():
            start = time.perf_counter()
            jax.block_until_ready(way(inputs))
            best[name] = min(best[name], time.perf_counter() - start)
    reference_pitch, steps = outputs["vmap over solve"]
    print(f"Machine: {described}.")
    print(
        f"Batch {arguments.batch}, best of {arguments.repeats} after compilation; vmap's "
        f"steps per run {int(np.min(steps))}-{int(np.max(steps))}."
    )
    print()
    print("| way | runs/s | / vmap | steps | pitch difference from vmap (deg) |")
    print("|---|---:|---:|---:|---:|")
    vmap_rate = arguments.batch / best["vmap over solve"]
    for name in ways:
        rate = arguments.batch / best[name]
        if name == "vmap over solve":
            shown_steps, difference = f"{int(np.max(steps))} (largest)", "-"
        else:
            pitch, shared = outputs[name]
            shown_steps = f"{int(shared)} (shared)"
            difference = f"{float(jnp.max(jnp.abs(pitch - reference_pitch))):.1e}"
        print(f"| {name} | {rate:.2f} | {rate / vmap_rate:.2f} | {shown_steps} | {difference} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
