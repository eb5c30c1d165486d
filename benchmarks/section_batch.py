"""Section `batch`: runs per second of one jitted `vmap` of `jaxtether.solve` against the
batch size, on one device and split over two host devices.

The two-device rows split each batch with `jax.shard_map` as `jaxtether montecarlo
--devices 2` does; they are measured by this file run as a script in a subprocess
started with `XLA_FLAGS=--xla_force_host_platform_device_count=2` (the flag must be set
before JAX starts): `python benchmarks/section_batch.py --devices 2 --json PATH`.
"""

import argparse
import json
import os
import sys

import equinox as eqx
import jax
import jax.numpy as jnp
from common import fig2a_setup, host_devices_result, split_over_devices, timed

import jaxtether as jt
from jaxtether.simulate import DEFAULT_RTOL

SIZES = (1, 16, 64, 256)


def _one(duration):
    def one(model, pitch):
        state = jt.TetherState(model.system.num_modes, pitch=pitch)
        return jt.solve(model, state, duration, num_saves=101).pitch

    return one


def _rows(devices, sizes):
    case, model, _ = fig2a_setup()
    duration = float(case.orbit.period)  # one orbit per run keeps 256 runs affordable
    batched = jax.vmap(_one(duration), in_axes=(None, 0))
    if devices > 1:
        batch, place = split_over_devices(batched, devices)
    else:
        batch, place = eqx.filter_jit(batched), jnp.asarray
    rows = []
    for size in sizes:
        pitches = place(jnp.linspace(-0.02, 0.02, size))
        wall, _ = timed(lambda: batch(model, pitches), repeats=1 if size >= 64 else 3)
        rows.append(dict(batch=size, wall_s=wall, runs_per_s=size / wall))
        print(devices, "device(s):", rows[-1], flush=True)
    return rows


def measure(sizes=SIZES) -> dict:
    """vmapped batch throughput: runs per second at batch sizes 1, 16, 64, 256."""
    rows = _rows(1, sizes)
    even = [str(size) for size in sizes if size % 2 == 0]  # batch 1 does not split
    command = [sys.executable, os.path.abspath(__file__), "--devices", "2", "--sizes"]
    results = host_devices_result(command + even, 2)
    two = {row["batch"]: row for row in results}
    for row in rows:
        row["two_devices"] = two.get(row["batch"])
    return dict(rows=rows, orbits=1.0, rtol=DEFAULT_RTOL)


def render(data) -> list[str]:
    """The section's lines on the page, ending with a blank line."""
    lines = [
        "## vmapped batch throughput",
        "",
        f"Machine: {data['machine']}.",
        "",
        f"Fig. 2(a), N = 4, {data['orbits']:g} orbit per run, Dopri8 at rtol = "
        f"{data['rtol']:.0e}, initial pitch spread over +-0.02 rad; one jitted `vmap` "
        "of `jaxtether.solve` per batch, after compilation. Two host devices: the same "
        "batch split in two by `jax.shard_map` (as `jaxtether montecarlo --devices 2`), "
        "in a process started with `XLA_FLAGS=--xla_force_host_platform_device_count=2`.",
        "",
        "| batch | wall (s) | runs / s | runs / s relative to batch 1 "
        "| 2 host devices: runs / s | relative to batch 1 on one device |",
        "|---|---|---|---|---|---|",
    ]
    single = data["rows"][0]["runs_per_s"]
    for row in data["rows"]:
        two = row.get("two_devices")
        lines.append(
            f"| {row['batch']} | {row['wall_s']:.2f} | {row['runs_per_s']:.2f} | "
            f"{row['runs_per_s'] / single:.1f} | "
            f"{'-' if two is None else format(two['runs_per_s'], '.2f')} | "
            f"{'-' if two is None else format(two['runs_per_s'] / single, '.1f')} |"
        )
    lines.append("")
    return lines


def _child(argv=None) -> int:
    parser = argparse.ArgumentParser(description="two-device rows of the batch section")
    parser.add_argument("--devices", type=int, required=True)
    parser.add_argument("--sizes", type=int, nargs="+", required=True)
    arguments = parser.parse_args(argv)
    assert len(jax.local_devices()) >= arguments.devices, jax.local_devices()
    print("RESULT " + json.dumps(_rows(arguments.devices, arguments.sizes)))
    return 0


if __name__ == "__main__":
    raise SystemExit(_child())
