"""CSV series and JSON summaries of a `SimulationResult`."""

import json
import pathlib
from typing import TYPE_CHECKING

import numpy as np

from .columns import TIME, columns
from .safety import atomic_path, atomic_write_text

if TYPE_CHECKING:
    from ..result import SimulationResult


def write_csv(result: "SimulationResult", path) -> pathlib.Path:
    """Write one row per saved time, one column per series of `jaxtether.io.columns`:
    `t_s,orbits,length_m,pitch_deg,roll_deg,strain,B1_m..BN_m,A1_m..AN_m,
    tension_shuttle_N,tension_subsatellite_N,jacobi_J`, and for a closed-loop run
    `length_rate_m_per_s` and the commanded quantity. Units are in the names. Written
    atomically (`jaxtether.io.safety.atomic_path`).
    """
    path = pathlib.Path(path)
    table = {name: np.asarray(values) for name, values in columns(result).items()}
    with atomic_path(path) as temporary:
        np.savetxt(
            temporary,
            np.column_stack(list(table.values())),
            delimiter=",",
            header=",".join(table),
            comments="",
            fmt="%.10g",
        )
    return path


def extrema(result: "SimulationResult", series: np.ndarray) -> dict[str, float]:
    """The largest |value| of `series` with its sign, time (`t_s`, s) and orbits."""
    values = np.asarray(series)
    index = int(np.argmax(np.abs(values)))
    return {
        "abs_value": float(abs(values[index])),
        "value": float(values[index]),
        TIME: float(result.time[index]),
        "orbits": float(result.orbits[index]),
    }


def write_summary(summary: dict, path) -> pathlib.Path:
    """Write a JSON summary (indented, keys in insertion order), atomically."""
    return atomic_write_text(path, json.dumps(summary, indent=2) + "\n")
