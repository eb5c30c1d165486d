"""CSV series and JSON summaries of a `SimulationResult`."""

import json
import pathlib

import numpy as np

from ..simulate import SimulationResult
from .safety import atomic_path, atomic_write_text

_CSV_MODES = 3  # the column scheme of the paper cases carries B1..B3 and A1..A3


def _columns(result: SimulationResult) -> dict[str, np.ndarray]:
    columns = {
        "t_s": result.time,
        "orbits": result.orbits,
        "length_m": result.length,
        "pitch_deg": result.pitch_deg,
        "roll_deg": result.roll_deg,
        "strain": result.strain,
    }
    shown = min(_CSV_MODES, result.num_modes)
    for n in range(shown):
        columns[f"B{n + 1}_m"] = result.in_plane[:, n]
    for n in range(shown):
        columns[f"A{n + 1}_m"] = result.out_of_plane[:, n]
    columns["tension_a_N"] = result.tension_shuttle
    columns["tension_b_N"] = result.tension_subsatellite
    if result.command is not None:  # closed loop (jaxtether.control)
        columns["length_rate_m_per_s"] = result.length_rate
        columns[result.command_name] = result.command
    return {name: np.asarray(values) for name, values in columns.items()}


def write_csv(result: SimulationResult, path) -> pathlib.Path:
    """Write one row per saved time with the columns
    `t_s,orbits,length_m,pitch_deg,roll_deg,strain,B1_m..B3_m,A1_m..A3_m,tension_a_N,
    tension_b_N` (fewer mode columns when N < 3). Units are in the names: s, m, deg, N.
    A closed-loop run adds `length_rate_m_per_s` and the commanded quantity,
    `reel_acceleration_m_per_s2` (rate control) or `reel_tension_N` (tension control).
    """
    path = pathlib.Path(path)
    columns = _columns(result)
    table = np.column_stack(list(columns.values()))
    with atomic_path(path) as temporary:
        np.savetxt(
            temporary, table, delimiter=",", header=",".join(columns), comments="", fmt="%.10g"
        )
    return path


def extrema(result: SimulationResult, series: np.ndarray) -> dict[str, float]:
    """The largest |value| of `series` with its sign, time (s) and orbits."""
    values = np.asarray(series)
    index = int(np.argmax(np.abs(values)))
    return {
        "abs_value": float(abs(values[index])),
        "value": float(values[index]),
        "time_s": float(result.time[index]),
        "orbits": float(result.orbits[index]),
    }


def write_summary(summary: dict, path) -> pathlib.Path:
    """Write a JSON summary (indented, keys in insertion order), atomically."""
    return atomic_write_text(path, json.dumps(summary, indent=2) + "\n")
