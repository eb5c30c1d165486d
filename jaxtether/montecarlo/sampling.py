"""The uncertain inputs: their names, how a draw enters the model, and seeding.

**Seeding.** Run $k$ of a study with seed $s$ draws input $p$ from the key
`fold_in(fold_in(key(s), k), crc32(q))` (`jax.random`, threefry), where $q$ is the name of
the input's quantity without its unit (`seed_name`: `pitch` for `pitch_deg`, `in_plane_1`
for `B1_m`; the input names before units entered them, so that a study keeps its draws
across that renaming). A run's inputs therefore depend only on the seed, its index and
the input: not on the chunk size, on the order in which chunks run, on which worker ran
them, or on which other inputs are uncertain (adding an input leaves the draws of the
others unchanged).
"""

import zlib
from collections.abc import Mapping

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from ..control import ClosedLoopModel
from ..io.columns import in_plane_column, out_of_plane_column
from ..io.mission import SCHEMA
from ..models.modal import LinearisedModel, ModalModel
from ..state import TetherState
from .distributions import AbstractDistribution

_BASE_PARAMETERS = {
    # name: (unit, meaning); the names and units are those of the mission file's keys
    # (docs/missions.md, "Units in key names"), and a draw replaces the mission's value.
    "pitch_deg": ("deg", "initial pitch, from the local vertical (initial_state.pitch_deg)"),
    "roll_deg": ("deg", "initial roll, from the orbital plane (initial_state.roll_deg)"),
    "pitch_rate_deg_per_s": ("deg/s", "initial pitch rate (initial_state.pitch_rate_deg_per_s)"),
    "roll_rate_deg_per_s": ("deg/s", "initial roll rate (initial_state.roll_rate_deg_per_s)"),
    "rate_bias": ("-", "fractional error of the law's rate c: c -> c (1 + rate_bias)"),
    "axial_stiffness_N": ("N", "EA of the tether (system.axial_stiffness_N)"),
    "shuttle_mass_kg": ("kg", "Shuttle with reel and whole tether (system.shuttle_mass_kg)"),
    "subsatellite_mass_kg": ("kg", "subsatellite (system.subsatellite_mass_kg)"),
    "line_density_kg_per_m": ("kg/m", "tether mass per length (system.line_density_kg_per_m)"),
}
_DRAG_PARAMETERS = {
    "tether_drag_coefficient": ("-", "Cd of the tether (atmosphere.tether_drag_coefficient)"),
    "subsatellite_drag_coefficient": (
        "-",
        "Cd of the subsatellite (atmosphere.subsatellite_drag_coefficient)",
    ),
    "density_scale": ("-", "factor on the atmosphere's density (atmosphere.density_scale)"),
}
# The mission-file keys whose range (jaxtether.io.mission.SCHEMA) a draw must respect,
# and rate_bias's own: the biased rate c (1 + rate_bias) keeps the sign of c.
_RANGE_KEYS = {
    "axial_stiffness_N": "system",
    "shuttle_mass_kg": "system",
    "subsatellite_mass_kg": "system",
    "line_density_kg_per_m": "system",
    "tether_drag_coefficient": "atmosphere",
    "subsatellite_drag_coefficient": "atmosphere",
    "density_scale": "atmosphere",
}
_RATE_BIAS_RANGE = (lambda bias: bias > -1.0, "> -1")
# Input names of the earlier format (SI units, no unit in the name) -> today's name.
_RENAMED = {
    "pitch": "pitch_deg (now in degrees)",
    "roll": "roll_deg (now in degrees)",
    "pitch_rate": "pitch_rate_deg_per_s (now in deg/s)",
    "roll_rate": "roll_rate_deg_per_s (now in deg/s)",
    "axial_stiffness": "axial_stiffness_N",
    "shuttle_mass": "shuttle_mass_kg",
    "subsatellite_mass": "subsatellite_mass_kg",
    "line_density": "line_density_kg_per_m",
}
# System fields (SI) set by the inputs of the same quantity.
_SYSTEM_INPUTS = {
    "axial_stiffness_N": "axial_stiffness",
    "shuttle_mass_kg": "shuttle_mass",
    "subsatellite_mass_kg": "subsatellite_mass",
    "line_density_kg_per_m": "line_density",
}
# State fields (rad, rad/s) set by the inputs in degrees.
_ANGLE_INPUTS = {
    "pitch_deg": "pitch",
    "roll_deg": "roll",
    "pitch_rate_deg_per_s": "pitch_rate",
    "roll_rate_deg_per_s": "roll_rate",
}


def _old_mode_name(name: str) -> str | None:
    # in_plane_n / out_of_plane_n of the earlier format -> Bn_m / An_m.
    for prefix, letter in (("in_plane_", "B"), ("out_of_plane_", "A")):
        number = name.removeprefix(prefix)
        if name.startswith(prefix) and number.isdigit():
            return f"{letter}{number}_m"
    return None


def known_parameters(num_modes: int, drag: bool) -> dict[str, tuple[str, str]]:
    """Names of the inputs that may be uncertain, with (unit, meaning).

    Mode amplitudes are `Bn_m` ($B_n$, m) and `An_m` ($A_n$, m) for $n = 1..N$ (the
    column names of `jaxtether.io.columns`); drag inputs exist only when the mission has
    drag.
    """
    names = dict(_BASE_PARAMETERS)
    for n in range(1, num_modes + 1):
        names[in_plane_column(n)] = ("m", f"initial in-plane amplitude B_{n}")
        names[out_of_plane_column(n)] = ("m", f"initial out-of-plane amplitude A_{n}")
    if drag:
        names.update(_DRAG_PARAMETERS)
    return names


def check_uncertainties(
    uncertainties: Mapping[str, AbstractDistribution], num_modes: int, drag: bool
) -> None:
    """Raise `ValueError` naming any unknown input or non-distribution entry."""
    known = known_parameters(num_modes, drag)
    for name, distribution in uncertainties.items():
        if name not in known:
            hint = ""
            renamed = _RENAMED.get(name) or _old_mode_name(name)
            if renamed is not None:
                hint = f" It is now called {renamed}."
            elif name in _DRAG_PARAMETERS:
                hint = (
                    " It needs drag: give the mission an [atmosphere] section with a model "
                    "other than 'none'."
                )
            elif name[:1] in "AB" and name.endswith("_m"):
                hint = f" The mission has num_modes = {num_modes} modes per plane."
            raise ValueError(
                f"unknown uncertain parameter {name!r}.{hint} Known: {', '.join(known)}."
            )
        if not isinstance(distribution, AbstractDistribution):
            raise ValueError(
                f"uncertain parameter {name!r}: {distribution!r} is not a distribution; "
                "give a Normal, Uniform, LogNormal or Truncated."
            )
        _check_range(name, distribution)


def _check_range(name: str, distribution: AbstractDistribution) -> None:
    """Raise `ValueError` if `distribution` can draw a value the input may not take.

    A drawn value that the mission file would refuse (a negative mass, say) is a run
    that describes nothing, and may run to `max_steps`; so the distribution's
    `draw_range` must lie inside the key's allowed range (the range's ends are checked:
    every allowed range here is an interval).
    """
    if name in _RANGE_KEYS:
        key = SCHEMA[_RANGE_KEYS[name]][name]
        check, allowed, where = key.check, key.allowed, f"{_RANGE_KEYS[name]}.{name}"
    elif name == "rate_bias":
        (check, allowed), where = _RATE_BIAS_RANGE, name
    else:
        return
    low, high = distribution.draw_range()
    if check is not None and not (check(low) and check(high)):
        raise ValueError(
            f"uncertain parameter {name!r}: {distribution.describe()} draws values from "
            f"{low:g} to {high:g}, but {where} must be {allowed}; bound the distribution "
            "inside that range (a uniform's low and high, a normal's low = ..., or a "
            "lognormal for a positive input)."
        )


def seed_name(name: str) -> str:
    """The name whose crc32 seeds the draws of input `name` (module docstring)."""
    for old, new in _RENAMED.items():
        if name == new.split(" ")[0]:
            return old
    for prefix, letter in (("in_plane_", "B"), ("out_of_plane_", "A")):
        number = name.removeprefix(letter).removesuffix("_m")
        if name == f"{letter}{number}_m" and number.isdigit():
            return f"{prefix}{number}"
    return name


def _name_code(name: str) -> int:
    # crc32 is fixed by its standard (ISO 3309), unlike Python's salted hash().
    return zlib.crc32(seed_name(name).encode())


def sample(
    uncertainties: Mapping[str, AbstractDistribution],
    seed: int,
    run_indices: Int[Array, " runs"] | np.ndarray,
) -> dict[str, Float[Array, " runs"]]:
    """Draw every uncertain input for the runs `run_indices` (see the module docstring).

    **Returns:** a dict name -> float64 array of shape `(runs,)`.
    """
    root = jax.random.key(int(seed))
    indices = jnp.asarray(run_indices, dtype=jnp.uint32)
    draws = {}
    for name in sorted(uncertainties):
        code = jnp.asarray(_name_code(name), dtype=jnp.uint32)
        distribution = uncertainties[name]

        def draw(index, distribution=distribution, code=code):
            return distribution.sample(jax.random.fold_in(jax.random.fold_in(root, index), code))

        draws[name] = jax.vmap(draw)(indices)
    return draws


def apply_inputs(
    model: ModalModel | LinearisedModel | ClosedLoopModel,
    state: TetherState,
    inputs: Mapping[str, Float[Array, ""]],
    pitch_offset: float = 0.0,
    roll_offset: float = 0.0,
    out_of_plane_offset: tuple[float, ...] = (),
    in_plane_offset: tuple[float, ...] = (),
) -> tuple[ModalModel | LinearisedModel | ClosedLoopModel, TetherState]:
    """The nominal `model` and `state` with the drawn `inputs` (scalars) put in.

    A draw replaces the mission's value of the same key (converted to SI: degrees to
    radians). `pitch_offset` (rad) is added to a drawn pitch: the drag equilibrium pitch
    of a mission with `initial_state.start_at_reference`, which the mission adds to its
    `pitch_deg` too (or the static equilibrium's of `start_at_equilibrium`);
    `roll_offset` (rad), `out_of_plane_offset` and `in_plane_offset` (m, one per mode) to
    a drawn roll, $A_n$, $B_n$: the rest of that equilibrium. Works on traced values
    (under `jax.vmap`): every input is an array field. A `ClosedLoopModel` keeps its
    feedback law, reel and limits; the draws change its system, forces and state.
    """
    linearised = model if isinstance(model, LinearisedModel) else None
    modal = model.nonlinear if isinstance(model, LinearisedModel) else model
    system = modal.system
    for name, field in _SYSTEM_INPUTS.items():
        if name in inputs:
            system = eqx.tree_at(lambda s, f=field: getattr(s, f), system, inputs[name])
    law = modal.law
    if "rate_bias" in inputs:
        law = eqx.tree_at(lambda law_: law_.rate, law, law.rate * (1.0 + inputs["rate_bias"]))
    forces = modal.forces
    drag_names = [name for name in _DRAG_PARAMETERS if name in inputs]
    if drag_names:
        # The mission's one AerodynamicDrag comes first; the runner puts its atmosphere
        # under a ScaledAtmosphere when density_scale is uncertain.
        drag = forces[0]
        for name in ("tether_drag_coefficient", "subsatellite_drag_coefficient"):
            if name in inputs:
                drag = eqx.tree_at(lambda d, n=name: getattr(d, n), drag, inputs[name])
        if "density_scale" in inputs:
            drag = eqx.tree_at(lambda d: d.atmosphere.scale, drag, inputs["density_scale"])
        forces = (drag, *forces[1:])
    if isinstance(modal, ClosedLoopModel):
        # The config refuses rate_bias for a feedback law (its reel follows the state).
        model = ClosedLoopModel(system, modal.orbit, law, forces, modal.reel, modal.limits)
    else:
        modal = ModalModel(system, modal.orbit, law, forces)
        model = modal if linearised is None else LinearisedModel(modal, linearised.reference_pitch)

    replacements = {}
    for name, field in _ANGLE_INPUTS.items():
        if name in inputs:
            replacements[field] = jnp.deg2rad(inputs[name])
    if "pitch" in replacements and pitch_offset != 0.0:
        replacements["pitch"] = replacements["pitch"] + pitch_offset
    if "roll" in replacements and roll_offset != 0.0:
        replacements["roll"] = replacements["roll"] + roll_offset
    mode_offsets = {"out_of_plane": out_of_plane_offset, "in_plane": in_plane_offset}
    for field, column in (("in_plane", in_plane_column), ("out_of_plane", out_of_plane_column)):
        amplitudes = getattr(state, field)
        for n in range(1, state.num_modes + 1):
            if column(n) in inputs:
                value = inputs[column(n)]
                offset = mode_offsets[field]
                if offset and offset[n - 1] != 0.0:
                    value = value + offset[n - 1]
                amplitudes = amplitudes.at[n - 1].set(value)
        replacements[field] = amplitudes
    for name, value in replacements.items():
        state = eqx.tree_at(lambda s, n=name: getattr(s, n), state, value)
    return model, state
