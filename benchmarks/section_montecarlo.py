"""Section `montecarlo`: Monte Carlo runs per second, vmapped batch against a jit loop, a
SciPy loop and Dask (measured by `montecarlo_throughput.py` in a fresh process)."""

from common import script_section


def measure() -> dict:
    """Monte Carlo throughput: vmapped batch vs jit loop vs SciPy loop (N = 2, 4)."""
    return script_section("montecarlo_throughput.py")


def render(data) -> list[str]:
    """The section's lines on the page, ending with a blank line."""
    arguments = data["arguments"]
    lines = [
        "## Monte Carlo throughput",
        "",
        f"Machine: {data['machine']}.",
        "",
        f"`benchmarks/montecarlo_throughput.py`: Fig. 2(a), {arguments['orbits']:g} "
        f"orbits, Dopri8 at rtol = atol = 1e-8, a batch of {arguments['batch']} runs "
        "with uncertain initial pitch; runs per second (higher is better). The SciPy "
        "loop is `solve_ivp` (DOP853, same tolerances) calling the jitted vector field.",
        "",
        "| N | vmap batch, 1 process | vmap, 2 host devices | Dask, 2 worker processes "
        "| jit loop | SciPy loop | vmap / SciPy | 2 devices / SciPy | Dask / SciPy "
        "| vmap / jit loop |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in data["rows"]:
        two, dask = row["two_devices"], row.get("dask")
        scipy = row["scipy_loop"]["runs_per_s"]
        lines.append(
            f"| {row['num_modes']} | {row['vmap']['runs_per_s']:.3f} | "
            f"{'-' if two is None else format(two['runs_per_s'], '.3f')} | "
            f"{'-' if dask is None else format(dask['runs_per_s'], '.3f')} | "
            f"{row['jit_loop']['runs_per_s']:.3f} | {scipy:.4f} | "
            f"{row['vmap']['runs_per_s'] / scipy:.0f}x | "
            f"{'-' if two is None else format(two['runs_per_s'] / scipy, '.0f') + 'x'} | "
            f"{'-' if dask is None else format(dask['runs_per_s'] / scipy, '.0f') + 'x'} | "
            f"{row['vmap']['runs_per_s'] / row['jit_loop']['runs_per_s']:.2f}x |"
        )
    lines += [
        "",
        "The Dask figure is a LocalCluster of two single-threaded worker processes on "
        "this 2-core machine, each running whole vmapped chunks (compile excluded: each "
        "worker ran one chunk first). The two host devices are one process whose batch "
        "`jax.shard_map` splits in two (`jaxtether montecarlo --devices 2`, which makes "
        "the two host devices itself), measured in a subprocess started with "
        "`XLA_FLAGS=--xla_force_host_platform_device_count=2`, the same two devices.",
        "",
    ]
    return lines
