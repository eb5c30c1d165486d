"""Command line: `jaxtether reproduce CASE --out DIR`."""

import argparse
import os
import pathlib
import sys
import time


def enable_compilation_cache(directory: str | None = None) -> pathlib.Path:
    """Turn on JAX's persistent compilation cache, so a second run skips the compile.

    The directory is `directory`, else `$JAXTETHER_CACHE_DIR`, else
    `$XDG_CACHE_HOME/jaxtether/jax` (default `~/.cache/jaxtether/jax`).
    """
    import jax

    if directory is None:
        directory = os.environ.get("JAXTETHER_CACHE_DIR")
    if directory is None:
        base = os.environ.get("XDG_CACHE_HOME", os.path.join(os.path.expanduser("~"), ".cache"))
        directory = os.path.join(base, "jaxtether", "jax")
    path = pathlib.Path(directory)
    path.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(path))
    # Cache every compilation: the solve's compile is seconds, the lookup milliseconds.
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    return path


def errors_as_nan() -> None:
    """Make equinox's runtime checks return NaN instead of raising through a callback.

    Compiled code that holds a host callback is never written to JAX's persistent
    cache, and diffrax's runtime checks (`equinox.error_if`) are such callbacks. Equinox
    reads `EQX_ON_ERROR` once, at import, so the command line sets both the variable
    and the value equinox already read, before anything is traced. Nothing is lost:
    `simulate` turns a failed or non-finite solve into a readable `SimulationError`.
    """
    import equinox._errors

    os.environ["EQX_ON_ERROR"] = "nan"
    equinox._errors.EQX_ON_ERROR = "nan"


def _reproduce(arguments) -> int:
    from . import cases, io, plotting, simulate

    if arguments.case not in cases.CASES:
        known = ", ".join(sorted(cases.CASES))
        print(f"unknown case {arguments.case!r}; known cases: {known}", file=sys.stderr)
        return 2
    case = cases.CASES[arguments.case](num_modes=arguments.num_modes)
    out = pathlib.Path(arguments.out)
    out.mkdir(parents=True, exist_ok=True)
    print(
        f"{case.title}: simulating {case.orbits:g} orbits, N = {case.system.num_modes} modes "
        "per plane ...",
        flush=True,
    )
    start = time.perf_counter()
    result = simulate(
        case.system,
        case.orbit,
        case.law,
        case.initial_state,
        orbits=case.orbits,
        num_saves=arguments.saves,
    )
    wall = time.perf_counter() - start
    stem = out / case.name
    io.write_csv(result, stem.with_suffix(".csv"))
    plotting.plot_in_plane(result, stem.with_suffix(".png"), title=case.title)
    pitch = io.extrema(result, result.pitch_deg)
    first_mode = io.extrema(result, result.in_plane[:, 0])
    summary = {
        "case": case.name,
        "title": case.title,
        "paper": case.paper,
        "max_abs_pitch_deg": pitch,
        "max_abs_B1_m": first_mode,
        "final_pitch_deg": float(result.pitch_deg[-1]),
        "final_length_m": float(result.length[-1]),
        "num_modes": case.system.num_modes,
        "num_steps": int(result.num_steps),
        "num_rejected_steps": int(result.num_rejected_steps),
        "wall_time_s": wall,
    }
    io.write_summary(summary, stem.with_suffix(".json"))
    side = "ahead of" if pitch["value"] < 0 else "behind"
    print(
        f"{case.title}. Over {case.orbits:g} orbits the tether grows from "
        f"{float(result.length[0]) / 1e3:.1f} km to {float(result.length[-1]) / 1e3:.1f} km. "
        f"|pitch| peaks at {pitch['abs_value']:.2f} deg ({pitch['value']:+.2f} deg, the "
        f"subsatellite {side} the local vertical) at {pitch['orbits']:.2f} orbits and "
        f"ends at {summary['final_pitch_deg']:+.2f} deg; |B1| peaks at "
        f"{first_mode['abs_value']:.1f} m at {first_mode['orbits']:.2f} orbits. The paper: "
        f"{case.paper}. Solver: {summary['num_steps']} steps "
        f"({summary['num_rejected_steps']} rejected), {wall:.1f} s wall time including "
        f"compilation. Wrote {stem}.png, .csv, .json."
    )
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="jaxtether",
        description="Deployment dynamics of tethered two-body systems (Modi & Misra 1979).",
    )
    parser.add_argument(
        "--no-cache",
        action="store_true",
        help="do not use JAX's persistent compilation cache "
        "(default: on, in $JAXTETHER_CACHE_DIR or ~/.cache/jaxtether/jax)",
    )
    commands = parser.add_subparsers(dest="command", required=True)
    reproduce = commands.add_parser(
        "reproduce", help="reproduce one of the paper's cases: figure, CSV and JSON"
    )
    reproduce.add_argument("case", help="case name, e.g. fig2a")
    reproduce.add_argument("--out", required=True, help="output directory (created if missing)")
    reproduce.add_argument(
        "--num-modes", type=int, default=4, help="sine modes per plane, N (default 4)"
    )
    reproduce.add_argument(
        "--saves", type=int, default=1201, help="saved time points, ends included (default 1201)"
    )
    arguments = parser.parse_args(argv)
    if not arguments.no_cache:
        errors_as_nan()
        enable_compilation_cache()
    if arguments.command == "reproduce":
        return _reproduce(arguments)
    parser.error(f"unknown command {arguments.command}")
    return 2


if __name__ == "__main__":
    raise SystemExit(main())
