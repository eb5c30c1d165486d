"""Process set-up shared by every command: equinox's error mode, JAX's compilation cache
and, for `jaxtether montecarlo --devices K`, the host devices.

Every command line (`jaxtether reproduce`, `run`, `montecarlo`, `optimise`) calls
`configure` once, first thing, before it imports the simulation stack: so this module
imports neither equinox nor anything that does at import time.

**Error mode.** Compiled code that holds a host callback is never written to JAX's
persistent cache, and equinox's runtime checks (`equinox.error_if`, used by diffrax) are
such callbacks unless equinox's public environment variable `EQX_ON_ERROR` is `"nan"`:
then a failed check returns NaN instead of raising. Equinox reads the variable once, when
it is first imported, so it has to be set before that. Nothing is lost: `simulate` turns
a failed or non-finite solve into a readable `SimulationError`, and a Monte Carlo run
with NaN is recorded as failed.

**XLA flags.** XLA's CPU backend compiles a solve about 40 % faster with its elemental
emitter for fusions than with its MLIR fusion emitters, and the program runs as fast,
with the same float64 arithmetic (`benchmarks/compile_flags.py`). Its scheduler for
concurrency runs a solve's independent kernels on a second thread: the closed-loop and
drag solves then keep two cores busy, and the closed loop runs slower in wall time
(`benchmarks/cpu_scheduler.py`); scheduled in order, every solve runs on one core with
bit-for-bit the same results. The commands ask for both (`request_xla_flags`).

**Stored solves.** The persistent cache saves the compile, not the trace that has to come
before the look-up; `jaxtether.persisted` stores the traced program of each solve beside
it, so that a warm command skips the trace too (same numbers, bit for bit).
"""

import os
import pathlib
import sys

CACHE_ENVIRONMENT_VARIABLE = "JAXTETHER_CACHE_DIR"
STORED_SOLVES_ENVIRONMENT_VARIABLE = "JAXTETHER_STORED_SOLVES"
"""Set to `0` to trace every solve again while keeping the compilation cache."""


def default_cache_directory() -> pathlib.Path:
    """`$JAXTETHER_CACHE_DIR`, else `$XDG_CACHE_HOME/jaxtether/jax` (`~/.cache/jaxtether/jax`)."""
    directory = os.environ.get(CACHE_ENVIRONMENT_VARIABLE)
    if directory is None:
        base = os.environ.get("XDG_CACHE_HOME", os.path.join(os.path.expanduser("~"), ".cache"))
        directory = os.path.join(base, "jaxtether", "jax")
    return pathlib.Path(directory)


def errors_as_nan() -> bool:
    """Ask equinox to return NaN from failed runtime checks (`EQX_ON_ERROR=nan`).

    **Returns:** whether the mode is in effect: `False` when equinox was already imported
    in this process with another mode (a Python session that calls a command's `main`
    after using the package); then equinox keeps the mode it read, the results are the
    same, and only the solves with runtime checks miss the persistent cache.
    """
    if "equinox" in sys.modules:
        return os.environ.get("EQX_ON_ERROR") == "nan"
    os.environ["EQX_ON_ERROR"] = "nan"
    return True


def enable_compilation_cache(directory: str | os.PathLike | None = None) -> pathlib.Path:
    """Turn on JAX's persistent compilation cache, so a second run skips the compile.

    The directory is `directory`, else `default_cache_directory()`.
    """
    import jax

    path = default_cache_directory() if directory is None else pathlib.Path(directory)
    path.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(path))
    # Cache every compilation: the solve's compile is seconds, the lookup milliseconds.
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    return path


XLA_CPU_FLAGS = (
    # The elemental emitter for fusions: cold compiles 0.60-0.70x (compile_flags.py).
    "--xla_cpu_use_fusion_emitters=false",
    # Operations in order on one thread: the closed-loop solve 0.58x the wall time on
    # one core instead of two; the drag solve and a vmapped batch, which also kept a
    # second core busy, 1.11x and 0.99x the wall time at 0.56x and 0.69x the CPU time;
    # every result bit for bit the same (cpu_scheduler.py).
    "--xla_cpu_enable_concurrency_optimized_scheduler=false",
)
XLA_FLAGS_JAXLIB = ("0", "10")
"""The jaxlib release (major, minor) the flags were measured on; XLA aborts the process
on a flag it does not know, so no other release is given them."""


def request_xla_flags() -> tuple[str, ...]:
    """Add the flags of `XLA_CPU_FLAGS` to `XLA_FLAGS`, for JAX to read when it starts.

    Measured on jaxlib 0.10.2, 2-core machine: Fig. 2(a) at N = 2 compiles in 5.2-5.4 s
    instead of 8.7-8.9 s and runs in the same 0.07 s, its pitch within 1.3e-15 rad
    (`benchmarks/compile_flags.py`); the closed-loop Fig. 2(a) run takes 0.9-1.0 s on one
    core instead of 1.6-2.4 s on two, bit for bit the same (`benchmarks/cpu_scheduler.py`).
    **Returns** the flags added: none for another jaxlib release than `XLA_FLAGS_JAXLIB`,
    and none whose option `XLA_FLAGS` already names (the user's choice stands). They take
    effect only if JAX has not started in this process (no array made or program compiled
    yet); the processes this one starts inherit them.
    """
    from importlib import metadata

    try:
        release = tuple(metadata.version("jaxlib").split(".")[:2])
    except metadata.PackageNotFoundError:
        return ()
    if release != XLA_FLAGS_JAXLIB:
        return ()
    flags = os.environ.get("XLA_FLAGS", "")
    added = tuple(flag for flag in XLA_CPU_FLAGS if flag.split("=")[0] not in flags)
    if added:
        os.environ["XLA_FLAGS"] = " ".join([flags, *added]).strip()
    return added


HOST_DEVICE_FLAG = "--xla_force_host_platform_device_count"


def request_host_devices(count: int) -> bool:
    """Ask JAX for `count` CPU (host) devices, before it starts, so that a batch can be
    split over the cores of one process (`jaxtether montecarlo --devices K`).

    JAX makes its CPU devices once, at its first operation, from its public option
    `jax_num_cpu_devices` (or from `XLA_FLAGS=--xla_force_host_platform_device_count=K`);
    by default it makes one, whatever the number of cores. **Returns** whether the
    request was made: `False` for `count <= 1`, when `XLA_FLAGS` already names a count
    (the user's choice stands), or when JAX has already started in this process (a Python
    session that calls a command's `main` after using JAX; then the devices are what they
    are, and `jaxtether.montecarlo.runner.local_mesh` refuses a count it does not see).
    Other platforms' devices (GPUs) are not affected.
    """
    if count <= 1 or HOST_DEVICE_FLAG in os.environ.get("XLA_FLAGS", ""):
        return False
    import jax

    try:
        jax.config.update("jax_num_cpu_devices", count)
    except RuntimeError:  # JAX has started: its devices are fixed
        return False
    return True


def configure(cache: bool = True, directory: str | os.PathLike | None = None) -> None:
    """The set-up of a command: with `cache`, the NaN error mode, the persistent cache
    and the stored traced solves (`jaxtether.persisted`, in the cache's `traces/`
    folder; off with `JAXTETHER_STORED_SOLVES=0`).

    `cache=False` (`--no-cache`) leaves all three as they are: equinox raises from
    runtime checks and nothing is read from or written to the cache. Either way the
    XLA flags are requested (`request_xla_flags`).
    """
    request_xla_flags()
    if cache:
        nan_mode = errors_as_nan()
        path = enable_compilation_cache(directory)
        if nan_mode and os.environ.get(STORED_SOLVES_ENVIRONMENT_VARIABLE, "1") != "0":
            # Traced solves beside the compiled ones (jaxtether.persisted); only in the
            # NaN mode, whose programs hold no host callback and so can be exported.
            from . import persisted

            persisted.enable(path / "traces")
