"""Helpers shared by the measured sections (`section_*.py`) and the page writer (`page.py`).

Paths of the results and the page, the description of the machine, the timers, the
Fig. 2(a) set-up with its reference solve and errors, the runner of the benchmark scripts
that measure in a fresh process (also one started with several XLA host devices), the
split of a vmapped batch over host devices, and the choice of the fastest accurate row.
"""

import functools
import json
import os
import pathlib
import platform
import statistics
import subprocess
import sys
import tempfile
import time

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

import jaxtether as jt
from jaxtether import cases

ROOT = pathlib.Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
PAGE = ROOT / "docs" / "benchmarks.md"
NUM_SAVES = 1201


def machine() -> str:
    """The machine, the library versions and the load average now."""
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return (
        f"{platform.machine()} {platform.processor() or ''} {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, jax {jax.__version__}, "
        f"diffrax {diffrax.__version__}; load average {load:.1f}"
    )


def timed(function, repeats=3):
    """Median wall time (s) of `function()` after one warm-up call, and its last value."""
    value = function()
    jax.block_until_ready(value)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        value = function()
        jax.block_until_ready(value)
        times.append(time.perf_counter() - start)
    return statistics.median(times), value


def best_of(function, repeats=5):
    """Shortest wall time (s) of `function()` over `repeats` calls after a warm-up."""
    value = jax.block_until_ready(function())
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        value = jax.block_until_ready(function())
        best = min(best, time.perf_counter() - start)
    return best, value


def fig2a_setup(num_modes=4):
    """The Fig. 2(a) case, its model and the duration of its run (s)."""
    case = cases.fig2a(num_modes=num_modes)
    model = jt.ModalModel(case.system, case.orbit, case.law)
    duration = case.orbits * float(case.orbit.period)
    return case, model, duration


def run_solve(model, state, duration, solver, rtol, num_saves=NUM_SAVES, max_steps=400_000):
    """`jaxtether.solve` with `atol = rtol`, the tolerance the sections sweep."""
    return jt.solve(
        model,
        state,
        duration,
        num_saves=num_saves,
        solver=solver,
        rtol=rtol,
        atol=rtol,
        max_steps=max_steps,
    )


def reference_fig2a():
    """Fig. 2(a), N = 4, by Dopri8 at rtol = atol = 1e-12: what errors are measured from."""
    case, model, duration = fig2a_setup()
    return run_solve(model, case.initial_state, duration, diffrax.Dopri8(), 1e-12)


def errors(result, reference):
    """Largest pitch difference (deg) and largest B1 difference (m) over the saves."""
    pitch = float(np.max(np.abs(np.asarray(result.pitch_deg) - np.asarray(reference.pitch_deg))))
    b1 = float(np.max(np.abs(np.asarray(result.in_plane[:, 0] - reference.in_plane[:, 0]))))
    return pitch, b1


def script_section(script, *options):
    """Run another benchmark script in a fresh process; return the JSON it writes."""
    with tempfile.TemporaryDirectory() as folder:
        path = pathlib.Path(folder) / "out.json"
        subprocess.run(
            [sys.executable, str(ROOT / "benchmarks" / script), *options, "--json", str(path)],
            check=True,
        )
        return json.loads(path.read_text())


EVALUATIONS_PER_STEP = {"dopri8": 13, "rk4": 4}
"""New evaluations of the vector field per step (first same as last): diffrax's Dopri8 has
14 stages, the classical pair 5 (docs/integrators.md, eq. I2); counted with a host
callback on a small problem."""


def fastest_below(rows, threshold=1e-3):
    """The fastest of `rows` whose pitch error is below `threshold` (deg), or None."""
    accurate = [row for row in rows if row["pitch_error_deg"] < threshold]
    return min(accurate, key=lambda row: row["wall_s"]) if accurate else None


def host_devices_result(command, devices):
    """Run `command` (an argv list) in a process started with `devices` XLA host devices.

    The flag must be set before JAX starts, hence a fresh process; it also slows a
    one-device program in the same process, so the one-device rows are measured here.
    **Returns:** the JSON of the last line of its output that starts with `RESULT `.
    """
    environment = dict(os.environ)
    environment["XLA_FLAGS"] = (
        environment.get("XLA_FLAGS", "") + f" --xla_force_host_platform_device_count={devices}"
    ).strip()
    output = subprocess.run(
        command, env=environment, capture_output=True, text=True, check=True
    ).stdout
    line = [line for line in output.splitlines() if line.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT ") :])


def split_over_devices(batched, devices):
    """`batched(model, *arrays)`, a `vmap` over the arrays, split over `devices` devices.

    As `jaxtether montecarlo --devices K` splits its batches: `jax.shard_map` over the
    arrays' leading axis, each device running `batched` on its slice (no communication).
    **Returns:** `(run, place)`: the compiled `run(model, *arrays)`, and `place(array)`,
    which puts an array on the devices, split the same way.
    """
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    mesh = Mesh(np.array(jax.local_devices()[:devices]), ("runs",))
    split = PartitionSpec("runs")

    @eqx.filter_jit
    def run(model, *arrays):
        return jax.shard_map(
            functools.partial(batched, model),
            mesh=mesh,
            in_specs=(split,) * len(arrays),
            out_specs=split,
            check_vma=False,  # no value is shared between the devices
        )(*arrays)

    def place(array):
        return jax.device_put(jnp.asarray(array), NamedSharding(mesh, split))

    return run, place
