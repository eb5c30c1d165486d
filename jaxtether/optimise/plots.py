"""Figures of a design run: the law and motion before and after, and the Pareto front."""

import pathlib
import textwrap

import matplotlib

matplotlib.use("Agg")  # files only; no display is assumed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def plot_before_after(start, optimised, path, title: str = "") -> pathlib.Path:
    """$L(t)$, pitch, roll, $B_1$, $A_1$ of the start and the optimised law against orbits (PNG).

    `start` and `optimised` are `SimulationResult`s at the verification fidelity.
    """
    panels = [
        ("L (km)", lambda r: np.asarray(r.length) / 1e3),
        ("pitch (deg)", lambda r: np.asarray(r.pitch_deg)),
        ("roll (deg)", lambda r: np.asarray(r.roll_deg)),
        ("$B_1$ (m)", lambda r: np.asarray(r.in_plane[:, 0])),
        ("$A_1$ (m)", lambda r: np.asarray(r.out_of_plane[:, 0])),
    ]
    figure, axes = plt.subplots(len(panels), 1, sharex=True, figsize=(6.5, 9.0))
    for axis, (label, series) in zip(axes, panels):
        axis.plot(
            np.asarray(start.orbits),
            series(start),
            color="0.55",
            linewidth=0.9,
            label="start (mission's law)",
        )
        axis.plot(
            np.asarray(optimised.orbits),
            series(optimised),
            color="black",
            linewidth=0.9,
            label="optimised",
        )
        axis.set_ylabel(label)
        axis.axhline(0.0, color="0.8", linewidth=0.5)
        axis.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="lower right")
    axes[-1].set_xlabel("orbits")
    if title:
        axes[0].set_title("\n".join(textwrap.wrap(title, 80)), fontsize=9)
    figure.align_ylabels(axes)
    figure.tight_layout()
    path = pathlib.Path(path)
    figure.savefig(path, dpi=130, format="png")
    plt.close(figure)
    return path


def plot_front(rows: list[dict], start: dict, path) -> pathlib.Path:
    """Peak $|$pitch$|$ against peak $|B_1|$ of the verified front, start marked (PNG)."""
    figure, axis = plt.subplots(figsize=(5.5, 4.2))
    b1 = [row["peak_b1_m"] for row in rows]
    pitch = [row["peak_pitch_deg"] for row in rows]
    axis.plot(b1, pitch, "o-", color="black", label="designed (bound on peak $B_1$ swept)")
    for row in rows:
        axis.annotate(
            f"{row['bound_b1_m']:g}",
            (row["peak_b1_m"], row["peak_pitch_deg"]),
            textcoords="offset points",
            xytext=(4, 4),
            fontsize=7,
        )
    axis.plot(
        [start["peak_b1_m"]],
        [start["peak_pitch_deg"]],
        "s",
        color="tab:red",
        label="mission's law (start)",
    )
    axis.set_xlabel("peak $|B_1|$ (m)")
    axis.set_ylabel("peak $|$pitch$|$ (deg)")
    axis.grid(alpha=0.3)
    axis.legend(fontsize=8)
    axis.set_title("Pareto front at the mission's deadline (verification fidelity)", fontsize=9)
    figure.tight_layout()
    path = pathlib.Path(path)
    figure.savefig(path, dpi=130, format="png")
    plt.close(figure)
    return path
