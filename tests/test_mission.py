"""Mission files: strict validation, round trip, and the self-describing exports."""

import numpy as np
import pytest

import jaxtether as jt
from jaxtether import io

# The module's fixtures are computed once: its tests share one pytest-xdist worker
# (`--dist loadgroup`, pyproject.toml).
pytestmark = pytest.mark.xdist_group("mission")

VALID = """
[system]
num_modes = 2

[orbit]
perigee_altitude_km = 220.0

[law]
type = "combination"
initial_length_km = 1.0
rate_per_s = 5e-4
first_switch_length_km = 10.0
second_switch_length_km = 90.0

[simulation]
duration_s = 300.0
num_saves = 31
"""


def _replace(old: str, new: str) -> str:
    assert old in VALID, old
    return VALID.replace(old, new)


MALFORMED = [
    # (mission text, the key path the message must name)
    (VALID + "\n[weather]\nwind = 1\n", "weather"),
    (_replace("num_modes = 2", "num_modes = 2\nmodes = 3"), "system.modes"),
    (_replace("num_modes = 2", "num_modes = 2.5"), "system.num_modes"),
    (_replace("num_modes = 2", "num_modes = -1"), "system.num_modes"),
    (_replace("num_modes = 2", "num_modes = true"), "system.num_modes"),
    (_replace("num_modes = 2", "shuttle_mass_kg = -5.0"), "system.shuttle_mass_kg"),
    (_replace("num_modes = 2", 'axial_stiffness_N = "stiff"'), "system.axial_stiffness_N"),
    (
        _replace("perigee_altitude_km = 220.0", "perigee_altitude_km = 10.0"),
        "orbit.perigee_altitude_km",
    ),
    (_replace("perigee_altitude_km = 220.0", "eccentricity = 0.1"), "orbit.perigee_altitude_km"),
    (
        _replace("perigee_altitude_km = 220.0", "perigee_altitude_km = nan"),
        "orbit.perigee_altitude_km",
    ),
    (_replace('type = "combination"', 'type = "spiral"'), "law.type"),
    (_replace("rate_per_s = 5e-4", "rate_per_s = 0.0"), "law.rate_per_s"),
    (_replace("rate_per_s = 5e-4\n", ""), "law.rate_per_s"),
    (_replace("second_switch_length_km = 90.0", "second_switch_length_km = 5.0"), "law"),
    (
        _replace(
            "second_switch_length_km = 90.0",
            "second_switch_length_km = 90.0\nfinal_length_km = 50.0",
        ),
        "law.final_length_km",
    ),
    (_replace("duration_s = 300.0", "orbits = 2.0\nduration_s = 300.0"), "simulation.orbits"),
    (_replace("duration_s = 300.0\n", ""), "simulation.orbits"),
    (_replace("num_saves = 31", "num_saves = 1"), "simulation.num_saves"),
    (_replace("num_saves = 31", 'num_saves = 31\nequations = "cubic"'), "simulation.equations"),
    (_replace("num_saves = 31", 'num_saves = 31\nsolver = "euler"'), "simulation.solver"),
    (VALID + "\n[initial_state]\nin_plane_m = [1.0]\n", "initial_state.in_plane_m"),
    (VALID + "\n[initial_state]\npitch_deg = 120.0\n", "initial_state.pitch_deg"),
    (VALID + '\n[initial_state]\nstrain = "stretched"\n', "initial_state.strain"),
    (VALID + '\n[output]\nformats = ["png", "gif"]\n', "output.formats"),
    (VALID.replace("[orbit]\nperigee_altitude_km = 220.0\n", ""), "orbit"),
    ("[system\nnum_modes = 2", "not valid TOML"),
]


@pytest.mark.parametrize("text, path", MALFORMED, ids=[p for _, p in MALFORMED])
def test_malformed_mission_names_the_key(text, path):
    with pytest.raises(io.MissionError) as raised:
        io.loads_mission(text)
    assert path in str(raised.value), str(raised.value)


def test_valid_mission_round_trips(tmp_path):
    mission = io.loads_mission(VALID)
    path = io.save_mission(mission, tmp_path / "mission.toml")
    again = io.load_mission(path)
    assert again.table == mission.table
    assert io.dumps_mission(again) == io.dumps_mission(mission)
    # Units converted to SI on the way in.
    assert float(mission.law.first_switch_length) == 10e3
    assert float(mission.orbit.semi_major_axis) == jt.constants.EARTH_EQUATORIAL_RADIUS + 220e3


@pytest.fixture(scope="module")
def short_result():
    mission = io.loads_mission(VALID)
    return jt.simulate(
        mission.system,
        mission.orbit,
        mission.law,
        mission.initial_state,
        **mission.simulate_options(),
    )


def test_netcdf_reopens_with_units_and_dimensions(short_result, tmp_path):
    import xarray as xr

    path = io.write_netcdf(short_result, tmp_path / "run.nc")
    with xr.open_dataset(path) as dataset:
        assert dataset["B_m"].dims == ("t_s", "mode")
        assert dataset["pitch_deg"].attrs["units"] == "deg"
        assert dataset["tension_shuttle_N"].attrs["units"] == "N"
        assert dataset["t_s"].attrs["units"] == "s"
        # Written as float64, reopened bit for bit.
        np.testing.assert_array_equal(
            dataset["pitch_deg"].values, np.asarray(short_result.pitch_deg)
        )
        np.testing.assert_array_equal(dataset["mode"].values, [1, 2])
        # One naming: every DataFrame column is a NetCDF variable of the same name, or
        # mode n of B_m / A_m.
        frame = short_result.to_dataframe()
        for column in frame.columns:
            if column[0] in "AB" and column[1:-2].isdigit():
                values = dataset[f"{column[0]}_m"].sel(mode=int(column[1:-2])).values
            else:
                values = dataset[column].values
            np.testing.assert_array_equal(values, frame[column].to_numpy())


@pytest.mark.parametrize("modes", [2, 0])
def test_netcdf_writer_matches_xarrays_own(short_result, tmp_path, modes):
    """`write_netcdf` writes with SciPy directly (no xarray import in the commands); the
    file must be the one xarray's own writer makes of `to_dataset`: the same variables,
    dimensions, types and attributes, and the same Dataset when reopened. Exact: both
    are the same float64 values and text in the same NetCDF-3 format. With no modes the
    file leaves out `mode`, `B_m` and `A_m` (a zero-length `mode` would be NetCDF-3's
    record dimension, and xarray's own file of it cannot be reopened)."""
    import dataclasses

    import xarray as xr
    from scipy.io import netcdf_file

    if modes == 0:
        short_result = dataclasses.replace(
            short_result,
            coordinates=short_result.coordinates[:, :3],
            velocities=short_result.velocities[:, :3],
            num_modes=0,
        )

    attributes = {"mission": '[system]\ntitle = "Fig. 2(a) — ü"\n', "physical": 1}
    ours = io.write_netcdf(short_result, tmp_path / "ours.nc", attributes)
    theirs = tmp_path / "xarray.nc"
    dataset = io.to_dataset(short_result, attributes)
    if modes == 0:
        dataset = dataset.drop_vars(["B_m", "A_m", "mode"])
    dataset.to_netcdf(theirs, engine="scipy")
    with xr.open_dataset(ours) as mine, xr.open_dataset(theirs) as reference:
        xr.testing.assert_identical(mine, reference)
    with netcdf_file(ours, mmap=False) as mine, netcdf_file(theirs, mmap=False) as reference:
        assert mine.version_byte == reference.version_byte
        assert mine.dimensions == reference.dimensions
        assert mine._attributes.keys() == reference._attributes.keys()
        for key, value in reference._attributes.items():
            assert mine._attributes[key] == value, key
        assert mine.variables.keys() == reference.variables.keys()
        for name, variable in reference.variables.items():
            other = mine.variables[name]
            assert other.dimensions == variable.dimensions, name
            assert other.data.dtype == variable.data.dtype, name
            np.testing.assert_array_equal(other.data, variable.data)
            # _FillValue is NaN on both, and NaN != NaN: compare its text.
            assert repr(other._attributes) == repr(variable._attributes), name


def test_dataframe_columns_carry_units(short_result):
    frame = short_result.to_dataframe()
    assert frame.index.name == "t_s"
    for column in ("pitch_deg", "B1_m", "A2_m", "tension_shuttle_N", "length_m"):
        assert column in frame.columns
    np.testing.assert_array_equal(frame["B2_m"].to_numpy(), np.asarray(short_result.in_plane[:, 1]))


def test_csv_and_dataframe_share_the_column_names(short_result, tmp_path):
    path = io.write_csv(short_result, tmp_path / "run.csv")
    header = path.read_text().splitlines()[0].split(",")
    frame = short_result.to_dataframe()
    assert header == [frame.index.name, *frame.columns]
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    # The CSV holds 10 significant digits (%.10g): a relative error below 5e-10.
    np.testing.assert_allclose(table[:, 1:], frame.to_numpy(), rtol=1e-9, atol=0.0)


def test_reprs_show_units():
    # A user printing an object sees the physical parameters with their units.
    assert "subsatellite_mass=150 kg" in repr(jt.TetherSystem.shuttle_subsatellite())
    assert "rate=0.0005 1/s" in repr(jt.CombinationLaw(1e3, 5e-4, 10e3, 90e3))
    assert "semi_major_axis=6.59814e+06 m" in repr(jt.KeplerOrbit.circular(220e3))


# --- [atmosphere] model = "msis" (jaxtether.msis) -----------------------------------------

MSIS = (
    VALID
    + """
[atmosphere]
model = "msis"
date = 2019-12-15T12:00:00Z
f107_sfu = 70.0
f107a_sfu = 70.0
ap = 4.0
latitude_deg = 10.0
"""
)


def _msis(old: str, new: str) -> str:
    assert old in MSIS, old
    return MSIS.replace(old, new)


MSIS_MALFORMED = [
    (_msis("f107_sfu = 70.0\n", ""), "atmosphere.f107_sfu: missing"),
    (_msis("ap = 4.0\n", ""), "atmosphere.ap: missing"),
    (_msis("date = 2019-12-15T12:00:00Z\n", ""), "atmosphere.date: missing"),
    (_msis("f107_sfu = 70.0", "f107_sfu = 700.0"), "atmosphere.f107_sfu = 700.0"),
    (_msis("ap = 4.0", "ap = -3.0"), "atmosphere.ap = -3.0"),
    (_msis("latitude_deg = 10.0", "latitude_deg = 100.0"), "atmosphere.latitude_deg"),
    (_msis("date = 2019-12-15T12:00:00Z", 'date = "15 Dec 2019"'), "atmosphere.date"),
    (
        _msis(
            "ap = 4.0", "ap = 4.0\ngrid_lower_altitude_km = 100.0\ngrid_upper_altitude_km = 101.0"
        ),
        "atmosphere.grid_upper_altitude_km",
    ),
    (_msis('model = "msis"', 'model = "table"'), "used only by model = 'msis'"),
]


@pytest.mark.parametrize("text, message", MSIS_MALFORMED, ids=[m for _, m in MSIS_MALFORMED])
def test_malformed_msis_atmosphere_names_the_key(text, message):
    with pytest.raises(io.MissionError, match=message.replace("(", r"\(")):
        io.loads_mission(text)


def test_msis_mission_builds_the_nrlmsis_profile_and_round_trips(tmp_path):
    pytest.importorskip("pymsis")
    import datetime

    from jaxtether.io.mission import atmosphere_metadata
    from jaxtether.msis import MSISInputs, msis_density

    mission = io.loads_mission(MSIS)
    (drag,) = mission.forces
    # The profile is NRLMSIS at the file's date, place and indices (a TOML date-time with
    # Z and a plain ISO string give the same UTC time); 1e-3 as in test_atmosphere.py.
    inputs = MSISInputs(datetime.datetime(2019, 12, 15, 12), 70.0, 70.0, 4.0, latitude=10.0)
    heights = np.array([120.0, 220.0, 450.0])
    expected = msis_density(inputs, heights)
    assert np.allclose(drag.atmosphere.density_at_altitude(heights * 1e3), expected, rtol=1e-3)
    text = _msis("date = 2019-12-15T12:00:00Z", 'date = "2019-12-15T13:00:00+01:00"')
    (same,) = io.loads_mission(text).forces
    assert np.allclose(same.atmosphere.log_densities, drag.atmosphere.log_densities, rtol=0)
    again = io.load_mission(io.save_mission(mission, tmp_path / "msis.toml"))
    assert again.table == mission.table
    metadata = atmosphere_metadata(mission.table)
    assert metadata["msis"]["date_utc"] == "2019-12-15T12:00:00"
    assert metadata["msis"]["f107_sfu"] == 70.0 and metadata["msis"]["ap"] == 4.0
    assert metadata["msis"]["latitude_deg"] == 10.0


def test_msis_without_pymsis_says_how_to_install(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "pymsis", None)  # import pymsis raises ImportError
    with pytest.raises(io.MissionError, match=r"jaxtether\[msis\]"):
        io.loads_mission(MSIS)


def test_bad_msis_mission_exits_2_without_traceback(tmp_path, capsys):
    from jaxtether.cli import main

    path = tmp_path / "bad.toml"
    path.write_text(_msis("f107_sfu = 70.0", "f107_sfu = 1.0"))
    assert main(["--no-cache", "run", str(path), "--out", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err
    assert "atmosphere.f107_sfu = 1.0" in error and "Traceback" not in error
    assert not (tmp_path / "out").exists()
