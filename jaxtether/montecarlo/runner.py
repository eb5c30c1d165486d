"""Batched runs: `jax.vmap` of the jitted simulation over chunks of runs.

A chunk of `chunk_size` runs is integrated in batches of `batch_size` runs, each batch
by one `jax.vmap` of `jaxtether.simulate.solve` (compiled once per study: a short last
batch is padded to the same size with copies of its last run, whose results are
dropped). The compiled shape is therefore the same for every chunk size, and so are the
bits of every run. Under `vmap` the
adaptive solver's loop runs until the chunk's slowest run finishes; the others are
masked, so each run keeps its own steps and its own result. The per-run summaries are
reduced inside the compiled function, so only a few numbers per run leave it.
"""

import dataclasses
import math
import time
from collections.abc import Callable, Iterable

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
from jaxtyping import Array

from .. import physical
from ..control import AbstractFeedbackLaw, ClosedLoopModel
from ..io.columns import column_names, columns, in_plane_column
from ..models.modal import LinearisedModel, ModalModel
from ..result import SimulationResult
from ..simulate import solve
from ..solvers import solver_named
from ..state import TetherState
from .config import MonteCarloConfig
from .sampling import apply_inputs, sample
from .statistics import SUMMARY_COLUMNS

# The names of diffrax's RESULTS items (those of diffrax, optimistix and lineax, which
# diffrax's RESULTS extends), looked up by the public attribute access; an item's integer
# code is its one pytree leaf (an equinox Enumeration item is a Module). -1 marks a run
# whose compiled call raised (an equinox runtime check), recorded rather than dropped.
_RESULT_CANDIDATES = (
    "successful",
    "max_steps_reached",
    "dt_min_reached",
    "event_occurred",
    "max_steps_rejected",
    "internal_error",
    "nonlinear_max_steps_reached",
    "nonlinear_divergence",
    "nonfinite",
    "singular",
    "breakdown",
    "stagnation",
    "conlim",
    "nonfinite_input",
)
EXCEPTION_CODE = -1


def result_code(result: diffrax.RESULTS) -> Array:
    """The integer code of a diffrax `RESULTS` item (works on traced items too)."""
    (code,) = jax.tree_util.tree_leaves(result)
    return code


_RESULT_NAMES = {}
for _name in _RESULT_CANDIDATES:
    _item = getattr(diffrax.RESULTS, _name, None)
    if _item is not None:
        _RESULT_NAMES.setdefault(int(result_code(_item)), _name)


def result_name(code: int) -> str:
    """The diffrax `RESULTS` name of an integer code (`"exception"` for -1)."""
    if code == EXCEPTION_CODE:
        return "exception"
    return _RESULT_NAMES.get(int(code), f"unknown({code})")


def nominal_model(
    config: MonteCarloConfig,
) -> tuple[ModalModel | LinearisedModel | ClosedLoopModel, TetherState, float]:
    """The study's nominal model, initial state and duration (s), from its mission.

    The mission's system, orbit, law and forces make a `ModalModel` (a `LinearisedModel`
    about zero pitch for `equations = "linearised"`, as `jaxtether run` does); a feedback
    law (`jaxtether.control`) makes a `ClosedLoopModel` with the mission's reel and
    limits, as in `jaxtether run` (the length is then a state of every run). When the
    density scale is uncertain, the drag's atmosphere goes under a `ScaledAtmosphere`
    (nominal factor: the mission's `density_scale`, 1 by default), so that the factor is
    an array field that `apply_inputs` can replace per run.
    """
    mission = config.nominal
    forces = tuple(mission.forces)
    if "density_scale" in config.uncertainties:
        from ..atmosphere import ScaledAtmosphere

        drag = forces[0]
        if not isinstance(drag.atmosphere, ScaledAtmosphere):
            drag = eqx.tree_at(lambda d: d.atmosphere, drag, ScaledAtmosphere(drag.atmosphere, 1.0))
        forces = (drag, *forces[1:])
    if isinstance(mission.law, AbstractFeedbackLaw):
        model = ClosedLoopModel(
            mission.system, mission.orbit, mission.law, forces, mission.reel, mission.limits
        )
        return model, mission.initial_state, config.duration_s
    model = ModalModel(mission.system, mission.orbit, mission.law, forces)
    if mission.simulation["equations"] == "linearised":
        model = LinearisedModel(model, 0.0)
    return model, mission.initial_state, config.duration_s


def pitch_offset(config: MonteCarloConfig) -> float:
    """The pitch (rad) that the mission adds to its `pitch_deg`: the drag equilibrium
    of `initial_state.start_at_reference` or the static equilibrium of
    `start_at_equilibrium` (of the nominal mission), else 0."""
    mission = config.nominal
    table = mission.table["initial_state"]
    if not (table["start_at_reference"] or table["start_at_equilibrium"]):
        return 0.0
    given = np.deg2rad(table["pitch_deg"])
    return float(mission.initial_state.pitch) - float(given)


def equilibrium_offsets(config: MonteCarloConfig) -> tuple:
    """`(roll, out_of_plane, in_plane)` that the mission adds to its `roll_deg` (rad),
    `out_of_plane_m` and `in_plane_m` (m, one per mode): the static equilibrium of
    `initial_state.start_at_equilibrium` (nominal mission), else zeros."""
    mission = config.nominal
    table = mission.table["initial_state"]
    modes = mission.system.num_modes
    if not table["start_at_equilibrium"]:
        return 0.0, (0.0,) * modes, (0.0,) * modes
    state = mission.initial_state

    def given(key):
        return np.asarray(table[key] or np.zeros(modes), dtype=float)

    roll = float(state.roll) - float(np.deg2rad(table["roll_deg"]))
    out_of_plane = np.asarray(state.out_of_plane) - given("out_of_plane_m")
    in_plane = np.asarray(state.in_plane) - given("in_plane_m")
    return roll, tuple(float(a) for a in out_of_plane), tuple(float(b) for b in in_plane)


def trace_indices(config: MonteCarloConfig) -> tuple[int, ...]:
    """Indices of the saved points kept as traces, evenly spread, ends included."""
    return tuple(
        int(i) for i in np.round(np.linspace(0, config.num_saves - 1, config.trace_points))
    )


def _final_rate(result: SimulationResult, model) -> Array:
    """$\\dot L$ (m/s) at the last saved time."""
    if result.length_rate is not None:
        return result.length_rate[-1]
    law = model.nonlinear.law if isinstance(model, LinearisedModel) else model.law
    return law(result.time[-1]).rate


def _summarise(result: SimulationResult, traces: tuple[int, ...], model, subdivisions: int = 1):
    """Per-run reductions of the run of `model` (inside the compiled batch), with the
    physical flags, over every point of `result`; the traces at the indices `traces` and
    the series at every `subdivisions`-th point (the study's saved points)."""
    q = result.coordinates
    finite = jnp.all(jnp.isfinite(q), axis=-1) & jnp.all(jnp.isfinite(result.velocities), axis=-1)

    # Peaks over the points saved before any failure: a failed run keeps what it reached.
    def peak(values):
        return jnp.max(jnp.where(finite, jnp.abs(values), -jnp.inf))

    num_modes = result.num_modes
    zeros = jnp.zeros_like(result.pitch)
    in_plane_1 = result.in_plane[:, 0] if num_modes > 0 else zeros
    out_of_plane_1 = result.out_of_plane[:, 0] if num_modes > 0 else zeros
    tension = jnp.minimum(result.tension_shuttle, result.tension_subsatellite)
    min_tension = jnp.min(jnp.where(finite, tension, jnp.inf))
    ok = result.succeeded & jnp.all(finite)
    last_orbit = result.orbits >= result.orbits[-1] - 1.0
    nan = jnp.asarray(jnp.nan)
    summary = {
        "result_code": result_code(result.result),
        "num_steps": result.num_steps,
        "peak_pitch_deg": peak(result.pitch_deg),
        "peak_roll_deg": peak(result.roll_deg),
        "peak_B1_m": peak(in_plane_1),
        "peak_A1_m": peak(out_of_plane_1),
        "min_tension_N": min_tension,
        "final_pitch_deg": jnp.where(ok, result.pitch_deg[-1], nan),
        "final_roll_deg": jnp.where(ok, result.roll_deg[-1], nan),
        "final_B1_m": jnp.where(ok, in_plane_1[-1], nan),
        # The libration left at the end: the largest |pitch| over the last orbit.
        "last_orbit_peak_pitch_deg": jnp.where(
            ok, jnp.max(jnp.where(last_orbit, jnp.abs(result.pitch_deg), 0.0)), nan
        ),
        # Where the reel left the tether: the final length (m) and the final speed (m/s,
        # the state's rate under a feedback law, else the prescribed law's).
        "final_length_m": jnp.where(ok, result.length[-1], nan),
        "final_speed_m_per_s": jnp.where(ok, jnp.abs(_final_rate(result, model)), nan),
        "all_finite": jnp.all(finite),
    }
    # The same extremes and flags as `jaxtether run` (jaxtether/physical.py).
    quantities = physical.physical_quantities(result, model.system, model.orbit)
    flags = physical.flags_from_quantities(quantities, model.system.tension_only)
    summary["lowest_subsatellite_altitude_m"] = quantities["lowest_subsatellite_altitude_m"]
    summary["max_strain"] = quantities["max_strain"]
    summary["max_abs_angle_deg"] = quantities["max_abs_angle_deg"]
    summary.update(flags)
    index = jnp.asarray(traces)
    trace = {
        "orbits": result.orbits[index],
        "pitch_deg": result.pitch_deg[index],
        in_plane_column(1): in_plane_1[index],
    }
    # The full series under the names of every other table (jaxtether.io.columns).
    series = {name: values[::subdivisions] for name, values in columns(result).items()}
    return summary, trace, series


@eqx.filter_jit
def _run_batch(
    model,
    state,
    inputs,
    duration,
    rtol,
    atol,
    *,
    summary_points,
    max_steps,
    solver,
    traces,
    offsets,
    subdivisions,
):
    # The solve saves the summaries' finer grid (`MonteCarloConfig.summary_points`); the
    # saved points are every `subdivisions`-th of its points (`jnp.linspace` puts them at
    # the same times, to round-off).
    def one(run_inputs):
        roll, out_of_plane, in_plane = offsets[1]
        run_model, run_state = apply_inputs(
            model,
            state,
            run_inputs,
            pitch_offset=offsets[0],
            roll_offset=roll,
            out_of_plane_offset=out_of_plane,
            in_plane_offset=in_plane,
        )
        result = solve(
            run_model,
            run_state,
            duration,
            num_saves=summary_points,
            rtol=rtol,
            atol=atol,
            max_steps=max_steps,
            solver=solver,
            # The series keep every `subdivisions`-th point: the Jacobi integral is not
            # needed between them, and it is the costliest of the outputs.
            jacobi_every=subdivisions,
        )
        return _summarise(result, traces, run_model, subdivisions)

    return jax.vmap(one)(inputs)


def _sharded_run_batch(mesh, model, state, inputs, duration, rtol, atol, **static):
    """`_run_batch` with the batch split over the devices of `mesh` (axis `"runs"`).

    Each device integrates its slice of the chunk on its own (no communication), so a
    run's result does not depend on the number of devices beyond the round-off of a
    narrower `vmap` (each device vectorises `batch_size / K` runs).
    """
    from jax.sharding import NamedSharding, PartitionSpec

    inputs = jax.device_put(inputs, NamedSharding(mesh, PartitionSpec("runs")))
    return _sharded_program(mesh, model, state, inputs, duration, rtol, atol, **static)


@eqx.filter_jit
def _sharded_program(mesh, model, state, inputs, duration, rtol, atol, **static):
    # Jitted at module level (the mesh is a static, hashable argument), so every chunk
    # of a study reuses one compilation, as `_run_batch` does.
    from jax.sharding import PartitionSpec

    def local(local_inputs):
        return _run_batch(model, state, local_inputs, duration, rtol, atol, **static)

    # No value is shared between the devices, so the varying-axes check has nothing to
    # guard; with it on, shard_map rejects diffrax's loops, whose carries start from
    # constants (the same on every device) and become per-device values.
    return jax.shard_map(
        local,
        mesh=mesh,
        in_specs=PartitionSpec("runs"),
        out_specs=PartitionSpec("runs"),
        check_vma=False,
    )(inputs)


def chunk_runs(config: MonteCarloConfig, chunk: int) -> np.ndarray:
    """Run indices of chunk `chunk` (the last chunk may be short)."""
    start = chunk * config.chunk_size
    return np.arange(start, min(start + config.chunk_size, config.num_runs))


def _frames(config, runs, inputs, summary, trace, series):
    count = len(runs)
    columns = {"run": runs.astype(np.int64)}
    codes = np.asarray(summary["result_code"])[:count].astype(np.int64)
    columns["result"] = [result_name(code) for code in codes]
    columns["result_code"] = codes
    columns["succeeded"] = (codes == 0) & np.asarray(summary["all_finite"])[:count]
    for name, values in summary.items():
        if name in ("result_code", "all_finite"):
            continue
        columns[name] = np.asarray(values)[:count]
    columns["num_steps"] = columns["num_steps"].astype(np.int64)
    columns["slack"] = columns["min_tension_N"] <= 0.0
    flags = [name for name in physical.FLAG_NAMES if name in columns]
    if flags:
        # A run is physical when it raised no flag; a failed run is judged on what it
        # reached, and counts as neither success nor result in the statistics.
        columns["physical"] = ~np.any([np.asarray(columns[name]) for name in flags], axis=0)
    for name in sorted(inputs):
        columns[f"input_{name}"] = np.asarray(inputs[name])[:count]
    summary_frame = pd.DataFrame(columns)

    points = len(np.asarray(trace["orbits"])[0])
    trace_frame = pd.DataFrame(
        {
            "run": np.repeat(runs, points).astype(np.int64),
            "point": np.tile(np.arange(points), count).astype(np.int64),
            **{name: np.asarray(values)[:count].reshape(-1) for name, values in trace.items()},
        }
    )

    keep = runs < config.series_runs
    series_frame = None
    if keep.any():
        kept = np.flatnonzero(keep)
        saves = config.num_saves
        data = {
            "run": np.repeat(runs[kept], saves).astype(np.int64),
            "point": np.tile(np.arange(saves), len(kept)).astype(np.int64),
        }
        # In the order of every other table (a pytree of dicts comes back key-sorted).
        for name in column_names(config.num_modes):
            data[name] = np.asarray(series[name])[kept].reshape(-1)
        series_frame = pd.DataFrame(data)
    return summary_frame, trace_frame, series_frame


def _exception_frames(config, runs, inputs, error):
    """Frames for runs whose compiled call raised: recorded with code -1, values NaN."""
    count = len(runs)
    nan = np.full(count, np.nan)
    summary = {
        "result_code": np.full(count, EXCEPTION_CODE),
        "num_steps": np.zeros(count, dtype=np.int64),
        "all_finite": np.zeros(count, dtype=bool),
        **{name: nan for name in SUMMARY_COLUMNS if name != "num_steps"},
        "lowest_subsatellite_altitude_m": nan,
        "max_strain": nan,
        "max_abs_angle_deg": nan,
        **{name: np.zeros(count, dtype=bool) for name in physical.FLAG_NAMES},
    }
    points = config.trace_points
    trace = {
        name: np.full((count, points), np.nan)
        for name in ("orbits", "pitch_deg", in_plane_column(1))
    }
    frames = _frames(config, runs, inputs, summary, trace, {})
    frames[0]["error"] = str(error).splitlines()[0][:500] if str(error) else type(error).__name__
    return frames[0], frames[1], None


def _concatenate(parts):
    series = [part[2] for part in parts if part[2] is not None]
    return (
        pd.concat([part[0] for part in parts], ignore_index=True),
        pd.concat([part[1] for part in parts], ignore_index=True),
        pd.concat(series, ignore_index=True) if series else None,
    )


def simulate_runs(
    config: MonteCarloConfig, runs: np.ndarray, *, batch_size: int | None = None, mesh=None
):
    """Simulate the runs `runs` in padded batches of `batch_size` (default: the config's).

    **Returns:** `(summary, traces, series)` DataFrames (series `None` if no run of the
    batch is below `series_runs`). A failing solve is recorded by its diffrax result
    code; a batch whose compiled call raises is retried run by run, so that one bad run
    is recorded with code -1 (`"exception"`) and does not take the others with it.
    """
    batch_size = config.batch_size if batch_size is None else batch_size
    runs = np.asarray(runs)
    if len(runs) > batch_size:
        return _concatenate(
            [
                simulate_runs(config, runs[i : i + batch_size], batch_size=batch_size, mesh=mesh)
                for i in range(0, len(runs), batch_size)
            ]
        )
    padded = np.concatenate([runs, np.full(batch_size - len(runs), runs[-1])])
    inputs = sample(config.uncertainties, config.seed, padded)
    model, state, duration = nominal_model(config)
    simulation = config.nominal.simulation
    static = dict(
        summary_points=config.summary_points,
        max_steps=simulation["max_steps"],
        solver=solver_named(config.solver),
        traces=tuple(index * config.summary_subdivisions for index in trace_indices(config)),
        offsets=(pitch_offset(config), equilibrium_offsets(config)),
        subdivisions=config.summary_subdivisions,
    )
    arguments = (
        model,
        state,
        inputs,
        jnp.asarray(duration),
        jnp.asarray(simulation["rtol"]),
        jnp.asarray(simulation["atol"]),
    )
    try:
        if mesh is not None:  # `study_mesh` checked that the batch splits evenly
            outputs = _sharded_run_batch(mesh, *arguments, **static)
        else:
            outputs = _run_batch(*arguments, **static)
        summary, trace, series = jax.device_get(outputs)
    except (jax.errors.JaxRuntimeError, eqx.EquinoxRuntimeError) as error:
        # A runtime check failed in one run of the batch. Anything else (a tracing or
        # type error) is a fault of the program, not of a run, and is raised as it is.
        if len(runs) == 1:
            return _exception_frames(config, runs, inputs, error)
        return _concatenate(
            [simulate_runs(config, runs[i : i + 1], batch_size=1) for i in range(len(runs))]
        )
    return _frames(config, runs, inputs, summary, trace, series)


def simulate_chunk(config: MonteCarloConfig, chunk: int, mesh=None):
    """Simulate chunk `chunk` of the study (see `simulate_runs`)."""
    return simulate_runs(config, chunk_runs(config, chunk), mesh=mesh)


def local_mesh(devices: int | None):
    """A 1-D mesh (axis `"runs"`) over `devices` local JAX devices, or `None` for one.

    On CPU, several host devices exist only if JAX was asked for them before it started:
    `jaxtether montecarlo --devices K` does so (`jaxtether.runtime.request_host_devices`);
    in Python, `jax.config.update("jax_num_cpu_devices", K)` before the first JAX array is
    made, or `XLA_FLAGS=--xla_force_host_platform_device_count=K` in the environment.
    """
    available = jax.local_devices()
    count = len(available) if devices is None else devices
    if count > len(available):
        raise ValueError(
            f"devices = {count} but JAX sees {len(available)} local device(s); on CPU ask "
            f"for them before JAX starts: jax.config.update('jax_num_cpu_devices', {count})"
            f" before any JAX array is made, or XLA_FLAGS=--xla_force_host_platform_device_count"
            f"={count} (the jaxtether montecarlo command does this for --devices itself)."
        )
    if count <= 1:
        return None
    return jax.sharding.Mesh(np.array(available[:count]), ("runs",))


@dataclasses.dataclass
class Progress:
    """Progress of a study: runs done out of the total, and the rate of this session."""

    total: int
    done: int
    start_done: int
    start_time: float

    @property
    def runs_per_second(self) -> float:
        elapsed = time.perf_counter() - self.start_time
        return (self.done - self.start_done) / elapsed if elapsed > 0 else math.nan

    @property
    def seconds_left(self) -> float:
        rate = self.runs_per_second
        return (self.total - self.done) / rate if rate > 0 else math.inf


def run_chunks(
    config: MonteCarloConfig,
    chunks: Iterable[int],
    on_chunk: Callable[[int, tuple], None],
    *,
    mesh=None,
) -> None:
    """Run `chunks` one after another in this process, calling `on_chunk(chunk, frames)`."""
    for chunk in chunks:
        on_chunk(chunk, simulate_chunk(config, chunk, mesh=mesh))
