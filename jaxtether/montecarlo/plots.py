"""Fan charts and histograms of a study (matplotlib, Agg backend)."""

import pathlib

import numpy as np
import pandas as pd

from ..io.safety import atomic_path
from .statistics import fan_bands, usable


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def fan_chart(summary: pd.DataFrame, traces: pd.DataFrame, path: str | pathlib.Path, title=""):
    """Pitch (deg) and $B_1$ (m) against orbits: median, 25-75 % and 5-95 % bands."""
    plt = _pyplot()
    runs = summary.loc[usable(summary), "run"]
    figure, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for axis, column, label in (
        (axes[0], "pitch_deg", "pitch (deg)"),
        (axes[1], "B1_m", "$B_1$ (m)"),
    ):
        orbits, bands = fan_bands(traces, runs, column)
        axis.fill_between(orbits, bands[0], bands[4], alpha=0.25, color="C0", label="5-95 %")
        axis.fill_between(orbits, bands[1], bands[3], alpha=0.45, color="C0", label="25-75 %")
        axis.plot(orbits, bands[2], color="C0", label="median")
        axis.set_ylabel(label)
        axis.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    axes[1].set_xlabel("orbits")
    axes[0].set_title(title or f"{len(runs)} successful runs")
    figure.tight_layout()
    with atomic_path(path) as temporary:
        figure.savefig(temporary, dpi=120, format="png")
    plt.close(figure)


def histograms(summary: pd.DataFrame, path: str | pathlib.Path, title=""):
    """Histograms of peak |pitch|, peak |B1|, minimum tension and final pitch."""
    plt = _pyplot()
    good = summary[usable(summary)]
    columns = (
        ("peak_pitch_deg", "peak |pitch| (deg)"),
        ("peak_B1_m", "peak |$B_1$| (m)"),
        ("min_tension_N", "minimum tension (N)"),
        ("final_pitch_deg", "final pitch (deg)"),
    )
    figure, axes = plt.subplots(2, 2, figsize=(8, 6))
    for axis, (column, label) in zip(axes.flat, columns):
        values = good[column].to_numpy(dtype=float)
        values = values[np.isfinite(values)]
        axis.hist(values, bins=max(5, min(50, int(np.sqrt(max(len(values), 1))) * 2)))
        axis.set_xlabel(label)
        axis.set_ylabel("runs")
    figure.suptitle(title or f"{len(good)} successful runs")
    figure.tight_layout()
    with atomic_path(path) as temporary:
        figure.savefig(temporary, dpi=120, format="png")
    plt.close(figure)
