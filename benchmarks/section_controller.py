"""Section `controller`: the step-size controller's coefficients on the paper's cases.

`jaxtether.solve` builds `diffrax.PIDController` with `pcoeff` and `icoeff` from
`jaxtether.defaults` (`STEP_PROPORTIONAL_COEFFICIENT`, `STEP_INTEGRAL_COEFFICIENT`). This
section sets those two module constants of `jaxtether.simulate` to each candidate in
turn, clears JAX's compilation caches so that the next solve is traced with them, and
records the steps taken, the steps rejected and the largest pitch error against a
Dopri8 rtol = atol = 1e-11 run made with diffrax's default controller (pcoeff 0,
icoeff 1). The cost of one step does not depend on the controller, so the step count is
the cost; the wall times of the default and the shipped controller are measured as well,
each the best of five.
"""

import importlib
import pathlib

import jax
import numpy as np
from common import ROOT, best_of, run_solve

import jaxtether as jt
from jaxtether import cases
from jaxtether.defaults import STEP_INTEGRAL_COEFFICIENT, STEP_PROPORTIONAL_COEFFICIENT
from jaxtether.io.mission import load_mission

# The module, not the function `jaxtether.simulate` that the package exports by that name.
SIMULATE = importlib.import_module("jaxtether.simulate")
NUM_SAVES = 201
# (mission, rtol = atol): Fig. 2(a) at its fastest accurate tolerance and at the default
# one, and the drag (Fig. 2(c)) and retrieval (Fig. 3) cases at 1e-6.
RUNS = (("fig2a", 1e-5), ("fig2a", 1e-8), ("fig2c", 1e-6), ("fig3", 1e-6))
# A shipped mission run as `jaxtether run` runs it (its own tolerances and saves): the
# closed-loop retrieval with the quasi-static strain and axial damping, where the steps
# are seldom rejected. Steps only (one run takes 30-40 s).
MISSION_FILES = ("experiments/retrieval_closed_loop.toml",)
DEFAULT = (0.0, 1.0)  # diffrax's default: the integral controller
SHIPPED = (STEP_PROPORTIONAL_COEFFICIENT, STEP_INTEGRAL_COEFFICIENT)
# diffrax's documented suggestions for moderately difficult ODEs (0.4/0.3, 0.3/0.3,
# 0.2/0.4) and its range (pcoeff >= 0.2, icoeff >= 0.3, sum <= 0.7), and one below it.
CANDIDATES = (DEFAULT, (0.4, 0.3), (0.3, 0.3), (0.2, 0.4), (0.3, 0.4), (0.2, 0.3), (0.1, 0.3))


def _use(coefficients):
    """Make `jaxtether.solve` build its controller with these (pcoeff, icoeff)."""
    SIMULATE.STEP_PROPORTIONAL_COEFFICIENT, SIMULATE.STEP_INTEGRAL_COEFFICIENT = coefficients
    jax.clear_caches()


def measure() -> dict:
    rows = []
    try:
        for name, rtol in RUNS:
            mission = cases.mission(name, 4)
            model = jt.ModalModel(mission.system, mission.orbit, mission.law, mission.forces)
            duration = float(mission.simulation["orbits"]) * float(mission.orbit.period)

            def run(tolerance, model=model, mission=mission, duration=duration):
                return run_solve(
                    model, mission.initial_state, duration, None, tolerance, num_saves=NUM_SAVES
                )

            _use(DEFAULT)
            reference = np.asarray(run(1e-11).pitch_deg)
            for coefficients in CANDIDATES:
                _use(coefficients)
                result = run(rtol)
                wall = None
                if coefficients in (DEFAULT, SHIPPED):
                    wall, _ = best_of(lambda: run(rtol).pitch, repeats=5)
                rows.append(
                    dict(
                        case=name,
                        rtol=rtol,
                        pcoeff=coefficients[0],
                        icoeff=coefficients[1],
                        steps=int(result.num_steps),
                        rejected=int(result.num_rejected_steps),
                        pitch_error_deg=float(
                            np.max(np.abs(np.asarray(result.pitch_deg) - reference))
                        ),
                        wall_s=wall,
                        succeeded=bool(result.succeeded),
                    )
                )
                print(rows[-1], flush=True)
        for path in MISSION_FILES:
            mission = load_mission(ROOT / path)
            for coefficients in CANDIDATES:
                _use(coefficients)
                result = jt.simulate(
                    mission.system,
                    mission.orbit,
                    mission.law,
                    mission.initial_state,
                    **mission.simulate_options(),
                )
                rows.append(
                    dict(
                        case=pathlib.Path(path).stem,
                        rtol=mission.simulation["rtol"],
                        pcoeff=coefficients[0],
                        icoeff=coefficients[1],
                        steps=int(result.num_steps),
                        rejected=int(result.num_rejected_steps),
                        pitch_error_deg=None,
                        wall_s=None,
                        succeeded=bool(result.succeeded),
                    )
                )
                print(rows[-1], flush=True)
    finally:
        _use(SHIPPED)
    return dict(rows=rows, shipped=list(SHIPPED))


def render(data) -> list[str]:
    """The section's lines on the page, ending with a blank line."""
    shipped = tuple(data["shipped"])
    lines = [
        "## Step-size controller",
        "",
        f"Machine: {data['machine']}.",
        "",
        "Dopri8, N = 4, each mission's own duration, 201 saves, `rtol = atol`; "
        "`diffrax.PIDController` with the coefficients of each row (`jaxtether.defaults`"
        f" ships pcoeff = {shipped[0]}, icoeff = {shipped[1]}). Pitch error: the largest "
        "difference from a rtol = atol = 1e-11 run. One step costs the same under every "
        "controller, so the steps are the cost; wall: best of 5 after compilation, for "
        "the default and the shipped controller, one after the other in one process: "
        "this machine's run-to-run noise (up to 1.5x) is larger than the controllers' "
        "difference, which the exact step counts give.",
        "",
        "| case | rtol | pcoeff | icoeff | steps | rejected | steps / default's "
        "| pitch error (deg) | wall (s) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    default_steps = {}
    for row in data["rows"]:
        key = (row["case"], row["rtol"])
        if (row["pcoeff"], row["icoeff"]) == DEFAULT:
            default_steps[key] = row["steps"]
        wall = "-" if row["wall_s"] is None else f"{row['wall_s']:.3f}"
        error = "-" if row["pitch_error_deg"] is None else f"{row['pitch_error_deg']:.1e}"
        marker = " (shipped)" if (row["pcoeff"], row["icoeff"]) == shipped else ""
        lines.append(
            f"| {row['case']} | {row['rtol']:.0e} | {row['pcoeff']}{marker} | "
            f"{row['icoeff']} | {row['steps']} | {row['rejected']} | "
            f"{row['steps'] / default_steps[key]:.2f} | {error} | {wall} |"
        )
    paper_runs = [row for row in data["rows"] if row["pitch_error_deg"] is not None]
    totals = {}
    for row in paper_runs:
        key = (row["pcoeff"], row["icoeff"])
        totals[key] = totals.get(key, 0) + row["steps"]
    in_range = {
        key: total
        for key, total in totals.items()
        if key[0] >= 0.2 and key[1] >= 0.3 and key[0] + key[1] <= 0.7 + 1e-12
    }
    best = min(in_range, key=in_range.get)
    lines += [
        "",
        "The explicit solver's step is bounded by the stability of the fast axial and "
        "transverse oscillations (section above): on the paper's cases the integral "
        "controller keeps pushing the step past that bound and has a large share of its "
        "steps rejected. A PI controller (Gustafsson, ACM TOMS 17 (4), 1991) damps the "
        f"step sequence. Steps over the {len(RUNS)} runs of the paper's cases: default "
        f"{totals[DEFAULT]}, shipped {totals[shipped]} "
        f"({totals[shipped] / totals[DEFAULT]:.2f}x); fewest within diffrax's recommended "
        f"range (pcoeff >= 0.2, icoeff >= 0.3, sum <= 0.7): pcoeff = {best[0]}, icoeff = "
        f"{best[1]}, {in_range[best]}.",
    ]
    for row in data["rows"]:
        if row["pitch_error_deg"] is None and (row["pcoeff"], row["icoeff"]) == shipped:
            default = next(
                other["steps"]
                for other in data["rows"]
                if other["case"] == row["case"] and (other["pcoeff"], other["icoeff"]) == DEFAULT
            )
            lines.append(
                f"On `{row['case']}`, whose steps are seldom rejected, the shipped controller "
                f"takes {row['steps'] / default:.2f}x the default's steps."
            )
    lines.append("")
    return lines
