"""Section `solvers`: diffrax solvers on Fig. 2(a), N = 4, against a Dopri8 reference."""

import diffrax
from common import errors, fastest_below, fig2a_setup, reference_fig2a, run_solve, timed

from jaxtether.solvers import ClassicalRungeKutta


def measure() -> dict:
    """diffrax solvers on Fig. 2(a), N = 4, against a Dopri8 rtol = 1e-12 reference."""
    case, model, duration = fig2a_setup()
    reference = reference_fig2a()
    rows = []
    candidates = [
        ("Tsit5", diffrax.Tsit5()),
        ("Dopri5", diffrax.Dopri5()),
        ("Dopri8", diffrax.Dopri8()),
        ("rk4 (ClassicalRungeKutta)", ClassicalRungeKutta()),
        ("Kvaerno5 (implicit)", diffrax.Kvaerno5()),
    ]
    tolerances = {
        "Tsit5": (1e-6, 1e-8),
        "Dopri5": (1e-6, 1e-8),
        "Dopri8": (1e-2, 1e-3, 1e-5, 1e-6, 1e-8, 1e-10),
        # Loose tolerances, where the step is bounded by stability (docs/integrators.md).
        "rk4 (ClassicalRungeKutta)": (1e-2, 1e-3, 1e-4),
        # Implicit: each step solves a nonlinear system with a Jacobian of the full RHS.
        "Kvaerno5 (implicit)": (1e-6,),
    }
    for name, solver in candidates:
        for rtol in tolerances[name]:
            wall, result = timed(
                lambda: run_solve(model, case.initial_state, duration, solver, rtol), repeats=2
            )
            pitch_error, b1_error = errors(result, reference)
            steps = int(result.num_steps)
            rows.append(
                dict(
                    solver=name,
                    rtol=rtol,
                    steps=steps,
                    rejected=int(result.num_rejected_steps),
                    wall_s=wall,
                    us_per_step=wall / steps * 1e6,
                    pitch_error_deg=pitch_error,
                    b1_error_m=b1_error,
                    succeeded=bool(result.succeeded),
                )
            )
            print(rows[-1], flush=True)
    return dict(rows=rows)


def render(data) -> list[str]:
    """The section's lines on the page, ending with a blank line."""
    lines = [
        "## Solver choice: Fig. 2(a), N = 4, 6 orbits",
        "",
        f"Machine: {data['machine']}.",
        "",
        "Error: the largest difference over the 1201 saved points from a Dopri8 "
        "rtol = atol = 1e-12 run (pitch in deg, B1 in m). Wall time: median after "
        "compilation. `rtol = atol` on the scaled state (docs/physics.md, state scaling).",
        "",
        "| solver | rtol | steps | rejected | wall (s) | us / step | pitch error (deg) "
        "| B1 error (m) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in data["rows"]:
        lines.append(
            f"| {row['solver']} | {row['rtol']:.0e} | {row['steps']} | {row['rejected']} | "
            f"{row['wall_s']:.2f} | {row['us_per_step']:.0f} | {row['pitch_error_deg']:.1e} "
            f"| {row['b1_error_m']:.1e} |"
        )
    best = fastest_below(data["rows"])
    if best:
        lines += [
            "",
            f"Fastest with pitch error below 1e-3 deg: **{best['solver']} at rtol = "
            f"{best['rtol']:.0e}** ({best['wall_s']:.2f} s, {best['steps']} steps). "
            "Dopri8's step count barely falls as the tolerance loosens: the axial and "
            "transverse modes are fast oscillations that bound an explicit method's "
            "step by stability, and an implicit method, which could step over them, "
            "pays a Jacobian and a linear solve per step that cost more here. Bounded "
            "by stability, the cost is the evaluations per unit of the stability "
            "interval on the imaginary axis: the classical Runge-Kutta pair (`rk4`, 4 "
            "evaluations per step, interval 2.83) covers 2.5x as much per evaluation as "
            "Dopri8 (13, 3.70), and wins at rtol 1e-3 .. 1e-2; at tighter tolerances "
            "Dopri8's order wins (docs/integrators.md).",
            "",
        ]
    return lines
