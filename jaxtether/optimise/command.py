"""`jaxtether optimise CONFIG --out DIR`: run an optimisation described by a TOML file."""

import argparse
import json
import pathlib
import sys


def main(argv=None) -> int:
    """Command-line entry point; returns the exit status (0 ok, 2 bad configuration)."""
    parser = argparse.ArgumentParser(
        prog="jaxtether optimise",
        description="Optimise a deployment law through the simulation (L-BFGS, optax).",
    )
    parser.add_argument("config", help="TOML file (see jaxtether/optimise/config.py)")
    parser.add_argument("--out", required=True, help="output directory (created if missing)")
    parser.add_argument("--iterations", type=int, help="override [optimiser] iterations")
    arguments = parser.parse_args(argv)

    from . import config as configuration
    from .loop import optimise

    try:
        problem, start, options = configuration.build(configuration.load(arguments.config))
    except (ValueError, OSError) as error:
        # Reported before anything is traced or compiled.
        print(f"jaxtether optimise: {error}", file=sys.stderr)
        return 2
    out = pathlib.Path(arguments.out)
    out.mkdir(parents=True, exist_ok=True)
    iterations = options["iterations"] if arguments.iterations is None else arguments.iterations
    result = optimise(
        problem,
        start,
        iterations=iterations,
        history=out / options["history"],
        max_step=options["max_step"],
    )
    last = result.history[-1]
    summary = dict(
        parameters=last["parameters"],
        value=last["value"],
        peak_pitch_deg=last["peak_pitch_deg"],
        peak_b1_m=last["peak_b1_m"],
        final_length_m=last["final_length_m"],
        iterations=last["iteration"],
        converged=result.converged,
        evaluations_this_run=result.evaluations,
        wall_time_s_this_run=result.wall_time_s,
    )
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
