"""Command line: `jaxtether reproduce CASE --out DIR`."""

import argparse
import json
import logging
import os
import sys
import time

from . import runtime
from .montecarlo import command as montecarlo_command

EXIT_BAD_INPUT = 2
"""Exit status for bad input (a mission, config, option or `--out`), or a failed solve."""
EXIT_NOT_PHYSICAL = 3
"""Exit status of a run that finished but is physically impossible (`jaxtether.physical`)."""
EXIT_BROKEN_PIPE = 1
"""Exit status when the reader of standard output went away (`jaxtether run M | head`):
the files in `--out` are as far as they got (the set is complete when its JSON summary
is there); as Python's documentation recommends for a closed pipe."""


def run_mission(mission, out, paper: str = "", progress: bool = False) -> dict:
    """Simulate a validated mission and write its outputs into `out`; returns the summary.

    Every file is written atomically (`jaxtether.io.safety`); the JSON summary is written
    last and names the other files with their SHA-256 (`files`), so a set of outputs is
    complete exactly when those digests match. The summary's `physical` and `flags` say
    whether the run is physically possible (`jaxtether.physical`); an impossible run is
    written for diagnosis but announced as such, not as a result.

    **Raises:** `ValueError` (bad input, including `safety.OutputError` for `out`) or
    `SimulationError` (the solve failed), before any file is written.
    """
    from . import io, physical, plotting, simulate
    from .io import safety
    from .io.mission import atmosphere_metadata

    out = safety.check_writable_output_dir(out)
    output = mission.output
    title = output["title"] or output["name"]
    options = mission.simulate_options()
    span = f"{options['orbits']:g} orbits" if "orbits" in options else f"{options['duration']:g} s"
    print(
        f"{title}: simulating {span}, N = {mission.system.num_modes} modes per plane, "
        f"{mission.system.axial_strain} strain, {mission.simulation['equations']} equations ...",
        flush=True,
    )
    start = time.perf_counter()
    result = simulate(
        mission.system,
        mission.orbit,
        mission.law,
        mission.initial_state,
        progress=progress,
        **options,
    )
    wall = time.perf_counter() - start
    flags, quantities = physical.physical_flags(result, mission.system, mission.orbit)
    is_physical = not any(flags.values())
    stem = out / output["name"]
    formats = output["formats"]
    summary_path = stem.with_suffix(".json")
    if "json" in formats:
        # The old summary goes first: until the new one is written, the set is visibly
        # incomplete (no summary), never an old summary beside new files.
        summary_path.unlink(missing_ok=True)
    # The [atmosphere] inputs as used (for model = "msis" with the NRLMSIS versions): in
    # the summary and, as JSON text, in the NetCDF attributes.
    atmosphere = atmosphere_metadata(mission.table)
    written = []
    if "csv" in formats:
        written.append(io.write_csv(result, stem.with_suffix(".csv")))
    for suffix in ("png", "svg"):
        if suffix in formats:
            written.append(
                plotting.plot_result(
                    result, stem.with_suffix(f".{suffix}"), title=title, plane=output["plane"]
                )
            )
    if "netcdf" in formats:
        written.append(
            io.write_netcdf(
                result,
                stem.with_suffix(".nc"),
                {
                    "mission": io.dumps_mission(mission),
                    "physical": int(is_physical),
                    "atmosphere": json.dumps(atmosphere),
                },
            )
        )
    in_plane = output["plane"] == "in"
    angle = io.extrema(result, result.pitch_deg if in_plane else result.roll_deg)
    angle_name, mode_name = ("pitch", "B1") if in_plane else ("roll", "A1")
    first_mode = None  # no modes (num_modes = 0): no B1 or A1
    if mission.system.num_modes > 0:
        modes = result.in_plane if in_plane else result.out_of_plane
        first_mode = io.extrema(result, modes[:, 0])
    summary = {
        "case": output["name"],
        "title": title,
        "paper": paper,
        "physical": is_physical,
        "flags": flags,
        "physical_quantities": quantities,
        f"max_abs_{angle_name}_deg": angle,
        f"max_abs_{mode_name}_m": first_mode,
        f"final_{angle_name}_deg": float((result.pitch_deg if in_plane else result.roll_deg)[-1]),
        "final_length_m": float(result.length[-1]),
        "atmosphere": atmosphere,
        "num_modes": mission.system.num_modes,
        "axial_strain": mission.system.axial_strain,
        "equations": mission.simulation["equations"],
        "num_saves": int(mission.simulation["num_saves"]),
        "duration_s": float(result.time[-1]),
        "num_steps": int(result.num_steps),
        "num_rejected_steps": int(result.num_rejected_steps),
        "wall_time_s": wall,
        "files": safety.file_digests(written, out),
    }
    damping = mission.table["system"]["damping_time_s"]
    if damping:
        # Only when set, so that the summaries of elastic tethers stay as they were.
        summary["damping_time_s"] = damping
    if result.command is not None:
        summary["closed_loop"] = _closed_loop_summary(result)
    if "json" in formats:
        written.append(io.write_summary(summary, summary_path))
    files = ", ".join(str(p) for p in written) if written else "nothing (output.formats = [])"
    if not is_physical:
        print(
            f"{title}: WARNING: physically impossible run: {physical.describe(flags, quantities)}. "
            f"Its numbers are not a result (the summary says physical = false); change the "
            f"mission (docs/missions.md, Reliability). Wrote {files} for diagnosis.",
            file=sys.stderr,
        )
        return summary
    side = ""
    if in_plane:
        side = (
            ", subsatellite ahead of the local vertical"
            if angle["value"] < 0
            else ", subsatellite behind the local vertical"
        )
    sentence = (
        f"{title}. Over {span} the tether goes from {float(result.length[0]) / 1e3:.1f} km "
        f"to {float(result.length[-1]) / 1e3:.1f} km. |{angle_name}| peaks at "
        f"{angle['abs_value']:.2f} deg ({angle['value']:+.2f} deg{side}) at "
        f"{angle['orbits']:.2f} orbits and ends at "
        f"{summary[f'final_{angle_name}_deg']:+.2f} deg"
    )
    if first_mode is not None:
        sentence += (
            f"; |{mode_name}| peaks at {first_mode['abs_value']:.1f} m at "
            f"{first_mode['orbits']:.2f} orbits"
        )
    sentence += ". "
    if paper:
        sentence += f"The paper: {paper}. "
    sentence += (
        f"Solver: {mission.simulation['solver']}, {summary['num_steps']} steps "
        f"({summary['num_rejected_steps']} rejected), "
        f"{wall:.1f} s wall time including compilation. Wrote {files}."
    )
    print(sentence)
    if result.command is not None:
        loop = summary["closed_loop"]
        print(
            f"Closed loop: peak |pitch| {loop['max_abs_pitch_deg']:.2f} deg, peak |roll| "
            f"{loop['max_abs_roll_deg']:.2f} deg; final pitch {loop['final_pitch_deg']:+.2f} "
            f"deg, roll {loop['final_roll_deg']:+.2f} deg, length "
            f"{loop['final_length_m'] / 1e3:.3f} km, rate {loop['final_length_rate_m_per_s']:+.3f} "
            f"m/s; least tension {loop['min_tension_shuttle_N']:.3f} N (reel), "
            f"{loop['min_tension_subsatellite_N']:.3f} N (subsatellite)."
        )
    return summary


def _simulate_mission(mission, out, label: str, paper: str = "", progress: bool = False):
    """`run_mission` with its failures as one line on stderr: `(status, summary)`."""
    from .io.safety import OutputError
    from .simulate import SimulationError

    try:
        summary = run_mission(mission, out, paper=paper, progress=progress)
    except OutputError as error:
        print(f"{error}", file=sys.stderr)
        return EXIT_BAD_INPUT, None
    except (ValueError, SimulationError) as error:
        print(f"{label}: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT, None
    except BrokenPipeError:
        raise  # standard output was closed, not `--out`: `console_main` ends quietly
    except OSError as error:
        print(
            f"--out {out}: writing the outputs failed ({error.strerror or error}); free "
            "space or fix the permissions and run again",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT, None
    return (0 if summary["physical"] else EXIT_NOT_PHYSICAL), summary


def _closed_loop_summary(result) -> dict:
    """Peak and final libration, final length and rate, least tensions of a closed loop."""
    import numpy as np

    pitch, roll = np.asarray(result.pitch_deg), np.asarray(result.roll_deg)
    command = np.asarray(result.command)
    return {
        "max_abs_pitch_deg": float(np.max(np.abs(pitch))),
        "max_abs_roll_deg": float(np.max(np.abs(roll))),
        "final_pitch_deg": float(pitch[-1]),
        "final_roll_deg": float(roll[-1]),
        "final_length_m": float(result.length[-1]),
        "final_length_rate_m_per_s": float(result.length_rate[-1]),
        "min_tension_shuttle_N": float(np.min(result.tension_shuttle)),
        "min_tension_subsatellite_N": float(np.min(result.tension_subsatellite)),
        "command": result.command_name,
        "command_range": [float(np.min(command)), float(np.max(command))],
    }


def _reproduce(arguments) -> int:
    from . import cases
    from .io.mission import MissionError
    from .io.safety import OutputError, check_writable_output_dir

    names = cases.names() if arguments.case == "all" else [arguments.case]
    for name in names:
        if name not in cases.names():
            print(
                f"unknown case {name!r}; known cases: {', '.join(cases.names())}, all",
                file=sys.stderr,
            )
            return EXIT_BAD_INPUT
    # Every input and the output directory are checked before the first simulation.
    missions = []
    for name in names:
        try:
            mission = cases.mission(name, arguments.num_modes)
            if arguments.saves is not None:
                mission = _override(mission, {"simulation.num_saves": arguments.saves})
        except MissionError as error:
            option = "--saves" if "num_saves" in str(error) else "--num-modes"
            print(f"reproduce {name} {option}: {error}", file=sys.stderr)
            return EXIT_BAD_INPUT
        missions.append((name, mission))
    try:
        check_writable_output_dir(arguments.out)
    except OutputError as error:
        print(error, file=sys.stderr)
        return EXIT_BAD_INPUT
    status = 0
    for name, mission in missions:
        code, _ = _simulate_mission(
            mission,
            arguments.out,
            f"reproduce {name}",
            paper=cases.PAPER_STATEMENTS.get(name, ""),
            progress=arguments.progress,
        )
        if code == EXIT_BAD_INPUT:
            return code
        status = max(status, code)
    return status


def _override(mission, overrides):
    from .io.mission import with_overrides

    return with_overrides(mission, overrides)


def _run(arguments) -> int:
    from .io.mission import MissionError, load_mission
    from .io.safety import OutputError, check_writable_output_dir

    try:
        mission = load_mission(arguments.mission)
    except MissionError as error:
        print(f"{arguments.mission}: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        check_writable_output_dir(arguments.out)
    except OutputError as error:
        print(error, file=sys.stderr)
        return EXIT_BAD_INPUT
    code, _ = _simulate_mission(
        mission, arguments.out, str(arguments.mission), progress=arguments.progress
    )
    return code


def _command_and_cache(argv) -> tuple[str | None, bool]:
    """The sub-command and whether the cache is on, read before the full parser is built."""
    first = argparse.ArgumentParser(add_help=False)
    first.add_argument("--no-cache", action="store_true")
    first.add_argument("command", nargs="?")
    known, _ = first.parse_known_args(argv)
    return known.command, not known.no_cache


def main(argv=None) -> int:
    command, cache = _command_and_cache(sys.argv[1:] if argv is None else argv)
    # Before anything imports equinox (jaxtether.runtime says why).
    runtime.configure(cache=cache)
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
        "reproduce",
        help="reproduce one of the paper's cases (figure, CSV, NetCDF and JSON)",
        description="Run a shipped paper case (jaxtether/missions/CASE.toml) and write "
        "DIR/CASE.png, .csv (one row per saved time), .nc (full state, units) and .json "
        "(maxima with times).",
    )
    reproduce.add_argument("case", help="case name (fig2a, ...) or 'all'")
    reproduce.add_argument("--out", required=True, help="output directory (created if missing)")
    reproduce.add_argument(
        "--num-modes",
        type=int,
        default=None,
        help="sine modes per plane, N (default: the case's, 4)",
    )
    reproduce.add_argument(
        "--saves",
        type=int,
        default=None,
        help="saved time points, ends included (default: the case's)",
    )
    run = commands.add_parser(
        "run",
        help="run a mission file",
        description="Simulate the mission described by a TOML file (format: docs/missions.md) "
        "and write its outputs to DIR.",
    )
    run.add_argument("mission", help="path to the mission TOML file")
    run.add_argument("--out", required=True, help="output directory (created if missing)")
    for subparser in (reproduce, run):
        subparser.add_argument(
            "--progress",
            action="store_true",
            help="show a progress bar while integrating (turns the compilation cache off "
            "for that solve: the bar is a host callback)",
        )
    montecarlo = commands.add_parser(
        "montecarlo",
        help="run or resume a Monte Carlo study from a TOML config",
        description="Batched Monte Carlo over uncertain inputs (format: docs/montecarlo.md); "
        "re-running the same command resumes from the last finished chunk.",
    )
    montecarlo_command.build_parser(montecarlo)
    optimise = commands.add_parser(
        "optimise",
        help="optimise a deployment law, or a feedback law's gains, through the simulation",
        description="Deployment-law design from a TOML config naming a mission "
        "(format: docs/optimisation.md), or the gains of the mission's feedback law "
        "(family = 'tracking_gains'): the optimum, a Pareto front of peak pitch against "
        "peak B1, verification at higher fidelity, DIR/optimised.toml for jaxtether run. "
        "The history is written each iteration and a re-run resumes.",
    )
    if command == "optimise":
        # Only for this command: the optimisation package imports optax and equinox,
        # which must come after runtime.configure.
        from .optimise import command as optimise_command

        optimise_command.build_parser(optimise)
    arguments = parser.parse_args(argv)
    if arguments.command == "montecarlo":
        return montecarlo_command.run(arguments)
    if arguments.command == "optimise":
        return optimise_command.run(arguments)
    if arguments.command == "reproduce":
        return _reproduce(arguments)
    if arguments.command == "run":
        return _run(arguments)
    parser.error(f"unknown command {arguments.command}")
    return 2


FAST_EXIT_COMMANDS = ("reproduce", "run")
"""Commands that end with `os._exit` (see `console_main`): they start no other process."""


def console_main() -> None:
    """The `jaxtether` executable (and `python -m jaxtether.cli`): `main`, then the exit.

    After `reproduce` or `run` the process ends with `os._exit` once logging and the
    standard streams are flushed: the interpreter's own teardown (freeing every module
    and XLA's loaded programs) took 0.3 s of a 3.3 s warm `reproduce fig2a`
    (benchmarks/start_up.py), and there is nothing left for it to do: every output is
    written and closed atomically before `main` returns, and JAX writes its cache as it
    compiles. The Monte Carlo and design commands exit normally (a Monte Carlo may own
    worker processes that its exit handlers stop). An exception leaves as usual, except
    a closed standard output (`BrokenPipeError`), which ends the process quietly with
    `EXIT_BROKEN_PIPE`.
    """
    try:
        code = main()
        if _command_and_cache(sys.argv[1:])[0] in FAST_EXIT_COMMANDS:
            logging.shutdown()
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(code)
    except BrokenPipeError:
        # Standard output is closed: send what is still buffered nowhere, so that the
        # exit's own flush raises no second error (Python's documentation, "Note on
        # SIGPIPE").
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os._exit(EXIT_BROKEN_PIPE)
    raise SystemExit(code)


if __name__ == "__main__":
    console_main()
