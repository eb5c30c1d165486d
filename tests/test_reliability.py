"""Reliability (issue 17): confined and atomic outputs, checked resumes, failures that
are failures, physically impossible runs flagged, one-line errors instead of tracebacks.

One test group per class of the issue. The simulations are tiny (a 1 km fixed tether,
N = 0 or 1, a few seconds of flight) so that the file runs in well under a minute.
"""

import json
import os
import pathlib
import shutil
import string
import subprocess
import sys
import time
import tomllib

import jax
import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import jaxtether as jt
from jaxtether import cli, physical
from jaxtether.io import safety
from jaxtether.io.mission import SCHEMA, MissionError, load_mission, loads_mission

# A 1 km tether at fixed length for 20 s, N = 0: a few hundred milliseconds of solve.
# The command-line tests share few compiled shapes (N = 0; static or given initial
# strain; max_steps), so that the file compiles the solve only a handful of times.
TINY = """
[system]
num_modes = {modes}
{system}
[orbit]
altitude_km = 220.0

[law]
type = "fixed"
initial_length_km = 1.0

[initial_state]
{state}
[simulation]
duration_s = {duration}
num_saves = 11

[output]
name = "tiny"
formats = {formats}
"""


def _tiny(
    tmp_path,
    modes=0,
    system="",
    state="",
    duration=20.0,
    formats='["csv", "json", "netcdf", "png"]',
    name="tiny.toml",
) -> pathlib.Path:
    path = tmp_path / name
    path.write_text(
        TINY.format(modes=modes, system=system, state=state, duration=duration, formats=formats)
    )
    return path


def _one_line_error(capsys) -> str:
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert "Traceback" not in captured.err
    return lines[0]


# -- 1. writes outside --out ------------------------------------------------------------


@pytest.mark.parametrize(
    "name, message",
    [
        ("/tmp/victim.txt", "absolute path"),
        ("../../victim.txt", r"'\.\.' would leave --out"),
        ("sub/../../victim.txt", r"'\.\.' would leave --out"),
        ("", "give a file name relative to --out"),
        (None, "give a file name relative to --out"),
    ],
)
def test_confined_path_rejects_escapes_naming_the_key(tmp_path, name, message):
    with pytest.raises(safety.OutputError, match=rf"optimiser\.history = .*{message}"):
        safety.confined_path(tmp_path / "out", name, "optimiser.history")


def test_confined_path_follows_symlinks(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    (out / "link").symlink_to(outside)
    with pytest.raises(safety.OutputError, match="outside --out.*symbolic link"):
        safety.confined_path(out, "link/history.jsonl", "optimiser.history")
    (out / "inner").mkdir()
    (out / "inside").symlink_to(out / "inner")
    assert safety.confined_path(out, "inside/h.jsonl", "k") == out / "inside" / "h.jsonl"
    assert safety.confined_path(out, "sub/history.jsonl", "k") == out / "sub" / "history.jsonl"


def test_unusable_out_is_refused_before_anything(tmp_path):
    a_file = tmp_path / "file"
    a_file.write_text("keep me")
    with pytest.raises(safety.OutputError, match="is a file, not a directory"):
        safety.check_writable_output_dir(a_file)
    with pytest.raises(safety.OutputError, match="is a file, so no directory"):
        safety.check_writable_output_dir(a_file / "sub" / "dir")
    assert a_file.read_text() == "keep me"
    made = safety.check_writable_output_dir(tmp_path / "new" / "dir")
    assert made.is_dir() and list(made.iterdir()) == []  # the probe file is gone


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_read_only_out_is_refused(tmp_path):
    read_only = tmp_path / "ro"
    read_only.mkdir()
    read_only.chmod(0o500)
    try:
        with pytest.raises(safety.OutputError, match="cannot write there"):
            safety.check_writable_output_dir(read_only)
    finally:
        read_only.chmod(0o700)


def test_run_writes_only_inside_out(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    mission = _tiny(tmp_path)
    before = set(tmp_path.iterdir())
    assert cli.main(["--no-cache", "run", str(mission), "--out", "out"]) == 0
    assert set(tmp_path.iterdir()) - before == {tmp_path / "out"}
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [
        "tiny.csv",
        "tiny.json",
        "tiny.nc",
        "tiny.png",
    ]


# -- 3. atomic outputs, complete sets -----------------------------------------------------


def test_atomic_write_keeps_the_old_file_on_failure(tmp_path):
    path = tmp_path / "table.csv"
    safety.atomic_write_text(path, "old\n")
    with pytest.raises(RuntimeError, match="killed"):
        with safety.atomic_path(path) as temporary:
            temporary.write_text("half a ne")
            raise RuntimeError("killed")
    assert path.read_text() == "old\n"
    assert list(tmp_path.iterdir()) == [path]  # no temporary left behind
    safety.atomic_write_bytes(path, b"new\n")
    assert path.read_bytes() == b"new\n"


def test_summary_is_last_and_names_its_files(tmp_path, capsys):
    out = tmp_path / "out"
    assert cli.main(["--no-cache", "run", str(_tiny(tmp_path)), "--out", str(out)]) == 0
    summary = json.loads((out / "tiny.json").read_text())
    assert sorted(summary["files"]) == ["tiny.csv", "tiny.nc", "tiny.png"]
    assert safety.verify_digests(summary["files"], out) == []
    assert summary["physical"] is True and not any(summary["flags"].values())
    # The summary is the newest file: it was written after the files it names.
    times = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    assert times["tiny.json"] >= max(times.values())
    # A damaged member makes the set recognisably incomplete.
    (out / "tiny.csv").write_text("t_s\n0\n")
    assert safety.verify_digests(summary["files"], out) == ["tiny.csv"]


def test_fingerprint_is_canonical():
    a = {"b": 1, "a": [1.0, 2.0], "c": {"y": "x", "x": None}}
    b = {"c": {"x": None, "y": "x"}, "a": [1.0, 2.0], "b": 1}
    assert safety.fingerprint(a, {"m": 1}) == safety.fingerprint(b, {"m": 1})
    assert safety.fingerprint(a, {"m": 1}) != safety.fingerprint(a, {"m": 2})
    assert safety.fingerprint({"v": 1}) != safety.fingerprint({"v": 1.0})
    assert safety.fingerprint({"v": float("nan")}) == safety.fingerprint({"v": float("nan")})


# -- 4. Monte Carlo resume verifies every chunk ---------------------------------------------

MONTECARLO = """
mission = "fig2a_short.toml"

[study]
num_modes = 0
num_runs = 4
seed = 1
batch_size = 2
chunk_size = 2
num_saves = 5
trace_points = 3
solver = "tsit5"

[uncertain.pitch_deg]
distribution = "normal"
mean = 0.0
std = 0.5729577951308232
"""


def _montecarlo(tmp_path, out, fail=False):
    from jaxtether.io.mission import dumps_mission, resolve_mission, with_overrides
    from jaxtether.montecarlo import main as montecarlo_main

    # Fig. 2(a) over 0.01 orbits, a mission file of the user's (the study names it); with
    # `fail`, a whole orbit in at most 10 steps, which no run can do.
    overrides = {"simulation.orbits": 0.01, "simulation.max_steps": 4000}
    if fail:
        overrides = {"simulation.orbits": 1.0, "simulation.max_steps": 10}
    mission = with_overrides(resolve_mission("fig2a"), overrides)
    (tmp_path / "fig2a_short.toml").write_text(dumps_mission(mission))
    config = tmp_path / "study.toml"
    config.write_text(MONTECARLO)
    return montecarlo_main([str(config), "--out", str(out), "--no-progress", "--no-cache"])


def test_montecarlo_resume_recomputes_missing_and_corrupt_chunks(tmp_path, capsys):
    import pandas as pd

    out = tmp_path / "study"
    assert _montecarlo(tmp_path, out) == 0
    text = capsys.readouterr().out
    assert "fan_chart.png" in text and "summary.parquet" in text
    reference = pd.read_parquet(out / "summary.parquet")
    assert len(reference) == 4 and reference["physical"].all()
    assert set(physical.FLAG_NAMES) <= set(reference.columns)
    statistics = json.loads((out / "statistics.json").read_text())
    assert safety.verify_digests(statistics["files"], out) == []
    manifest = json.loads((out / "manifest.json").read_text())
    assert sorted(manifest["chunks"]) == ["0", "1"]
    chunks = out / "chunks"
    # A deleted traces file and a truncated summary file: both chunks run again.
    (chunks / "traces-000001.parquet").unlink()
    damaged = chunks / "summary-000000.parquet"
    damaged.write_bytes(damaged.read_bytes()[:100])
    assert _montecarlo(tmp_path, out) == 0
    captured = capsys.readouterr()
    assert "chunk 0: summary-000000.parquet does not match its checksum" in captured.err
    assert "chunk 1: traces-000001.parquet missing; recomputing it" in captured.err
    pd.testing.assert_frame_equal(pd.read_parquet(out / "summary.parquet"), reference)
    # A rerun with every chunk intact recomputes nothing.
    assert _montecarlo(tmp_path, out) == 0
    assert "recomputing" not in capsys.readouterr().err
    # A report over fewer runs than the study has is refused, not drawn.
    from jaxtether.montecarlo import write_report
    from jaxtether.montecarlo.config import load_config

    (chunks / "summary-000001.parquet").unlink()
    with pytest.raises(RuntimeError, match="hold 2 of the study's 4 runs"):
        write_report(load_config(tmp_path / "study.toml"), out)
    # A corrupt manifest is one line with the fix.
    (out / "manifest.json").write_text('{"version": 2, "finger')
    assert _montecarlo(tmp_path, out) == 2
    line = _one_line_error(capsys)
    assert "manifest.json is corrupt" in line and "start the study afresh" in line


def test_montecarlo_reports_only_what_it_wrote(tmp_path, capsys):
    # Every run fails (max_steps), so there is nothing to plot.
    out = tmp_path / "study"
    assert _montecarlo(tmp_path, out, fail=True) == 0
    captured = capsys.readouterr()
    assert "fan_chart.png" not in captured.out and "histograms.png" not in captured.out
    assert "no fan chart or histograms were written" in captured.err
    assert not (out / "fan_chart.png").exists()
    statistics = json.loads((out / "statistics.json").read_text())
    assert statistics["outcomes"]["succeeded"] == 0
    assert "fan_chart.png" not in statistics["files"]


def test_montecarlo_bad_out_is_one_line(tmp_path, capsys):
    a_file = tmp_path / "taken"
    a_file.write_text("keep")
    assert _montecarlo(tmp_path, a_file) == 2
    assert _one_line_error(capsys).startswith(f"--out {a_file}: is a file")


# -- 5. failures reported as success --------------------------------------------------------


def _fixed_model(modes=1):
    system = jt.TetherSystem.shuttle_subsatellite(num_modes=modes)
    orbit = jt.KeplerOrbit.circular(220e3)
    law = jt.FixedLength(1e3)
    return jt.ModalModel(system, orbit, law), jt.TetherState(modes)


def test_jitted_solve_with_invalid_numbers_fails():
    model, state = _fixed_model(0)
    solve = jax.jit(lambda d, r: jt.solve(model, state, d, rtol=r, num_saves=5))
    good = solve(10.0, 1e-8)
    assert bool(good.succeeded) and float(good.time_reached) == 10.0
    for duration, rtol in ((np.nan, 1e-8), (-10.0, 1e-8), (0.0, 1e-8), (np.inf, 1e-8)):
        result = solve(duration, rtol)
        assert not bool(result.succeeded), (duration, rtol)
        assert np.all(np.isnan(np.asarray(result.coordinates)))
    for rtol in (np.nan, np.inf, -1e-8, 0.0, 1.0):
        assert not bool(solve(10.0, rtol).succeeded), rtol


@pytest.mark.parametrize(
    "keywords, message",
    [
        ({"duration": np.nan}, "duration = nan s; give a finite, positive duration"),
        ({"duration": -5.0}, "duration = -5.0 s"),
        ({"rtol": np.inf}, "rtol = inf is not finite; give a tolerance in 1e-14 .. 0.01"),
        ({"rtol": np.nan}, "rtol = nan is not finite"),
        ({"atol": -1e-8}, "atol = -1e-08 is outside 1e-14 .. 0.01"),
        ({"rtol": 0.5}, "rtol = 0.5 is outside"),
        ({"num_saves": 2.5}, "num_saves = 2.5; give a whole number >= 2"),
        ({"num_saves": 1}, "num_saves = 1; give a whole number >= 2"),
    ],
)
def test_solve_rejects_concrete_invalid_numbers(keywords, message):
    model, state = _fixed_model()
    arguments = {"duration": 10.0, **keywords}
    with pytest.raises(ValueError, match=message):
        jt.solve(model, state, arguments.pop("duration"), **arguments)
    assert "loosen" not in message


@pytest.mark.parametrize(
    "keywords, message",
    [
        ({"rtol": np.nan}, "rtol = nan is not finite"),
        ({"atol": np.inf}, "atol = inf is not finite"),
        ({"num_saves": 2.5}, "num_saves = 2.5"),
        ({"rtol": 1e-20}, "rtol = 1e-20 is outside"),
    ],
)
def test_simulate_rejects_invalid_options(keywords, message):
    system = jt.TetherSystem.shuttle_subsatellite(num_modes=1)
    with pytest.raises(ValueError, match=message):
        jt.simulate(
            system, jt.KeplerOrbit.circular(220e3), jt.FixedLength(1e3), duration=10.0, **keywords
        )


@pytest.mark.parametrize("value", ["nan", "inf", "-1e-8", "0.5", '"1e-8"', "true"])
def test_montecarlo_config_tolerances_belong_to_the_mission(value):
    from jaxtether.montecarlo import config_from_dict

    # A Monte Carlo study integrates its mission with the mission's tolerances (checked
    # by test_mission_rejects_bad_tolerances); a tolerance in [study] is refused, naming
    # the mission key that replaces it.
    for name in ("rtol", "atol"):
        data = tomllib.loads(f'mission = "fig2a"\n[study]\n{name} = {value}\n')
        with pytest.raises(ValueError, match=f"simulation.{name}"):
            config_from_dict(data)


@pytest.mark.parametrize("value", ["nan", "inf", "-1e-8", "0.5", "1e-15"])
def test_mission_rejects_bad_tolerances(tmp_path, value):
    text = _tiny(tmp_path).read_text().replace("num_saves = 11", f"num_saves = 11\nrtol = {value}")
    with pytest.raises(MissionError, match="simulation.rtol"):
        loads_mission(text)


# -- 6. physically impossible runs -----------------------------------------------------------


def test_tether_below_ground_is_rejected_before_the_run():
    system = jt.TetherSystem.shuttle_subsatellite(num_modes=1)
    orbit = jt.KeplerOrbit.circular(220e3)
    # 500 km of tether at 220 km: the centre of mass sits (1.5e-3 * 500e3**2 / 2 + 150 *
    # 500e3) / 200150 = 1311 m below the Shuttle, so the subsatellite is 498.7 km below it.
    with pytest.raises(ValueError, match=r"278\.7 km below the Earth's surface.*raise the orbit"):
        jt.simulate(system, orbit, jt.FixedLength(500e3), duration=10.0)
    eccentric = jt.KeplerOrbit.from_perigee_altitude(220e3, 0.1)
    with pytest.raises(ValueError, match="below the Earth's surface"):
        jt.simulate(system, eccentric, jt.UniformLaw(1e3, 50.0, 300e3), duration=10_000.0)
    # 199 km of tether at 220 km: the subsatellite stays 21 km up; accepted (not run).
    physical.check_before_run(system, orbit, jt.FixedLength(199e3), 10.0)


@pytest.mark.parametrize(
    "amplitudes, message",
    [
        ("in_plane_m = [1.0e6]", r"initial_state.in_plane_m = \[1000000.0\].*exceeds"),
        ("out_of_plane_m = [-2000.0]", "initial_state.out_of_plane_m.*2000 m exceeds"),
    ],
)
def test_absurd_initial_amplitudes_are_rejected(tmp_path, amplitudes, message):
    with pytest.raises(MissionError, match=message):
        load_mission(_tiny(tmp_path, modes=1, state=amplitudes))
    model_state = jt.TetherState(1, in_plane=[5e3])
    with pytest.raises(ValueError, match="initial_state.in_plane.*more than the initial"):
        jt.simulate(
            jt.TetherSystem.shuttle_subsatellite(num_modes=1),
            jt.KeplerOrbit.circular(220e3),
            jt.FixedLength(1e3),
            model_state,
            duration=10.0,
        )


def _result_with(pitch_deg=0.0, strain=0.001, tension=10.0, length=1e3):
    """A two-point SimulationResult with the given values (N = 0), for the flags."""
    coordinates = np.array([[0.0, 0.0, 0.001], [np.deg2rad(pitch_deg), 0.0, strain]])
    return jt.SimulationResult(
        time=np.array([0.0, 10.0]),
        orbits=np.array([0.0, 0.002]),
        length=np.array([1e3, length]),
        coordinates=coordinates,
        velocities=np.zeros_like(coordinates),
        tension_shuttle=np.array([10.0, tension]),
        tension_subsatellite=np.array([10.0, tension]),
        jacobi=np.zeros(2),
        num_steps=np.array(2),
        num_accepted_steps=np.array(2),
        num_rejected_steps=np.array(0),
        result=jax.numpy.asarray(0),
        num_modes=0,
    )


@pytest.mark.parametrize(
    "values, raised",
    [
        ({}, set()),
        ({"pitch_deg": 100.0}, {"tumbling"}),
        ({"pitch_deg": -270.0}, {"tumbling"}),
        ({"strain": 4.3}, {"excess_strain"}),
        ({"tension": -13.0}, {"compression"}),
        # A dip of half a newton is a tether going briefly slack, not one that pushes.
        ({"tension": -0.5}, set()),
        ({"length": 300e3}, {"ground_impact"}),
        ({"pitch_deg": 120.0, "tension": -2.0}, {"tumbling", "compression"}),
    ],
)
def test_physical_flags(values, raised):
    system = jt.TetherSystem.shuttle_subsatellite(num_modes=0)
    orbit = jt.KeplerOrbit.circular(220e3)
    flags, quantities = physical.physical_flags(_result_with(**values), system, orbit)
    assert {name for name, up in flags.items() if up} == raised
    assert set(flags) == set(physical.FLAG_NAMES)
    if not raised:
        assert physical.describe(flags, quantities) == ""
    # A tension-only tether goes slack rather than pushing: compression is not a flag.
    slack = jt.TetherSystem.shuttle_subsatellite(num_modes=0, tension_only=True)
    assert not physical.physical_flags(_result_with(**values), slack, orbit)[0]["compression"]


def test_impossible_run_is_flagged_and_exits_3(tmp_path, capsys):
    # A compressed start (strain -0.05) without tension_only: the tether pushes.
    mission = _tiny(tmp_path, state="strain = -0.05")
    out = tmp_path / "out"
    assert cli.main(["--no-cache", "run", str(mission), "--out", str(out)]) == 3
    captured = capsys.readouterr()
    assert "WARNING: physically impossible run: compression without tension_only" in captured.err
    assert "peaks at" not in captured.out  # no number presented as a result
    summary = json.loads((out / "tiny.json").read_text())
    assert summary["physical"] is False and summary["flags"]["compression"] is True
    assert summary["physical_quantities"]["min_tension_N"] < 0
    # (With tension_only the same start is a slack tether: test_physical_flags.)


# -- 7. one-line errors instead of tracebacks ----------------------------------------------


def test_non_utf8_mission_is_one_line(tmp_path, capsys):
    path = tmp_path / "latin1.toml"
    path.write_bytes(_tiny(tmp_path).read_bytes().replace(b'"tiny"', b'"t\xe9"'))
    assert cli.main(["--no-cache", "run", str(path), "--out", str(tmp_path / "o")]) == 2
    line = _one_line_error(capsys)
    assert "not UTF-8" in line and "save the file as UTF-8" in line
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("where", ["file", "under_file"])
def test_bad_out_is_one_line_before_simulating(tmp_path, capsys, monkeypatch, where):
    a_file = tmp_path / "taken"
    a_file.write_text("keep")
    out = a_file if where == "file" else a_file / "sub"

    def no_simulation(*arguments, **keywords):
        raise AssertionError("simulated before checking --out")

    monkeypatch.setattr(cli, "_simulate_mission", no_simulation)
    for argv in (
        ["run", str(_tiny(tmp_path)), "--out", str(out)],
        ["reproduce", "fig2a", "--out", str(out)],
    ):
        assert cli.main(["--no-cache", *argv]) == 2
        line = _one_line_error(capsys)
        assert line.startswith(f"--out {out}") and "directory" in line
    assert a_file.read_text() == "keep"


@pytest.mark.parametrize(
    "argv, message",
    [
        (
            ["reproduce", "fig2a", "--saves", "1"],
            "reproduce fig2a --saves: simulation.num_saves = 1",
        ),
        (["reproduce", "fig2a", "--num-modes", "99"], "--num-modes: system.num_modes = 99"),
        (["reproduce", "fig9"], "unknown case 'fig9'"),
    ],
)
def test_reproduce_bad_options_are_one_line(tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    assert cli.main(["--no-cache", *argv, "--out", str(out)]) == 2
    assert message in _one_line_error(capsys)
    assert not out.exists()


def test_pre_run_check_and_solver_failure_are_one_line(tmp_path, capsys):
    below = (
        _tiny(tmp_path).read_text().replace("initial_length_km = 1.0", "initial_length_km = 500.0")
    )
    path = tmp_path / "below.toml"
    path.write_text(below)
    assert cli.main(["--no-cache", "run", str(path), "--out", str(tmp_path / "o")]) == 2
    assert "below the Earth's surface" in _one_line_error(capsys)
    # An axial vibration (initial strain 0.01, period about 11 s) over 5000 s needs far
    # more than 10 steps.
    steps = _tiny(tmp_path, state="strain = 0.01").read_text()
    steps = steps.replace("num_saves = 11", "num_saves = 11\nmax_steps = 10")
    path.write_text(steps.replace("duration_s = 20.0", "duration_s = 5000.0"))
    assert cli.main(["--no-cache", "run", str(path), "--out", str(tmp_path / "o")]) == 2
    line = _one_line_error(capsys)
    assert "max_steps = 10 steps and reached only t = " in line and "Raise max_steps" in line
    assert not list((tmp_path / "o").iterdir())  # nothing written for a failed run


def test_no_modes_writes_the_summary(tmp_path, capsys):
    out = tmp_path / "out"
    assert cli.main(["--no-cache", "run", str(_tiny(tmp_path, modes=0)), "--out", str(out)]) == 0
    summary = json.loads((out / "tiny.json").read_text())
    assert summary["num_modes"] == 0 and summary["max_abs_B1_m"] is None
    assert "|B1|" not in capsys.readouterr().out


# -- 8. misleading messages --------------------------------------------------------------------


def test_empty_formats_says_nothing_was_written(tmp_path, capsys):
    out = tmp_path / "out"
    assert (
        cli.main(["--no-cache", "run", str(_tiny(tmp_path, formats="[]")), "--out", str(out)]) == 0
    )
    text = capsys.readouterr().out
    assert "Wrote nothing (output.formats = [])." in text and "Wrote ." not in text
    assert list(out.iterdir()) == []


def test_max_steps_message_gives_how_far_the_solver_got():
    system = jt.TetherSystem.shuttle_subsatellite(num_modes=0)
    orbit = jt.KeplerOrbit.circular(220e3)
    state = jt.TetherState(0, strain=0.01)  # an axial vibration of about 11 s period
    options = dict(duration=5000.0, num_saves=11, max_steps=10)
    model = jt.ModalModel(system, orbit, jt.FixedLength(1e3))
    result = jt.solve(model, state, options["duration"], num_saves=11, max_steps=10)
    reached = float(result.time_reached)
    # The saves are 500 s apart: the last finite one (0 s) is not how far the solver got.
    assert 0.0 < reached < 500.0
    assert np.all(np.isfinite(np.asarray(result.time)[:1]))
    with pytest.raises(jt.SimulationError, match=rf"reached only t = {reached:.1f} s"):
        jt.simulate(system, orbit, jt.FixedLength(1e3), state, **options)


# -- fuzz: random mission files at `jaxtether run`'s validation ---------------------------------

_KEYS = [(section, key) for section, keys in SCHEMA.items() for key in keys]
_scalars = st.one_of(
    st.integers(-(2**63), 2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(string.printable, max_size=12),
    st.booleans(),
    st.sampled_from(["static", "uniform", "fixed", "combination", "png", "in", "table"]),
)
_values = st.recursive(
    _scalars,
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=5), children, max_size=3)
    ),
    max_leaves=8,
)


@st.composite
def _mission_documents(draw):
    """Bytes of a mission file: mostly near-valid TOML, sometimes garbage."""
    kind = draw(st.sampled_from(["near_valid", "random_tables", "garbage"]))
    if kind == "garbage":
        return draw(st.binary(max_size=200))
    base = (
        {}
        if kind == "random_tables"
        else tomllib.loads(
            TINY.format(modes=1, system="", state="", duration=20.0, formats='["json"]')
        )
    )
    for _ in range(draw(st.integers(0, 4))):
        if draw(st.booleans()):
            section, key = draw(st.sampled_from(_KEYS))
        else:
            section = draw(st.sampled_from([*SCHEMA, "bogus"]))
            key = draw(st.text(string.ascii_letters + "_", min_size=1, max_size=8))
        table = base.setdefault(section, {})
        value = draw(_values)
        if isinstance(table, dict):
            table[key] = value
        if draw(st.integers(0, 9)) == 0:
            base[section] = value  # a section that is not a table
    try:
        return tomli_w.dumps(base).encode()
    except (TypeError, ValueError):  # tomli_w cannot write NaN keys and the like
        return b"[system\n"


@settings(
    max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(document=_mission_documents())
def test_fuzz_run_validation_gives_a_mission_or_one_line(tmp_path, capsys, monkeypatch, document):
    path = tmp_path / "fuzz.toml"
    path.write_bytes(document)
    validated = []

    def stop_before_simulating(mission, out, label, paper="", progress=False):
        validated.append(mission)
        return 0, None

    monkeypatch.setattr(cli, "_simulate_mission", stop_before_simulating)
    capsys.readouterr()
    status = cli.main(["--no-cache", "run", str(path), "--out", str(tmp_path / "out")])
    if status == 0:
        assert len(validated) == 1 and validated[0].table["output"]["name"]
    else:
        assert status == 2
        line = _one_line_error(capsys)
        assert line.startswith(str(path))


# -- kill -9 during a rerun into the same --out -------------------------------------------------
#
# Every command writes its outputs atomically and its summary JSON last, naming the
# files with their SHA-256; a set is complete exactly when those digests match. Each
# loop below runs a command to completion, then reruns it into the same --out again and
# again, killing it (SIGKILL) at a random moment of the rerun, and checks after every
# kill that no set of outputs looks complete without being so. A last uninterrupted
# rerun must then leave a complete set: the kills never wedge the directory.


def _check_run_outputs(out: pathlib.Path, name: str = "tiny") -> str:
    """'complete', 'incomplete' or 'empty'; fails on a set that looks complete but is not."""
    summaries = list(out.glob("*.json"))
    if not summaries:
        return "empty"
    state = "complete"
    for path in summaries:
        summary = json.loads(path.read_text())  # atomic: never a half JSON
        if safety.verify_digests(summary["files"], out):
            state = "incomplete"
            continue
        # The digests match: the files must be the run the summary describes.
        table = np.loadtxt(out / f"{name}.csv", delimiter=",", skiprows=1, ndmin=2)
        assert table.shape[0] == summary["num_saves"], path
        assert table[-1, 0] == pytest.approx(summary["duration_s"], rel=1e-9), path
        assert np.isclose(
            np.max(np.abs(table[:, 3])), summary["max_abs_pitch_deg"]["abs_value"], rtol=1e-8
        )
    return state


def _verified_summary(path: pathlib.Path):
    """The summary at `path` if its digests match, else 'empty' or 'incomplete'."""
    if not path.exists():
        return "empty"
    summary = json.loads(path.read_text())  # atomic: never a half JSON
    if safety.verify_digests(summary["files"], path.parent):
        return "incomplete"
    return summary


def _check_study(out: pathlib.Path, num_runs: int = 4) -> str:
    """The Monte Carlo report: complete only with every run in summary.parquet."""
    import pandas as pd

    statistics = _verified_summary(out / "statistics.json")
    if isinstance(statistics, str):
        return statistics
    summary = pd.read_parquet(out / "summary.parquet")
    assert sorted(summary["run"]) == list(range(num_runs))
    assert statistics["outcomes"]["runs"] == num_runs
    return "complete"


def _check_design(out: pathlib.Path) -> str:
    """The design's summary: complete only with a replayable optimised.toml."""
    summary = _verified_summary(out / "summary.json")
    if isinstance(summary, str):
        return summary
    assert "optimised.toml" in summary["files"]
    mission = load_mission(out / "optimised.toml")
    np.testing.assert_allclose(
        np.asarray(mission.law.coefficients), summary["parameters"], rtol=1e-12
    )
    return "complete"


def _temporaries(out: pathlib.Path) -> set:
    return set(out.rglob(".*.tmp")) if out.exists() else set()


def _wait_for_a_write(process, out: pathlib.Path, before: set, limit: float) -> None:
    """Until a temporary file that was not in `before` appears under `out` (an atomic
    write of `process` under way; killed runs leave theirs behind), `process` ends, or
    `limit` seconds pass."""
    deadline = time.perf_counter() + limit
    while process.poll() is None and time.perf_counter() < deadline:
        if _temporaries(out) - before:
            return
        time.sleep(0.002)


def _kill_loop(
    tmp_path, commands, check, kills: int, seed: int = 0, window=(0.6, 1.3), fresh_every=None
):
    """Run `commands` in turn into `tmp_path / "out"`, killing `kills` reruns.

    Every other kill lands at a uniform fraction `window` of one warm run's wall time
    (it reaches past the end, so that some reruns finish and a complete set must then be
    recognised); the others land inside a write: as soon as a temporary file of an
    atomic write appears in `--out`, after a further 0-20 ms. With `fresh_every`, every
    that many kills `--out` is emptied first, so that the reruns that follow resume a
    study from its start instead of rewriting a finished one. Returns the states `check`
    reported after each kill.
    """
    random = np.random.default_rng(seed)
    environment = dict(os.environ, JAXTETHER_CACHE_DIR=str(tmp_path / "cache"))
    out = tmp_path / "out"

    def full(arguments):
        subprocess.run(
            [*arguments, "--out", str(out)], env=environment, check=True, capture_output=True
        )

    # A full run of each: the first compiles into the cache, the last times a warm run.
    for arguments in commands:
        start = time.perf_counter()
        full(arguments)
        span = time.perf_counter() - start
    assert check(out) == "complete"
    states = []
    for attempt in range(kills):
        if fresh_every and attempt % fresh_every == 0:
            shutil.rmtree(out)
        before = _temporaries(out)
        process = subprocess.Popen(
            [*commands[attempt % len(commands)], "--out", str(out)],
            env=environment,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        if attempt % 2:
            _wait_for_a_write(process, out, before, limit=3.0 * span)
            time.sleep(float(random.uniform(0.0, 0.02)))
        else:
            try:
                process.wait(timeout=float(random.uniform(*window)) * span)
            except subprocess.TimeoutExpired:
                pass
        if process.poll() is None:
            process.kill()  # SIGKILL
        process.wait()
        states.append(check(out))
    full(commands[-1])
    assert check(out) == "complete"
    return states


def _run_commands(tmp_path):
    # Two missions whose outputs differ (their durations), run in turn. The duration is
    # traced, so both share one compilation, cached in JAXTETHER_CACHE_DIR.
    command = [sys.executable, "-m", "jaxtether.cli", "run"]
    return [
        [*command, str(_tiny(tmp_path, duration=20.0, name="a.toml"))],
        [*command, str(_tiny(tmp_path, duration=30.0, name="b.toml"))],
    ]


@pytest.mark.slow  # 80 s on two cores; the default run keeps the resume checks
# (test_montecarlo_resume_recomputes_missing_and_corrupt_chunks, and
# tests/test_montecarlo.py::test_interrupted_run_resumes_to_the_same_results)
def test_kill_during_rerun_never_leaves_a_false_complete_set(tmp_path):
    # Two kills only (each run is a fresh Python process importing JAX); the 20-kill
    # variants of every command below are marked slow too.
    states = _kill_loop(tmp_path, _run_commands(tmp_path), _check_run_outputs, kills=2)
    assert len(states) == 2


def _assert_kills_landed_inside_and_outside_the_writes(states):
    # The kills must land both inside the writes and outside them for the test to mean
    # anything: some sets end complete, some are left visibly incomplete or empty.
    assert "complete" in states, states
    assert set(states) - {"complete"}, states


@pytest.mark.slow
def test_kill_run_20_times(tmp_path):
    states = _kill_loop(tmp_path, _run_commands(tmp_path), _check_run_outputs, kills=24, seed=1)
    _assert_kills_landed_inside_and_outside_the_writes(states)


@pytest.mark.slow
def test_kill_reproduce_20_times(tmp_path):
    # The paper's Fig. 2(a) at N = 0 and two save counts, so the two reruns differ.
    command = [sys.executable, "-m", "jaxtether.cli", "reproduce", "fig2a", "--num-modes", "0"]
    commands = [[*command, "--saves", "101"], [*command, "--saves", "201"]]
    states = _kill_loop(
        tmp_path, commands, lambda out: _check_run_outputs(out, "fig2a"), kills=20, seed=2
    )
    _assert_kills_landed_inside_and_outside_the_writes(states)


@pytest.mark.slow
def test_kill_montecarlo_20_times(tmp_path):
    # The study of the resume tests above (four runs in two chunks). A rerun of a
    # finished study rewrites the same report, which stays complete whenever it is
    # killed; so every third kill starts from an empty --out, and the reruns after it
    # resume what the killed one left: kills land in the chunks and in the report.
    from jaxtether.io.mission import dumps_mission, resolve_mission, with_overrides

    mission = with_overrides(
        resolve_mission("fig2a"), {"simulation.orbits": 0.01, "simulation.max_steps": 4000}
    )
    (tmp_path / "fig2a_short.toml").write_text(dumps_mission(mission))
    config = tmp_path / "study.toml"
    config.write_text(MONTECARLO)
    command = [sys.executable, "-m", "jaxtether.cli", "montecarlo", str(config), "--no-progress"]
    states = _kill_loop(
        tmp_path, [command], _check_study, kills=21, seed=3, window=(0.2, 1.3), fresh_every=3
    )
    _assert_kills_landed_inside_and_outside_the_writes(states)


DESIGN_MISSION = """
[system]
num_modes = 2

[orbit]
altitude_km = 220.0

[law]
type = "combination"
initial_length_km = 1.0
rate_per_s = 1e-3
first_switch_length_km = 1.3
second_switch_length_km = 2.0

[simulation]
duration_s = 600.0
num_saves = 61
"""

DESIGN = """
mission = "mine.toml"

[design]
num_saves = 61
rtol = 1e-7

[verify]
num_modes = 2
rtol = 1e-8

[law]
family = "chebyshev_rate"
final_length_km = 1.6
deadline_s = 500.0
num_coefficients = 2

[objective]
peak_pitch = 1.0
peak_b1 = 0.05

[optimiser]
iterations = 2
"""


@pytest.mark.slow
def test_kill_optimise_20_times(tmp_path):
    # A two-iteration design of a small user mission; a rerun resumes its history. As
    # for the Monte Carlo study, a finished design rewrites identical outputs, so every
    # third kill starts from an empty --out.
    (tmp_path / "mine.toml").write_text(DESIGN_MISSION)
    (tmp_path / "design.toml").write_text(DESIGN)
    command = [sys.executable, "-m", "jaxtether.cli", "optimise", str(tmp_path / "design.toml")]
    states = _kill_loop(
        tmp_path, [command], _check_design, kills=21, seed=4, window=(0.2, 1.3), fresh_every=3
    )
    _assert_kills_landed_inside_and_outside_the_writes(states)
