"""Self-describing exports: pandas DataFrame and xarray Dataset / NetCDF.

The Dataset has named dimensions (`time`, `mode`), a `units` attribute on every
variable and the CF `long_name`; `xarray.open_dataset(path)` reopens it in one line.
NetCDF files are written with SciPy's NetCDF-3 writer, so no extra binary is needed.
"""

import pathlib

import numpy as np

from ..simulate import SimulationResult
from .safety import atomic_path

_SERIES = {
    # name: (unit, long name, getter)
    "orbits": ("1", "time in orbital periods", lambda r: r.orbits),
    "length": ("m", "unstretched deployed tether length L", lambda r: r.length),
    "pitch": ("deg", "pitch, deviation from the local vertical", lambda r: r.pitch_deg),
    "roll": ("deg", "roll, deviation from the orbital plane", lambda r: r.roll_deg),
    "strain": ("1", "uniform axial strain", lambda r: r.strain),
    "tension_shuttle": ("N", "tether tension at the Shuttle end", lambda r: r.tension_shuttle),
    "tension_subsatellite": (
        "N",
        "tether tension at the subsatellite end",
        lambda r: r.tension_subsatellite,
    ),
    "jacobi": ("J", "Jacobi integral h = qdot . dL/dqdot - L", lambda r: r.jacobi),
}


def to_dataframe(result: SimulationResult):
    """A `pandas.DataFrame` indexed by time (s), one column per series.

    Column names carry units: `pitch_deg`, `B1_m`, `tension_shuttle_N`, ...
    """
    import pandas as pd

    columns = {}
    for name, (unit, _, getter) in _SERIES.items():
        suffix = "" if unit == "1" else f"_{unit}"
        columns[name + suffix] = np.asarray(getter(result))
    for n in range(result.num_modes):
        columns[f"B{n + 1}_m"] = np.asarray(result.in_plane[:, n])
        columns[f"A{n + 1}_m"] = np.asarray(result.out_of_plane[:, n])
    index = pd.Index(np.asarray(result.time), name="time_s")
    return pd.DataFrame(columns, index=index)


def to_dataset(result: SimulationResult, attributes: dict | None = None):
    """An `xarray.Dataset` with dimensions `time` (s) and `mode` (1..N) and units."""
    import xarray as xr

    variables = {}
    for name, (unit, long_name, getter) in _SERIES.items():
        variables[name] = (
            "time",
            np.asarray(getter(result)),
            {"units": unit, "long_name": long_name},
        )
    variables["in_plane"] = (
        ("time", "mode"),
        np.asarray(result.in_plane),
        {"units": "m", "long_name": "in-plane modal amplitudes B_n"},
    )
    variables["out_of_plane"] = (
        ("time", "mode"),
        np.asarray(result.out_of_plane),
        {"units": "m", "long_name": "out-of-plane modal amplitudes A_n"},
    )
    coordinates = {
        "time": ("time", np.asarray(result.time), {"units": "s", "long_name": "time from start"}),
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


def write_netcdf(result: SimulationResult, path, attributes: dict | None = None) -> pathlib.Path:
    """Write the Dataset of `to_dataset` to a NetCDF file (atomically)."""
    path = pathlib.Path(path)
    dataset = to_dataset(result, attributes)
    with atomic_path(path) as temporary:
        dataset.to_netcdf(temporary, engine="scipy")
    return path
