"""Issue 14: batched throughput of jaxtether against heyoka's ensemble, same equations.

Fig. 2(a), N = 4 (circular 220 km orbit, combination law 1 km, 5e-4 1/s, 10 km, 90 km),
`--orbits` per run (default 1, the case of the vmapped-batch section of
docs/benchmarks.md), a batch of `--batch` runs (default 64) whose initial pitch is spread
over +-0.02 rad, each starting from the quasi-static strain at its pitch with all
rates zero, `--saves` saved points per run (default 101).

- jaxtether: one `eqx.filter_jit` of `jax.vmap` over `jaxtether.solve` (Dopri8,
  rtol = atol, jump_ts at the law's switches), the batch path of docs/montecarlo.md; it
  runs on one core. With `--devices K` (default 2), also the same vmap split over K
  XLA host devices by `jax.shard_map`, as `jaxtether montecarlo --devices K` splits its
  batches, measured in a subprocess started with K host devices (the flag must be set
  before JAX starts, and it slows a one-device program in the same process).
- heyoka: the same closed-form equations as heyoka expressions
  (`benchmarks/numpy_equations.py`, `heyoka_system`), Taylor integrator in compact mode,
  `ensemble_propagate_grid` over the batch with heyoka's thread pool (one thread per
  core, both cores), one
  law phase at a time (the law's parameters are runtime parameters; the state at a
  phase's end starts the next). With `--simd`, also heyoka's batch mode (one integrator
  advancing 4 runs in SIMD lanes, AVX2 float64) under the same ensemble.
- Accuracy: the largest pitch difference (deg) over every run and save from jaxtether at
  rtol = atol = 1e-12. Each library is compared at its fastest setting with that error
  below 1e-3 deg ("equal accuracy", as in the single-run comparison).

Wall times: median of 3 after a warm-up call (compiles excluded). Run from the
repository root: `python benchmarks/ensemble_baselines.py [--simd] [--json PATH]`
(needs the benchmark extra `pip install heyoka`).
"""

import argparse
import json
import os
import statistics
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import diffrax  # noqa: E402
import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxtether as jt  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402
import numpy_equations  # noqa: E402

ACCURACY_DEG = 1e-3
SIMD_WIDTH = 4  # float64 lanes of AVX2


def median_wall(function, repeats=3):
    """Median wall time (s) of `function()` after a warm-up call, and its last value."""
    jax.block_until_ready(function())
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        value = jax.block_until_ready(function())
        times.append(time.perf_counter() - start)
    return statistics.median(times), value


def problem(batch: int, orbits: float, saves: int):
    """Model, duration (s), save times (s), initial pitches (rad) and scaled states."""
    system = jt.TetherSystem.shuttle_subsatellite(num_modes=4)
    orbit = jt.KeplerOrbit.circular(220e3)
    law = jt.CombinationLaw(1e3, 5e-4, 10e3, 90e3)
    model = jt.ModalModel(system, orbit, law)
    duration = orbits * float(orbit.period)
    save_times = np.linspace(0.0, duration, saves)
    pitches = np.linspace(-0.02, 0.02, batch)
    n = system.num_coordinates
    states = []
    for pitch in pitches:
        strain = model.static_strain(0.0, pitch)
        q0 = jnp.zeros(n).at[0].set(pitch).at[2].set(strain)
        states.append(np.asarray(model.pack(q0, jnp.zeros(n))))
    return model, duration, save_times, pitches, np.stack(states)


def _one_run(duration, saves, rtol):
    """One run of the batch from its initial pitch (rad) and strain: its pitch (rad).

    The model is an argument of the compiled function (traced, as a user's model is),
    not a constant folded into it.
    """

    def one(model, pitch, strain):
        state = jt.TetherState(model.system.num_modes, pitch=pitch, strain=strain)
        result = jt.solve(
            model,
            state,
            duration,
            num_saves=saves,
            solver=diffrax.Dopri8(),
            rtol=rtol,
            atol=rtol,
            max_steps=400_000,
        )
        return result.pitch

    return one


def jaxtether_batch(model, duration, saves, pitches, strains, rtol):
    """A compiled function running the whole batch; returns pitch (rad), (batch, saves)."""
    one = _one_run(duration, saves, rtol)

    @eqx.filter_jit
    def run(model, pitches, strains):
        return jax.vmap(one, in_axes=(None, 0, 0))(model, pitches, strains)

    return lambda: run(model, jnp.asarray(pitches), jnp.asarray(strains))


def jaxtether_sharded_batch(model, duration, saves, pitches, strains, rtol, devices):
    """`jaxtether_batch` with the batch split over `devices` host devices (`jax.shard_map`).

    Each device runs `jax.vmap` over its slice (no communication), as the Monte Carlo
    runner's `--devices` does (`jaxtether/montecarlo/runner.py`, `_sharded_run_batch`).
    """
    batched = jax.vmap(_one_run(duration, saves, rtol), in_axes=(None, 0, 0))
    run, place = common.split_over_devices(batched, devices)
    pitches, strains = place(pitches), place(strains)
    return lambda: run(model, pitches, strains)


def _devices_child(arguments):
    # Runs in a subprocess started with `arguments.child_devices` host devices.
    model, duration, _, pitches, states = problem(
        arguments.batch, arguments.orbits, arguments.saves
    )
    strains = states[:, 2] * 1e-3
    devices = arguments.child_devices
    assert len(jax.local_devices()) >= devices, jax.local_devices()
    rows = []
    for rtol in arguments.rtols:
        if rtol > 1e-2:
            continue
        wall, pitch = median_wall(
            jaxtether_sharded_batch(
                model, duration, arguments.saves, pitches, strains, rtol, devices
            )
        )
        rows.append(dict(rtol=rtol, wall_s=wall, pitch=np.asarray(pitch).tolist()))
    print("RESULT " + json.dumps(rows))


def jaxtether_on_devices(arguments, devices):
    """The rows of `jaxtether_sharded_batch`, measured in a subprocess with K host devices."""
    command = [sys.executable, os.path.abspath(__file__), f"--child-devices={devices}"]
    command += [f"--batch={arguments.batch}", f"--orbits={arguments.orbits}"]
    command += [f"--saves={arguments.saves}", "--rtols", *map(str, arguments.rtols)]
    return common.host_devices_result(command, devices)


def heyoka_ensemble(params, states, switch_times, duration, save_times, tol, simd):
    """A function running the batch as heyoka ensembles; returns pitch (rad), (batch, saves)."""
    import heyoka as hy

    system, phases = numpy_equations.heyoka_system(params)
    batch = states.shape[0]
    switches = [0.0, *(t for t in switch_times if 0.0 < t < duration), duration]
    width = SIMD_WIDTH if simd else 1
    if batch % width:
        raise SystemExit(f"--batch must be a multiple of {width} with --simd")
    if simd:
        template = hy.taylor_adaptive_batch(
            system,
            np.repeat(states[0][:, None], width, axis=1),
            tol=tol,
            compact_mode=True,
            pars=np.repeat(np.asarray(phases[0])[:, None], width, axis=1),
        )
    else:
        template = hy.taylor_adaptive(system, states[0], tol=tol, compact_mode=True, pars=phases[0])

    def run():
        current = states.copy()
        pieces = []
        for phase, (left, right) in enumerate(zip(switches[:-1], switches[1:])):
            last = right >= duration
            inside = save_times[(save_times >= left) & ((save_times < right) | last)]
            grid = np.concatenate([[left], inside, [] if last else [right]])
            grid = np.unique(grid)  # `left` may be a save time too

            def generate(integrator, i, phase=phase, left=left, current=current):
                lanes = slice(i * width, (i + 1) * width)
                if simd:
                    integrator.set_time(np.full(width, left))
                    integrator.state[:] = current[lanes].T
                    integrator.pars[:] = np.repeat(np.asarray(phases[phase])[:, None], width, 1)
                else:
                    integrator.time = left
                    integrator.state[:] = current[i]
                    integrator.pars[:] = phases[phase]
                return integrator

            # One-dimensional in both modes: heyoka repeats it over the SIMD lanes.
            results = hy.ensemble_propagate_grid(
                template, grid, batch // width, generate, max_workers=os.cpu_count()
            )
            saved, finals = [], []
            for result in results:
                integrator, grid_states = result[0], result[-1]
                # grid_states: (grid, state) scalar, (grid, state, lane) in batch mode.
                if simd:
                    saved += [grid_states[:, 0, lane] for lane in range(width)]
                    finals += [integrator.state[:, lane].copy() for lane in range(width)]
                else:
                    saved.append(grid_states[:, 0])
                    finals.append(integrator.state.copy())
            saved = np.stack(saved)  # (batch, grid)
            keep = np.isin(grid, inside)
            pieces.append(saved[:, keep])
            current = np.stack(finals)
        return np.concatenate(pieces, axis=1)

    return run


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--orbits", type=float, default=1.0)
    parser.add_argument("--saves", type=int, default=101)
    parser.add_argument("--rtols", type=float, nargs="+", default=[1e-1, 1e-2, 1e-3, 1e-5, 1e-8])
    parser.add_argument("--simd", action="store_true", help="also heyoka's SIMD batch mode")
    parser.add_argument(
        "--devices",
        type=int,
        default=2,
        help="also jaxtether split over this many host devices (0 or 1: not)",
    )
    parser.add_argument("--json", metavar="PATH", help="also write the rows as JSON here")
    parser.add_argument("--child-devices", type=int, default=0, help=argparse.SUPPRESS)
    arguments = parser.parse_args(argv)
    if arguments.child_devices:
        _devices_child(arguments)
        return 0
    started = os.getloadavg()[0]
    model, duration, save_times, pitches, states = problem(
        arguments.batch, arguments.orbits, arguments.saves
    )
    strains = states[:, 2] * 1e-3  # the strain's state scale (jaxtether.ModalModel.pack)
    np.testing.assert_allclose(strains[0], float(model.static_strain(0.0, pitches[0])), rtol=1e-12)
    params = numpy_equations.parameters(model)
    switch_times = [float(t) for t in np.asarray(model.law.switch_times)]

    reference = np.asarray(
        jaxtether_batch(model, duration, arguments.saves, pitches, strains, 1e-12)()
    )
    reference_deg = np.rad2deg(reference)

    rows = []

    def record(row):
        rows.append(row)
        print(
            f"{row['library']:<38} tol {row['rtol']:.0e}: {row['wall_s']:.3f} s, "
            f"{row['runs_per_s']:.1f} runs/s, pitch error {row['pitch_error_deg']:.1e} deg",
            flush=True,
        )

    def error(pitch_rad):
        return float(np.max(np.abs(np.rad2deg(np.asarray(pitch_rad)) - reference_deg)))

    for rtol in arguments.rtols:
        if rtol > 1e-2:  # jaxtether.solve refuses tolerances looser than 1e-2
            continue
        wall, pitch = median_wall(
            jaxtether_batch(model, duration, arguments.saves, pitches, strains, rtol)
        )
        record(
            dict(
                library="jaxtether (vmap, 1 core)",
                rtol=rtol,
                wall_s=wall,
                runs_per_s=arguments.batch / wall,
                pitch_error_deg=error(pitch),
            )
        )
    if arguments.devices > 1:
        for row in jaxtether_on_devices(arguments, arguments.devices):
            record(
                dict(
                    library=f"jaxtether (vmap on {arguments.devices} host devices)",
                    rtol=row["rtol"],
                    wall_s=row["wall_s"],
                    runs_per_s=arguments.batch / row["wall_s"],
                    pitch_error_deg=error(np.asarray(row["pitch"])),
                )
            )
    for simd in (False, True) if arguments.simd else (False,):
        label = "heyoka ensemble, SIMD batch of 4" if simd else "heyoka ensemble"
        for rtol in arguments.rtols:
            start = time.perf_counter()
            run = heyoka_ensemble(params, states, switch_times, duration, save_times, rtol, simd)
            compile_s = time.perf_counter() - start
            wall, pitch = median_wall(run)
            record(
                dict(
                    library=f"{label} ({os.cpu_count()} threads)",
                    rtol=rtol,
                    wall_s=wall,
                    runs_per_s=arguments.batch / wall,
                    pitch_error_deg=error(pitch),
                    compile_s=compile_s,
                )
            )

    print(
        f"\nFig. 2(a), N = 4, {arguments.orbits:g} orbit(s), batch {arguments.batch}, "
        f"{arguments.saves} saves; load average {started:.1f} -> {os.getloadavg()[0]:.1f}"
    )
    print("| library | tol | wall (s) | runs / s | pitch error (deg) |")
    print("|---|---|---|---|---|")
    for row in rows:
        print(
            f"| {row['library']} | {row['rtol']:.0e} | {row['wall_s']:.3f} | "
            f"{row['runs_per_s']:.1f} | {row['pitch_error_deg']:.1e} |"
        )
    best = {}
    for row in rows:
        if row["pitch_error_deg"] < ACCURACY_DEG:
            name = row["library"]
            if name not in best or row["runs_per_s"] > best[name]["runs_per_s"]:
                best[name] = row
    for ours_name in [name for name in best if name.startswith("jaxtether")]:
        ours = best[ours_name]
        for name, row in best.items():
            if not name.startswith("jaxtether"):
                print(
                    f"equal accuracy: {name} {row['runs_per_s']:.1f} runs/s (tol "
                    f"{row['rtol']:.0e}) against {ours_name} {ours['runs_per_s']:.1f} (rtol "
                    f"{ours['rtol']:.0e}): heyoka / jaxtether = "
                    f"{row['runs_per_s'] / ours['runs_per_s']:.2f}"
                )
    if arguments.json:
        with open(arguments.json, "w") as file:
            json.dump(dict(arguments=vars(arguments), load=started, rows=rows), file, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
