"""The description of a Monte Carlo study: from Python or from a TOML file.

A TOML config (read with `tomllib`) has a `[study]` table, one `[uncertain.NAME]` table per
uncertain input and an optional `[statistics]` table; `docs/montecarlo.md` gives the
format and `experiments/montecarlo_fig2a.toml` an example.
"""

import dataclasses
import hashlib
import json
import math
import pathlib
import tomllib
from collections.abc import Mapping

import diffrax

from .. import cases
from .distributions import AbstractDistribution, from_config
from .sampling import check_uncertainties

SOLVERS = {"dopri8": diffrax.Dopri8, "tsit5": diffrax.Tsit5, "dopri5": diffrax.Dopri5}

# Exceedance thresholds used when the config gives none, one list per summary column.
DEFAULT_THRESHOLDS = {
    "peak_pitch_deg": [20.0, 25.0, 30.0],
    "peak_in_plane_1_m": [50.0, 100.0, 150.0],
}


def _case_names() -> list[str]:
    # jaxtether.cases lists shipped missions with names() (older versions: a CASES dict).
    if hasattr(cases, "names"):
        return cases.names()
    return sorted(cases.CASES)


@dataclasses.dataclass(frozen=True)
class MonteCarloConfig:
    """A study: which case, which inputs are uncertain, how many runs, how to batch.

    **Fields:**

    - `case`: name in `jaxtether.cases.CASES` (e.g. `"fig2a"`); `num_modes`: $N$.
    - `orbits`: duration in orbital periods (`None`: the case's own).
    - `num_runs`, `seed`: the study; `seed` fixes every draw (`sampling.py`).
    - `uncertainties`: mapping input name -> distribution (`sampling.known_parameters`).
    - `batch_size`: runs integrated together by one `jax.vmap` (the compiled shape, and
      the unit of memory: about `batch_size` x `num_saves` x state size floats). It
      fixes the floating-point round-off of every run (XLA vectorises a batch of 16
      differently from one of 64), so it is part of the study's identity.
    - `chunk_size`: runs per stored chunk (progress, resume and Dask-task unit), a
      multiple of `batch_size`; results are bitwise the same for any chunk size.
    - `num_saves`: saved points per run (summaries are taken over them);
      `trace_points`: points of the pitch/$B_1$ traces kept for every run (fan chart);
      `series_runs`: the first `series_runs` runs also keep their full saved series.
    - `rtol`, `atol`, `max_steps`: solver options (`jaxtether.simulate.solve`);
      `solver`: `"dopri8"` (the project's default), `"tsit5"` or `"dopri5"` (diffrax).
    - `drag`: add `AerodynamicDrag` over a `ScaledAtmosphere` of the standard
      piecewise-exponential atmosphere (`jaxtether.atmosphere`).
    - `thresholds`: summary column -> exceedance thresholds for the statistics.
    """

    case: str = "fig2a"
    num_modes: int = 2
    orbits: float | None = None
    num_runs: int = 100
    seed: int = 0
    uncertainties: Mapping[str, AbstractDistribution] = dataclasses.field(default_factory=dict)
    batch_size: int = 16
    chunk_size: int = 64
    num_saves: int = 241
    trace_points: int = 121
    series_runs: int = 0
    rtol: float = 1e-8
    atol: float = 1e-8
    max_steps: int = 400_000
    solver: str = "dopri8"
    drag: bool = False
    thresholds: Mapping[str, list[float]] = dataclasses.field(
        default_factory=lambda: dict(DEFAULT_THRESHOLDS)
    )

    def __post_init__(self):
        if self.case not in _case_names():
            raise ValueError(
                f"case = {self.case!r} is not a known case; use one of {_case_names()}."
            )
        for name in (
            "num_modes",
            "num_runs",
            "seed",
            "batch_size",
            "chunk_size",
            "num_saves",
            "max_steps",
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
            ("max_steps", 1),
        ):
            if getattr(self, name) < least:
                raise ValueError(f"{name} = {getattr(self, name)}; it must be >= {least}.")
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
        if not 0 <= self.series_runs <= self.num_runs:
            raise ValueError(
                f"series_runs = {self.series_runs}; give 0 <= series_runs <= num_runs."
            )
        if self.orbits is not None and not (math.isfinite(self.orbits) and self.orbits > 0):
            raise ValueError(f"orbits = {self.orbits}; give a positive number of orbits.")
        for name in ("rtol", "atol"):
            value = getattr(self, name)
            # The same range as jaxtether.simulate.TOLERANCE_RANGE (finite, 1e-14 .. 1e-2).
            if (
                isinstance(value, bool)
                or not isinstance(value, int | float)
                or not (math.isfinite(value) and 1e-14 <= value <= 1e-2)
            ):
                raise ValueError(
                    f"{name} = {value!r}; give a finite tolerance in 1e-14 .. 1e-2 (default 1e-08)."
                )
        if self.solver not in SOLVERS:
            raise ValueError(f"solver = {self.solver!r}; use one of {sorted(SOLVERS)}.")
        check_uncertainties(self.uncertainties, self.num_modes, self.drag)
        for column, values in self.thresholds.items():
            if not isinstance(values, (list, tuple)) or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in values
            ):
                raise ValueError(
                    f"statistics.thresholds.{column} = {values!r}; give a list of numbers."
                )

    @property
    def num_chunks(self) -> int:
        return -(-self.num_runs // self.chunk_size)

    def case_object(self) -> cases.Case:
        if hasattr(cases, "case"):
            return cases.case(self.case, self.num_modes)
        return cases.CASES[self.case](num_modes=self.num_modes)

    @property
    def duration_orbits(self) -> float:
        return float(self.case_object().orbits if self.orbits is None else self.orbits)

    def fingerprint(self, include_chunking: bool = True) -> str:
        """SHA-256 of everything that fixes the results (chunking optional)."""
        data = self.to_dict()
        data.pop("thresholds")
        if not include_chunking:
            data.pop("chunk_size")
        text = json.dumps(data, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()

    def to_dict(self) -> dict:
        """A JSON-able form (distributions written as their `describe()` and fields)."""
        data = {
            field.name: getattr(self, field.name)
            for field in dataclasses.fields(self)
            if field.name != "uncertainties"
        }
        data["thresholds"] = {k: list(v) for k, v in self.thresholds.items()}
        data["uncertainties"] = {
            name: repr(self.uncertainties[name]) for name in sorted(self.uncertainties)
        }
        return data


_STUDY_KEYS = {
    field.name
    for field in dataclasses.fields(MonteCarloConfig)
    if field.name not in ("uncertainties", "thresholds")
}


def config_from_dict(data: Mapping) -> MonteCarloConfig:
    """Build a `MonteCarloConfig` from parsed TOML (tables `study`, `uncertain`,
    `statistics`); every error names the entry."""
    unknown_tables = set(data) - {"study", "uncertain", "statistics"}
    if unknown_tables:
        raise ValueError(
            f"unknown table(s) {sorted(unknown_tables)}; a config has [study], "
            "[uncertain.NAME] and [statistics]."
        )
    study = dict(data.get("study", {}))
    unknown = set(study) - _STUDY_KEYS
    if unknown:
        raise ValueError(
            f"unknown key(s) {sorted(unknown)} in [study]; known: {sorted(_STUDY_KEYS)}."
        )
    uncertainties = {
        name: from_config(name, table) for name, table in data.get("uncertain", {}).items()
    }
    statistics = dict(data.get("statistics", {}))
    thresholds = statistics.pop("thresholds", DEFAULT_THRESHOLDS)
    if statistics:
        raise ValueError(f"unknown key(s) {sorted(statistics)} in [statistics]; known: thresholds.")
    return MonteCarloConfig(uncertainties=uncertainties, thresholds=dict(thresholds), **study)


def load_config(path: str | pathlib.Path) -> MonteCarloConfig:
    """Read a TOML config file (see `config_from_dict`)."""
    with open(path, "rb") as file:
        return config_from_dict(tomllib.load(file))
