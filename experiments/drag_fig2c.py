"""Fig. 2(a) deployment with and without aerodynamic drag (paper Fig. 2(c)).

The combination law of eqs. (15)-(16) (c = 5e-4 1/s, Li = 1 km, L1 = 10 km, L2 = 90 km),
N = 4 modes per plane, over 6 orbits, on a circular equatorial orbit 220 km above the
equatorial radius (the orbit of the paper's Fig. 4), so that the subsatellite ends near
120 km altitude. Drag uses the paper's exponential atmosphere (eq. 6b) fitted to the
standard table (Vallado 2013, Table 8-4) over the tether's lowest 20 km, and, for
comparison, the piecewise table itself. Parameters: docs/drag.md.

Run: `python experiments/drag_fig2c.py` (about a minute or two on a laptop CPU).
"""

import time

import numpy as np

import jaxtether as jt
from jaxtether.atmosphere import PiecewiseExponentialAtmosphere, fit_exponential
from jaxtether.models.modal.drag import AerodynamicDrag
from jaxtether.reference import reference_state

ORBIT_ALTITUDE = 220e3  # m above the equatorial radius (paper, Fig. 4)
FINAL_SUBSATELLITE_ALTITUDE = ORBIT_ALTITUDE - 100e3  # m, for L -> 100 km


def paper_atmosphere():
    """Eq. (6b) fitted to the standard table over the tether's lowest 20 km."""
    return fit_exponential(
        PiecewiseExponentialAtmosphere.standard(),
        FINAL_SUBSATELLITE_ALTITUDE,
        FINAL_SUBSATELLITE_ALTITUDE + 20e3,
    )


def report(name, result):
    pitch = np.abs(np.asarray(result.pitch_deg))
    in_plane = np.abs(np.asarray(result.in_plane[:, 0]))
    orbits = np.asarray(result.orbits)
    k, j = int(np.argmax(pitch)), int(np.argmax(in_plane))
    print(
        f"{name:>34}: max |pitch| = {pitch[k]:6.2f} deg at {orbits[k]:.3f} orbits; "
        f"max |B1| = {in_plane[j]:7.2f} m at {orbits[j]:.3f} orbits; "
        f"steps {int(result.num_steps)}"
    )
    late = orbits >= 3.0
    k_late = int(np.argmax(np.where(late, pitch, -1.0)))
    print(
        f"{'':>34}  after 3 orbits (L > 60 km): max |pitch| = {pitch[k_late]:.2f} deg at "
        f"{orbits[k_late]:.3f} orbits"
    )
    last = orbits >= orbits[-1] - 1.0
    print(
        f"{'':>34}  last orbit: mean pitch {np.mean(np.asarray(result.pitch_deg)[last]):.2f} "
        f"deg, max |B1| {np.max(in_plane[last]):.2f} m; final L {float(result.length[-1]):.0f} m"
    )


def main():
    system = jt.TetherSystem.shuttle_subsatellite(num_modes=4)
    orbit = jt.KeplerOrbit.circular(ORBIT_ALTITUDE)
    law = jt.CombinationLaw(1e3, 5e-4, 1e4, 9e4)
    atmosphere = paper_atmosphere()
    print(
        f"eq. (6b) fit: rho0 = {float(atmosphere.reference_density):.4e} kg/m^3 at "
        f"{float(atmosphere.reference_altitude) / 1e3:.0f} km, "
        f"h0 = {float(atmosphere.scale_height) / 1e3:.3f} km"
    )
    cases = [
        ("no drag", ()),
        ("drag, eq. (6b) fit", (AerodynamicDrag(atmosphere),)),
        ("drag, Vallado table", (AerodynamicDrag(PiecewiseExponentialAtmosphere.standard()),)),
    ]
    for name, forces in cases:
        start = time.perf_counter()
        result = jt.simulate(system, orbit, law, orbits=6.0, num_saves=6001, forces=forces)
        report(name, result)
        print(f"{'':>34}  ({time.perf_counter() - start:.0f} s wall, with compilation)")
    for name, model in [
        ("eq. (6b) fit", atmosphere),
        ("Vallado table", PiecewiseExponentialAtmosphere.standard()),
    ]:
        reference = reference_state(system, orbit, AerodynamicDrag(model), 100e3)
        print(
            f"equilibrium pitch at L = 100 km ({model.__class__.__name__}, {name}): "
            f"{np.rad2deg(float(reference.pitch)):.3f} deg, "
            f"horizontal (eq. 11g): {bool(reference.horizontal)}"
        )


if __name__ == "__main__":
    main()
