"""Monte Carlo: distributions, seeding, batched runs, resume, Dask, statistics.

The physics is cut down, and every study below has the same compiled shape (vmap
batches of 16 runs, whatever the chunk size), so the file compiles the batched
simulation once: N = 1, 0.05 orbit of the Fig. 2(a) deployment, Tsit5, 21 saved points,
from a mission file that the tests write (`MISSION`). The Dask cluster runs its workers
as threads of this process to share that compilation. One test compiles a second shape
(the same study with `summary_subdivisions`). At the end, two tiny studies on other
missions (drag; an eccentric inclined orbit) run from the command line.
"""

import json
import math
import shutil
import tomllib

import jax
import numpy as np
import pandas as pd
import pytest

from jaxtether.montecarlo import (
    LogNormal,
    MonteCarloConfig,
    Normal,
    Truncated,
    Uniform,
    config_from_dict,
    main,
    run_montecarlo,
    sample,
    write_report,
)
from jaxtether.montecarlo.statistics import exceedance_table, percentile_table, wilson_interval
from jaxtether.montecarlo.storage import ResultStore

# The module's fixtures are computed once: its tests share one pytest-xdist worker
# (`--dist loadgroup`, pyproject.toml).
pytestmark = pytest.mark.xdist_group("montecarlo")

# Inputs spread wide enough that the stiffest runs (large EA, large B1) need more than
# max_steps = 1500 Tsit5 steps over 0.05 orbit, while the others need 500-1400: the
# study always holds solver failures, which must be recorded and must not stop the rest.
MISSION = """
[system]
num_modes = 1

[orbit]
perigee_altitude_km = 220.0

[law]
type = "combination"
initial_length_km = 1.0
rate_per_s = 0.0005
first_switch_length_km = 10.0
second_switch_length_km = 90.0

[simulation]
orbits = 0.05
num_saves = 21
max_steps = 1500

[output]
name = "short_fig2a"
"""

TOML = """
mission = "short_fig2a.toml"

[study]
num_runs = 64
seed = 2024
batch_size = 16
chunk_size = 16
trace_points = 6
series_runs = 3
solver = "tsit5"

[uncertain.pitch_deg]
distribution = "normal"
mean = 0.0
std = 1.0

[uncertain.axial_stiffness_N]
distribution = "lognormal"
median = 5.0e4
sigma = 1.0

[uncertain.B1_m]
distribution = "normal"
mean = 0.0
std = 1.0
low = -2.0
high = 2.0

[uncertain.rate_bias]
distribution = "uniform"
low = -0.05
high = 0.05

[statistics.thresholds]
peak_pitch_deg = [2.0, 3.0]
min_tension_N = [0.0]
"""


@pytest.fixture(scope="module", autouse=True)
def study_directory(tmp_path_factory):
    """A directory holding the user's mission file, where the config file would be."""
    directory = tmp_path_factory.mktemp("study")
    (directory / "short_fig2a.toml").write_text(MISSION)
    global _STUDY_DIRECTORY
    _STUDY_DIRECTORY = directory
    return directory


_STUDY_DIRECTORY = None


def _config(**changes) -> MonteCarloConfig:
    data = tomllib.loads(TOML)
    data["study"].update(changes)
    # As load_config does for a file: the mission path is relative to the config file.
    return config_from_dict(data, relative_to=_STUDY_DIRECTORY / "study.toml")


def _assert_same(left: pd.DataFrame, right: pd.DataFrame):
    # Bitwise claim: exact equality of every value (NaN matches NaN), same columns/order.
    pd.testing.assert_frame_equal(left, right, check_exact=True)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted local study, chunk size 16 (four chunks)."""
    out = tmp_path_factory.mktemp("reference")
    # Module-scoped fixtures are set up outside conftest's function-scoped strict
    # promotion; the promotion mode is part of jax.jit's cache key, so run strict here
    # too, both to test strict mode and to compile once for the whole file.
    with jax.numpy_dtype_promotion("strict"):
        summary = run_montecarlo(_config(), out, progress=False)
    return out, summary


# -- distributions and config --------------------------------------------------------


@pytest.mark.parametrize(
    "entry, message",
    [
        ({"distribution": "normal", "mean": 0.0, "std": -1.0}, "'pitch'.*std = -1.0 is negative"),
        ({"distribution": "uniform", "low": 1.0, "high": 0.0}, "'pitch'.*low = 1.0 > high = 0.0"),
        (
            {"distribution": "normal", "mean": 0.0, "std": 1.0, "low": 2.0, "high": 1.0},
            "'pitch'.*low = 2.0 >= high = 1.0",
        ),
        ({"distribution": "lognormal", "median": -1.0, "sigma": 0.1}, "'pitch'.*median"),
        ({"distribution": "gamma", "k": 1.0}, "'pitch'.*distribution = 'gamma'"),
        ({"distribution": "normal", "mean": 0.0, "sd": 1.0}, "'pitch'.*missing std.*sd"),
    ],
)
def test_invalid_distribution_is_rejected_naming_the_entry(entry, message):
    data = tomllib.loads(TOML)
    data["uncertain"]["pitch"] = entry
    with pytest.raises(ValueError, match=message):
        config_from_dict(data, relative_to=_STUDY_DIRECTORY / "study.toml")


def test_unknown_parameter_is_rejected_naming_it():
    data = tomllib.loads(TOML)
    data["uncertain"]["pitchh"] = {"distribution": "normal", "mean": 0.0, "std": 1.0}
    with pytest.raises(ValueError, match="unknown uncertain parameter 'pitchh'"):
        config_from_dict(data, relative_to=_STUDY_DIRECTORY / "study.toml")
    # A mode beyond num_modes and a drag input without drag say what to change.
    with pytest.raises(ValueError, match="'B2_m'.*num_modes = 1"):
        MonteCarloConfig(num_modes=1, uncertainties={"B2_m": Normal(0.0, 1.0)})
    with pytest.raises(ValueError, match="'density_scale'.*needs drag.*atmosphere"):
        MonteCarloConfig(uncertainties={"density_scale": LogNormal(1.0, 0.3)})
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['chunks'\] in \[study\]"):
        config_from_dict({"mission": "fig2a", "study": {"chunks": 3}})
    # Names of the earlier format (SI units, no unit in the name) name today's key.
    with pytest.raises(ValueError, match="'pitch'.*now called pitch_deg"):
        MonteCarloConfig(uncertainties={"pitch": Normal(0.0, 0.01)})
    with pytest.raises(ValueError, match="'in_plane_1'.*now called B1_m"):
        MonteCarloConfig(uncertainties={"in_plane_1": Normal(0.0, 1.0)})
    from jaxtether.io import loads_mission

    fixed = loads_mission(
        MISSION.split("[law]")[0]
        + '[law]\ntype = "fixed"\ninitial_length_km = 1.0\n[simulation]\norbits = 0.05\n'
    )
    with pytest.raises(ValueError, match="'rate_bias'.*FixedLength.*has no rate"):
        MonteCarloConfig(mission=fixed, uncertainties={"rate_bias": Normal(0.0, 0.01)})


@pytest.mark.parametrize(
    "name, distribution, message",
    [
        # A mass's uniform reaching below 0 kg: the mission file refuses such a mass.
        (
            "subsatellite_mass_kg",
            Uniform(-10.0, 170.0),
            "'subsatellite_mass_kg'.*from -10 to 170.*system.subsatellite_mass_kg must be > 0",
        ),
        # Normal(150, 30): 150 - 6 * 30 = -30 kg lies inside its 6-sigma range.
        ("subsatellite_mass_kg", Normal(150.0, 30.0), "from -30 to 330"),
        ("axial_stiffness_N", Normal(5e4, 1e4), "system.axial_stiffness_N must be > 0"),
        ("rate_bias", Uniform(-1.5, 0.5), "'rate_bias'.*must be > -1"),
    ],
)
def test_a_distribution_that_draws_impossible_values_is_rejected(name, distribution, message):
    with pytest.raises(ValueError, match=message):
        MonteCarloConfig(uncertainties={name: distribution})


def test_distributions_inside_the_allowed_range_are_accepted():
    # The ends of each draw range, against the 6-sigma rule: 150 - 6 * 20 = 30 kg > 0,
    # the truncation at 130 kg holds whatever the spread, a lognormal is positive.
    for name, distribution in (
        ("subsatellite_mass_kg", Normal(150.0, 20.0)),
        ("subsatellite_mass_kg", Truncated(Normal(150.0, 100.0), 130.0, 170.0)),
        ("axial_stiffness_N", LogNormal(5e4, 2.0)),
        ("rate_bias", Normal(0.0, 0.1)),
    ):
        MonteCarloConfig(uncertainties={name: distribution})
    assert Normal(150.0, 20.0).draw_range() == (30.0, 270.0)
    assert Truncated(Normal(150.0, 100.0), 130.0, 170.0).draw_range() == (130.0, 170.0)
    low, high = LogNormal(5e4, 2.0).draw_range()
    np.testing.assert_allclose([low, high], [5e4 * math.exp(-12.0), 5e4 * math.exp(12.0)])


def test_old_case_key_fails_naming_the_mission_key():
    # The earlier [study] case = "fig2a" fails with a message that names mission = ...
    with pytest.raises(ValueError, match='study.case .*mission = "fig2a"'):
        config_from_dict({"study": {"case": "fig2a"}})
    for key, new in (("orbits", "simulation.orbits"), ("drag", r"\[atmosphere\]")):
        with pytest.raises(ValueError, match=f"study.{key} .*{new}"):
            config_from_dict({"mission": "fig2a", "study": {key: 1}})
    with pytest.raises(ValueError, match="mission: missing"):
        config_from_dict({"study": {"num_runs": 3}})
    with pytest.raises(ValueError, match="mission = 'nowhere.toml': no file"):
        config_from_dict({"mission": "nowhere.toml"})


def test_python_distributions_validate():
    with pytest.raises(ValueError, match="std = -0.5 is negative"):
        Normal(1.0, -0.5)
    with pytest.raises(ValueError, match="low = 3.0 > high = 2.0"):
        Uniform(3.0, 2.0)
    with pytest.raises(ValueError, match="holds probability"):
        Truncated(Normal(0.0, 1.0), 50.0, 60.0)


# -- seeding ---------------------------------------------------------------------------


def test_draws_do_not_depend_on_chunking_or_on_other_inputs():
    inputs = {
        "pitch_deg": Normal(0.0, 0.02),
        "axial_stiffness_N": LogNormal(5e4, 0.3),
        "B1_m": Truncated(Normal(0.0, 1.0), -2.0, 2.0),
        "rate_bias": Uniform(-0.05, 0.05),
    }
    whole = sample(inputs, 7, np.arange(64))
    pieces = [sample(inputs, 7, np.arange(start, start + 16)) for start in range(0, 64, 16)]
    for name in inputs:
        joined = np.concatenate([np.asarray(piece[name]) for piece in pieces])
        # Bitwise: a run's key is fold_in(fold_in(key(seed), run), crc32(name)).
        np.testing.assert_array_equal(joined, np.asarray(whole[name]), err_msg=name)
    alone = sample({"pitch_deg": inputs["pitch_deg"]}, 7, np.arange(64))
    np.testing.assert_array_equal(np.asarray(alone["pitch_deg"]), np.asarray(whole["pitch_deg"]))
    # Another seed gives other draws (equality would mean the seed is ignored).
    other = sample(inputs, 8, np.arange(64))
    assert not np.any(np.asarray(other["pitch_deg"]) == np.asarray(whole["pitch_deg"]))


def test_draws_follow_their_distributions():
    n = 4000
    draws = sample(
        {
            "pitch_deg": Normal(0.1, 0.02),
            "axial_stiffness_N": LogNormal(5e4, 0.3),
            "B1_m": Truncated(Normal(0.0, 1.0), -0.5, 2.0),
            "rate_bias": Uniform(-0.05, 0.05),
        },
        0,
        np.arange(n),
    )
    pitch = np.asarray(draws["pitch_deg"])
    # Sample mean within 4 standard errors (a 6e-5 chance of a false failure).
    assert abs(pitch.mean() - 0.1) < 4 * 0.02 / math.sqrt(n)
    log_ea = np.log(np.asarray(draws["axial_stiffness_N"]))
    assert abs(np.median(log_ea) - math.log(5e4)) < 4 * 1.2533 * 0.3 / math.sqrt(n)
    b1 = np.asarray(draws["B1_m"])
    assert b1.min() >= -0.5 and b1.max() <= 2.0  # truncation is exact, not clipped
    bias = np.asarray(draws["rate_bias"])
    assert bias.min() >= -0.05 and bias.max() < 0.05
    assert all(np.asarray(v).dtype == np.float64 for v in draws.values())


def test_drawn_inputs_reach_the_model():
    from jaxtether.montecarlo.runner import nominal_model
    from jaxtether.montecarlo.sampling import apply_inputs

    config = MonteCarloConfig(
        mission="fig2c",  # a shipped case with drag
        num_modes=2,
        uncertainties={"density_scale": LogNormal(1.0, 0.3)},
    )
    model, state, _ = nominal_model(config)
    inputs = {
        "pitch_deg": 0.5,
        "roll_rate_deg_per_s": 2e-3,
        "B2_m": 0.7,
        "A1_m": -0.3,
        "rate_bias": 0.1,
        "axial_stiffness_N": 6e4,
        "subsatellite_mass_kg": 140.0,
        "tether_drag_coefficient": 2.4,
        "subsatellite_drag_coefficient": 2.1,
        "density_scale": 1.7,
    }
    inputs = {name: jax.numpy.asarray(value) for name, value in inputs.items()}
    new_model, new_state = apply_inputs(model, state, inputs)
    drag = new_model.forces[0]
    # Each draw lands in its own field (angles converted from degrees: to 1 ulp), and
    # nothing else moves.
    assert float(new_state.pitch) == pytest.approx(np.deg2rad(0.5), rel=1e-15)
    assert float(new_state.roll_rate) == pytest.approx(np.deg2rad(2e-3), rel=1e-15)
    np.testing.assert_array_equal(np.asarray(new_state.in_plane), [0.0, 0.7])
    np.testing.assert_array_equal(np.asarray(new_state.out_of_plane), [-0.3, 0.0])
    assert float(new_model.law.rate) == float(model.law.rate) * 1.1
    assert float(new_model.system.axial_stiffness) == 6e4
    assert float(new_model.system.subsatellite_mass) == 140.0
    assert float(new_model.system.shuttle_mass) == float(model.system.shuttle_mass)
    assert float(drag.tether_drag_coefficient) == 2.4
    assert float(drag.subsatellite_drag_coefficient) == 2.1
    assert float(drag.atmosphere.scale) == 1.7
    assert float(model.forces[0].atmosphere.scale) == 1.0  # the nominal model is untouched


# -- batched runs, failures, reproducibility ------------------------------------------


def test_every_run_recorded_and_failures_kept(reference):
    _, summary = reference
    # All 64 runs are present once, in order, whatever their outcome.
    np.testing.assert_array_equal(summary["run"].to_numpy(), np.arange(64))
    failed = summary[~summary["succeeded"]]
    assert len(failed) > 0 and len(failed) < 64, summary["result"].value_counts()
    assert set(failed["result"]) == {"max_steps_reached"}
    assert (failed["num_steps"] == 1500).all()
    assert failed["final_pitch_deg"].isna().all()
    good = summary[summary["succeeded"]]
    assert np.isfinite(good["peak_pitch_deg"]).all() and (good["num_steps"] < 1500).all()
    # The failures are the stiff tethers: every failed run has a larger EA than the
    # median successful one (the step count follows the axial frequency sqrt(EA)).
    assert failed["input_axial_stiffness_N"].min() > good["input_axial_stiffness_N"].median()


def test_chunk_size_does_not_change_results(reference, tmp_path):
    _, summary = reference
    other = run_montecarlo(_config(chunk_size=64), tmp_path, progress=False)
    _assert_same(other, summary)


def _assert_same_runs_to_roundoff(other, expected):
    """The same runs, integrated by another XLA program (another vectorisation).

    The runs that finished agree to round-off amplified by their ~1000 steps (1e-9
    relative), not bitwise. The same runs fail (max_steps), with the same inputs; their
    extremes are not compared: a run that hits max_steps stops where its step budget
    ends, round-off moves that time, and with it the saved points its extremes are taken
    over (one run's peak pitch moved from 1.50 to 1.32 deg under a round-off change
    of the orbit, measured).
    """
    assert (other["succeeded"] == expected["succeeded"]).all()
    finished = expected["succeeded"].to_numpy()
    pd.testing.assert_frame_equal(
        other[finished].drop(columns=["num_steps"]).reset_index(drop=True),
        expected[finished].drop(columns=["num_steps"]).reset_index(drop=True),
        rtol=1e-9,
    )
    inputs = [column for column in expected.columns if column.startswith("input_")]
    pd.testing.assert_frame_equal(other[inputs], expected[inputs])


@pytest.mark.slow
def test_vmap_width_changes_only_roundoff(reference, tmp_path):
    _, summary = reference
    # A vmap of 64 runs is another XLA program (another vectorisation) than one of 16.
    other = run_montecarlo(_config(batch_size=64, chunk_size=64), tmp_path, progress=False)
    _assert_same_runs_to_roundoff(other, summary)


def test_interrupted_run_resumes_to_the_same_results(reference, tmp_path):
    _, summary = reference

    class Killed(Exception):
        pass

    def kill_after_two(chunk, progress):
        if progress.done - progress.start_done >= 32:
            raise Killed

    with pytest.raises(Killed):
        run_montecarlo(_config(), tmp_path, progress=False, on_chunk=kill_after_two)
    store = ResultStore(tmp_path, _config())
    assert store.finished_chunks() == {0, 1}
    # A write cut short leaves only a temporary file, which must not count as a chunk.
    (tmp_path / "chunks" / ".summary-000002.parquet.999.tmp").write_bytes(b"partial")
    resumed_chunks = []
    resumed = run_montecarlo(
        _config(), tmp_path, progress=False, on_chunk=lambda c, p: resumed_chunks.append(c)
    )
    assert sorted(resumed_chunks) == [2, 3]  # the finished chunks were not rerun
    _assert_same(resumed, summary)
    _assert_same(pd.read_parquet(tmp_path / "summary.parquet"), summary)


def test_dask_local_cluster_gives_the_same_results(reference, tmp_path):
    _, summary = reference
    # The conftest's strict promotion is a thread-local context that Dask's worker
    # threads do not see, and it is part of jit's cache key: set it globally while the
    # cluster runs, so the workers reuse this file's one compilation.
    previous = jax.config.jax_numpy_dtype_promotion
    jax.config.update("jax_numpy_dtype_promotion", "strict")
    try:
        distributed = _run_on_local_cluster(tmp_path)
    finally:
        jax.config.update("jax_numpy_dtype_promotion", previous)
    _assert_same(distributed, summary)


def _run_on_local_cluster(tmp_path):
    from distributed import Client, LocalCluster

    # Threads (processes=False) share this process's compiled batch; separate worker
    # processes would each compile it again (about a minute each on 2 cores).
    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        summary = run_montecarlo(_config(), tmp_path, backend="dask", client=client, progress=False)
        # Two workers took part in the cluster (the chunks went through the scheduler).
        assert len(client.scheduler_info()["workers"]) == 2
    return summary


# The command in a fresh process, where it can still ask JAX for K host devices before
# JAX starts (hence a subprocess); it prints how many batches the sharded program ran,
# so that a silent fall-back to one device (or to one run at a time) fails the test.
_DEVICES_SCRIPT = """
import sys
from jaxtether.montecarlo import command, runner
sharded = runner._sharded_program
calls = []
def counted(*arguments, **keywords):
    outputs = sharded(*arguments, **keywords)
    calls.append(1)
    return outputs
runner._sharded_program = counted
status = command.main(sys.argv[1:])
print("sharded batches:", len(calls))
sys.exit(status)
"""


def _study_on_host_devices(study, out, devices, flags: bool):
    """`--devices devices`; with `flags`, the host devices named in `XLA_FLAGS` too,
    else an environment without any, where the command has to make them itself."""
    import os
    import subprocess
    import sys

    environment = dict(os.environ)
    kept = [
        flag
        for flag in environment.get("XLA_FLAGS", "").split()
        if not flag.startswith("--xla_force_host_platform_device_count")
    ]
    if flags:
        kept.append(f"--xla_force_host_platform_device_count={devices}")
    environment["XLA_FLAGS"] = " ".join(kept)
    command = [sys.executable, "-c", _DEVICES_SCRIPT, str(study), "--out", str(out)]
    command += ["--devices", str(devices), "--no-progress"]
    return subprocess.run(command, capture_output=True, text=True, env=environment)


@pytest.mark.slow  # 75 s on two cores: a fresh process compiles the sharded study
def test_two_local_devices_give_the_same_runs(reference, study_directory, tmp_path):
    """`--devices 2` splits each batch of 16 over two host devices (`jax.shard_map`),
    which the command makes itself (no `XLA_FLAGS`).

    The study is the first chunk of the reference (its 16 runs, the same draws: a run's
    draws depend on its index alone). Each device vectorises 8 runs where the reference
    vectorises 16, another XLA program, so the runs agree to round-off, as in
    `test_vmap_width_changes_only_roundoff`.
    """
    study = study_directory / "two_devices.toml"
    study.write_text(TOML.replace("num_runs = 64", "num_runs = 16"))
    process = _study_on_host_devices(study, tmp_path / "out", 2, flags=False)
    assert process.returncode == 0, process.stderr
    assert "sharded batches: 1" in process.stdout  # the one batch of 16, on both devices
    _, summary = reference
    other = pd.read_parquet(tmp_path / "out" / "summary.parquet")
    expected = summary.iloc[:16].reset_index(drop=True)
    assert other["succeeded"].any() and not other["succeeded"].all()  # both kinds of run
    _assert_same_runs_to_roundoff(other, expected)


def test_devices_the_batch_does_not_split_over_are_refused(study_directory, tmp_path):
    # 16 runs per batch over 3 devices (named in XLA_FLAGS, which the command keeps):
    # one line and exit 2 before any run (and before anything is compiled); in this
    # process, where JAX has started with one device, 2 devices are refused.
    study = study_directory / "three_devices.toml"
    study.write_text(TOML.replace("num_runs = 64", "num_runs = 16"))
    process = _study_on_host_devices(study, tmp_path / "a", 3, flags=True)
    assert process.returncode == 2
    assert "batch_size = 16 does not split over devices = 3" in process.stderr
    assert "Traceback" not in process.stderr
    assert not (tmp_path / "a").exists()  # nothing written, not even --out
    with pytest.raises(ValueError, match="JAX sees 1 local device"):
        run_montecarlo(_config(), tmp_path / "b", devices=2, progress=False)
    assert not (tmp_path / "b").exists()
    # No devices at all is refused too, not run on one.
    with pytest.raises(ValueError, match="devices = 0; give 1 or more"):
        run_montecarlo(_config(), tmp_path / "c", devices=0, progress=False)
    assert not (tmp_path / "c").exists()


def test_host_devices_are_not_requested_once_jax_has_started():
    # `jaxtether.runtime.request_host_devices` sets JAX's jax_num_cpu_devices, which JAX
    # refuses (RuntimeError) once it has started, as it has in this process: the request
    # must decline without an error and leave JAX's devices as they are, so that a
    # command's `main` called from a Python session still runs (and `local_mesh` then
    # refuses the devices it does not see, as above).
    import jax

    from jaxtether import runtime

    before = len(jax.devices("cpu"))
    assert runtime.request_host_devices(before + 1) is False
    assert len(jax.devices("cpu")) == before


def test_resume_refuses_another_study(reference, tmp_path):
    out, _ = reference
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    with pytest.raises(ValueError, match="holds a different study"):
        run_montecarlo(_config(seed=1), copy, progress=False)


def test_series_subset_matches_traces(reference):
    out, summary = reference
    store = ResultStore(out, _config())
    series = store.read_series()
    traces = store.read_traces()
    assert sorted(series["run"].unique()) == [0, 1, 2]  # series_runs = 3
    assert len(traces) == 64 * 6  # trace_points for every run
    for run in (0, 1, 2):
        pitch = series.loc[series["run"] == run, "pitch_deg"].to_numpy()
        trace = traces.loc[traces["run"] == run, "pitch_deg"].to_numpy()
        index = np.round(np.linspace(0, 20, 6)).astype(int)
        # The same saved values, through the same conversion in the same program: exact.
        np.testing.assert_array_equal(pitch[index], trace)
        good = bool(summary.loc[run, "succeeded"])
        if good:
            assert np.max(np.abs(pitch)) == summary.loc[run, "peak_pitch_deg"]
    # The series use the column names of every other table (jaxtether.io.columns).
    assert list(series.columns[:9]) == [
        "run",
        "point",
        "t_s",
        "orbits",
        "length_m",
        "pitch_deg",
        "roll_deg",
        "strain",
        "B1_m",
    ]


def test_summaries_over_subdivided_saves_see_between_the_saved_points(reference):
    """`summary_subdivisions = K` takes the summaries over K times finer saves: the same
    runs, so every extreme can only grow (a maximum or minimum over a superset of points),
    the series at the saved points stay those of the coarse study, and the axial
    vibration that the 21 saved points alias shows up in the smallest tension."""
    from jaxtether.montecarlo.runner import simulate_runs

    out, coarse = reference
    config = _config(summary_subdivisions=10)
    assert config.summary_points == 201
    # The draws depend on the run index and the seed only, so these are the reference's
    # runs 0..15 (one vmap batch of the same width).
    fine, traces, series = simulate_runs(config, np.arange(16))
    both = coarse.iloc[:16]
    # The runs themselves are the same: the saves do not move diffrax's steps.
    np.testing.assert_array_equal(fine["num_steps"], both["num_steps"])
    np.testing.assert_array_equal(fine["succeeded"], both["succeeded"])
    good = both["succeeded"].to_numpy()
    assert good.sum() >= 8, both["result"].value_counts()

    # A superset of points: no peak can fall and no minimum rise. The two are different
    # XLA programs (201 against 21 saves), so their steps may differ in round-off; 1e-9
    # relative is the bound that the file allows such programs (as for the vmap width,
    # `_assert_same_runs_to_roundoff`), with a floor of 1e-9 N or deg or m for values
    # near zero.
    def allowance(values):
        return 1e-9 * np.maximum(np.abs(values), 1.0)

    for column in ("peak_pitch_deg", "peak_B1_m", "max_strain"):
        coarse_values = both[column].to_numpy()[good]
        grown = fine[column].to_numpy()[good] - coarse_values
        assert np.all(grown >= -allowance(coarse_values)), column
    coarse_tension = both["min_tension_N"].to_numpy()[good]
    fell = coarse_tension - fine["min_tension_N"].to_numpy()[good]
    assert np.all(fell >= -allowance(coarse_tension))
    # The final values are the same last point of both grids.
    np.testing.assert_allclose(
        fine["final_pitch_deg"].to_numpy()[good],
        both["final_pitch_deg"].to_numpy()[good],
        rtol=1e-9,
        atol=1e-12,
    )
    # The 21 saves over 0.05 orbit lie 13 s apart, longer than the 1 km tether's axial
    # period (2 pi sqrt(L m_b / EA) = 11 s at the median EA), which the drawn B1 excites:
    # the finer grid finds tension troughs that the saved points step over (up to
    # 0.034 N deeper among these runs, against the 0.6 N quasi-static tension). 0.01 N
    # is far above round-off, which is all that a grid without the new points gives.
    assert np.max(fell) > 0.01, fell
    # The stored series are the saved points of the finer grid: the same states, at the
    # same times to round-off (jnp.linspace of 201 and of 21 points), through the dense
    # output of the same steps.
    store = ResultStore(out, _config())
    stored, stored_traces = store.read_series(), store.read_traces()
    # Runs 0..2 (series_runs = 3) are failed runs of this study (they reach max_steps):
    # their series hold the points they reached, the same steps in both, and no values
    # (not finite) after; both must match, point for point.
    for run in range(3):
        expected = stored.loc[stored["run"] == run, "pitch_deg"].to_numpy()
        got = series.loc[series["run"] == run, "pitch_deg"].to_numpy()
        assert len(got) == 21 and np.isfinite(got[:5]).all()
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12, equal_nan=True)
        # The Jacobi integral, which the finer grid evaluates at the saved points only
        # (`solve(jacobi_every=K)`), is there at every saved point the run reached.
        expected = stored.loc[stored["run"] == run, "jacobi_J"].to_numpy()
        got = series.loc[series["run"] == run, "jacobi_J"].to_numpy()
        assert np.isfinite(got[:5]).all()
        np.testing.assert_allclose(got, expected, rtol=1e-9, equal_nan=True)
    # And so are the traces, at every run's trace points (the same saved points).
    for run in np.flatnonzero(good):
        expected = stored_traces.loc[stored_traces["run"] == run, "pitch_deg"].to_numpy()
        got = traces.loc[traces["run"] == run, "pitch_deg"].to_numpy()
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12)


def test_summary_subdivisions_are_part_of_the_study():
    # A default study's fingerprint leaves the key out (studies stored before it
    # existed still resume); any other value makes a different study.
    assert "summary_subdivisions" not in _config().to_dict()
    assert _config(summary_subdivisions=2).fingerprint() != _config().fingerprint()
    with pytest.raises(ValueError, match="summary_subdivisions = 0; it must be >= 1"):
        _config(summary_subdivisions=0)
    with pytest.raises(ValueError, match="summary_subdivisions = 20000: the summaries would"):
        _config(summary_subdivisions=20000)
    # The cap is on the finer grid only: the saved points alone may be as many as the
    # mission format allows.
    assert _config(num_saves=300_001).summary_points == 300_001


# -- statistics, report and command line -------------------------------------------------


def test_statistics(reference):
    _, summary = reference
    good = summary[summary["succeeded"]]
    table = percentile_table(summary).set_index("quantity")
    # Same numbers by the same NumPy routine: exact.
    assert table.loc["peak_pitch_deg", "p50"] == np.median(good["peak_pitch_deg"])
    assert table.loc["peak_pitch_deg", "count"] == len(good)
    exceed = exceedance_table(summary, {"peak_pitch_deg": [2.0], "min_tension_N": [0.0]})
    row = exceed.iloc[0]
    assert row["count"] == int((good["peak_pitch_deg"] > 2.0).sum())
    assert row["wilson95_low"] <= row["probability"] <= row["wilson95_high"]
    assert exceed.iloc[1]["count"] == int((good["min_tension_N"] < 0.0).sum())
    # Wilson interval for 0 of 10: upper bound z^2 / (n + z^2) = 0.2775 (to 4 digits).
    assert wilson_interval(0, 10)[0] == 0.0
    assert abs(wilson_interval(0, 10)[1] - 0.27754) < 1e-5
    with pytest.raises(ValueError, match="'peak_pich_deg'"):
        exceedance_table(summary, {"peak_pich_deg": [1.0]})


def test_command_line_resumes_and_writes_report(reference, tmp_path, capsys):
    out, summary = reference
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    config_path = tmp_path / "study.toml"
    config_path.write_text(TOML)
    (tmp_path / "short_fig2a.toml").write_text(MISSION)  # beside the config, as a user has it
    # The TOML file describes the reference study exactly, so every chunk is on disk
    # and the command only reads, summarises and plots.
    status = main([str(config_path), "--out", str(copy), "--no-progress", "--no-cache"])
    assert status == 0
    for name in ("statistics.json", "percentiles.csv", "exceedance.csv", "fan_chart.png"):
        assert (copy / name).stat().st_size > 0, name
    _assert_same(pd.read_parquet(copy / "summary.parquet"), summary)
    bad = tmp_path / "bad.toml"
    bad.write_text(TOML.replace("mean = 0.0\nstd = 1.0", "mean = 0.0\nstd = -1.0", 1))
    assert main([str(bad), "--out", str(tmp_path / "bad"), "--no-progress", "--no-cache"]) == 2
    # An old config (case = ...) and a bad mission file fail before anything runs, with
    # exit status 2 and a message that names the key.
    old = tmp_path / "old.toml"
    old.write_text(
        TOML.replace('mission = "short_fig2a.toml"', "").replace(
            "[study]", '[study]\ncase = "fig2a"'
        )
    )
    (tmp_path / "broken.toml").write_text(MISSION.replace("num_saves = 21", "num_saves = 1"))
    broken = tmp_path / "uses_broken.toml"
    broken.write_text(TOML.replace("short_fig2a.toml", "broken.toml"))
    capsys.readouterr()
    for path, message in ((old, "mission = "), (broken, "simulation.num_saves = 1")):
        assert main([str(path), "--out", str(tmp_path / "no"), "--no-cache"]) == 2
        assert message in capsys.readouterr().err
    assert not (tmp_path / "no").exists()


def test_write_report_statistics_json(reference):
    out, _ = reference
    statistics = write_report(_config(), out)
    assert statistics["outcomes"]["runs"] == 64
    assert sum(statistics["outcomes"]["results"].values()) == 64
    assert jax.config.jax_enable_x64  # the study ran in float64


# -- a study on a user's own mission, from one command -----------------------------------

# Two tiny studies (2 runs, N = 2, a fraction of an orbit), each on a mission file that
# the test writes, each from one command. Run 0 is then simulated alone by
# `jaxtether.simulate` from the same mission file with the drawn values put into the
# mission's keys of the same name: a draw must replace exactly that key, and the study's
# nominal must be the mission (its orbit, law, drag, initial state, tension_only, ...).
DRAG_MISSION = """
[system]
num_modes = 2
tension_only = true

[orbit]
perigee_altitude_km = 220.0

[law]
type = "uniform"
initial_length_km = 20.0
rate_per_s = 2e-4
final_length_km = 30.0

[atmosphere]
model = "exponential_fit"
fit_lower_altitude_km = 180.0
fit_upper_altitude_km = 220.0
density_scale = 1.3

[initial_state]
start_at_reference = true
pitch_deg = 1.0

[simulation]
orbits = 0.1
num_saves = 11

[output]
name = "drag"
"""
DRAG_STUDY = """
mission = "missions/drag.toml"

[study]
num_runs = 2
batch_size = 2
chunk_size = 2
seed = 3

[uncertain.roll_deg]
distribution = "normal"
mean = 0.0
std = 2.0

[uncertain.B1_m]
distribution = "uniform"
low = -1.0
high = 1.0

[uncertain.pitch_rate_deg_per_s]
distribution = "normal"
mean = 0.0
std = 1e-3
"""
ECCENTRIC_MISSION = """
[system]
num_modes = 2

[orbit]
perigee_altitude_km = 300.0
eccentricity = 0.05
inclination_deg = 51.6
argument_of_perigee_deg = 30.0
initial_true_anomaly_deg = 45.0

[law]
type = "exponential"
initial_length_km = 5.0
rate_per_s = 3e-4
final_length_km = 20.0

[initial_state]
pitch_deg = 3.0
in_plane_m = [0.5, 0.0]

[simulation]
duration_s = 400.0
num_saves = 11

[output]
name = "eccentric"
"""
ECCENTRIC_STUDY = """
mission = "missions/eccentric.toml"

[study]
num_runs = 2
batch_size = 2
chunk_size = 2
seed = 4

[uncertain.pitch_deg]
distribution = "normal"
mean = 3.0
std = 2.0

[uncertain.subsatellite_mass_kg]
distribution = "uniform"
low = 140.0
high = 160.0

[uncertain.A1_m]
distribution = "normal"
mean = 0.0
std = 0.5
"""
# A feedback law (the length a state of every run): a rate-control tracking law around
# an exponential deployment, with pitch feedback, on the paper's orbit.
CLOSED_LOOP_MISSION = """
[system]
num_modes = 1

[orbit]
perigee_altitude_km = 220.0

[law]
type = "tracking"
reference = "exponential"
initial_length_km = 2.0
rate_per_s = 4e-4
final_length_km = 20.0
length_gain = 4.0
rate_gain = 3.0
pitch_gain = 2.0
pitch_rate_gain = 1.0

[initial_state]
pitch_deg = 2.0

[simulation]
duration_s = 600.0
num_saves = 11

[output]
name = "tracking"
"""
CLOSED_LOOP_STUDY = """
mission = "missions/tracking.toml"

[study]
num_runs = 2
batch_size = 2
chunk_size = 2
seed = 5

[uncertain.pitch_deg]
distribution = "normal"
mean = 2.0
std = 2.0

[uncertain.subsatellite_mass_kg]
distribution = "uniform"
low = 140.0
high = 160.0

[statistics.success.upper]
max_abs_angle_deg = 90.0

[statistics.success.lower]
min_tension_N = 0.0
"""
# Mission key of each drawn input (the same name and unit) for the cross-check.
_MISSION_KEYS = {
    "pitch_deg": "initial_state.pitch_deg",
    "roll_deg": "initial_state.roll_deg",
    "pitch_rate_deg_per_s": "initial_state.pitch_rate_deg_per_s",
    "subsatellite_mass_kg": "system.subsatellite_mass_kg",
}


@pytest.mark.parametrize(
    "mission_text, study_text",
    [
        # The drag study compiles the drag forces: two minutes on two cores.
        pytest.param(DRAG_MISSION, DRAG_STUDY, marks=pytest.mark.slow),
        # 85 s each on two cores; the closed-loop study (a length state, a reel) stays in
        # the default run, the eccentric inclined orbit is slow.
        pytest.param(ECCENTRIC_MISSION, ECCENTRIC_STUDY, marks=pytest.mark.slow),
        (CLOSED_LOOP_MISSION, CLOSED_LOOP_STUDY),
    ],
    ids=["drag", "eccentric_inclined", "closed_loop"],
)
def test_study_of_a_users_mission_from_one_command(tmp_path, mission_text, study_text):
    import jaxtether as jt
    from jaxtether import io

    (tmp_path / "missions").mkdir()
    name = tomllib.loads(mission_text)["output"]["name"]
    mission_path = tmp_path / "missions" / f"{name}.toml"
    mission_path.write_text(mission_text)
    config_path = tmp_path / "study.toml"
    config_path.write_text(study_text)
    out = tmp_path / "out"
    assert main([str(config_path), "--out", str(out), "--no-progress", "--no-cache"]) == 0
    summary = pd.read_parquet(out / "summary.parquet")
    statistics = json.loads((out / "statistics.json").read_text())
    assert ("success" in statistics) == ("[statistics.success" in study_text)
    assert list(summary["run"]) == [0, 1] and summary["succeeded"].all()

    # Run 0 again, alone, from the mission file with its draws written into the mission.
    run = summary.iloc[0]
    overrides = {}
    mission = io.load_mission(mission_path)
    for name in tomllib.loads(study_text)["uncertain"]:
        value = float(run[f"input_{name}"])
        if name in _MISSION_KEYS:
            overrides[_MISSION_KEYS[name]] = value
        else:  # Bn_m / An_m: entry n of initial_state.in_plane_m / out_of_plane_m
            key = "in_plane_m" if name[0] == "B" else "out_of_plane_m"
            amplitudes = list(mission.table["initial_state"][key] or [0.0, 0.0])
            amplitudes[int(name[1:-2]) - 1] = value
            overrides[f"initial_state.{key}"] = amplitudes
    alone = io.with_overrides(mission, overrides)
    result = jt.simulate(
        alone.system, alone.orbit, alone.law, alone.initial_state, **alone.simulate_options()
    )
    # One vmapped run against one plain run of the same equations, solver and
    # tolerances (rtol = atol = 1e-8): the programs differ in round-off only, which the
    # adaptive steps of this short run amplify far less than 1e-7.
    # (atol 1e-9 deg for a roll that stays near zero.)
    peaks = (("peak_pitch_deg", result.pitch_deg), ("peak_roll_deg", result.roll_deg))
    for column, series in peaks:
        np.testing.assert_allclose(
            run[column], np.max(np.abs(np.asarray(series))), rtol=1e-7, atol=1e-9, err_msg=column
        )
    np.testing.assert_allclose(
        run["final_pitch_deg"], float(result.pitch_deg[-1]), rtol=1e-7, atol=1e-9
    )

    # Where the reel left the tether: the length (a state under a feedback law, the
    # law's value otherwise) and the speed, to the same round-off.
    np.testing.assert_allclose(run["final_length_m"], float(result.length[-1]), rtol=1e-9)
    if result.length_rate is not None:
        final_rate = float(result.length_rate[-1])
    else:
        final_rate = float(alone.law(result.time[-1]).rate)
    np.testing.assert_allclose(run["final_speed_m_per_s"], abs(final_rate), rtol=1e-7, atol=1e-9)


def test_success_counts_every_run_and_each_bound():
    from jaxtether.montecarlo.statistics import success_table

    # Five runs built by hand: run 0 meets every bound, run 1 tumbles (flagged not
    # physical), run 2 goes slack, run 3 ends short, run 4 failed in the solver.
    summary = pd.DataFrame(
        {
            "succeeded": [True, True, True, True, False],
            "physical": [True, False, True, True, True],
            "max_abs_angle_deg": [20.0, 120.0, 30.0, 25.0, np.nan],
            "min_tension_N": [0.5, 0.2, -0.1, 0.4, np.nan],
            "final_length_m": [1.0e5, 1.0e5, 1.0e5, 9.0e4, np.nan],
        }
    )
    bounds = {
        "upper": {"max_abs_angle_deg": 90.0},
        "lower": {"min_tension_N": 0.0, "final_length_m": 99500.0},
    }
    table = success_table(summary, bounds)
    assert (table["runs"], table["successes"]) == (5, 1)
    assert table["probability"] == 0.2
    assert table["failures"] == {
        "solver_or_physical": 2,
        "max_abs_angle_deg <= 90": 2,  # run 1 (120 deg) and run 4 (NaN)
        "min_tension_N >= 0": 2,
        "final_length_m >= 99500": 2,
    }
    assert (table["wilson95_low"], table["wilson95_high"]) == wilson_interval(1, 5)


def test_impossible_runs_are_counted_by_flag_and_the_warning_names_only_those():
    from jaxtether.montecarlo.command import impossible_runs_warning
    from jaxtether.montecarlo.statistics import outcome_counts

    # Four runs built by hand: run 0 is physical; run 1 pushes (compression); run 2
    # pushes and tumbles; run 3 failed in the solver (no flags, NaN quantities).
    summary = pd.DataFrame(
        {
            "succeeded": [True, True, True, False],
            "result": ["successful", "successful", "successful", "max_steps_reached"],
            "slack": [False, True, True, False],
            "physical": [True, False, False, True],
            "ground_impact": [False, False, False, False],
            "compression": [False, True, True, False],
            "excess_strain": [False, False, False, False],
            "tumbling": [False, False, True, False],
        }
    )
    outcomes = outcome_counts(summary)
    assert outcomes["not_physical"] == 2 and outcomes["in_statistics"] == 1
    assert outcomes["not_physical_by_flag"] == {
        "ground_impact": 0,
        "compression": 2,
        "excess_strain": 0,
        "tumbling": 1,
    }
    warning = impossible_runs_warning(outcomes)
    assert warning.startswith("WARNING: 2 of 4 runs are physically impossible (compression: 2")
    assert "tumbling: 1" in warning
    # The flags no run raised are not named, so the line cannot be read as all of them.
    assert "ground_impact" not in warning and "excess_strain" not in warning
    # A study stored without the flag columns still gets a warning that reads.
    old = outcome_counts(summary.drop(columns=["compression", "tumbling"]))
    assert impossible_runs_warning(old).startswith(
        "WARNING: 2 of 4 runs are physically impossible (summary.parquet column physical"
    )


@pytest.mark.parametrize(
    "success, message",
    [
        ({"upper": {"peak_pich_deg": 1.0}}, "statistics.success.upper.peak_pich_deg"),
        ({"upper": {"peak_pitch_deg": "high"}}, "give a finite number"),
        ({"above": {}}, "statistics.success.above"),
    ],
)
def test_invalid_success_bounds_are_rejected_naming_the_entry(success, message):
    with pytest.raises(ValueError, match=message):
        MonteCarloConfig(mission="fig2a", success=success)
