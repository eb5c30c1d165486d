"""Monte Carlo throughput on this machine: vmapped batch vs loops, Fig. 2(a) case.

For N = 2 and N = 4 modes per plane, the Fig. 2(a) deployment (6 orbits, 241 saved
points, rtol = atol = 1e-8, Dopri8) with a N(0, 0.01 rad) initial pitch:

- `vmap`: one chunk of `--batch` runs through `jaxtether.montecarlo` (compile excluded:
  the chunk is run twice and the second is timed);
- `jit loop`: a Python loop of `jaxtether.simulate.solve` (jitted) over `--loop` runs;
- `SciPy loop`: `scipy.integrate.solve_ivp` (DOP853, same tolerances on the same scaled
  state) calling the jitted vector field, over `--scipy` runs;
- `vmap, 2 host devices`: the chunk split over two XLA host devices
  (`--xla_force_host_platform_device_count=2`), in a subprocess;
- `Dask`: a LocalCluster of 2 single-threaded worker processes, 2 chunks each, after
  one untimed chunk per worker.

Run: `python benchmarks/montecarlo_throughput.py [--json FILE]` (prints a Markdown
table; about 6 minutes on a 2-core machine). The measured table and what it means are in
`docs/montecarlo.md`, section "Throughput".
"""

import argparse
import json
import os
import platform
import sys
import time

import numpy as np
from common import host_devices_result


def _mission(orbits):
    """Fig. 2(a)'s shipped mission over `orbits` orbits."""
    from jaxtether import cases
    from jaxtether.io import with_overrides

    return with_overrides(cases.mission("fig2a"), {"simulation.orbits": float(orbits)})


def _config(num_modes, batch, orbits):
    from jaxtether.montecarlo import MonteCarloConfig, Normal

    return MonteCarloConfig(
        mission=_mission(orbits),
        num_modes=num_modes,
        num_runs=batch,
        batch_size=batch,
        chunk_size=batch,
        num_saves=241,
        trace_points=121,
        seed=0,
        uncertainties={"pitch_deg": Normal(0.0, float(np.degrees(0.01)))},
    )


def time_vmap(num_modes, batch, orbits, devices=1):
    from jaxtether.montecarlo.runner import chunk_runs, local_mesh, simulate_runs

    config = _config(num_modes, batch, orbits)
    mesh = local_mesh(devices)
    runs = chunk_runs(config, 0)
    start = time.perf_counter()
    simulate_runs(config, runs, mesh=mesh)
    first = time.perf_counter() - start
    start = time.perf_counter()
    summary, _, _ = simulate_runs(config, runs, mesh=mesh)
    second = time.perf_counter() - start
    assert summary["succeeded"].all(), "a benchmark run failed"
    return {"compile_s": first - second, "runs_per_s": batch / second, "wall_s": second}


def _warm_worker(config):
    # Runs on each worker (client.run): compile and run one chunk there, untimed.
    from jaxtether.montecarlo.runner import simulate_chunk

    simulate_chunk(config, 0)
    return True


def time_dask(num_modes, batch, orbits, workers=2, chunks_per_worker=2):
    """Runs per second over a LocalCluster of `workers` single-threaded worker processes.

    Every worker first compiles and runs one chunk (untimed); then
    `workers * chunks_per_worker` chunks of `batch` runs are timed end to end.
    """
    from jaxtether.montecarlo import MonteCarloConfig, Normal
    from jaxtether.montecarlo.cluster import dask_client, run_chunks_dask

    num_chunks = workers * chunks_per_worker
    config = MonteCarloConfig(
        mission=_mission(orbits),
        num_modes=num_modes,
        num_runs=batch * num_chunks,
        batch_size=batch,
        chunk_size=batch,
        num_saves=241,
        trace_points=121,
        seed=0,
        uncertainties={"pitch_deg": Normal(0.0, float(np.degrees(0.01)))},
    )
    client, cluster = dask_client(workers=workers)
    try:
        client.run(_warm_worker, config)
        results = {}
        start = time.perf_counter()
        run_chunks_dask(config, range(num_chunks), results.__setitem__, client)
        wall = time.perf_counter() - start
    finally:
        client.close()
        cluster.close()
    assert len(results) == num_chunks
    return {"runs_per_s": batch * num_chunks / wall, "wall_s": wall, "workers": workers}


def _model_and_states(num_modes, count, orbits):
    import jaxtether as jt
    from jaxtether import cases
    from jaxtether.montecarlo import Normal, sample
    from jaxtether.montecarlo.sampling import apply_inputs

    case = cases.fig2a(num_modes)
    model = jt.ModalModel(case.system, case.orbit, case.law)
    draws = sample({"pitch_deg": Normal(0.0, float(np.degrees(0.01)))}, 0, np.arange(count))
    states = [
        apply_inputs(model, case.initial_state, {"pitch_deg": draws["pitch_deg"][i]})[1]
        for i in range(count)
    ]
    return model, states, orbits * float(case.orbit.period)


def time_jit_loop(num_modes, count, orbits):
    from jaxtether.simulate import solve

    model, states, duration = _model_and_states(num_modes, count, orbits)
    solve(model, states[0], duration, num_saves=241).pitch.block_until_ready()
    start = time.perf_counter()
    for state in states:
        solve(model, state, duration, num_saves=241).pitch.block_until_ready()
    return {"runs_per_s": count / (time.perf_counter() - start)}


def time_scipy_loop(num_modes, count, orbits):
    import equinox as eqx
    import jax
    import jax.numpy as jnp
    from scipy.integrate import solve_ivp

    model, states, duration = _model_and_states(num_modes, count, orbits)
    field = jax.jit(lambda t, y: model.vector_field(t, y))
    static_strain = eqx.filter_jit(lambda pitch, roll: model.static_strain(0.0, pitch, roll))

    def fun(t, y):
        return np.asarray(field(jnp.asarray(t), jnp.asarray(y)))

    def initial(state):
        strain = static_strain(state.pitch, state.roll)
        return np.asarray(model.pack(state.coordinates(strain), state.velocities()))

    fun(0.0, initial(states[0]))
    evaluations = 0
    start = time.perf_counter()
    for state in states:
        solution = solve_ivp(
            fun,
            (0.0, duration),
            initial(state),
            method="DOP853",
            rtol=1e-8,
            atol=1e-8,
            t_eval=np.linspace(0.0, duration, 241),
        )
        assert solution.success, solution.message
        evaluations += solution.nfev
    elapsed = time.perf_counter() - start
    return {"runs_per_s": count / elapsed, "evaluations_per_run": evaluations / count}


def _child(arguments):
    # Runs in a subprocess that started with two XLA host devices.
    import jax

    result = time_vmap(arguments.num_modes, arguments.batch, arguments.orbits, devices=2)
    result["devices"] = len(jax.local_devices())
    print("RESULT " + json.dumps(result))


def time_two_devices(num_modes, batch, orbits):
    command = [sys.executable, __file__, "--child", f"--num-modes={num_modes}"]
    command += [f"--batch={batch}", f"--orbits={orbits}"]
    return host_devices_result(command, 2)


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as file:
            names = [line.split(":", 1)[1].strip() for line in file if "model name" in line]
        cpu = names[0] if names else cpu
    except OSError:
        pass
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return f"{cpu}, {os.cpu_count()} logical cores, load average {load:.1f} at start"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modes", type=int, nargs="+", default=[2, 4])
    parser.add_argument("--batch", type=int, default=16)
    parser.add_argument("--loop", type=int, default=4)
    parser.add_argument("--scipy", type=int, default=1)
    parser.add_argument("--orbits", type=float, default=6.0)
    parser.add_argument("--no-devices", action="store_true")
    parser.add_argument("--child", action="store_true")
    parser.add_argument("--num-modes", type=int, default=2)
    parser.add_argument("--json", help="also write the numbers to this file")
    arguments = parser.parse_args(argv)
    import jaxtether  # noqa: F401  (enables float64)

    if arguments.child:
        return _child(arguments)
    described = machine()  # the load average before the runs, as the label says
    print(f"Machine: {described}; JAX {__import__('jax').__version__}.", flush=True)
    rows = []
    for num_modes in arguments.modes:
        vmap = time_vmap(num_modes, arguments.batch, arguments.orbits)
        print(f"N = {num_modes}: vmap {vmap}", flush=True)
        loop = time_jit_loop(num_modes, arguments.loop, arguments.orbits)
        print(f"N = {num_modes}: jit loop {loop}", flush=True)
        scipy = time_scipy_loop(num_modes, arguments.scipy, arguments.orbits)
        print(f"N = {num_modes}: SciPy loop {scipy}", flush=True)
        two = (
            None
            if arguments.no_devices
            else time_two_devices(num_modes, arguments.batch, arguments.orbits)
        )
        print(f"N = {num_modes}: two devices {two}", flush=True)
        dask = time_dask(num_modes, arguments.batch, arguments.orbits)
        print(f"N = {num_modes}: Dask, 2 worker processes {dask}", flush=True)
        rows.append((num_modes, vmap, loop, scipy, two, dask))
    print()
    print(
        f"Fig. 2(a), {arguments.orbits:g} orbits, Dopri8, rtol = atol = 1e-8; batch "
        f"{arguments.batch}; runs per second (higher is better)."
    )
    print()
    print(
        "| N | vmap batch | vmap, 2 host devices | Dask, 2 processes | jit loop "
        "| SciPy loop (DOP853) | vmap / SciPy | Dask / SciPy | vmap compile (s) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for num_modes, vmap, loop, scipy, two, dask in rows:
        two_text = "-" if two is None else f"{two['runs_per_s']:.3f}"
        print(
            f"| {num_modes} | {vmap['runs_per_s']:.3f} | {two_text} | {dask['runs_per_s']:.3f} "
            f"| {loop['runs_per_s']:.3f} | {scipy['runs_per_s']:.4f} "
            f"| {vmap['runs_per_s'] / scipy['runs_per_s']:.0f}x "
            f"| {dask['runs_per_s'] / scipy['runs_per_s']:.0f}x | {vmap['compile_s']:.0f} |"
        )
    if arguments.json:
        record = dict(
            machine=described,
            arguments=vars(arguments),
            rows=[
                dict(
                    num_modes=n,
                    vmap=vmap,
                    jit_loop=loop,
                    scipy_loop=scipy,
                    two_devices=two,
                    dask=dask,
                )
                for n, vmap, loop, scipy, two, dask in rows
            ],
        )
        with open(arguments.json, "w") as file:
            json.dump(record, file, indent=2)


if __name__ == "__main__":
    main()
