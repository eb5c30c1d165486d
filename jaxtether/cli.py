"""Command line: `jaxtether reproduce CASE --out DIR`."""

import argparse
import pathlib
import sys
import time

from . import runtime
from .montecarlo import command as montecarlo_command


def run_mission(mission, out, paper: str = "", progress: bool = False) -> dict:
    """Simulate a validated mission and write its outputs into `out`; returns the summary."""
    from . import io, plotting, simulate

    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    output = mission.output
    title = output["title"] or output["name"]
    options = mission.simulate_options()
    span = f"{options['orbits']:g} orbits" if "orbits" in options else f"{options['duration']:g} s"
    print(
        f"{title}: simulating {span}, N = {mission.system.num_modes} modes per plane, "
        f"{mission.simulation['equations']} equations ...",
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
    stem = out / output["name"]
    formats = output["formats"]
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
            io.write_netcdf(result, stem.with_suffix(".nc"), {"mission": io.dumps_mission(mission)})
        )
    in_plane = output["plane"] == "in"
    angle = io.extrema(result, result.pitch_deg if in_plane else result.roll_deg)
    first_mode = io.extrema(result, (result.in_plane if in_plane else result.out_of_plane)[:, 0])
    angle_name, mode_name = ("pitch", "B1") if in_plane else ("roll", "A1")
    summary = {
        "case": output["name"],
        "title": title,
        "paper": paper,
        f"max_abs_{angle_name}_deg": angle,
        f"max_abs_{mode_name}_m": first_mode,
        f"final_{angle_name}_deg": float((result.pitch_deg if in_plane else result.roll_deg)[-1]),
        "final_length_m": float(result.length[-1]),
        "num_modes": mission.system.num_modes,
        "equations": mission.simulation["equations"],
        "num_steps": int(result.num_steps),
        "num_rejected_steps": int(result.num_rejected_steps),
        "wall_time_s": wall,
    }
    if "json" in formats:
        written.append(io.write_summary(summary, stem.with_suffix(".json")))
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
        f"{summary[f'final_{angle_name}_deg']:+.2f} deg; |{mode_name}| peaks at "
        f"{first_mode['abs_value']:.1f} m at {first_mode['orbits']:.2f} orbits. "
    )
    if paper:
        sentence += f"The paper: {paper}. "
    sentence += (
        f"Solver: {summary['num_steps']} steps ({summary['num_rejected_steps']} rejected), "
        f"{wall:.1f} s wall time including compilation. Wrote "
        + ", ".join(str(p) for p in written)
        + "."
    )
    print(sentence)
    return summary


def _reproduce(arguments) -> int:
    from . import cases

    names = cases.names() if arguments.case == "all" else [arguments.case]
    for name in names:
        if name not in cases.names():
            print(
                f"unknown case {name!r}; known cases: {', '.join(cases.names())}, all",
                file=sys.stderr,
            )
            return 2
    for name in names:
        mission = cases.mission(name, arguments.num_modes)
        if arguments.saves is not None:
            mission = _override(mission, {"simulation.num_saves": arguments.saves})
        run_mission(
            mission,
            arguments.out,
            paper=cases.PAPER_STATEMENTS.get(name, ""),
            progress=arguments.progress,
        )
    return 0


def _override(mission, overrides):
    from .io.mission import with_overrides

    return with_overrides(mission, overrides)


def _run(arguments) -> int:
    from .io.mission import MissionError, load_mission

    try:
        mission = load_mission(arguments.mission)
    except MissionError as error:
        print(f"{arguments.mission}: {error}", file=sys.stderr)
        return 2
    run_mission(mission, arguments.out, progress=arguments.progress)
    return 0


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
        help="optimise a deployment law through the simulation (L-BFGS)",
        description="Deployment-law design from a TOML config naming a mission "
        "(format: docs/optimisation.md): the optimum, a Pareto front of peak pitch against "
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


if __name__ == "__main__":
    raise SystemExit(main())
