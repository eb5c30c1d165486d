"""Paper's combination law vs optimised (c, L1, L2) vs a Chebyshev rate law (Fig. 2(a) case).

Usage (from the repository root):

    python experiments/optimise_deployment.py --out /tmp/optimise

All three laws start at 1 km and end at 100 km. The paper's law (c = 5e-4 1/s,
L1 = 10 km, L2 = 90 km) reaches 99 % of 100 km at t99 = 25 210 s; the optimised
combination law keeps L1 + L2 = 100 km and the same t99 exactly (`FixedEndCombination`),
and the Chebyshev law reaches 100 km exactly at that t99 (so 99 % earlier). No drag,
or with `--drag` the aerodynamic drag of Fig. 2(c) (`jaxtether/missions/fig2c.toml`:
rotating air, eq. (6b) fitted over 120-140 km; docs/drag.md) in both the optimisation
and the verification. The optimisation runs the nonlinear flexible model with N modes
per plane (default 2); the optimum is then re-simulated with N = 4 and rtol = 1e-10 to show that the
improvement is physical. Writes a figure, the table (Markdown and JSON) and the
optimisation histories to --out, and prints the table.
"""

import argparse
import json
import pathlib
import time

import jax
import jax.numpy as jnp
import numpy as np

import jaxtether as jt
from jaxtether import optimise as jo
from jaxtether.optimise.config import PAPER_LAW, paper_deadline


def objective() -> jo.Objective:
    # 1 per degree of smoothed peak pitch; 0.05 per metre of peak B1 (20 m of B1 cost
    # as much as 1 deg); penalties: reel speed under 30 m/s, no slack.
    return jo.Objective(
        (
            jo.PitchPeak(1.0, sharpness=16.0),
            jo.ModePeak(0.05, sharpness=16.0, mode=1),
            jo.ReelSpeedLimit(30.0, weight=100.0),
            jo.TensionFloor(0.0, weight=100.0),
        )
    )


def problem(parametrisation, num_modes, orbits, rtol, num_saves, forces=()) -> jo.DeploymentProblem:
    orbit = jt.KeplerOrbit.circular(220e3)
    return jo.DeploymentProblem(
        jt.TetherSystem.shuttle_subsatellite(num_modes=num_modes),
        orbit,
        parametrisation,
        objective(),
        orbits * float(orbit.period),
        rtol=rtol,
        num_saves=num_saves,
        max_steps=100_000,
        mode="forward",
        forces=forces,
    )


def t99(result, final_length) -> float:
    """First save time (s) with L >= 0.99 L_f, refined by linear interpolation."""
    length, time_ = np.asarray(result.length), np.asarray(result.time)
    index = int(np.argmax(length >= 0.99 * final_length))
    if index == 0:
        return float("nan")
    a, b = length[index - 1], length[index]
    return float(
        time_[index - 1] + (0.99 * final_length - a) / (b - a) * (time_[index] - time_[index - 1])
    )


def row(name, result, final_length) -> dict:
    pitch = np.abs(np.asarray(result.pitch_deg))
    b1 = np.abs(np.asarray(result.in_plane[:, 0]))
    return dict(
        law=name,
        peak_pitch_deg=float(pitch.max()),
        peak_pitch_orbits=float(np.asarray(result.orbits)[pitch.argmax()]),
        peak_b1_m=float(b1.max()),
        peak_b1_orbits=float(np.asarray(result.orbits)[b1.argmax()]),
        final_length_km=float(result.length[-1]) / 1e3,
        t99_s=t99(result, final_length),
        max_reel_speed_m_s=None,
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="output directory (outside the repo)")
    parser.add_argument("--num-modes", type=int, default=2, help="modes per plane while optimising")
    parser.add_argument("--orbits", type=float, default=6.0)
    parser.add_argument("--rtol", type=float, default=1e-7)
    parser.add_argument("--saves", type=int, default=600)
    parser.add_argument("--coefficients", type=int, default=4, help="Chebyshev K")
    parser.add_argument("--iterations", type=int, default=12)
    parser.add_argument("--verify-modes", type=int, default=4)
    parser.add_argument("--verify-rtol", type=float, default=1e-10)
    parser.add_argument("--drag", action="store_true", help="with the drag of Fig. 2(c)")
    arguments = parser.parse_args(argv)
    out = pathlib.Path(arguments.out)
    out.mkdir(parents=True, exist_ok=True)

    initial = PAPER_LAW["initial_length"]
    final = PAPER_LAW["first"] + PAPER_LAW["second"]
    deadline = paper_deadline(0.99)
    size = (arguments.num_modes, arguments.orbits, arguments.rtol, arguments.saves)
    forces = jt.cases.mission("fig2c").forces if arguments.drag else ()
    setting = "with the drag of Fig. 2(c)" if arguments.drag else "no drag"

    fixed_end = jo.FixedEndCombination(initial, final, deadline, 0.99)
    chebyshev = jo.ChebyshevParametrisation(initial, final, deadline, arguments.coefficients)
    runs = {}
    for name, parametrisation, start in (
        ("combination", fixed_end, fixed_end.parameters_of(PAPER_LAW["first"])),
        ("chebyshev", chebyshev, jnp.zeros(arguments.coefficients)),
    ):
        print(f"-- optimising the {name} law", flush=True)
        began = time.perf_counter()
        outcome = jo.optimise(
            problem(parametrisation, *size, forces),
            start,
            iterations=arguments.iterations,
            history=out / f"history_{name}.jsonl",
        )
        runs[name] = dict(
            parametrisation=parametrisation,
            start=start,
            outcome=outcome,
            wall_s=time.perf_counter() - began,
        )

    paper_z = fixed_end.parameters_of(PAPER_LAW["first"])
    laws = {
        "paper (c = 5e-4, L1 = 10 km, L2 = 90 km)": (fixed_end, paper_z),
        "optimised (c, L1, L2)": (fixed_end, runs["combination"]["outcome"].parameters),
        f"Chebyshev rate law, K = {arguments.coefficients}": (
            chebyshev,
            runs["chebyshev"]["outcome"].parameters,
        ),
    }
    table, verify, results = [], [], {}
    for name, (parametrisation, z) in laws.items():
        coarse = jo.loop.simulation_result(problem(parametrisation, *size, forces), z)
        fine = jo.loop.simulation_result(
            problem(
                parametrisation,
                arguments.verify_modes,
                arguments.orbits,
                arguments.verify_rtol,
                2 * arguments.saves,
                forces,
            ),
            z,
        )
        law = parametrisation.law(z)
        speeds = np.abs(np.asarray(jax.vmap(lambda t: law(t).rate)(fine.time)))
        entry = row(name, fine, final)
        entry["max_reel_speed_m_s"] = float(speeds.max())
        entry["optimised_model_peak_pitch_deg"] = float(np.abs(np.asarray(coarse.pitch_deg)).max())
        entry["optimised_model_peak_b1_m"] = float(np.abs(np.asarray(coarse.in_plane[:, 0])).max())
        entry["parameters"] = np.asarray(z).tolist()
        if isinstance(law, jt.CombinationLaw):
            entry["c_1_s"] = float(law.rate)
            entry["L1_km"] = float(law.first_switch_length) / 1e3
            entry["L2_km"] = float(law.second_switch_length) / 1e3
        table.append(entry)
        results[name] = fine
    for name in ("combination", "chebyshev"):
        history = runs[name]["outcome"].history
        verify.append(
            dict(
                law=name,
                iterations=history[-1]["iteration"],
                evaluations=runs[name]["outcome"].evaluations,
                converged=runs[name]["outcome"].converged,
                wall_s=runs[name]["wall_s"],
                objective_start=history[0]["value"],
                objective_end=history[-1]["value"],
            )
        )

    lines = [
        f"Fig. 2(a) case, {setting}. "
        f"Verified with N = {arguments.verify_modes}, rtol = {arguments.verify_rtol:g}; "
        f"optimised with N = {arguments.num_modes}, rtol = {arguments.rtol:g}.",
        "",
        "| law | peak abs pitch (deg) | at (orbits) | peak abs B1 (m) | at (orbits) | "
        "final L (km) | t99 (s) | max reel speed (m/s) | peak pitch / B1 at optimisation "
        "fidelity |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for e in table:
        lines.append(
            f"| {e['law']} | {e['peak_pitch_deg']:.2f} | {e['peak_pitch_orbits']:.2f} | "
            f"{e['peak_b1_m']:.1f} | {e['peak_b1_orbits']:.2f} | {e['final_length_km']:.2f} | "
            f"{e['t99_s']:.0f} | {e['max_reel_speed_m_s']:.1f} | "
            f"{e['optimised_model_peak_pitch_deg']:.2f} / {e['optimised_model_peak_b1_m']:.1f} |"
        )
    lines += [
        "",
        "| optimisation | iterations | evaluations | converged | wall (s) | J start | J end |",
        "|---|---|---|---|---|---|---|",
    ]
    for v in verify:
        lines.append(
            f"| {v['law']} | {v['iterations']} | {v['evaluations']} | {v['converged']} | "
            f"{v['wall_s']:.0f} | {v['objective_start']:.3f} | {v['objective_end']:.3f} |"
        )
    text = "\n".join(lines)
    (out / "table.md").write_text(text + "\n")
    (out / "table.json").write_text(json.dumps(dict(laws=table, optimisation=verify), indent=2))
    print(text)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(3, 1, figsize=(8, 9), sharex=True)
    for name, result in results.items():
        orbits = np.asarray(result.orbits)
        axes[0].plot(orbits, np.asarray(result.length) / 1e3, label=name)
        axes[1].plot(orbits, np.asarray(result.pitch_deg), label=name)
        axes[2].plot(orbits, np.asarray(result.in_plane[:, 0]), label=name)
    axes[0].set_ylabel("L (km)")
    axes[1].set_ylabel("pitch (deg)")
    axes[2].set_ylabel("B1 (m)")
    axes[2].set_xlabel("orbits")
    axes[0].legend(fontsize=8)
    for axis in axes:
        axis.grid(alpha=0.3)
    figure.suptitle(
        f"Fig. 2(a) case, {setting}: same final length and t99; N = {arguments.verify_modes}"
    )
    figure.tight_layout()
    figure.savefig(out / "optimise_deployment.png", dpi=120)
    print(f"wrote {out}/optimise_deployment.png, table.md, table.json, history_*.jsonl")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
