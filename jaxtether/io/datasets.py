"""Self-describing exports: pandas DataFrame and xarray Dataset / NetCDF.

Both use the column names of `jaxtether.io.columns` (those of the CSV). The DataFrame is
indexed by `t_s`; the Dataset has the dimensions `t_s` (s) and `mode` (1..N), a `units`
attribute and the CF `long_name` on every variable, and the modal amplitudes as `B_m`
and `A_m` over (`t_s`, `mode`); `xarray.open_dataset(path)` reopens it in one line.
NetCDF files are written with SciPy's NetCDF-3 writer, so no extra binary is needed.
"""

import pathlib
from typing import TYPE_CHECKING

import numpy as np

from .columns import SERIES_AFTER_MODES, SERIES_BEFORE_MODES, TIME, columns
from .safety import atomic_path

if TYPE_CHECKING:
    from ..result import SimulationResult


def to_dataframe(result: "SimulationResult"):
    """A `pandas.DataFrame` indexed by `t_s` (s), one column per series (`io.columns`)."""
    import pandas as pd

    table = {name: np.asarray(values) for name, values in columns(result).items()}
    index = pd.Index(table.pop(TIME), name=TIME)
    return pd.DataFrame(table, index=index)


def to_dataset(result: "SimulationResult", attributes: dict | None = None):
    """An `xarray.Dataset` with dimensions `t_s` (s) and `mode` (1..N) and units."""
    import xarray as xr

    variables = {}
    for name, (unit, long_name, getter) in {**SERIES_BEFORE_MODES, **SERIES_AFTER_MODES}.items():
        variables[name] = (
            TIME,
            np.asarray(getter(result)),
            {"units": unit, "long_name": long_name},
        )
    variables["B_m"] = (
        (TIME, "mode"),
        np.asarray(result.in_plane),
        {"units": "m", "long_name": "in-plane modal amplitudes B_n"},
    )
    variables["A_m"] = (
        (TIME, "mode"),
        np.asarray(result.out_of_plane),
        {"units": "m", "long_name": "out-of-plane modal amplitudes A_n"},
    )
    coordinates = {
        TIME: (TIME, np.asarray(result.time), {"units": "s", "long_name": "time from start"}),
        "mode": (
            "mode",
            np.arange(1, result.num_modes + 1),
            {"units": "1", "long_name": "sine mode number n"},
        ),
    }
    dataset = xr.Dataset(variables, coords=coordinates)
    dataset.attrs.update(
        {
            "title": "jaxtether simulation",
            "model": "modal model of Modi & Misra (1979)",
            "num_steps": int(result.num_steps),
            "num_rejected_steps": int(result.num_rejected_steps),
        }
    )
    if attributes:
        dataset.attrs.update(attributes)
    return dataset


def write_netcdf(result: "SimulationResult", path, attributes: dict | None = None) -> pathlib.Path:
    """Write the Dataset of `to_dataset` to a NetCDF file (atomically)."""
    path = pathlib.Path(path)
    dataset = to_dataset(result, attributes)
    with atomic_path(path) as temporary:
        dataset.to_netcdf(temporary, engine="scipy")
    return path
