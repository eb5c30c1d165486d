"""Checks that a run describes something physically possible, before and after it.

A run can integrate cleanly and still describe nothing real: a tether longer than the
orbit's altitude puts the subsatellite underground; without `tension_only` the modal
model lets the tether push (negative tension); a strain of several hundred per cent is
far outside any tether material; a pitch past 90 deg is a tumbling system, outside the
small-libration setting of the paper (docs/physics.md). `check_before_run` rejects what
the inputs already decide; `physical_flags` flags what only the run shows. The command
line puts the flags in every summary (docs/missions.md, "Reliability").

Geometry (straight tether, spherical Earth of the equatorial radius, the altitude datum of
mission files): the centre of mass S follows the orbit at radius $R_0(t)$; the
centre of mass lies at $d = (\\rho_c L^2/2 + m_b L)/m$ from the attachment point towards
the subsatellite, so the subsatellite is at $\\ell = L(1 + \\epsilon) - d$ below S along the
tether, and its altitude is $R_0 - \\ell\\cos\\alpha\\cos\\gamma - R_E$ (pitch $\\alpha$
and roll $\\gamma$ from the downward local vertical). The transverse modes (metres, on
kilometres of tether) are neglected.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .constants import EARTH_EQUATORIAL_RADIUS

MAX_STRAIN = 0.1
"""Largest axial strain accepted as physical (dimensionless).

Tether fibres break far below it: Kevlar 49 at about 2.4 %, polyethylene (Dyneema) at
about 3.5 % (manufacturers' data sheets); 10 % is the bound the mission files already put
on an initial strain, kept here so that only gross failures are flagged.
"""
COMPRESSION_TOLERANCE_N = 1.0
"""Largest push (N) of a tether that is not `tension_only` still counted as slack.

Without `tension_only` the modal model's tension is $EA\\,\\epsilon$ and may dip below
zero. A dip of a fraction of a newton is a tether going briefly slack, which the Monte
Carlo studies report as such (column `slack`: 132 of the 1000 runs of
docs/montecarlo.md dip below 0 N, 12 of them below -1 N), so only a tether that pushes
harder than this is flagged: the issue's 50 m/s deployment pushes with 13 N, the Fig. 4
retrieval with about 500 N. The bound is a judgement, not a material property: about
2 % of the gravity-gradient tension of a 100 km tether, and 1.6 times the 0.6 N of a
1 km one.
"""
MAX_ANGLE_DEG = 90.0
"""|pitch| or |roll| beyond it (deg) means the system tumbles."""

FLAG_NAMES = ("ground_impact", "compression", "excess_strain", "tumbling")
"""The flags of `physical_flags`, in the order they are reported."""


def subsatellite_distance(system, length, strain=0.0):
    """Distance (m) from the centre of mass S to the subsatellite along a straight tether.

    **Arguments:** `system` (`TetherSystem`), unstretched `length` $L$ (m), axial
    `strain` $\\epsilon$.
    """
    total = system.shuttle_mass + system.subsatellite_mass
    attachment = (system.line_density * length**2 / 2 + system.subsatellite_mass * length) / total
    return length * (1.0 + strain) - attachment


def check_before_run(system, orbit, law, duration, samples: int = 2001, lengths=None) -> None:
    """Reject a run whose subsatellite would reach the ground (or leave the atmosphere
    models' range, which starts at the surface) whatever the dynamics.

    The lowest possible altitude is that of a subsatellite straight below S at the
    perigee, with the longest unstretched length of the law over `duration` (s),
    sampled at `samples` times, or taken from `lengths` (m) when the caller has them
    already (`law_lengths`).

    **Raises:** `ValueError` naming the numbers and the fix.
    """
    if lengths is None:
        lengths = law_lengths(law, duration, samples)
    longest = float(np.max(lengths))
    perigee = float(orbit.semi_major_axis) * (1.0 - float(orbit.eccentricity))
    lowest = perigee - float(subsatellite_distance(system, longest)) - EARTH_EQUATORIAL_RADIUS
    if lowest < 0:
        raise ValueError(
            f"the subsatellite would be {-lowest / 1e3:.1f} km below the Earth's surface: "
            f"the tether reaches {longest / 1e3:.1f} km and the perigee altitude is "
            f"{(perigee - EARTH_EQUATORIAL_RADIUS) / 1e3:.1f} km; shorten the tether or "
            "raise the orbit."
        )


@eqx.filter_jit
def _law_lengths(law, duration, samples: int):
    return jax.vmap(lambda t: law(t).length)(jnp.linspace(0.0, duration, samples))


def law_lengths(law, duration, samples: int = 2001) -> np.ndarray:
    """The law's unstretched length (m) at `samples` evenly spaced times over
    `[0, duration]` (s), ends included.

    Compiled, as one program: evaluated op by op, the law's few dozen operations cost a
    command a fifth of a second of dispatch at start-up.
    """
    return np.asarray(_law_lengths(law, jnp.asarray(float(duration)), samples))


def physical_quantities(result, system, orbit) -> dict:
    """The extremes the flags are judged on, from a `SimulationResult` (jittable).

    **Returns:** a dict of scalars: `lowest_subsatellite_altitude_m` (m), `min_tension_N`
    (N, the smaller end tension), `max_strain`, `max_abs_angle_deg` (deg, pitch or roll),
    over the saved points that are finite.
    """
    finite = jnp.all(jnp.isfinite(result.coordinates), axis=-1) & jnp.all(
        jnp.isfinite(result.velocities), axis=-1
    )
    radius = jax.vmap(lambda t: orbit.state(t).radius)(jnp.where(finite, result.time, 0.0))
    below = subsatellite_distance(system, result.length, result.strain) * (
        jnp.cos(result.pitch) * jnp.cos(result.roll)
    )
    altitude = radius - below - EARTH_EQUATORIAL_RADIUS
    tension = jnp.minimum(result.tension_shuttle, result.tension_subsatellite)
    angle = jnp.maximum(jnp.abs(result.pitch_deg), jnp.abs(result.roll_deg))
    return {
        "lowest_subsatellite_altitude_m": jnp.min(jnp.where(finite, altitude, jnp.inf)),
        "min_tension_N": jnp.min(jnp.where(finite, tension, jnp.inf)),
        "max_strain": jnp.max(jnp.where(finite, result.strain, -jnp.inf)),
        "max_abs_angle_deg": jnp.max(jnp.where(finite, angle, -jnp.inf)),
    }


# Compiled as one program: op by op it costs a command 0.3 s of dispatch at start-up.
_compiled_quantities = eqx.filter_jit(physical_quantities)


def flags_from_quantities(quantities: dict, tension_only: bool) -> dict:
    """The flags (true: impossible) from `physical_quantities`; works on arrays too."""
    compression = quantities["min_tension_N"] < -COMPRESSION_TOLERANCE_N
    if tension_only:
        # A tension-only tether goes slack instead of pushing: no compression to flag.
        compression = compression & False
    return {
        "ground_impact": quantities["lowest_subsatellite_altitude_m"] < 0,
        "compression": compression,
        "excess_strain": quantities["max_strain"] > MAX_STRAIN,
        "tumbling": quantities["max_abs_angle_deg"] > MAX_ANGLE_DEG,
    }


def physical_flags(result, system, orbit) -> tuple[dict, dict]:
    """The flags of a finished run and the quantities behind them, as plain Python.

    **Returns:** `(flags, quantities)`: `flags` maps each of `FLAG_NAMES` to a bool
    (true: that impossibility happened), `quantities` the numbers of
    `physical_quantities` as floats.
    """
    computed = _compiled_quantities(result, system, orbit)
    quantities = {name: float(value) for name, value in computed.items()}
    flags = {
        name: bool(value)
        for name, value in flags_from_quantities(quantities, system.tension_only).items()
    }
    return flags, quantities


def describe(flags: dict, quantities: dict) -> str:
    """One line naming the raised flags with their numbers."""
    parts = []
    if flags.get("ground_impact"):
        altitude = quantities["lowest_subsatellite_altitude_m"] / 1e3
        parts.append(f"ground impact (subsatellite altitude {altitude:.1f} km)")
    if flags.get("compression"):
        parts.append(
            f"compression without tension_only (tension {quantities['min_tension_N']:.3g} N "
            f"< -{COMPRESSION_TOLERANCE_N:g} N)"
        )
    if flags.get("excess_strain"):
        parts.append(f"strain {quantities['max_strain']:.3g} > {MAX_STRAIN:g}")
    if flags.get("tumbling"):
        parts.append(f"tumbling (|angle| {quantities['max_abs_angle_deg']:.0f} deg > 90 deg)")
    return "; ".join(parts)
