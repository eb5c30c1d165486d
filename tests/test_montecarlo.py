"""Monte Carlo: distributions, seeding, batched runs, resume, Dask, statistics.

The physics is cut down, and every study below has the same compiled shape (vmap
batches of 16 runs, whatever the chunk size), so the file compiles the batched
simulation once: N = 1, 0.05 orbit of the Fig. 2(a) deployment, Tsit5, 21 saved points.
The Dask cluster runs its workers as threads of this process to share that compilation.
"""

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

# Inputs spread wide enough that the stiffest runs (large EA, large B1) need more than
# max_steps = 1500 Tsit5 steps over 0.05 orbit, while the others need 500-1400: the
# study always holds solver failures, which must be recorded and must not stop the rest.
TOML = """
[study]
case = "fig2a"
num_modes = 1
orbits = 0.05
num_runs = 64
seed = 2024
batch_size = 16
chunk_size = 16
num_saves = 21
trace_points = 6
series_runs = 3
solver = "tsit5"
max_steps = 1500

[uncertain.pitch]
distribution = "normal"
mean = 0.0
std = 0.02

[uncertain.axial_stiffness]
distribution = "lognormal"
median = 5.0e4
sigma = 1.0

[uncertain.in_plane_1]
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


def _config(**changes) -> MonteCarloConfig:
    data = tomllib.loads(TOML)
    data["study"].update(changes)
    return config_from_dict(data)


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
        config_from_dict(data)


def test_unknown_parameter_is_rejected_naming_it():
    data = tomllib.loads(TOML)
    data["uncertain"]["pitchh"] = {"distribution": "normal", "mean": 0.0, "std": 1.0}
    with pytest.raises(ValueError, match="unknown uncertain parameter 'pitchh'"):
        config_from_dict(data)
    # A mode beyond num_modes and a drag input without drag say what to change.
    with pytest.raises(ValueError, match="'in_plane_2'.*num_modes = 1"):
        MonteCarloConfig(num_modes=1, uncertainties={"in_plane_2": Normal(0.0, 1.0)})
    with pytest.raises(ValueError, match="'density_scale'.*drag = true"):
        MonteCarloConfig(uncertainties={"density_scale": LogNormal(1.0, 0.3)})
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['chunks'\] in \[study\]"):
        config_from_dict({"study": {"chunks": 3}})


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
        "pitch": Normal(0.0, 0.02),
        "axial_stiffness": LogNormal(5e4, 0.3),
        "in_plane_1": Truncated(Normal(0.0, 1.0), -2.0, 2.0),
        "rate_bias": Uniform(-0.05, 0.05),
    }
    whole = sample(inputs, 7, np.arange(64))
    pieces = [sample(inputs, 7, np.arange(start, start + 16)) for start in range(0, 64, 16)]
    for name in inputs:
        joined = np.concatenate([np.asarray(piece[name]) for piece in pieces])
        # Bitwise: a run's key is fold_in(fold_in(key(seed), run), crc32(name)).
        np.testing.assert_array_equal(joined, np.asarray(whole[name]), err_msg=name)
    alone = sample({"pitch": inputs["pitch"]}, 7, np.arange(64))
    np.testing.assert_array_equal(np.asarray(alone["pitch"]), np.asarray(whole["pitch"]))
    # Another seed gives other draws (equality would mean the seed is ignored).
    other = sample(inputs, 8, np.arange(64))
    assert not np.any(np.asarray(other["pitch"]) == np.asarray(whole["pitch"]))


def test_draws_follow_their_distributions():
    n = 4000
    draws = sample(
        {
            "pitch": Normal(0.1, 0.02),
            "axial_stiffness": LogNormal(5e4, 0.3),
            "in_plane_1": Truncated(Normal(0.0, 1.0), -0.5, 2.0),
            "rate_bias": Uniform(-0.05, 0.05),
        },
        0,
        np.arange(n),
    )
    pitch = np.asarray(draws["pitch"])
    # Sample mean within 4 standard errors (a 6e-5 chance of a false failure).
    assert abs(pitch.mean() - 0.1) < 4 * 0.02 / math.sqrt(n)
    log_ea = np.log(np.asarray(draws["axial_stiffness"]))
    assert abs(np.median(log_ea) - math.log(5e4)) < 4 * 1.2533 * 0.3 / math.sqrt(n)
    b1 = np.asarray(draws["in_plane_1"])
    assert b1.min() >= -0.5 and b1.max() <= 2.0  # truncation is exact, not clipped
    bias = np.asarray(draws["rate_bias"])
    assert bias.min() >= -0.05 and bias.max() < 0.05
    assert all(np.asarray(v).dtype == np.float64 for v in draws.values())


def test_drawn_inputs_reach_the_model():
    from jaxtether.montecarlo.runner import nominal_model
    from jaxtether.montecarlo.sampling import apply_inputs

    config = MonteCarloConfig(
        num_modes=2,
        drag=True,
        uncertainties={"density_scale": LogNormal(1.0, 0.3)},
    )
    model, state, _ = nominal_model(config)
    inputs = {
        "pitch": 0.01,
        "roll_rate": 2e-5,
        "in_plane_2": 0.7,
        "out_of_plane_1": -0.3,
        "rate_bias": 0.1,
        "axial_stiffness": 6e4,
        "subsatellite_mass": 140.0,
        "tether_drag_coefficient": 2.4,
        "subsatellite_drag_coefficient": 2.1,
        "density_scale": 1.7,
    }
    inputs = {name: jax.numpy.asarray(value) for name, value in inputs.items()}
    new_model, new_state = apply_inputs(model, state, inputs)
    drag = new_model.forces[0]
    # Each draw lands in its own field, unchanged (exact), and nothing else moves.
    assert float(new_state.pitch) == 0.01 and float(new_state.roll_rate) == 2e-5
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
    assert failed["input_axial_stiffness"].min() > good["input_axial_stiffness"].median()


def test_chunk_size_does_not_change_results(reference, tmp_path):
    _, summary = reference
    other = run_montecarlo(_config(chunk_size=64), tmp_path, progress=False)
    _assert_same(other, summary)


@pytest.mark.slow
def test_vmap_width_changes_only_roundoff(reference, tmp_path):
    _, summary = reference
    # A vmap of 64 runs is another XLA program (another vectorisation) than one of 16:
    # the runs agree to round-off, amplified by the ~1000 steps, not bitwise.
    other = run_montecarlo(_config(batch_size=64, chunk_size=64), tmp_path, progress=False)
    pd.testing.assert_frame_equal(
        other.drop(columns=["num_steps"]), summary.drop(columns=["num_steps"]), rtol=1e-9
    )
    assert (other["succeeded"] == summary["succeeded"]).all()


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
        pitch = series.loc[series["run"] == run, "pitch_rad"].to_numpy()
        trace = traces.loc[traces["run"] == run, "pitch_deg"].to_numpy()
        index = np.round(np.linspace(0, 20, 6)).astype(int)
        # Same saved values, converted to degrees in two places: round-off only.
        np.testing.assert_allclose(np.rad2deg(pitch[index]), trace, rtol=1e-12, atol=1e-15)
        good = bool(summary.loc[run, "succeeded"])
        if good:
            np.testing.assert_allclose(
                np.max(np.abs(np.rad2deg(pitch))), summary.loc[run, "peak_pitch_deg"], rtol=1e-12
            )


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


def test_command_line_resumes_and_writes_report(reference, tmp_path):
    out, summary = reference
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    config_path = tmp_path / "study.toml"
    config_path.write_text(TOML)
    # The TOML file describes the reference study exactly, so every chunk is on disk
    # and the command only reads, summarises and plots.
    status = main([str(config_path), "--out", str(copy), "--no-progress", "--no-cache"])
    assert status == 0
    for name in ("statistics.json", "percentiles.csv", "exceedance.csv", "fan_chart.png"):
        assert (copy / name).stat().st_size > 0, name
    _assert_same(pd.read_parquet(copy / "summary.parquet"), summary)
    bad = tmp_path / "bad.toml"
    bad.write_text(TOML.replace("std = 0.02", "std = -0.02"))
    assert main([str(bad), "--out", str(tmp_path / "bad"), "--no-progress", "--no-cache"]) == 2


def test_write_report_statistics_json(reference):
    out, _ = reference
    statistics = write_report(_config(), out)
    assert statistics["outcomes"]["runs"] == 64
    assert sum(statistics["outcomes"]["results"].values()) == 64
    assert jax.config.jax_enable_x64  # the study ran in float64
