"""Paper-style figures: stacked panels against orbits."""

import pathlib

import matplotlib

matplotlib.use("Agg")  # files only; no display is assumed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .simulate import SimulationResult  # noqa: E402


def plot_in_plane(result: SimulationResult, path, title: str = "", num_modes: int = 3):
    """Pitch (deg), length (km) and $B_1..B_n$ (m) against orbits, one panel each.

    The layout follows the paper's Fig. 2. Returns the written path.
    """
    shown = min(num_modes, result.num_modes)
    orbits = np.asarray(result.orbits)
    panels = [
        ("pitch (deg)", np.asarray(result.pitch_deg)),
        ("L (km)", np.asarray(result.length) / 1e3),
    ]
    panels += [(f"$B_{n + 1}$ (m)", np.asarray(result.in_plane[:, n])) for n in range(shown)]
    figure, axes = plt.subplots(len(panels), 1, sharex=True, figsize=(6.5, 1.7 * len(panels) + 0.6))
    for axis, (label, values) in zip(axes, panels):
        axis.plot(orbits, values, linewidth=0.9, color="black")
        axis.set_ylabel(label)
        axis.axhline(0.0, color="0.7", linewidth=0.5)
        axis.grid(alpha=0.3)
    axes[-1].set_xlabel("orbits")
    if title:
        axes[0].set_title(title, fontsize=10)
    figure.align_ylabels(axes)
    figure.tight_layout()
    path = pathlib.Path(path)
    figure.savefig(path, dpi=130)
    plt.close(figure)
    return path
