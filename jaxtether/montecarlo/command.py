"""Command line: `jaxtether montecarlo CONFIG --out DIR` (entry point `main(argv)`)."""

import argparse
import sys

from .. import runtime


def build_parser(parser: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    """Add the Monte Carlo arguments to `parser` (a new one if `None`).

    Under `jaxtether montecarlo` the top-level `jaxtether --no-cache` governs the
    compilation cache; a stand-alone parser gets its own `--no-cache`.
    """
    standalone = parser is None
    if standalone:
        parser = argparse.ArgumentParser(
            prog="jaxtether montecarlo",
            description="Run (or resume) a Monte Carlo study from a TOML config.",
        )
    parser.add_argument("config", help="TOML config (see docs/montecarlo.md)")
    parser.add_argument("--out", required=True, help="output directory; rerun to resume")
    parser.add_argument(
        "--backend", choices=("local", "dask"), default="local", help="default: local"
    )
    parser.add_argument(
        "--scheduler", default=None, help="Dask scheduler address (default: a LocalCluster)"
    )
    parser.add_argument("--workers", type=int, default=2, help="LocalCluster workers")
    parser.add_argument(
        "--threads",
        action="store_true",
        help="LocalCluster workers as threads of this process (share its compilation)",
    )
    parser.add_argument(
        "--devices",
        type=int,
        default=1,
        help="local JAX devices each batch is split over (default 1); on CPU the command "
        "makes K host devices (more than the cores gains nothing)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    if standalone:
        parser.add_argument(
            "--no-cache", action="store_true", help="no persistent JAX compilation cache"
        )
    return parser


def run(arguments) -> int:
    """Run the study described by parsed `arguments`; returns the exit status.

    The caller sets up the process first (`jaxtether.runtime.configure`).
    """
    if arguments.backend == "local":
        # Before anything starts JAX (loading the config makes arrays): its CPU devices
        # are made once, at its first operation.
        runtime.request_host_devices(arguments.devices)
    from .config import load_config
    from .report import write_report
    from .study import run_montecarlo, study_mesh

    try:
        config = load_config(arguments.config)
    except (OSError, ValueError) as error:
        print(f"{arguments.config}: {error}", file=sys.stderr)
        return 2
    try:  # before --out is made: a bad --devices writes nothing
        study_mesh(config, arguments.backend, arguments.devices)
    except ValueError as error:
        print(f"{arguments.config}: {error}", file=sys.stderr)
        return 2
    from ..io.safety import OutputError, check_writable_output_dir

    try:
        check_writable_output_dir(arguments.out)
        run_montecarlo(
            config,
            arguments.out,
            backend=arguments.backend,
            scheduler=arguments.scheduler,
            workers=arguments.workers,
            processes=not arguments.threads,
            devices=arguments.devices,
            progress=not arguments.no_progress,
        )
        statistics = write_report(config, arguments.out)
    except OutputError as error:
        print(error, file=sys.stderr)
        return 2
    except (ValueError, RuntimeError) as error:  # a damaged or foreign --out, bad devices
        print(
            f"{arguments.out}: {error}" if str(arguments.out) not in str(error) else error,
            file=sys.stderr,
        )
        return 2
    outcomes = statistics["outcomes"]
    rows = {row["quantity"]: row for row in statistics["percentiles"]}
    pitch = rows.get("peak_pitch_deg", {})
    files = ", ".join(["statistics.json", *statistics["files"]])
    print(
        f"{outcomes['runs']} runs ({outcomes['succeeded']} succeeded; results "
        f"{outcomes['results']}); peak |pitch| median {pitch.get('p50', float('nan')):.2f} "
        f"deg, 95th percentile {pitch.get('p95', float('nan')):.2f} deg over the "
        f"{outcomes['in_statistics']} usable runs. Wrote {files} in {arguments.out}."
    )
    if "success" in statistics:
        success = statistics["success"]
        print(
            f"Success: {success['successes']} of {success['runs']} runs "
            f"({100 * success['probability']:.1f} %, 95 % interval "
            f"{100 * success['wilson95_low']:.1f}-{100 * success['wilson95_high']:.1f} %); "
            f"failures by bound {success['failures']}."
        )
    if outcomes["in_statistics"] == 0:
        print(
            f"{arguments.out}: no run is usable (none succeeded and is physically possible), "
            "so no fan chart or histograms were written; see summary.parquet (columns "
            "result, physical) and the config's uncertain inputs.",
            file=sys.stderr,
        )
    if outcomes["not_physical"]:
        print(impossible_runs_warning(outcomes), file=sys.stderr)
    return 0


def impossible_runs_warning(outcomes: dict) -> str:
    """The warning for a study with physically impossible runs, naming the flags raised.

    `outcomes` is `statistics.outcome_counts`' dict; only the flags some run raised are
    named, each with its count of runs (a run can raise several).
    """
    raised = {name: count for name, count in outcomes["not_physical_by_flag"].items() if count}
    columns = "summary.parquet column physical = false"
    if raised:  # a study stored without the flag columns has only `physical`
        flags = ", ".join(f"{name}: {count}" for name, count in raised.items())
        columns = f"{flags}; {columns} and {', '.join(raised)} = true"
    return (
        f"WARNING: {outcomes['not_physical']} of {outcomes['runs']} runs are physically "
        f"impossible ({columns}); they are left out of the statistics and plots."
    )


def main(argv=None) -> int:
    """`jaxtether montecarlo CONFIG --out DIR [...]`."""
    arguments = build_parser().parse_args(argv)
    runtime.configure(cache=not arguments.no_cache)
    return run(arguments)


if __name__ == "__main__":
    raise SystemExit(main())
