"""The uncertain inputs: their names, how a draw enters the model, and seeding.

**Seeding.** Run $k$ of a study with seed $s$ draws input $p$ from the key
`fold_in(fold_in(key(s), k), crc32(p))` (`jax.random`, threefry). A run's inputs therefore
depend only on the seed, its index and the input's name: not on the chunk size, on the
order in which chunks run, on which worker ran them, or on which other inputs are
uncertain (adding an input leaves the draws of the others unchanged).
"""

import zlib
from collections.abc import Mapping

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from ..models.modal import ModalModel
from ..state import TetherState
from .distributions import AbstractDistribution

_BASE_PARAMETERS = {
    # name: (unit, meaning)
    "pitch": ("rad", "initial pitch, from the local vertical"),
    "roll": ("rad", "initial roll, from the orbital plane"),
    "pitch_rate": ("rad/s", "initial pitch rate"),
    "roll_rate": ("rad/s", "initial roll rate"),
    "rate_bias": ("-", "fractional error of the law's rate c: c -> c (1 + rate_bias)"),
    "axial_stiffness": ("N", "EA of the tether"),
    "shuttle_mass": ("kg", "Shuttle with reel and whole tether"),
    "subsatellite_mass": ("kg", "subsatellite"),
    "line_density": ("kg/m", "tether mass per unstretched length"),
}
_DRAG_PARAMETERS = {
    "tether_drag_coefficient": ("-", "Cd of the tether (cross-flow)"),
    "subsatellite_drag_coefficient": ("-", "Cd of the subsatellite"),
    "density_scale": ("-", "factor on the atmosphere's density (solar activity)"),
}


def known_parameters(num_modes: int, drag: bool) -> dict[str, tuple[str, str]]:
    """Names of the inputs that may be uncertain, with (unit, meaning).

    Mode amplitudes are `in_plane_n` ($B_n$, m) and `out_of_plane_n` ($A_n$, m) for
    $n = 1..N$; drag inputs exist only when the study has drag.
    """
    names = dict(_BASE_PARAMETERS)
    for n in range(1, num_modes + 1):
        names[f"in_plane_{n}"] = ("m", f"initial in-plane amplitude B_{n}")
        names[f"out_of_plane_{n}"] = ("m", f"initial out-of-plane amplitude A_{n}")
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
            if name in _DRAG_PARAMETERS:
                hint = " It needs drag: set drag = true."
            elif name.startswith(("in_plane_", "out_of_plane_")):
                hint = f" The study has num_modes = {num_modes} modes per plane."
            raise ValueError(
                f"unknown uncertain parameter {name!r}.{hint} Known: {', '.join(known)}."
            )
        if not isinstance(distribution, AbstractDistribution):
            raise ValueError(
                f"uncertain parameter {name!r}: {distribution!r} is not a distribution; "
                "give a Normal, Uniform, LogNormal or Truncated."
            )


def _name_code(name: str) -> int:
    # crc32 is fixed by its standard (ISO 3309), unlike Python's salted hash().
    return zlib.crc32(name.encode())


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
    model: ModalModel, state: TetherState, inputs: Mapping[str, Float[Array, ""]]
) -> tuple[ModalModel, TetherState]:
    """The nominal `model` and `state` with the drawn `inputs` (scalars) put in.

    Works on traced values (under `jax.vmap`): every input is an array field.
    """
    system = model.system
    for name in ("axial_stiffness", "shuttle_mass", "subsatellite_mass", "line_density"):
        if name in inputs:
            system = eqx.tree_at(lambda s, n=name: getattr(s, n), system, inputs[name])
    law = model.law
    if "rate_bias" in inputs:
        law = eqx.tree_at(lambda law_: law_.rate, law, law.rate * (1.0 + inputs["rate_bias"]))
    forces = model.forces
    drag_names = [name for name in _DRAG_PARAMETERS if name in inputs]
    if drag_names:
        # The runner puts the study's one AerodynamicDrag, over a ScaledAtmosphere, first.
        drag = forces[0]
        for name in ("tether_drag_coefficient", "subsatellite_drag_coefficient"):
            if name in inputs:
                drag = eqx.tree_at(lambda d, n=name: getattr(d, n), drag, inputs[name])
        if "density_scale" in inputs:
            drag = eqx.tree_at(lambda d: d.atmosphere.scale, drag, inputs["density_scale"])
        forces = (drag, *forces[1:])
    model = ModalModel(system, model.orbit, law, forces)

    replacements = {}
    for name in ("pitch", "roll", "pitch_rate", "roll_rate"):
        if name in inputs:
            replacements[name] = inputs[name]
    for field, prefix in (("in_plane", "in_plane_"), ("out_of_plane", "out_of_plane_")):
        amplitudes = getattr(state, field)
        for n in range(1, state.num_modes + 1):
            if f"{prefix}{n}" in inputs:
                amplitudes = amplitudes.at[n - 1].set(inputs[f"{prefix}{n}"])
        replacements[field] = amplitudes
    for name, value in replacements.items():
        state = eqx.tree_at(lambda s, n=name: getattr(s, n), state, value)
    return model, state
