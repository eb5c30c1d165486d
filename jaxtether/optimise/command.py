"""`jaxtether optimise CONFIG --out DIR`: a whole deployment-law design from a TOML config."""

import argparse
import json
import pathlib
import sys

RECORD = "design.json"
"""The file in `--out` that names the design its history belongs to (the fingerprint)."""


def build_parser(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    parser.add_argument("config", help="TOML config (docs/optimisation.md)")
    parser.add_argument("--out", required=True, help="output directory (created if missing)")
    parser.add_argument(
        "--iterations", type=int, help="override [optimiser] iterations (a whole number >= 0)"
    )
    return parser


def _fail(message: str) -> int:
    print(f"jaxtether optimise: {message}", file=sys.stderr)
    return 2


def _check_resume(out: pathlib.Path, config) -> str | None:
    """Refuse to resume into an `--out` whose history belongs to another design."""
    history = out / config.history
    record_path = out / RECORD
    if not history.exists():
        return None
    try:
        record = json.loads(record_path.read_text())
        stored = record["fingerprint"]
    except (OSError, ValueError, KeyError, TypeError):
        return (
            f"--out {out}: holds {config.history} but no readable {RECORD}, so it cannot be "
            "checked to belong to this config; use a new --out directory or delete "
            f"{history} to start afresh."
        )
    if stored != config.fingerprint:
        return (
            f"--out {out}: holds the history of a different design (another config or "
            f"mission: {record.get('config', '?')}); use a new --out directory, or delete "
            f"{history} to start this design afresh."
        )
    return None


def run(arguments) -> int:
    """Run the parsed command; returns the exit status (0 ok, 2 bad input)."""
    from .config import ConfigError, build, load

    if arguments.iterations is not None and arguments.iterations < 0:
        return _fail(f"--iterations {arguments.iterations}: give a whole number >= 0.")
    out = pathlib.Path(arguments.out)
    try:
        config = build(load(arguments.config), arguments.config)
    except ConfigError as error:
        # Reported before anything is traced, compiled or written.
        return _fail(str(error))
    problem = _check_resume(out, config)
    if problem:
        return _fail(problem)
    from ..io.safety import OutputError, atomic_write_text, check_writable_output_dir
    from .design import run_design
    from .loop import HistoryError

    try:
        check_writable_output_dir(out)
    except OutputError as error:
        return _fail(str(error))
    record = dict(config=str(arguments.config), fingerprint=config.fingerprint)
    atomic_write_text(out / RECORD, json.dumps(record, indent=2) + "\n")
    try:
        # One line per iteration, flushed: a design runs for minutes, and a user who
        # sends its output to a file and follows it should see each iteration as it ends.
        summary = run_design(
            config, out, iterations=arguments.iterations, log=lambda line: print(line, flush=True)
        )
    except HistoryError as error:
        return _fail(str(error))
    print(json.dumps({k: summary[k] for k in ("start", "optimised")}, indent=2))
    print(f"Wrote {', '.join([*summary['files'], 'summary.json'])} in {out}.")
    return 0


def main(argv=None) -> int:
    """Command-line entry point; returns the exit status (0 ok, 2 bad configuration)."""
    parser = build_parser(
        argparse.ArgumentParser(
            prog="jaxtether optimise",
            description="Design a deployment law, or a feedback law's gains, through the "
            "simulation (L-BFGS, optax).",
        )
    )
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
