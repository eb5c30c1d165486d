"""The uniform and the quasi-static axial strain against the bead chain (issue 15).

For the paper's Fig. 2(a) (no drag), Fig. 2(c) (drag, equatorial) and Fig. 3 (drag,
polar) missions as shipped (`jaxtether/missions/*.toml`), and the Fig. 4 retrieval
without its drag (`fig4_no_drag`, compared up to 4.5 orbits, before it tumbles), this
runs the modal model at N = 4 with `axial_strain = "uniform"` (the paper's single
strain) and `"quasi-static"` (docs/physics.md, eqs. P20-P23), and the lumped chain
(`jaxtether.models.lumped`) at bead spacings of 5 and 2.5 km, and prints one Markdown
table: the peak |B1|, |B2| (Figs. 3, 4: |A1|, |A2|), the peak Shuttle-end tension, each
with its difference from the finest chain, and the largest pitch difference from it
over the run. Run:

    python experiments/axial_strain_crosscheck.py [--cases fig2a,fig2c,fig3,fig4_no_drag] [--quick]
    python experiments/axial_strain_crosscheck.py --convergence

(about 9 minutes on two cores, mostly the 2.5 km chains; --quick: the 5 km chain only.)
docs/validation.md quotes the table. `--convergence` prints instead the Fig. 2(c)
mission's peak |B1|, |B2| over t <= 30 605 s, its pitch there and the peak Shuttle-end
tension at N = 4, 8, 16 under both strains (about 3 minutes; docs/drag.md, section 9).
"""

import argparse
import dataclasses
import pathlib
import time

import numpy as np

from jaxtether import TetherState, simulate
from jaxtether.io.mission import load_mission
from jaxtether.models.lumped import simulate_lumped
from jaxtether.system import TetherSystem

MISSIONS = pathlib.Path(__file__).resolve().parent.parent / "jaxtether" / "missions"
# Without drag the Fig. 4 retrieval tumbles after about five orbits (docs/validation.md,
# (d)): compared up to 4.5 orbits. (With the mission's drag the 5 km chain stops before
# 2 orbits with a point below the ellipsoid; not traced.)
UNTIL_ORBITS = {"fig4_no_drag": 4.5}


def _modal(mission, axial_strain):
    fields = {f.name: getattr(mission.system, f.name) for f in dataclasses.fields(TetherSystem)}
    fields["axial_strain"] = axial_strain
    system = TetherSystem(**fields)
    table = mission.table["simulation"]
    return simulate(
        system,
        mission.orbit,
        mission.law,
        mission.initial_state,
        duration=table.get("duration_s"),
        orbits=table.get("orbits"),
        num_saves=table["num_saves"],
        forces=mission.forces,
    )


def _chain(mission, segment_length):
    table = mission.table["simulation"]
    drag = mission.forces[0] if mission.forces else None
    return simulate_lumped(
        mission.system,
        mission.orbit,
        mission.law,
        mission.initial_state,
        segment_length=segment_length,
        duration=table.get("duration_s"),
        orbits=table.get("orbits"),
        num_saves=table["num_saves"],
        drag=drag,
    )


def _peak(values):
    return float(np.max(np.abs(np.asarray(values))))


def convergence():
    mission = load_mission(MISSIONS / "fig2c.toml")
    until = 30605.0
    print(
        "| strain | N | peak abs B1 (m) | peak abs B2 (m) | pitch at 30 605 s (deg) |"
        " peak T Shuttle end (N) | steps |"
    )
    print("|---|---|---|---|---|---|---|")
    for axial_strain in ("uniform", "quasi-static"):
        for num_modes in (4, 8, 16):
            fields = {
                f.name: getattr(mission.system, f.name) for f in dataclasses.fields(TetherSystem)
            }
            fields.update(num_modes=num_modes, axial_strain=axial_strain, quadrature_points=None)
            state = mission.initial_state
            result = simulate(
                TetherSystem(**fields),
                mission.orbit,
                mission.law,
                TetherState(num_modes, pitch=state.pitch, strain=state.strain),
                orbits=mission.table["simulation"]["orbits"],
                num_saves=mission.table["simulation"]["num_saves"],
                forces=mission.forces,
            )
            time_s = np.asarray(result.time)
            keep = time_s <= until
            modes = np.abs(np.asarray(result.in_plane)[keep, :2]).max(axis=0)
            pitch = np.interp(until, time_s, np.rad2deg(np.asarray(result.pitch)))
            tension = np.asarray(result.tension_shuttle)[keep].max()
            print(
                f"| {axial_strain} | {num_modes} | {modes[0]:.1f} | {modes[1]:.1f} | "
                f"{pitch:.2f} | {tension:.1f} | {int(result.num_steps)} |",
                flush=True,
            )


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default="fig2a,fig2c,fig3,fig4_no_drag")
    parser.add_argument("--quick", action="store_true", help="the 5 km chain only")
    parser.add_argument("--convergence", action="store_true", help="Fig. 2(c) against N")
    options = parser.parse_args()
    if options.convergence:
        convergence()
        return
    segments = (5e3,) if options.quick else (5e3, 2.5e3)
    print(
        "| case | model | peak abs mode 1 (m) | vs chain | peak abs mode 2 (m) | vs chain |"
        " peak T Shuttle end (N) | vs chain | largest pitch difference (deg) | steps |"
        " wall (s) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for case in options.cases.split(","):
        mission = load_mission(MISSIONS / f"{case.removesuffix('_no_drag')}.toml")
        if case.endswith("_no_drag"):
            mission = dataclasses.replace(mission, forces=())
        out_of_plane = mission.table["output"].get("plane") == "out"
        until = UNTIL_ORBITS.get(case, np.inf)
        runs = {}
        for segment in segments:
            start = time.perf_counter()
            runs[f"chain l = {segment / 1e3:g} km"] = (
                _chain(mission, segment),
                time.perf_counter() - start,
            )
        for axial_strain in ("uniform", "quasi-static"):
            start = time.perf_counter()
            runs[f"modal N = 4, {axial_strain}"] = (
                _modal(mission, axial_strain),
                time.perf_counter() - start,
            )
        reference, _ = runs[f"chain l = {segments[-1] / 1e3:g} km"]

        def series(result):
            """Time (s), modes 1 and 2 (m), Shuttle-end tension (N), pitch (deg)."""
            keep = np.asarray(result.orbits) <= until
            amplitudes = np.asarray(result.out_of_plane if out_of_plane else result.in_plane)
            return (
                np.asarray(result.time)[keep],
                [amplitudes[keep, 0], amplitudes[keep, 1]],
                np.asarray(result.tension_shuttle)[keep],
                np.rad2deg(np.asarray(result.pitch))[keep],
            )

        reference_time, reference_modes, reference_tension, reference_pitch = series(reference)
        reference_modes = [_peak(m) for m in reference_modes]
        reference_tension = _peak(reference_tension)
        for name, (result, wall) in runs.items():
            time_s, modes, tension, pitch = series(result)
            peaks = [_peak(m) for m in modes]
            tension = _peak(tension)
            pitch_difference = float(
                np.max(np.abs(pitch - np.interp(time_s, reference_time, reference_pitch)))
            )
            relative = [100 * (p / r - 1) for p, r in zip(peaks, reference_modes)]
            print(
                f"| {case} | {name} | {peaks[0]:.2f} | {relative[0]:+.1f} % "
                f"| {peaks[1]:.2f} | {relative[1]:+.1f} % "
                f"| {tension:.3f} | {100 * (tension / reference_tension - 1):+.2f} % "
                f"| {pitch_difference:.3f} | {int(result.num_steps)} | {wall:.0f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
