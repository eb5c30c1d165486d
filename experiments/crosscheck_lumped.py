"""Cross-check of the modal model against the lumped-mass (bead) model.

Writes overlay figures, the difference table and the bead-count convergence study
(Markdown and JSON) into `--out` (never into the repository). docs/validation.md quotes
the numbers. Run:

    python experiments/crosscheck_lumped.py --out /tmp/crosscheck [--quick]

Cases (docs/validation.md, "Cross-check"):
(a) fixed length 10 km, small oscillations: pitch, roll, axial, first two string modes;
(b) the Fig. 2(a) deployment (combination law, no drag);
(c) the Fig. 2(c) deployment with drag (standard atmosphere, the same drag model);
(d) the Fig. 4 retrieval (exponential law 100 -> 4 km, polar, e = 0.001), without drag.
"""

import argparse
import json
import pathlib
import time

import jax
import jax.numpy as jnp
import numpy as np

import jaxtether as jt
from jaxtether.models.lumped import LumpedModel, equilibrium_state, simulate_lumped
from jaxtether.models.lumped.linear import (
    chain_frequencies,
    continuum_axial_frequencies,
    continuum_out_of_plane_frequencies,
)

SYSTEM = jt.TetherSystem.shuttle_subsatellite(num_modes=4)
CIRCULAR = jt.KeplerOrbit.circular(220e3)
FIG2A_LAW = jt.CombinationLaw(1e3, 5e-4, 10e3, 90e3)


def modal_frequencies(system, orbit, length):
    """Linearised modal model at a fixed length: frequencies labelled by coordinate."""
    model = jt.ModalModel(system, orbit, jt.FixedLength(length))
    n = system.num_coordinates
    q = jnp.zeros(n).at[2].set(model.static_strain(0.0))
    y0 = model.pack(q, jnp.zeros(n))
    jacobian = np.asarray(jax.jacfwd(lambda y: model.vector_field(0.0, y))(y0))
    eigenvalues, vectors = np.linalg.eig(jacobian)
    keep = eigenvalues.imag > 1e-12
    frequencies = eigenvalues.imag[keep]
    dominant = np.argmax(np.abs(vectors[:n, keep]), axis=0)
    names = ["pitch", "roll", "axial"] + [f"A{k}" for k in range(1, 5)]
    names += [f"B{k}" for k in range(1, 5)]
    return {names[d]: float(f) for f, d in sorted(zip(frequencies, dominant))}


def case_a(out, segments_list):
    length = 10e3
    omega = float(CIRCULAR.mean_motion)
    modal = modal_frequencies(SYSTEM, CIRCULAR, length)
    out_of_plane = continuum_out_of_plane_frequencies(SYSTEM, CIRCULAR, length)
    axial = continuum_axial_frequencies(SYSTEM, CIRCULAR, length)
    chains = {}
    for segments in segments_list:
        model = LumpedModel(
            SYSTEM, CIRCULAR, jt.FixedLength(length), length / segments, segments - 1
        )
        found = chain_frequencies(model, equilibrium_state(model))
        chains[segments] = {
            "pitch": found["pitch"][0],
            "roll": found["roll"][0],
            "axial 1": found["axial"][0],
            "axial 2": found["axial"][1],
            "out-of-plane string 1": found["out_of_plane_strings"][0],
            "out-of-plane string 2": found["out_of_plane_strings"][1],
            "in-plane string 1": found["in_plane_strings"][0],
            "in-plane string 2": found["in_plane_strings"][1],
        }
    continuum = {
        "pitch": np.sqrt(3.0) * omega,
        "roll": out_of_plane[0],
        "axial 1": axial[0],
        "axial 2": axial[1],
        "out-of-plane string 1": out_of_plane[1],
        "out-of-plane string 2": out_of_plane[2],
        "in-plane string 1": np.nan,
        "in-plane string 2": np.nan,
    }
    modal_named = {
        "pitch": modal["pitch"],
        "roll": modal["roll"],
        "axial 1": modal["axial"],
        "axial 2": np.nan,
        "out-of-plane string 1": modal["A1"],
        "out-of-plane string 2": modal["A2"],
        "in-plane string 1": modal["B1"],
        "in-plane string 2": modal["B2"],
    }
    finest = max(segments_list)
    lines = [
        "| mode | continuum / Omega | modal / Omega | "
        + " | ".join(f"lumped {m} seg. / Omega" for m in segments_list)
        + f" | modal vs lumped {finest} |",
        "|---" * (4 + len(segments_list)) + "|",
    ]
    for name in continuum:
        row = [name, f"{continuum[name] / omega:.5f}", f"{modal_named[name] / omega:.5f}"]
        row += [f"{chains[m][name] / omega:.5f}" for m in segments_list]
        difference = (modal_named[name] - chains[finest][name]) / chains[finest][name]
        row.append(f"{100 * difference:+.3f} %")
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines), dict(
        continuum=continuum, modal=modal_named, lumped={str(k): v for k, v in chains.items()}
    )


def _peak(times, values, until=np.inf):
    values = np.where(times <= until, values, 0.0)
    index = int(np.argmax(np.abs(values)))
    return float(values[index]), float(times[index])


def _running_mean(result, window_orbits):
    orbits = np.asarray(result.orbits)
    width = max(1, int(round(window_orbits / (orbits[1] - orbits[0]))))
    values = np.asarray(result.in_plane[:, 0])
    return np.convolve(values, np.ones(width) / width, mode="same")


def overlay(path, modal, lumped_runs, series, labels):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(len(series), 1, figsize=(8, 2.4 * len(series)), sharex=True)
    for axis, pick, label in zip(axes, series, labels):
        axis.plot(modal.orbits, pick(modal), "k-", lw=1.2, label="modal (N = 4)")
        for segment, run in lumped_runs.items():
            axis.plot(run.orbits, pick(run), lw=0.9, label=f"lumped, l = {segment / 1e3:g} km")
        axis.set_ylabel(label)
        axis.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("orbits")
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def compare(name, modal, lumped_runs, quantities, until=np.inf):
    rows, data = [], {}
    for label, pick, unit in quantities:
        modal_value, modal_time = _peak(np.asarray(modal.orbits), np.asarray(pick(modal)), until)
        row = [f"{name}: peak {label}", f"{modal_value:.3f} {unit} @ {modal_time:.3f}"]
        entry = {"modal": (modal_value, modal_time)}
        for segment, run in lumped_runs.items():
            value, at = _peak(np.asarray(run.orbits), np.asarray(pick(run)), until)
            relative = (abs(value) - abs(modal_value)) / abs(modal_value)
            row.append(f"{value:.3f} @ {at:.3f} ({100 * relative:+.1f} %)")
            entry[str(segment)] = (value, at)
        rows.append("| " + " | ".join(row) + " |")
        data[label] = entry
    return rows, data


def case_b(out, segment_lengths):
    modal = jt.simulate(SYSTEM, CIRCULAR, FIG2A_LAW, orbits=6)
    runs, timings = {}, {}
    for segment in segment_lengths:
        start = time.perf_counter()
        runs[segment] = simulate_lumped(
            SYSTEM, CIRCULAR, FIG2A_LAW, segment_length=segment, orbits=6
        )
        timings[segment] = (time.perf_counter() - start, int(runs[segment].num_steps))
    quantities = [
        ("pitch", lambda r: np.rad2deg(np.asarray(r.pitch)), "deg"),
        ("B1", lambda r: np.asarray(r.in_plane[:, 0]), "m"),
        ("B2", lambda r: np.asarray(r.in_plane[:, 1]), "m"),
        ("tension at Shuttle", lambda r: np.asarray(r.tension_shuttle), "N"),
    ]
    # The chain's B1 oscillates about the modal one (string vibration started by each
    # release, docs/validation.md); a running mean over 0.2 orbit (about one first
    # string-mode period at 90 km) compares the quasi-static parts.
    smoothed = [("B1, 0.2-orbit running mean", lambda r: _running_mean(r, 0.2), "m")]
    rows, data = compare("Fig. 2(a)", modal, runs, quantities + smoothed)
    overlay(
        out / "fig2a_overlay.png",
        modal,
        runs,
        [q[1] for q in quantities] + [lambda r: 1e3 * np.asarray(r.strain)],
        ["pitch (deg)", "B1 (m)", "B2 (m)", "T_A (N)", "chord strain x 1e3"],
    )
    return rows, data, timings


def case_c(out, segment_lengths):
    from jaxtether.atmosphere import PiecewiseExponentialAtmosphere
    from jaxtether.models.modal.drag import AerodynamicDrag

    # Fig. 2(c): the Fig. 2(a) deployment with drag in the co-rotating standard
    # atmosphere (the drag model's defaults: Cd = 2.2, exact wind), equatorial orbit.
    drag = AerodynamicDrag(PiecewiseExponentialAtmosphere.standard())
    modal = jt.simulate(SYSTEM, CIRCULAR, FIG2A_LAW, orbits=6, forces=(drag,))
    runs, timings = {}, {}
    for segment in segment_lengths:
        start = time.perf_counter()
        runs[segment] = simulate_lumped(
            SYSTEM, CIRCULAR, FIG2A_LAW, segment_length=segment, orbits=6, drag=drag
        )
        timings[segment] = (time.perf_counter() - start, int(runs[segment].num_steps))
    quantities = [
        ("pitch", lambda r: np.rad2deg(np.asarray(r.pitch)), "deg"),
        ("B1", lambda r: np.asarray(r.in_plane[:, 0]), "m"),
        ("B1, 0.2-orbit running mean", lambda r: _running_mean(r, 0.2), "m"),
        ("tension at Shuttle", lambda r: np.asarray(r.tension_shuttle), "N"),
    ]
    rows, data = compare("Fig. 2(c), drag", modal, runs, quantities)
    final = ["Fig. 2(c), drag: pitch at 6 orbits, deg"]
    for run in [modal, *runs.values()]:
        final.append(f"{float(np.rad2deg(run.pitch[-1])):.3f}")
    rows.append("| " + " | ".join(final) + " |")
    overlay(
        out / "fig2c_drag_overlay.png",
        modal,
        runs,
        [q[1] for q in quantities],
        ["pitch (deg)", "B1 (m)", "B1 mean (m)", "T_A (N)"],
    )
    return rows, data, timings


def case_d(out, segment_lengths):
    orbit = jt.KeplerOrbit.from_perigee_altitude(220e3, 0.001, inclination=np.pi / 2)
    law = jt.ExponentialLaw.from_orbits(100e3, 4e3, 6.0, orbit.mean_motion)
    # A small initial libration and vibration (the paper does not give them): 2 deg of
    # roll and 5 m in the first out-of-plane mode.
    start = jt.TetherState(4, roll=np.deg2rad(2.0), out_of_plane=[5.0, 0.0, 0.0, 0.0])
    modal = jt.simulate(SYSTEM, orbit, law, start, orbits=6)
    runs, timings = {}, {}
    for segment in segment_lengths:
        begin = time.perf_counter()
        runs[segment] = simulate_lumped(SYSTEM, orbit, law, start, segment_length=segment, orbits=6)
        timings[segment] = (time.perf_counter() - begin, int(runs[segment].num_steps))
    quantities = [
        ("roll", lambda r: np.rad2deg(np.asarray(r.roll)), "deg"),
        ("A1", lambda r: np.asarray(r.out_of_plane[:, 0]), "m"),
        ("A2", lambda r: np.asarray(r.out_of_plane[:, 1]), "m"),
        ("pitch", lambda r: np.rad2deg(np.asarray(r.pitch)), "deg"),
    ]
    # Without drag the retrieval is unstable in pitch (the Coriolis term pumps the
    # libration as exp(-c t), 25-fold over the run) and the tether tumbles after about
    # five orbits; peaks are compared before that, and the tumble onset is listed.
    rows, data = compare("Fig. 4 (no drag), t <= 4.5 orbits", modal, runs, quantities, 4.5)
    onset = ["Fig. 4 (no drag): first abs(pitch) > 90 deg, orbits"]
    for run in [modal, *runs.values()]:
        over = np.nonzero(np.abs(np.rad2deg(np.asarray(run.pitch))) > 90.0)[0]
        onset.append(f"{float(run.orbits[over[0]]):.3f}" if over.size else "never")
    rows.append("| " + " | ".join(onset) + " |")
    overlay(
        out / "fig4_retrieval_overlay.png",
        modal,
        runs,
        [q[1] for q in quantities],
        ["roll (deg)", "A1 (m)", "A2 (m)", "pitch (deg)"],
    )
    return rows, data, timings


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=pathlib.Path)
    parser.add_argument("--quick", action="store_true", help="coarse resolutions only")
    parser.add_argument("--cases", default="abcd", help="which cases to run, e.g. 'ad'")
    arguments = parser.parse_args()
    out = arguments.out
    out.mkdir(parents=True, exist_ok=True)
    segments_list = (4, 8, 16) if arguments.quick else (4, 8, 16, 32)
    deploy_lengths = (10e3, 5e3) if arguments.quick else (10e3, 5e3, 2.5e3)
    retrieve_lengths = (10e3,) if arguments.quick else (10e3, 5e3, 2.5e3)

    frequency_table, frequency_data = "(not run)", {}
    deploy_rows, deploy_data, deploy_timing = [], {}, {}
    retrieve_rows, retrieve_data, retrieve_timing = [], {}, {}
    if "a" in arguments.cases:
        frequency_table, frequency_data = case_a(out, segments_list)
    if "b" in arguments.cases:
        deploy_rows, deploy_data, deploy_timing = case_b(out, deploy_lengths)
    drag_rows, drag_data, drag_timing = [], {}, {}
    if "c" in arguments.cases:
        drag_rows, drag_data, drag_timing = case_c(out, deploy_lengths[:2])
    if "d" in arguments.cases:
        retrieve_rows, retrieve_data, retrieve_timing = case_d(out, retrieve_lengths)

    header = "| quantity | modal | " + " | ".join(
        f"lumped l = {s / 1e3:g} km" for s in deploy_lengths
    )
    report = [
        "# Modal vs lumped cross-check",
        "",
        "## (a) Fixed length 10 km, small oscillations (frequency / orbital rate)",
        "",
        frequency_table,
        "",
        "## (b) Fig. 2(a) deployment; (c) with drag; (d) Fig. 4 retrieval without drag",
        "",
        "Peak value @ orbits; in brackets the lumped |peak| relative to the modal one.",
        "",
        header + " |",
        "|---" * (2 + len(deploy_lengths)) + "|",
        *deploy_rows,
        *drag_rows,
        *retrieve_rows,
        "",
        "## Cost (wall s including compilation, steps)",
        "",
        *(
            f"- deployment, l = {s / 1e3:g} km: {t[0]:.1f} s, {t[1]} steps"
            for s, t in deploy_timing.items()
        ),
        *(
            f"- retrieval, l = {s / 1e3:g} km: {t[0]:.1f} s, {t[1]} steps"
            for s, t in retrieve_timing.items()
        ),
        *(
            f"- deployment with drag, l = {s / 1e3:g} km: {t[0]:.1f} s, {t[1]} steps"
            for s, t in drag_timing.items()
        ),
    ]
    (out / "crosscheck.md").write_text("\n".join(report) + "\n")
    (out / "crosscheck.json").write_text(
        json.dumps(
            dict(
                frequencies=frequency_data,
                deployment=deploy_data,
                drag=drag_data,
                retrieval=retrieve_data,
            ),
            indent=1,
            default=float,
        )
    )
    print("\n".join(report))


if __name__ == "__main__":
    main()
