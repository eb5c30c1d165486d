"""Stored traced solves (jaxtether.persisted): the same numbers as a traced solve, bit
for bit, and the ordinary path wherever a program cannot or must not be stored."""

import os
import pathlib
import subprocess
import sys
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxtether as jt
from jaxtether import persisted

# A tiny mission: two modes, a fifth of an orbit, so that each command runs in seconds.
MISSION = """
[system]
shuttle_mass_kg = 200000.0
subsatellite_mass_kg = 150.0
line_density_kg_per_m = 0.0015
axial_stiffness_N = 50000.0
num_modes = 2

[orbit]
perigee_altitude_km = 300.0
eccentricity = 0.01
inclination_deg = 28.5

[law]
type = "combination"
initial_length_km = 1.0
rate_per_s = 0.0005
first_switch_length_km = 2.0
second_switch_length_km = 10.0

[initial_state]
pitch_deg = 1.0
strain = "static"

[simulation]
orbits = 0.2
num_saves = 41

[output]
name = "tiny"
formats = ["csv"]
"""


def _run(mission: pathlib.Path, out: pathlib.Path, cache: pathlib.Path, *flags) -> bytes:
    environment = dict(os.environ, JAXTETHER_CACHE_DIR=str(cache))
    subprocess.run(
        [sys.executable, "-m", "jaxtether.cli", *flags, "run", str(mission), "--out", str(out)],
        check=True,
        capture_output=True,
        env=environment,
    )
    return (out / "tiny.csv").read_bytes()


def test_a_stored_solve_gives_the_traced_numbers_bit_for_bit(tmp_path):
    mission = tmp_path / "tiny.toml"
    mission.write_text(MISSION)
    cache = tmp_path / "cache"
    first = _run(mission, tmp_path / "first", cache)  # traces, stores, runs the stored
    stored = sorted((cache / "traces").glob("*.jaxexport"))
    assert len(stored) == 1
    stamp = stored[0].stat().st_mtime_ns
    second = _run(mission, tmp_path / "second", cache)  # reads the stored program
    assert stored[0].stat().st_mtime_ns == stamp  # read, not written again
    traced = _run(mission, tmp_path / "traced", cache, "--no-cache")  # no store at all
    # The CSV holds every saved series to 10 significant digits; equal bytes is the
    # strongest check the command's output allows (the programs are the same, so any
    # difference at all would be a different program, not rounding).
    assert first == second == traced


@pytest.mark.slow  # four more commands, 100 s on two cores
def test_an_unreadable_or_other_stored_solve_is_not_used(tmp_path):
    mission = tmp_path / "tiny.toml"
    mission.write_text(MISSION)
    cache = tmp_path / "cache"
    first = _run(mission, tmp_path / "first", cache)
    stored = sorted((cache / "traces").glob("*.jaxexport"))
    assert len(stored) == 1

    # An unreadable stored program: traced instead, and removed so that the next run
    # stores it afresh.
    stored[0].write_bytes(b'{"present": []}\nnot a program')
    assert _run(mission, tmp_path / "unreadable", cache) == first
    assert not stored[0].exists()
    assert _run(mission, tmp_path / "restored", cache) == first
    assert stored[0].exists()

    # The count of saves is a shape: another program, which must not reuse the stored one.
    mission.write_text(MISSION.replace("num_saves = 41", "num_saves = 21"))
    csv = _run(mission, tmp_path / "fewer", cache)
    assert len(list((cache / "traces").glob("*.jaxexport"))) == 2
    assert csv.count(b"\n") == 22  # header and 21 saves


class _OwnLaw(jt.UniformLaw):
    """A user's law: the package's uniform law under another name and module."""


def _small_problem():
    system = jt.TetherSystem.shuttle_subsatellite(num_modes=1)
    orbit = jt.KeplerOrbit.circular(220e3)
    law = jt.UniformLaw(initial_length=1e3, rate=1.0, final_length=2e3)
    return jt.ModalModel(system, orbit, law), jt.TetherState(1, pitch=0.01)


def test_solves_inside_a_trace_are_not_stored(tmp_path):
    model, state = _small_problem()
    persisted.enable(tmp_path)
    try:
        pitches = jnp.array([0.01, 0.02])
        batch = jax.vmap(
            lambda p: jt.solve(model, jt.TetherState(1, pitch=p), 100.0, num_saves=5).pitch
        )(pitches)
        # In this test process equinox raises from runtime checks (host callbacks,
        # which cannot be exported): a concrete solve falls back to tracing as well,
        # and says so.
        with pytest.warns(RuntimeWarning, match="stored solve could not be used"):
            single = jt.solve(model, state, 100.0, num_saves=5)
        # A law of the user's own (a class outside the package, whose code the key
        # does not cover) is never stored: not even tried, so no warning.
        own = jt.ModalModel(model.system, model.orbit, _OwnLaw(1e3, 1.0, 2e3))
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            jt.solve(own, state, 100.0, num_saves=5)
    finally:
        persisted.disable()
    assert list(tmp_path.iterdir()) == []
    reference = jt.solve(model, state, 100.0, num_saves=5)
    assert np.array_equal(np.asarray(single.pitch), np.asarray(reference.pitch))
    # Batched arithmetic may round differently in the last bits; the solve is the same.
    np.testing.assert_allclose(np.asarray(batch[0]), np.asarray(reference.pitch), rtol=1e-9)
