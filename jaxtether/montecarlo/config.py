"""The description of a Monte Carlo study: from Python or from a TOML file.

A study names its mission (the nominal system, orbit, law, forces, initial state and
simulation options; docs/missions.md) and adds what the job needs: the uncertain inputs
and how to run them. A TOML config (read with `tomllib`) has a top-level
`mission = "PATH"` (relative to the config file, or the name of a shipped case), a
`[study]` table, one `[uncertain.NAME]` table per uncertain input and an optional
`[statistics]` table; `docs/montecarlo.md` gives the format and
`experiments/montecarlo_fig2a.toml` an example.
"""

import dataclasses
import hashlib
import json
import math
import pathlib
import tomllib
from collections.abc import Mapping

from ..io.mission import (
    Mission,
    MissionError,
    dumps_mission,
    resolve_mission,
    with_num_modes,
    with_overrides,
)
from ..solvers import solver_named
from .distributions import AbstractDistribution, from_config
from .sampling import check_uncertainties


def check_success(success: Mapping) -> None:
    """Check `[statistics.success]`: tables `upper` and `lower` of summary column ->
    finite bound. Raises `ValueError` naming the entry."""
    from .statistics import SUMMARY_COLUMNS  # pandas, only when a study is checked

    known = (*SUMMARY_COLUMNS, "max_abs_angle_deg", "max_strain", "lowest_subsatellite_altitude_m")
    extra = set(success) - {"upper", "lower"}
    if extra:
        raise ValueError(
            f"statistics.success.{sorted(extra)[0]}: unknown; give tables "
            "[statistics.success.upper] and [statistics.success.lower] of summary column = bound."
        )
    for side, bounds in success.items():
        if not isinstance(bounds, Mapping):
            raise ValueError(
                f"statistics.success.{side} = {bounds!r}; give a table of summary column = bound."
            )
        for column, bound in bounds.items():
            if column not in known:
                raise ValueError(
                    f"statistics.success.{side}.{column}: not a summary column; use one of "
                    f"{', '.join(known)}."
                )
            if (
                isinstance(bound, bool)
                or not isinstance(bound, (int, float))
                or not math.isfinite(bound)
            ):
                raise ValueError(
                    f"statistics.success.{side}.{column} = {bound!r}; give a finite number."
                )


# Exceedance thresholds used when the config gives none, one list per summary column.
DEFAULT_THRESHOLDS = {
    "peak_pitch_deg": [20.0, 25.0, 30.0],
    "peak_B1_m": [50.0, 100.0, 150.0],
}

MAX_SUMMARY_POINTS = 200_001
"""Most points per run for the summaries (`summary_points`): a batch holds them all, at
about `batch_size` x points x (state size + 5) floats."""

DEFAULT_TRACE_POINTS = 121
"""Trace points per run when the config gives none (fewer if the mission saves fewer)."""

# Keys of the earlier config format, with the key that replaces each: an old config
# fails with a message that names the new key.
_MOVED_TOP_LEVEL = (
    'name the mission at the top of the config: mission = "fig2a" (a shipped case) or '
    'mission = "PATH" (a mission file, relative to the config file)'
)
_MOVED_STUDY_KEYS = {
    "case": _MOVED_TOP_LEVEL,
    "orbits": "set simulation.orbits (or simulation.duration_s) in the mission file",
    "rtol": "set simulation.rtol in the mission file",
    "atol": "set simulation.atol in the mission file",
    "max_steps": "set simulation.max_steps in the mission file",
    "drag": "give the mission file an [atmosphere] section with a model other than 'none'",
}


@dataclasses.dataclass(frozen=True)
class MonteCarloConfig:
    """A study: which mission, which inputs are uncertain, how many runs, how to batch.

    **Fields:**

    - `mission`: the nominal mission, a `jaxtether.io.Mission` or a reference to one (a
      mission file's path, relative to the working directory, or a shipped case name
      such as `"fig2a"`; see `jaxtether.io.resolve_mission`). Its system, orbit, law,
      forces (drag), initial state and `[simulation]` options (duration, `num_saves`,
      `equations`, `rtol`, `atol`, `max_steps`) are those that the uncertain inputs
      perturb.
    - `num_modes`: $N$ if given, replacing the mission's `system.num_modes` (initial
      amplitudes truncated or padded with zeros); `num_saves`: likewise for
      `simulation.num_saves` (the points of the stored series and traces).
    - `summary_subdivisions`: each interval between two saved points is cut into this
      many for the per-run summaries and physical flags, which are taken over the
      `(num_saves - 1) * summary_subdivisions + 1` points of that finer grid (the series
      keep every `summary_subdivisions`-th of them, the saved points themselves). The
      axial vibration's period is about $2\\pi\\sqrt{L m_b / EA}$ (11 s for the paper's
      1 km tether), far shorter than the spacing of a few hundred saves over an orbit:
      sampled that coarsely, the smallest tension and the slack probability come out
      too high (docs/montecarlo.md, "What the saved points miss"). Default 1 (the saved
      points only).
    - `num_runs`, `seed`: the study; `seed` fixes every draw (`sampling.py`).
    - `uncertainties`: mapping input name -> distribution (`sampling.known_parameters`).
    - `batch_size`: runs integrated together by one `jax.vmap` (the compiled shape, and
      the unit of memory: about `batch_size` x `summary_points` x (state size + 5)
      floats). It fixes the floating-point round-off of every run (XLA vectorises a
      batch of 16 differently from one of 64), so it is part of the study's identity.
    - `chunk_size`: runs per stored chunk (progress, resume and Dask-task unit), a
      multiple of `batch_size`; results are bitwise the same for any chunk size.
    - `trace_points`: points of the pitch/$B_1$ traces kept for every run (fan chart;
      default 121, or `num_saves` if fewer);
      `series_runs`: the first `series_runs` runs also keep their full saved series.
    - `solver`: one of `jaxtether.solvers.SOLVERS` (`"dopri8"`, `"rk4"`, `"tsit5"`,
      `"dopri5"`) in place of the mission's `simulation.solver`; `None` (the default)
      keeps the mission's.
    - `thresholds`: summary column -> exceedance thresholds for the statistics.
    - `success`: optional bounds that define a successful run, `{"upper": {column:
      bound}, "lower": {column: bound}}` over the summary columns (e.g. no tumble:
      `upper.max_abs_angle_deg = 90`; no slack: `lower.min_tension_N = 0`; the final
      length and speed); the report gives the fraction of runs that meet all of them,
      with a 95 % interval (`statistics.success_table`).
    """

    mission: Mission | str = "fig2a"
    num_modes: int | None = None
    num_runs: int = 100
    seed: int = 0
    uncertainties: Mapping[str, AbstractDistribution] = dataclasses.field(default_factory=dict)
    batch_size: int = 16
    chunk_size: int = 64
    num_saves: int | None = None
    trace_points: int | None = None
    series_runs: int = 0
    summary_subdivisions: int = 1
    solver: str | None = None
    thresholds: Mapping[str, list[float]] = dataclasses.field(
        default_factory=lambda: dict(DEFAULT_THRESHOLDS)
    )
    success: Mapping[str, Mapping[str, float]] = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        for name in ("num_modes", "num_saves", "trace_points"):
            value = getattr(self, name)
            if value is not None and (isinstance(value, bool) or not isinstance(value, int)):
                raise ValueError(f"{name} = {value!r}; give a whole number.")
        for name in (
            "num_runs",
            "seed",
            "batch_size",
            "chunk_size",
            "series_runs",
            "summary_subdivisions",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"{name} = {value!r}; give a whole number.")
        for name, least in (
            ("num_modes", 0),
            ("num_runs", 1),
            ("seed", 0),
            ("batch_size", 1),
            ("chunk_size", 1),
            ("num_saves", 2),
            ("summary_subdivisions", 1),
        ):
            value = getattr(self, name)
            if value is not None and value < least:
                raise ValueError(f"{name} = {value}; it must be >= {least}.")
        # The nominal mission, with the study's overrides: from here on a Mission.
        mission = self.mission
        if not isinstance(mission, Mission):
            mission = resolve_mission(mission)
        if self.num_modes is not None and self.num_modes != mission.system.num_modes:
            mission = with_num_modes(mission, self.num_modes)
        if self.num_saves is not None and self.num_saves != mission.simulation["num_saves"]:
            mission = with_overrides(mission, {"simulation.num_saves": self.num_saves})
        if self.solver is not None:
            solver_named(self.solver)  # a ValueError naming the known solvers
        if self.solver is not None and self.solver != mission.simulation["solver"]:
            mission = with_overrides(mission, {"simulation.solver": self.solver})
        object.__setattr__(self, "mission", mission)
        object.__setattr__(self, "num_modes", mission.system.num_modes)
        object.__setattr__(self, "num_saves", mission.simulation["num_saves"])
        object.__setattr__(self, "solver", mission.simulation["solver"])
        if self.trace_points is None:
            object.__setattr__(self, "trace_points", min(DEFAULT_TRACE_POINTS, self.num_saves))
        if self.chunk_size % self.batch_size:
            raise ValueError(
                f"chunk_size = {self.chunk_size} is not a multiple of batch_size = "
                f"{self.batch_size}; make each chunk a whole number of vmap batches."
            )
        if not 2 <= self.trace_points <= self.num_saves:
            raise ValueError(
                f"trace_points = {self.trace_points}; give 2 <= trace_points <= num_saves "
                f"= {self.num_saves}."
            )
        # Only a subdivided grid is capped: the saved points alone are the mission's own
        # `num_saves`, which the mission format bounds.
        if self.summary_subdivisions > 1 and self.summary_points > MAX_SUMMARY_POINTS:
            raise ValueError(
                f"summary_subdivisions = {self.summary_subdivisions}: the summaries would be "
                f"taken over {self.summary_points} points per run (num_saves = "
                f"{self.num_saves}), more than {MAX_SUMMARY_POINTS}, which a batch holds in "
                "memory at once; give fewer subdivisions or fewer saves."
            )
        if not 0 <= self.series_runs <= self.num_runs:
            raise ValueError(
                f"series_runs = {self.series_runs}; give 0 <= series_runs <= num_runs."
            )
        check_uncertainties(self.uncertainties, self.num_modes, self.has_drag)
        if "rate_bias" in self.uncertainties and not hasattr(self.nominal.law, "rate"):
            raise ValueError(
                f"uncertain parameter 'rate_bias': the mission's law "
                f"({type(self.nominal.law).__name__}) has no rate c to bias (a feedback "
                "law's reel follows the measured state); drop the input or give the "
                "mission a uniform, exponential or combination law."
            )
        check_success(self.success)
        for column, values in self.thresholds.items():
            if not isinstance(values, (list, tuple)) or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in values
            ):
                raise ValueError(
                    f"statistics.thresholds.{column} = {values!r}; give a list of numbers."
                )

    @property
    def nominal(self) -> Mission:
        """The nominal mission (with the study's `num_modes` and `num_saves`)."""
        assert isinstance(self.mission, Mission)  # resolved in __post_init__
        return self.mission

    @property
    def summary_points(self) -> int:
        """Points per run that the summaries are taken over (the saved points and
        `summary_subdivisions - 1` more in each interval between them)."""
        return (self.num_saves - 1) * self.summary_subdivisions + 1

    @property
    def has_drag(self) -> bool:
        """Whether the mission has aerodynamic drag (an `[atmosphere]` model)."""
        return self.nominal.drag is not None

    @property
    def num_chunks(self) -> int:
        return -(-self.num_runs // self.chunk_size)

    @property
    def duration_s(self) -> float:
        """The duration of every run (s): the mission's `orbits` or `duration_s`."""
        simulation = self.nominal.simulation
        if "orbits" in simulation:
            return float(simulation["orbits"]) * float(self.nominal.orbit.period)
        return float(simulation["duration_s"])

    @property
    def title(self) -> str:
        """A short name of the study for plots."""
        output = self.nominal.output
        name = output["title"] or output["name"]
        return f"{name}, N = {self.num_modes}, {self.num_runs} runs, seed {self.seed}"

    def fingerprint(self, include_chunking: bool = True) -> str:
        """SHA-256 of everything that fixes the results (chunking optional)."""
        data = self.to_dict()
        data.pop("thresholds")
        data.pop("success")
        if not include_chunking:
            data.pop("chunk_size")
        text = json.dumps(data, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()

    def to_dict(self) -> dict:
        """A JSON-able form: the mission as its normalised TOML text (defaults written
        out), distributions as their `repr`."""
        data = {
            field.name: getattr(self, field.name)
            for field in dataclasses.fields(self)
            if field.name not in ("uncertainties", "mission")
        }
        if self.summary_subdivisions == 1:
            # The key's default, which studies stored before the key existed ran with:
            # left out, so that their fingerprints, and so their resumes, still match.
            data.pop("summary_subdivisions")
        data["mission"] = dumps_mission(self.nominal)
        data["thresholds"] = {k: list(v) for k, v in self.thresholds.items()}
        data["success"] = {k: dict(v) for k, v in self.success.items()}
        data["uncertainties"] = {
            name: repr(self.uncertainties[name]) for name in sorted(self.uncertainties)
        }
        return data


_STUDY_KEYS = {
    field.name
    for field in dataclasses.fields(MonteCarloConfig)
    if field.name not in ("mission", "uncertainties", "thresholds", "success")
}


def config_from_dict(data: Mapping, relative_to=None) -> MonteCarloConfig:
    """Build a `MonteCarloConfig` from parsed TOML (top-level `mission`, tables `study`,
    `uncertain`, `statistics`); every error names the entry.

    `relative_to`: the config file's path, against whose directory a mission path is
    resolved (default: the working directory).
    """
    unknown_tables = set(data) - {"mission", "study", "uncertain", "statistics"}
    if unknown_tables:
        raise ValueError(
            f"unknown table(s) or key(s) {sorted(unknown_tables)}; a config has mission = "
            '"..." at the top, [study], [uncertain.NAME] and [statistics].'
        )
    study = dict(data.get("study", {}))
    for key, instead in _MOVED_STUDY_KEYS.items():
        if key in study:
            raise ValueError(f"study.{key} is no longer a study key: {instead}.")
    unknown = set(study) - _STUDY_KEYS
    if unknown:
        raise ValueError(
            f"unknown key(s) {sorted(unknown)} in [study]; known: {sorted(_STUDY_KEYS)}."
        )
    if "mission" not in data:
        raise ValueError(f"mission: missing; {_MOVED_TOP_LEVEL}.")
    mission = data["mission"]
    if not isinstance(mission, str):
        raise ValueError(f"mission = {mission!r}: give a string; {_MOVED_TOP_LEVEL}.")
    resolved = resolve_mission(mission, relative_to=relative_to)
    uncertainties = {
        name: from_config(name, table) for name, table in data.get("uncertain", {}).items()
    }
    statistics = dict(data.get("statistics", {}))
    thresholds = statistics.pop("thresholds", DEFAULT_THRESHOLDS)
    success = statistics.pop("success", {})
    if statistics:
        raise ValueError(
            f"unknown key(s) {sorted(statistics)} in [statistics]; known: thresholds, success."
        )
    return MonteCarloConfig(
        mission=resolved,
        uncertainties=uncertainties,
        thresholds=dict(thresholds),
        success={k: dict(v) if isinstance(v, Mapping) else v for k, v in success.items()},
        **study,
    )


def load_config(path: str | pathlib.Path) -> MonteCarloConfig:
    """Read a TOML config file (see `config_from_dict`); its `mission` path is relative
    to the config file. Errors in the mission file say so (`MissionError`)."""
    with open(path, "rb") as file:
        try:
            data = tomllib.load(file)
        except tomllib.TOMLDecodeError as error:
            raise ValueError(f"not valid TOML: {error}") from error
    try:
        return config_from_dict(data, relative_to=path)
    except MissionError as error:
        raise MissionError(f"mission {data.get('mission')!r}: {error}") from error
