"""The main job end to end: `jaxtether reproduce fig2a --out DIR`."""

import json

import numpy as np

from jaxtether.cli import main

COLUMNS = (
    "t_s,orbits,length_m,pitch_deg,roll_deg,strain,B1_m,B2_m,B3_m,A1_m,A2_m,A3_m,"
    "tension_shuttle_N,tension_subsatellite_N,jacobi_J"
)


def test_reproduce_fig2a_writes_figure_table_and_summary(tmp_path, capsys):
    code = main(
        [
            "--no-cache",
            "reproduce",
            "fig2a",
            "--out",
            str(tmp_path),
            "--num-modes",
            "3",
            "--saves",
            "1001",
        ]
    )
    assert code == 0
    assert "|pitch| peaks at" in capsys.readouterr().out
    png = (tmp_path / "fig2a.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    lines = (tmp_path / "fig2a.csv").read_text().splitlines()
    assert lines[0] == COLUMNS
    table = np.loadtxt(tmp_path / "fig2a.csv", delimiter=",", skiprows=1)
    assert table.shape == (1001, 15)
    summary = json.loads((tmp_path / "fig2a.json").read_text())
    pitch = summary["max_abs_pitch_deg"]
    # The JSON maxima are those of the CSV series (same run, written twice).
    assert np.isclose(pitch["abs_value"], np.max(np.abs(table[:, 3])), rtol=1e-9)
    assert np.isclose(summary["max_abs_B1_m"]["abs_value"], np.max(np.abs(table[:, 6])), rtol=1e-9)
    # Physics, loosely: the paper's ~23 deg swing and a B1 of tens of metres (N = 3
    # here; the N = 4 default gives 25.2 deg and 80.5 m), and the deployment reaches
    # within 0.1 % of L1 + L2 = 100 km.
    assert 20.0 < pitch["abs_value"] < 30.0
    assert 40.0 < summary["max_abs_B1_m"]["abs_value"] < 120.0
    assert abs(table[-1, 2] - 100e3) < 100.0
    # Out of plane stays exactly zero: no out-of-plane forcing without drag.
    assert np.all(table[:, 4] == 0.0) and np.all(table[:, 9:12] == 0.0)
    # The atmosphere as used is recorded (fig2a: drag off).
    assert summary["atmosphere"]["model"] == "none"


def test_the_executable_exits_with_mains_status_and_its_message(tmp_path):
    """`python -m jaxtether.cli` (and the `jaxtether` script) end `run` and `reproduce`
    with `os._exit` (`jaxtether.cli.console_main`): the status must still be main's, 2
    for bad input, and the message must reach stderr before the process ends (the
    streams are flushed first). The successful path is run as a subprocess by
    tests/test_persisted.py."""
    import subprocess
    import sys

    missing = tmp_path / "missing.toml"
    process = subprocess.run(
        [sys.executable, "-m", "jaxtether.cli", "run", str(missing), "--out", str(tmp_path)],
        capture_output=True,
        text=True,
    )
    assert process.returncode == 2
    assert "cannot read the mission file" in process.stderr
    assert "Traceback" not in process.stderr
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_a_closed_standard_output_ends_the_command_quietly(tmp_path):
    """`jaxtether run M | head -1`: the reader goes away and the last print raises
    BrokenPipeError. That is not a failure to write `--out` (which the command used to
    report), and no traceback: exit status 1 (`EXIT_BROKEN_PIPE`) and nothing on
    stderr. Closed before the first line (the command takes a second to import JAX
    before it prints), the command stops at that line, before the simulation: no
    summary, so no set of outputs that looks complete."""
    import subprocess
    import sys

    from jaxtether.cli import EXIT_BROKEN_PIPE

    mission = tmp_path / "tiny.toml"
    mission.write_text(
        "[system]\nnum_modes = 0\n[orbit]\naltitude_km = 220.0\n"
        '[law]\ntype = "fixed"\ninitial_length_km = 1.0\n'
        "[simulation]\nduration_s = 20.0\nnum_saves = 11\n"
        '[output]\nname = "tiny"\nformats = ["csv", "json"]\n'
    )
    out = tmp_path / "out"
    process = subprocess.Popen(
        [sys.executable, "-m", "jaxtether.cli", "run", str(mission), "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    process.stdout.close()  # the reader leaves before the first line
    stderr = process.stderr.read().decode()
    assert process.wait(timeout=300) == EXIT_BROKEN_PIPE, stderr
    assert stderr == ""
    assert not (out / "tiny.json").exists()


def test_xla_flags_are_added_once_and_only_for_the_measured_jaxlib(monkeypatch):
    import importlib.metadata
    import os

    from jaxtether import runtime

    emitters, scheduler = runtime.XLA_CPU_FLAGS
    # This process has them (tests/conftest.py asks for them as the commands do)
    # whenever the installed jaxlib is the measured release.
    measured = tuple(importlib.metadata.version("jaxlib").split(".")[:2])
    if measured == runtime.XLA_FLAGS_JAXLIB:
        named = [flag.split("=")[0] for flag in os.environ["XLA_FLAGS"].split()]
        assert emitters.split("=")[0] in named and scheduler.split("=")[0] in named

    release = "0.10.2"
    monkeypatch.setattr(importlib.metadata, "version", lambda name: release)
    monkeypatch.delenv("XLA_FLAGS", raising=False)
    assert runtime.request_xla_flags() == (emitters, scheduler)
    assert os.environ["XLA_FLAGS"].split() == [emitters, scheduler]
    assert runtime.request_xla_flags() == ()  # once: the options are named now
    assert os.environ["XLA_FLAGS"].split() == [emitters, scheduler]
    # Other flags are kept; a user's own setting of an option stands, the other is added.
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_enable_fast_math=false")
    assert runtime.request_xla_flags() == (emitters, scheduler)
    assert os.environ["XLA_FLAGS"].split() == [
        "--xla_cpu_enable_fast_math=false",
        emitters,
        scheduler,
    ]
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_use_fusion_emitters=true")
    assert runtime.request_xla_flags() == (scheduler,)
    assert os.environ["XLA_FLAGS"].split() == ["--xla_cpu_use_fusion_emitters=true", scheduler]
    # Another release may not know the options (XLA aborts on unknown flags): untouched.
    release = "0.11.0"
    monkeypatch.delenv("XLA_FLAGS", raising=False)
    assert runtime.request_xla_flags() == ()
    assert "XLA_FLAGS" not in os.environ
