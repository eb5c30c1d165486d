"""Linearised against nonlinear equations on Fig. 2(a) and Fig. 4 (docs/reproduction.md).

Usage: `python experiments/linearised_vs_nonlinear.py --out DIR [--num-modes N]`; writes
DIR/linearised_vs_nonlinear.png and prints the peak angles of both.
"""

import argparse
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import jaxtether as jt  # noqa: E402
from jaxtether import cases  # noqa: E402


def run(name, equations, num_modes):
    mission = cases.mission(name, num_modes=num_modes)
    options = mission.simulate_options()
    options["equations"] = equations
    if equations == "linearised":
        # The paper linearises about the reference pitch: the vertical without drag, the
        # drag equilibrium at the initial length with it.
        options["reference_pitch"] = float(mission.initial_state.pitch) if mission.forces else 0.0
    return jt.simulate(mission.system, mission.orbit, mission.law, mission.initial_state, **options)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out")
    parser.add_argument("--num-modes", type=int, default=4)
    arguments = parser.parse_args()
    out = pathlib.Path(arguments.out)
    out.mkdir(parents=True, exist_ok=True)
    figure, axes = plt.subplots(2, 2, sharex=True, figsize=(10, 6))
    for column, (name, angle, mode) in enumerate((("fig2a", "pitch", 0), ("fig4", "roll", 0))):
        for equations, style in (("nonlinear", "-"), ("linearised", "--")):
            result = run(name, equations, arguments.num_modes)
            series = np.asarray(result.pitch_deg if angle == "pitch" else result.roll_deg)
            modes = np.asarray(result.in_plane if angle == "pitch" else result.out_of_plane)
            axes[0, column].plot(result.orbits, series, style, label=equations, linewidth=0.9)
            axes[1, column].plot(result.orbits, modes[:, mode], style, linewidth=0.9)
            print(
                f"{name} {equations:>10}: max |{angle}| = {np.max(np.abs(series)):.2f} deg, "
                f"max |{'B1' if angle == 'pitch' else 'A1'}| = {np.max(np.abs(modes[:, 0])):.1f} m"
            )
        axes[0, column].set_title(name)
        axes[0, column].set_ylabel(f"{angle} (deg)")
        axes[1, column].set_ylabel(("$B_1$" if angle == "pitch" else "$A_1$") + " (m)")
        axes[1, column].set_xlabel("orbits")
        axes[0, column].legend()
    figure.tight_layout()
    figure.savefig(out / "linearised_vs_nonlinear.png", dpi=120)
    print(f"wrote {out / 'linearised_vs_nonlinear.png'}")


if __name__ == "__main__":
    main()
