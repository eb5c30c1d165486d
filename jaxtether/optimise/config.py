"""TOML configuration for `jaxtether optimise CONFIG --out DIR`, checked before anything compiles.

The config names a mission (the same file format as `jaxtether run`, docs/missions.md)
and adds only what the design needs: the law family, the objective, the constraints,
the fidelity of the design and of its verification, an optional Pareto front and an
optional robust batch. Units are in the key names, as in mission files (`_km`, `_deg`,
`_m`, `_s`, `_per_s`, `_N`); docs/optimisation.md lists every key with an example.

```toml
mission = "fig2a"           # a mission file, relative to this file, or a shipped case

[law]
family = "chebyshev_rate"   # or "combination" (free c, L1, L2), "fixed_end_combination",
                            # "tracking_gains" (the gains of a feedback mission)
num_coefficients = 6
end_order = 2               # the reel comes to rest smoothly at the deadline

[objective]                 # weights, deg-equivalents per unit (docs/optimisation.md)
peak_pitch = 1.0
peak_b1 = 0.05
last_orbit_pitch = 1.0

[constraints]
peak_b1_m = 60.0            # a hard bound on the true peak
max_reel_speed_m_per_s = 30.0

[optimiser]
iterations = 30
```
"""

import dataclasses
import math
import pathlib
import tomllib

import jax.numpy as jnp
import numpy as np

from ..control import AbstractFeedbackLaw, TrackingLaw
from ..deployment import CombinationLaw, ExponentialLaw, UniformLaw
from ..io import safety
from ..io.mission import Mission, MissionError, resolve_mission, validate, with_overrides
from ..solvers import solver_named
from . import objectives as terms
from .loop import MODES, DeploymentProblem
from .parametrisation import (
    TRACKING_GAINS,
    AbstractParametrisation,
    ChebyshevParametrisation,
    CombinationParametrisation,
    FixedEndCombination,
    TrackingGainsParametrisation,
    combination_time_to_fraction,
)

PAPER_LAW = dict(initial_length=1e3, rate=5e-4, first=10e3, second=90e3)
"""Fig. 2(a)'s combination law: $c$ = 5e-4 1/s, $L_i$ = 1 km, $L_1$ = 10 km, $L_2$ = 90 km."""

FAMILIES = ("chebyshev_rate", "combination", "fixed_end_combination", "tracking_gains")
PRESCRIBED_ONLY = ("final_length_km", "deadline_s", "fraction", "num_coefficients", "end_order")
SIGNALS = {"pitch": "deg", "roll": "deg", "b1": "m", "a1": "m"}

KNOWN = {
    "design": {"num_modes", "num_saves", "rtol", "atol", "max_steps", "solver", "mode"},
    "verify": {"num_modes", "num_saves", "rtol", "atol", "max_steps", "solver"},
    "law": {
        "family",
        "final_length_km",
        "deadline_s",
        "fraction",
        "num_coefficients",
        "end_order",
        "start",
        "start_parameters",
        "gains",
        "tune_reference",
    },
    "objective": {
        *(f"peak_{name}" for name in SIGNALS),
        *(f"last_orbit_{name}" for name in SIGNALS),
        "pitch_mean_square",
        "roll_mean_square",
        "terminal_libration",
        "final_speed",
        "sharpness",
    },
    "constraints": {
        *(f"peak_{name}_{unit}" for name, unit in SIGNALS.items()),
        "max_reel_speed_m_per_s",
        "max_reel_acceleration_m_per_s2",
        "min_tension_N",
        "final_speed_m_per_s",
        "final_length_tolerance",
        "penalty",
        "bound_penalty",
    },
    "front": {"peak_b1_m", "iterations"},
    "robust": {"num_samples", "seed", "statistic", "uncertain"},
    "optimiser": {"iterations", "history", "max_step"},
}

RENAMED = {
    # The keys of the format before every job took a mission file: where they went.
    "case": 'the top-level key mission = "PATH or case" and the [design] section',
    "case.altitude_m": "the mission's orbit.perigee_altitude_km",
    "case.orbits": "the mission's simulation.orbits",
    "case.num_modes": "design.num_modes",
    "case.num_saves": "design.num_saves",
    "case.rtol": "design.rtol",
    "case.mode": "design.mode",
    "case.max_steps": "design.max_steps",
    "law.kind": "law.family ('chebyshev_rate', 'combination', 'fixed_end_combination')",
    "law.initial_length_m": "the mission's law.initial_length_km",
    "law.final_length_m": "law.final_length_km",
    "objective.pitch_peak": "objective.peak_pitch",
    "objective.b1_peak": "objective.peak_b1",
    "objective.roll_peak": "objective.peak_roll",
    "objective.all_modes_peak": "objective.peak_b1 and objective.peak_a1",
    "constraints.max_reel_speed_m_s": "constraints.max_reel_speed_m_per_s",
    "constraints.max_reel_acceleration_m_s2": "constraints.max_reel_acceleration_m_per_s2",
    "constraints.min_tension_n": "constraints.min_tension_N",
    "constraints.weight": "constraints.penalty",
}

DESIGN_DEFAULTS = dict(num_modes=2, num_saves=600, rtol=1e-7, max_steps=50_000, mode="forward")
VERIFY_DEFAULTS = dict(num_modes=4, rtol=1e-10)


class ConfigError(ValueError):
    """An optimise config is malformed; the message names the key and the fix."""


@dataclasses.dataclass(frozen=True)
class DesignConfig:
    """A validated optimise config: the mission, the problem and the run options.

    **Fields:** `path` (the config file or None); `raw` (the parsed TOML); `mission` (the
    mission at design fidelity); `verify_mission` (the mission at verification
    fidelity, with the mission's own law); `problem` (a `DeploymentProblem`); `start`
    (initial parameters); `front_bounds` (peak-$B_1$ bounds of the front, m, loosest
    first); `front_iterations`; `robust` (None or a dict of `inputs`, `statistic`);
    `iterations`, `history` (a file name inside `--out`), `max_step`; `fingerprint`.
    """

    path: pathlib.Path | None
    raw: dict
    mission: Mission
    verify_mission: Mission
    problem: DeploymentProblem
    start: jnp.ndarray
    front_bounds: tuple[float, ...]
    front_iterations: int
    robust: dict | None
    iterations: int
    history: str
    max_step: float
    fingerprint: str


def paper_deadline(fraction: float = 0.99) -> float:
    """Time (s) for Fig. 2(a)'s law to reach `fraction` of $L_1 + L_2$ (about 25 210 s)."""
    return float(
        combination_time_to_fraction(
            PAPER_LAW["initial_length"],
            PAPER_LAW["rate"],
            PAPER_LAW["first"],
            PAPER_LAW["second"],
            fraction,
        )
    )


def load(path) -> dict:
    """The parsed TOML of a config file; `ConfigError` if it cannot be read."""
    path = pathlib.Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as error:
        raise ConfigError(f"{path}: cannot read the config ({error.strerror})") from error
    except UnicodeDecodeError as error:
        raise ConfigError(f"{path}: not UTF-8 text ({error.reason}); save it as UTF-8") from error
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{path}: not valid TOML: {error}") from error


def _number(path: str, value, *, low=None, high=None, integer=False, allowed="") -> float:
    kinds = (int,) if integer else (int, float)
    if isinstance(value, bool) or not isinstance(value, kinds):
        kind = "a whole number" if integer else "a number"
        raise ConfigError(
            f"{path} = {value!r}: expected {kind}" + (f" ({allowed})" if allowed else "")
        )
    if not math.isfinite(value):
        raise ConfigError(f"{path} = {value!r}: must be finite ({allowed or 'a number'})")
    if (low is not None and value < low) or (high is not None and value > high):
        raise ConfigError(f"{path} = {value!r}: out of range; allowed: {allowed}")
    return value


def _check_keys(config: dict) -> None:
    for section, keys in config.items():
        if section == "mission":
            continue
        if section in RENAMED and section not in KNOWN:
            raise ConfigError(f"[{section}]: this section is gone; use {RENAMED[section]}.")
        if section not in KNOWN:
            raise ConfigError(
                f"[{section}]: unknown section; known: mission, {', '.join(sorted(KNOWN))}."
            )
        if not isinstance(keys, dict):
            raise ConfigError(f"{section} = {keys!r}: expected a table [{section}].")
        for key in keys:
            if f"{section}.{key}" in RENAMED:
                raise ConfigError(f"{section}.{key}: renamed; use {RENAMED[f'{section}.{key}']}.")
            if key not in KNOWN[section]:
                raise ConfigError(
                    f"{section}.{key}: unknown key; known keys in [{section}]: "
                    f"{', '.join(sorted(KNOWN[section]))}."
                )


def _fidelity(mission: Mission, section: dict, defaults: dict, name: str) -> Mission:
    """The mission with the [design] or [verify] resolution and tolerances put in."""
    values = {**defaults, **section}
    overrides = {}
    if "num_modes" in values:
        modes = _number(
            f"{name}.num_modes",
            values["num_modes"],
            low=2,
            high=32,
            integer=True,
            allowed="2 .. 32: the design runs the flexible model",
        )
        overrides["system.num_modes"] = modes
        for key in ("in_plane_m", "out_of_plane_m"):
            amplitudes = list(mission.table["initial_state"].get(key, []))
            if amplitudes:
                overrides[f"initial_state.{key}"] = (amplitudes + [0.0] * modes)[:modes]
    if "num_saves" in values:
        overrides["simulation.num_saves"] = _number(
            f"{name}.num_saves",
            values["num_saves"],
            low=2,
            high=100_000,
            integer=True,
            allowed="2 .. 100000",
        )
    for key in ("rtol", "atol"):
        if key in values:
            overrides[f"simulation.{key}"] = float(
                _number(f"{name}.{key}", values[key], low=1e-14, high=1e-2, allowed="1e-14 .. 1e-2")
            )
    if "rtol" in values and "atol" not in values:
        overrides["simulation.atol"] = float(values["rtol"])
    if "max_steps" in values:
        overrides["simulation.max_steps"] = _number(
            f"{name}.max_steps",
            values["max_steps"],
            low=10,
            high=10**8,
            integer=True,
            allowed="10 .. 1e8",
        )
    if "solver" in values:
        try:
            solver_named(values["solver"])
        except ValueError as error:
            raise ConfigError(f"{name}.{error}") from error
        overrides["simulation.solver"] = values["solver"]
    try:
        return with_overrides(mission, overrides)
    except MissionError as error:
        raise ConfigError(f"[{name}]: {error}") from error


def _mission_final_and_deadline(mission: Mission, fraction: float):
    """The final length (m) of the mission's own law and its time to `fraction` of it (s).

    Known in closed form for the combination law (eq. 15); a uniform or exponential law
    gives its final length only; otherwise neither (the config must give them).
    """
    law = mission.law
    if isinstance(law, CombinationLaw):
        final = float(law.first_switch_length + law.second_switch_length)
        deadline = float(
            combination_time_to_fraction(
                law.initial_length,
                law.rate,
                law.first_switch_length,
                law.second_switch_length,
                fraction,
            )
        )
        return final, deadline
    if isinstance(law, UniformLaw | ExponentialLaw):
        return float(law.final_length), None
    return None, None


def _duration(mission: Mission) -> float:
    simulation = mission.simulation
    if "orbits" in simulation:
        return float(simulation["orbits"]) * float(mission.orbit.period)
    return float(simulation["duration_s"])


def _robust(section: dict, mission: Mission, num_modes: int):
    from ..montecarlo.distributions import from_config
    from ..montecarlo.sampling import check_uncertainties, sample

    count = _number(
        "robust.num_samples",
        section.get("num_samples", 16),
        low=1,
        high=4096,
        integer=True,
        allowed="1 .. 4096",
    )
    seed = _number("robust.seed", section.get("seed", 0), low=0, integer=True, allowed=">= 0")
    statistic = section.get("statistic", "mean")
    if statistic not in ("mean", "worst"):
        raise ConfigError(f"robust.statistic = {statistic!r}: use 'mean' or 'worst'.")
    table = section.get("uncertain", {})
    if not isinstance(table, dict) or not table:
        raise ConfigError(
            "robust.uncertain: give at least one uncertain input as a table, e.g. "
            '[robust.uncertain.subsatellite_mass_kg] distribution = "normal", mean = 150.0, '
            "std = 5.0 (names and units as in Monte Carlo configs, docs/montecarlo.md)."
        )
    try:
        uncertainties = {name: from_config(name, spec) for name, spec in table.items()}
        check_uncertainties(uncertainties, num_modes, drag=mission.drag is not None)
    except ValueError as error:
        raise ConfigError(f"robust.uncertain: {error}") from error
    if "rate_bias" in uncertainties:
        raise ConfigError(
            "robust.uncertain.rate_bias: the designed law is the thing being chosen; "
            "a rate error applies to the combination law of a Monte Carlo study only."
        )
    inputs = sample(uncertainties, int(seed), np.arange(int(count)))
    return dict(inputs=inputs, statistic=statistic, num_samples=int(count), seed=int(seed))


def _with_scaled_atmosphere(forces: tuple) -> tuple:
    """Drag over a `ScaledAtmosphere` (factor 1), so that a density scale can be drawn."""
    import equinox as eqx

    from ..atmosphere import ScaledAtmosphere
    from ..models.modal import AerodynamicDrag

    if not forces or not isinstance(forces[0], AerodynamicDrag):
        return forces

    drag = forces[0]
    if not isinstance(drag.atmosphere, ScaledAtmosphere):
        drag = eqx.tree_at(lambda d: d.atmosphere, drag, ScaledAtmosphere(drag.atmosphere, 1.0))
    return (drag, *forces[1:])


def _family(law: dict, mission: Mission) -> str:
    """The law family of the design, checked against the mission's law."""
    feedback = isinstance(mission.law, TrackingLaw)
    family = law.get("family", "tracking_gains" if feedback else "chebyshev_rate")
    if family not in FAMILIES:
        raise ConfigError(f"law.family = {family!r}: use one of {', '.join(FAMILIES)}.")
    if isinstance(mission.law, AbstractFeedbackLaw) and not feedback:
        raise ConfigError(
            f"mission law.type: the mission's {type(mission.law).__name__} has no design "
            "family; design tunes the gains of law.type = 'tracking' (family "
            "'tracking_gains') or a prescribed law."
        )
    if family == "tracking_gains" and not feedback:
        raise ConfigError(
            "law.family = 'tracking_gains': tuning gains needs a mission with a feedback "
            "law (law.type = 'tracking', docs/missions.md); this mission's law is "
            "prescribed."
        )
    if feedback and family != "tracking_gains":
        raise ConfigError(
            f"law.family = {family!r}: the mission's law is a feedback law (law.type = "
            "'tracking'); use family = 'tracking_gains' to tune its gains."
        )
    if family != "chebyshev_rate":
        for key in ("num_coefficients", "end_order"):
            if key in law:
                raise ConfigError(f"law.{key}: only for family = 'chebyshev_rate'.")
    if family == "tracking_gains":
        for key in (*PRESCRIBED_ONLY, "start"):
            if key in law:
                raise ConfigError(
                    f"law.{key}: not for family = 'tracking_gains'; the reference law, its "
                    "final length and deadline are the mission's (its [law] section), "
                    "and the gains start from the mission's."
                )
    else:
        for key in ("gains", "tune_reference"):
            if key in law:
                raise ConfigError(f"law.{key}: only for family = 'tracking_gains'.")
    return family


def _tracking_gains(law: dict, mission: Mission):
    """`TrackingGainsParametrisation` of [law] `gains` and `tune_reference`, and its start."""
    template = mission.law
    assert isinstance(template, TrackingLaw)  # checked by _family
    default = [name for name in TRACKING_GAINS if float(getattr(template, name)) > 0]
    names = law.get("gains", default)
    if (
        not isinstance(names, list)
        or not names
        or not all(isinstance(n, str) and n in TRACKING_GAINS for n in names)
        or len(set(names)) != len(names)
    ):
        raise ConfigError(
            f"law.gains = {names!r}: give a list of distinct gain names from "
            f"{', '.join(TRACKING_GAINS)} (default: those that are positive in the mission)."
        )
    tune_reference = law.get("tune_reference", False)
    if not isinstance(tune_reference, bool):
        raise ConfigError(f"law.tune_reference = {tune_reference!r}: give true or false.")
    try:
        parametrisation = TrackingGainsParametrisation(template, names, tune_reference)
        start = parametrisation.parameters_of()
    except ValueError as error:
        message = str(error)
        if "tune_reference" not in message:
            message = f"law.gains: the mission's {message}"
        raise ConfigError(message) from error
    return parametrisation, start


def _prescribed(
    law: dict, family: str, mission: Mission, penalty: float
) -> tuple[AbstractParametrisation, jnp.ndarray, list[terms.AbstractTerm]]:
    """The parametrisation, start and constraint terms of a prescribed-law family."""
    fraction = _number(
        "law.fraction", law.get("fraction", 0.99), low=0.5, high=0.999999, allowed="0.5 .. 0.999999"
    )
    initial = float(mission.law.initial_length)
    own_final, own_deadline = _mission_final_and_deadline(mission, fraction)
    if "final_length_km" in law:
        final = 1e3 * _number(
            "law.final_length_km", law["final_length_km"], low=1e-3, allowed="> 0"
        )
    elif own_final is not None:
        final = own_final
    else:
        raise ConfigError(
            "law.final_length_km: missing; the mission's law has no final length to take it "
            "from, so give it here."
        )
    if not final > initial:
        raise ConfigError(
            f"law.final_length_km = {final / 1e3:g}: must exceed the mission's initial "
            f"length {initial / 1e3:g} km (the design deploys)."
        )
    if "deadline_s" in law:
        deadline = _number("law.deadline_s", law["deadline_s"], low=1.0, allowed="> 0 s")
    elif own_deadline is not None and "final_length_km" not in law:
        deadline = own_deadline
    else:
        raise ConfigError(
            "law.deadline_s: missing; give the time (s) by which the tether must reach "
            "law.fraction of the final length."
        )
    duration = _duration(mission)
    if deadline >= duration:
        raise ConfigError(
            f"law.deadline_s = {deadline:g} s is not before the end of the mission "
            f"({duration:g} s); lengthen the mission's simulation.orbits or bring the "
            "deadline forward."
        )

    start_key = law.get("start", "mission")
    if start_key not in ("mission", "zeros"):
        raise ConfigError(f"law.start = {start_key!r}: use 'mission' or 'zeros'.")
    constraint_terms: list[terms.AbstractTerm] = []
    if family == "fixed_end_combination":
        parametrisation = FixedEndCombination(initial, final, deadline, fraction)
        first = 0.25 * final
        if start_key == "mission" and isinstance(mission.law, CombinationLaw):
            first = float(mission.law.first_switch_length)
        start = parametrisation.parameters_of(first)
    elif family == "combination":
        reference_rate = PAPER_LAW["rate"]
        if isinstance(mission.law, CombinationLaw):
            reference_rate = float(mission.law.rate)
        parametrisation = CombinationParametrisation(initial, reference_rate)
        if start_key == "mission" and isinstance(mission.law, CombinationLaw):
            start = parametrisation.parameters_of(
                mission.law.rate, mission.law.first_switch_length, mission.law.second_switch_length
            )
        else:
            start = parametrisation.parameters_of(reference_rate, 0.1 * final, 0.9 * final)
        constraint_terms += [
            terms.FinalLength(final, weight=penalty, tolerance=1e-3),
            terms.Deadline(final, deadline, fraction, weight=penalty),
        ]
    else:
        count = _number(
            "law.num_coefficients",
            law.get("num_coefficients", 6),
            low=1,
            high=32,
            integer=True,
            allowed="1 .. 32",
        )
        end_order = law.get("end_order", 2)
        if end_order not in (0, 2, 3, 4) or isinstance(end_order, bool):
            raise ConfigError(f"law.end_order = {end_order!r}: use 0 (abrupt stop) or 2, 3, 4.")
        parametrisation = ChebyshevParametrisation(initial, final, deadline, int(count), end_order)
        start = jnp.zeros(int(count))
    return parametrisation, start, constraint_terms


def _start_parameters(law: dict, parametrisation, start):
    """[law] `start_parameters` if given (checked against the family's size), else `start`."""
    if "start_parameters" in law:
        given = law["start_parameters"]
        size = parametrisation.num_parameters
        if not (
            isinstance(given, list)
            and len(given) == size
            and all(
                isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
                for x in given
            )
        ):
            raise ConfigError(
                f"law.start_parameters = {given!r}: give a list of {size} finite numbers "
                "(e.g. the `parameters` of an earlier design's summary.json)."
            )
        start = jnp.asarray(given, dtype=float)
    return start


def build(config: dict, path=None) -> DesignConfig:
    """A `DesignConfig` from a parsed config; raises `ConfigError` naming the key."""
    if not isinstance(config, dict):
        raise ConfigError("config: the file must be a TOML table")
    _check_keys(config)
    if "mission" not in config:
        raise ConfigError(
            "mission: missing; name the mission to design for by a top-level "
            'mission = "PATH" (a mission file, relative to this config) or a shipped case '
            '(mission = "fig2a").'
        )
    try:
        base = resolve_mission(config["mission"], path)
    except MissionError as error:
        raise ConfigError(str(error)) from error
    design_section = config.get("design", {})
    mode = design_section.get("mode", "forward")
    if mode not in MODES:
        raise ConfigError(f"design.mode = {mode!r}: use 'forward' or 'reverse'.")
    mission = _fidelity(base, design_section, DESIGN_DEFAULTS, "design")
    verify_mission = _fidelity(base, config.get("verify", {}), VERIFY_DEFAULTS, "verify")
    if mission.simulation["equations"] != "nonlinear":
        raise ConfigError(
            "mission simulation.equations = 'linearised': design runs the nonlinear model; "
            "remove the key from the mission."
        )

    law = config.get("law", {})
    family = _family(law, mission)
    weights = config.get("objective", {})
    for name, value in weights.items():
        low = 2.0 if name == "sharpness" else 0.0
        _number(
            f"objective.{name}",
            value,
            low=low,
            allowed=">= 2" if name == "sharpness" else "a weight >= 0",
        )
    bounds = config.get("constraints", {})
    for name, value in bounds.items():
        low = (
            0.0
            if name in ("min_tension_N", "penalty", "bound_penalty", "final_length_tolerance")
            else 1e-12
        )
        _number(f"constraints.{name}", value, low=low, allowed=">= 0" if low == 0 else "> 0")
    penalty = float(bounds.get("penalty", 100.0))
    bound_penalty = float(bounds.get("bound_penalty", 1e4))
    sharpness = float(weights.get("sharpness", 16.0))

    if family == "tracking_gains":
        parametrisation, start = _tracking_gains(law, mission)
        # The feedback reaches the reference's final length only approximately (the
        # loop lags): a penalty keeps it there, to `final_length_tolerance` (relative).
        tolerance = float(bounds.get("final_length_tolerance", 0.01))
        final = float(parametrisation.template.reference(_duration(mission)).length)
        constraint_terms: list[terms.AbstractTerm] = [
            terms.FinalLength(final, weight=penalty, tolerance=tolerance)
        ]
    else:
        if "final_length_tolerance" in bounds:
            raise ConfigError(
                "constraints.final_length_tolerance: only for family = 'tracking_gains' "
                "(a prescribed law reaches its final length by construction or by "
                "FinalLength at 1e-3)."
            )
        parametrisation, start, constraint_terms = _prescribed(law, family, mission, penalty)
    start = _start_parameters(law, parametrisation, start)

    objective_terms = []
    for name in SIGNALS:
        weight = weights.get(f"peak_{name}", 1.0 if name == "pitch" else 0.0)
        if weight:
            objective_terms.append(_peak(name, weight, sharpness))
        weight = weights.get(f"last_orbit_{name}", 0.0)
        if weight:
            kind = "peak" if name in ("pitch", "roll") else "oscillation"
            objective_terms.append(terms.Residual(weight, _signal(name), kind, sharpness))
    if weights.get("pitch_mean_square", 0.0):
        objective_terms.append(terms.PitchMeanSquare(weights["pitch_mean_square"]))
    if weights.get("roll_mean_square", 0.0):
        objective_terms.append(terms.RollMeanSquare(weights["roll_mean_square"]))
    if weights.get("terminal_libration", 0.0):
        objective_terms.append(terms.TerminalLibration(weights["terminal_libration"]))
    if weights.get("final_speed", 0.0):
        objective_terms.append(terms.FinalSpeed(weights["final_speed"]))
    if not objective_terms:
        raise ConfigError("[objective]: every weight is zero; give at least one positive weight.")
    for name, unit in SIGNALS.items():
        if f"peak_{name}_{unit}" in bounds:
            constraint_terms.append(
                terms.PeakBound(_signal(name), bounds[f"peak_{name}_{unit}"], bound_penalty)
            )
    if "max_reel_speed_m_per_s" in bounds:
        constraint_terms.append(terms.ReelSpeedLimit(bounds["max_reel_speed_m_per_s"], penalty))
    if "max_reel_acceleration_m_per_s2" in bounds:
        constraint_terms.append(
            terms.ReelAccelerationLimit(bounds["max_reel_acceleration_m_per_s2"], penalty)
        )
    if "min_tension_N" in bounds:
        constraint_terms.append(terms.TensionFloor(bounds["min_tension_N"], penalty))
    if "final_speed_m_per_s" in bounds:
        constraint_terms.append(terms.FinalSpeedLimit(bounds["final_speed_m_per_s"], penalty))

    front = config.get("front", {})
    front_bounds = front.get("peak_b1_m", [])
    if not isinstance(front_bounds, list) or not all(
        isinstance(b, int | float) and not isinstance(b, bool) and math.isfinite(b) and b > 0
        for b in front_bounds
    ):
        raise ConfigError(
            f"front.peak_b1_m = {front_bounds!r}: give a list of positive bounds (m), "
            "e.g. [40.0, 50.0, 60.0]."
        )
    front_iterations = _number(
        "front.iterations",
        front.get("iterations", 10),
        low=0,
        high=10_000,
        integer=True,
        allowed="0 .. 10000",
    )

    optimiser = config.get("optimiser", {})
    iterations = _number(
        "optimiser.iterations",
        optimiser.get("iterations", 30),
        low=0,
        high=10_000,
        integer=True,
        allowed="0 .. 10000",
    )
    history = optimiser.get("history", "history.jsonl")
    if not isinstance(history, str) or not _is_plain_name(history):
        raise ConfigError(
            f"optimiser.history = {history!r}: give a plain file name (it is written inside "
            "--out; no directories, no '..', no absolute path)."
        )
    max_step = _number(
        "optimiser.max_step", optimiser.get("max_step", 1.0), low=1e-9, allowed="> 0"
    )

    design = mission.simulation
    forces = mission.forces
    robust = None
    if "robust" in config:
        forces = _with_scaled_atmosphere(forces)
        robust = _robust(config["robust"], mission, mission.system.num_modes)
    try:
        problem = DeploymentProblem(
            mission.system,
            mission.orbit,
            parametrisation,
            terms.Objective(tuple(objective_terms + constraint_terms)),
            _duration(mission),
            forces=forces,
            initial_state=mission.initial_state,
            rtol=design["rtol"],
            atol=design["atol"],
            num_saves=design["num_saves"],
            max_steps=design["max_steps"],
            solver=solver_named(design["solver"]),
            mode=mode,
            reel=mission.reel,
            limits=mission.limits,
        )
    except ValueError as error:
        raise ConfigError(f"config: {error}") from error
    return DesignConfig(
        path=None if path is None else pathlib.Path(path),
        raw=config,
        mission=mission,
        verify_mission=verify_mission,
        problem=problem,
        start=start,
        front_bounds=tuple(sorted((float(b) for b in front_bounds), reverse=True)),
        front_iterations=int(front_iterations),
        robust=robust,
        iterations=int(iterations),
        history=history,
        max_step=float(max_step),
        fingerprint=fingerprint(config, mission),
    )


def _signal(name: str) -> str:
    return {"pitch": "pitch", "roll": "roll", "b1": "B1", "a1": "A1"}[name]


def _peak(name: str, weight, sharpness):
    if name == "pitch":
        return terms.PitchPeak(weight, sharpness)
    if name == "roll":
        return terms.RollPeak(weight, sharpness)
    return terms.ModePeak(weight, sharpness, mode=1, plane="in" if name == "b1" else "out")


def _is_plain_name(name: str) -> bool:
    return bool(name) and pathlib.PurePath(name).name == name and name not in (".", "..")


def fingerprint(config: dict, mission: Mission) -> str:
    """SHA-256 of the config and the normalised mission it names (a resume checks it).

    The iteration count and the history's name are left out: raising `iterations`
    continues the same design.
    """
    trimmed = {k: v for k, v in config.items() if k != "mission"}
    trimmed["optimiser"] = {
        k: v for k, v in trimmed.get("optimiser", {}).items() if k not in ("iterations",)
    }
    trimmed["front"] = {k: v for k, v in trimmed.get("front", {}).items() if k != "iterations"}
    return safety.fingerprint(trimmed, validate(mission.table))
