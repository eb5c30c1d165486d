"""Static drag equilibrium: the string BVP against the modal model and the bead chain.

For a fixed length L (20 km and 100 km) on the Fig. 2(c) orbit (circular, equatorial,
220 km above the equatorial radius, co-rotating air) and the Fig. 2(c) atmosphere
(eq. 6b fitted to Vallado's table over 120-140 km), this compares

- the boundary-value solution of `jaxtether.validation.solve_static_drag` (a string
  with the local tension, docs/drag.md section 10, eqs. D17-D22),
- the modal model's static equilibrium: the root of its own accelerations at zero
  rates, $\\ddot q(q, 0) = 0$, by Newton's method on pitch, strain and $B_n$, with the
  paper's uniform strain and with the quasi-static one (docs/physics.md, P20-P23),
- the bead chain's static equilibrium: the root of its nodes' accelerations at zero
  rates, by Newton's method on the in-plane node positions.

A root of a model's accelerations at zero rates is the state that model settles to
with any damping that vanishes at rest (if it is stable), without integrating for the
decay. Reported: the chord pitch, the largest deflection from the chord, the end
tensions (and, for the chain, the BVP's tension at the same places: the midpoints of
its end segments). Run:

    python experiments/static_drag_check.py [--quick]

(about 10 minutes of CPU time, mostly compiling the Newton Jacobians of N = 16 and the
finest chains; --quick, only the coarsest resolutions, about 3.)
"""

import argparse

import jax
import jax.numpy as jnp
import numpy as np

import jaxtether as jt
from jaxtether.atmosphere import PiecewiseExponentialAtmosphere, fit_exponential
from jaxtether.models.lumped import LumpedModel, equilibrium_state
from jaxtether.models.lumped.reel import count_released
from jaxtether.models.modal.drag import AerodynamicDrag
from jaxtether.reference import reference_state
from jaxtether.validation import solve_static_drag

ORBIT = jt.KeplerOrbit.circular(220e3)
ATMOSPHERE = fit_exponential(PiecewiseExponentialAtmosphere.standard(), 120e3, 140e3)
DRAG = AerodynamicDrag(ATMOSPHERE)


def modal_equilibrium(length, num_modes, axial_strain="uniform"):
    """Pitch (rad), largest deflection (m), end tensions (N), residual of the modal root."""
    system = jt.TetherSystem.shuttle_subsatellite(num_modes=num_modes, axial_strain=axial_strain)
    model = jt.ModalModel(system, ORBIT, jt.FixedLength(length), forces=(DRAG,))
    n = system.num_coordinates
    in_plane = np.array([0, 2, *range(3 + num_modes, 3 + 2 * num_modes)])
    pitch = float(reference_state(system, ORBIT, DRAG, length).pitch)
    strain = float(model.static_strain(0.0, pitch))
    start = jnp.zeros(len(in_plane)).at[0].set(pitch).at[1].set(strain)

    def coordinates(unknown):
        return jnp.zeros(n).at[in_plane].set(unknown)

    @jax.jit
    def residual(unknown):
        # Accelerations in units of Omega^2 (rad, strain) and Omega^2 L (modes, m).
        scale = jnp.ones(len(in_plane)).at[2:].set(length)
        acceleration = model.accelerations(0.0, coordinates(unknown), jnp.zeros(n))
        return acceleration[in_plane] / (ORBIT.mean_motion**2 * scale)

    jacobian = jax.jit(jax.jacfwd(residual))
    unknown = start
    for _ in range(30):
        unknown = unknown - jnp.linalg.solve(jacobian(unknown), residual(unknown))
    q = coordinates(unknown)
    modes = np.asarray(q[3 + num_modes :])
    xi = np.linspace(0.0, 1.0, 4001)
    shapes = np.sqrt(2.0) * np.sin(np.outer(xi, np.pi * np.arange(1, num_modes + 1)))
    deflection = float(np.max(np.abs(shapes @ modes)))
    tension_a, tension_b = model.end_tensions(0.0, q, jnp.zeros(n))
    return dict(
        pitch=float(q[0]),
        deflection=deflection,
        tension_shuttle=float(tension_a),
        tension_subsatellite=float(tension_b),
        residual=float(jnp.max(jnp.abs(residual(unknown)))),
    )


def chain_equilibrium(length, segment_length, guess):
    """The same for the bead chain; `guess` is a `StaticDragEquilibrium` to start from."""
    system = jt.TetherSystem.shuttle_subsatellite(num_modes=4)
    beads = int(round(length / segment_length)) - 1
    model = LumpedModel(system, ORBIT, jt.FixedLength(length), segment_length, beads, drag=DRAG)
    released = count_released(length, segment_length, beads)
    assert int(released) == beads
    vertical = equilibrium_state(model)
    nodes = np.arange(beads + 1)
    # Start from the BVP shape at each node's material point (node k at s = k l from
    # the subsatellite); the root found is the chain's own whatever the start.
    s_nodes = nodes * segment_length
    start = np.stack(
        [np.interp(s_nodes, guess.arc_length, guess.position[:, i]) for i in (0, 1)], axis=-1
    )
    scale = ORBIT.mean_motion**2 * length

    def state(unknown):
        positions = vertical.positions.at[:, 1:].set(unknown.reshape(-1, 2))
        return positions, jnp.zeros_like(positions)

    @jax.jit
    def residual(unknown):
        _, acceleration = model.vector_field(0.0, state(unknown), released)
        return acceleration[:, 1:].reshape(-1) / scale

    jacobian = jax.jit(jax.jacfwd(residual))
    unknown = jnp.asarray(start.reshape(-1))
    for _ in range(20):
        unknown = unknown - jnp.linalg.solve(jacobian(unknown), residual(unknown))
    y = state(unknown)
    positions = np.asarray(y[0])
    shuttle, _ = model.shuttle(0.0, y, released)
    shuttle = np.asarray(shuttle)
    chord = positions[0] - shuttle
    direction = chord / np.linalg.norm(chord)
    relative = positions - shuttle
    deflection = np.linalg.norm(relative - np.outer(relative @ direction, direction), axis=-1)
    tensions, reel_tension = model.segment_tensions(0.0, y, released)
    return dict(
        pitch=float(np.arctan2(-chord[2], -chord[1])),
        deflection=float(np.max(deflection)),
        tension_shuttle=float(reel_tension),
        tension_subsatellite=float(tensions[0]),
        residual=float(jnp.max(jnp.abs(residual(unknown)))),
    )


def _relative(value, reference):
    return f"{100 * (value / reference - 1):+.2f} %" if reference > 0 else "-"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="coarsest resolutions only")
    options = parser.parse_args()
    system = jt.TetherSystem.shuttle_subsatellite(num_modes=4)
    print(
        "| L | model | pitch (deg) | largest deflection from chord (m) | vs BVP | "
        "T Shuttle end (N) | vs BVP | T subsatellite end (N) | vs BVP | root residual |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")

    def row(length, name, result, reference_a, reference_b):
        print(
            f"| {length / 1e3:g} km | {name} | {np.degrees(result['pitch']):.3f} | "
            f"{result['deflection']:.2f} | {_relative(result['deflection'], deflection)} | "
            f"{result['tension_shuttle']:.3f} | "
            f"{_relative(result['tension_shuttle'], reference_a)} | "
            f"{result['tension_subsatellite']:.3f} | "
            f"{_relative(result['tension_subsatellite'], reference_b)} | "
            f"{result['residual']:.1e} |",
            flush=True,
        )

    for length in (20e3, 100e3):
        exact = solve_static_drag(system, ORBIT, DRAG, length)
        deflection = exact.max_deflection
        bvp = dict(
            pitch=exact.pitch,
            deflection=deflection,
            tension_shuttle=exact.tension_shuttle,
            tension_subsatellite=exact.tension_subsatellite,
            residual=exact.residual / length,
        )
        row(
            length,
            "BVP (string, local tension)",
            bvp,
            exact.tension_shuttle,
            exact.tension_subsatellite,
        )
        for axial_strain in ("uniform", "quasi-static"):
            for num_modes in (4,) if options.quick else (4, 8, 16):
                result = modal_equilibrium(length, num_modes, axial_strain)
                row(
                    length,
                    f"modal N = {num_modes}, {axial_strain} strain",
                    result,
                    exact.tension_shuttle,
                    exact.tension_subsatellite,
                )
        segments = (length / 20,) if options.quick else (length / 20, length / 40, length / 80)
        for segment in segments:
            result = chain_equilibrium(length, segment, exact)
            # The chain's end tensions are those of its end segments: compared with the
            # BVP at the midpoints of those segments.
            row(
                length,
                f"chain l = {segment / 1e3:g} km",
                result,
                float(exact.tension_at(length - 0.5 * segment)),
                float(exact.tension_at(0.5 * segment)),
            )


if __name__ == "__main__":
    main()
