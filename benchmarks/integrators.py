"""The tables of docs/integrators.md: why the step is bounded by stability, and Dopri8
against the classical Runge-Kutta pair on the paper's cases.

Usage (from the repository root):

    python benchmarks/integrators.py                    # both tables
    python benchmarks/integrators.py --cases fig2a      # one case
    python benchmarks/integrators.py --eigenvalues      # the eigenvalue table only

Step counts and errors, not wall times: they do not depend on the machine's load.
"""

import argparse

import diffrax
import jax
import numpy as np
from common import EVALUATIONS_PER_STEP

import jaxtether as jt
from jaxtether import cases
from jaxtether.io.mission import with_overrides

RUNS = (
    ("dopri8", 1e-2),
    ("rk4", 1e-2),
    ("dopri8", 1e-3),
    ("rk4", 1e-3),
    ("dopri8", 1e-4),
    ("rk4", 1e-4),
)
REFERENCE_RTOL = 1e-11


def _run(mission, solver, rtol):
    overrides = {"simulation.solver": solver, "simulation.rtol": rtol, "simulation.atol": rtol}
    mission = with_overrides(mission, overrides)
    options = mission.simulate_options()
    options["max_steps"] = 400_000
    return jt.simulate(mission.system, mission.orbit, mission.law, mission.initial_state, **options)


def case_rows(name):
    """Steps, evaluations and errors of each of `RUNS` on the shipped case `name`."""
    mission = cases.mission(name)
    num_modes = mission.system.num_modes
    reference = _run(mission, "dopri8", REFERENCE_RTOL)
    b1 = np.asarray(reference.coordinates[:, 3 + num_modes])
    rows = []
    for solver, rtol in RUNS:
        result = _run(mission, solver, rtol)
        steps = int(result.num_steps)
        pitch = np.degrees(np.asarray(result.pitch) - np.asarray(reference.pitch))
        rows.append(
            dict(
                case=name,
                solver=solver,
                rtol=rtol,
                steps=steps,
                rejected=int(result.num_rejected_steps),
                evaluations=EVALUATIONS_PER_STEP[solver] * steps,
                pitch_error_deg=float(np.max(np.abs(pitch))),
                b1_error_m=float(
                    np.max(np.abs(np.asarray(result.coordinates[:, 3 + num_modes]) - b1))
                ),
                b1_peak_m=float(np.max(np.abs(b1))),
            )
        )
    return rows


def eigenvalue_rows(saves=(1, 5, 11), num_saves=13):
    """The fastest eigenvalues of the vector field's Jacobian along Fig. 2(a), and the
    Dopri8 step there at rtol 1e-3 (`SaveAt(steps=True)`), as h omega."""
    mission = cases.mission("fig2a")
    model = mission.model
    duration = float(mission.simulation["orbits"]) * float(mission.orbit.period)
    state = mission.initial_state
    result = jt.solve(model, state, duration, num_saves=num_saves, rtol=1e-8, atol=1e-8)
    strain = model.static_strain(0.0, state.pitch, state.roll)
    y0 = model.initial_state(state.coordinates(strain), state.velocities())
    controller = diffrax.ClipStepSizeController(
        diffrax.PIDController(rtol=1e-3, atol=1e-3, pcoeff=0.2, icoeff=0.3),
        jump_ts=model.switch_times,
    )
    steps = diffrax.diffeqsolve(
        diffrax.ODETerm(lambda t, y, args: model.vector_field(t, y)),
        diffrax.Dopri8(),
        0.0,
        duration,
        None,
        y0,
        stepsize_controller=controller,
        saveat=diffrax.SaveAt(steps=True),
        max_steps=20_000,
    )
    ends = np.asarray(steps.ts)
    ends = ends[np.isfinite(ends)]
    lengths = np.diff(np.concatenate([[0.0], ends]))
    rows = []
    for index in saves:
        t = float(result.time[index])
        y = model.pack(result.coordinates[index], result.velocities[index])
        jacobian = jax.jacfwd(lambda y_: model.vector_field(t, y_))(y)
        eigenvalues = np.linalg.eigvals(np.asarray(jacobian))
        eigenvalues = eigenvalues[np.argsort(-np.abs(eigenvalues))]
        at = np.searchsorted(ends, t)
        step = float(np.median(lengths[max(at - 5, 0) : at + 5]))
        rows.append(
            dict(
                time_s=t,
                length_km=float(result.length[index]) / 1e3,
                fastest=[complex(e) for e in eigenvalues[:6]],
                dopri8_step_s=step,
                h_omega=step * abs(eigenvalues[0].imag),
            )
        )
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="*", default=["fig2a", "fig2c", "fig3"])
    parser.add_argument("--eigenvalues", action="store_true", help="only the eigenvalues")
    arguments = parser.parse_args(argv)
    print("| t (s) | L (km) | fastest eigenvalues (rad/s) | Dopri8 step, rtol 1e-3 (s) | h omega |")
    print("|---|---|---|---|---|")
    for row in eigenvalue_rows():
        fastest = ", ".join(f"{e.real:.2g}{e.imag:+.3g}i" for e in row["fastest"][::2])
        print(
            f"| {row['time_s']:.0f} | {row['length_km']:.1f} | {fastest} | "
            f"{row['dopri8_step_s']:.1f} | {row['h_omega']:.2f} |"
        )
    if arguments.eigenvalues:
        return 0
    print()
    print(
        "| case | solver | rtol | steps | rejected | evaluations | pitch error (deg) "
        "| B1 error (m) | B1 peak (m) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for name in arguments.cases:
        for row in case_rows(name):
            print(
                f"| {row['case']} | {row['solver']} | {row['rtol']:.0e} | {row['steps']} | "
                f"{row['rejected']} | {row['evaluations']} | {row['pitch_error_deg']:.1e} | "
                f"{row['b1_error_m']:.1e} | {row['b1_peak_m']:.1f} |"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
