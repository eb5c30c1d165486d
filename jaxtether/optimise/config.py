"""TOML configuration for `jaxtether optimise CONFIG`, checked before anything compiles.

Example (every key optional except `law.kind`; units in the key names):

```toml
[case]                      # circular orbit, Shuttle-subsatellite system (paper's data)
altitude_m = 220e3
num_modes = 2
orbits = 6.0
num_saves = 600
rtol = 1e-7
mode = "forward"            # or "reverse"

[law]
kind = "fixed-end-combination"   # or "combination" (free c, L1, L2) or "chebyshev"
initial_length_m = 1e3
final_length_m = 1e5
deadline_s = 25210.0        # time to reach `fraction` of the final length
fraction = 0.99
num_coefficients = 6        # chebyshev only
start = "paper"             # start from the paper's law (c = 5e-4, L1 = 10 km, L2 = 90 km)

[objective]                 # weights (deg-equivalents per unit, see docs/optimisation.md)
pitch_peak = 1.0
b1_peak = 0.05
pitch_mean_square = 0.0
terminal_libration = 0.0
sharpness = 16.0

[constraints]
max_reel_speed_m_s = 30.0
max_reel_acceleration_m_s2 = 0.05
min_tension_n = 0.0
weight = 100.0

[optimiser]
iterations = 20
history = "history.jsonl"   # relative to --out
```
"""

import tomllib

import jax.numpy as jnp
import numpy as np

from ..orbit import KeplerOrbit
from ..system import TetherSystem
from . import objectives as terms
from .loop import DeploymentProblem
from .parametrisation import (
    ChebyshevParametrisation,
    CombinationParametrisation,
    FixedEndCombination,
    combination_time_to_fraction,
)

PAPER_LAW = dict(initial_length=1e3, rate=5e-4, first=10e3, second=90e3)
"""Fig. 2(a)'s combination law: $c$ = 5e-4 1/s, $L_i$ = 1 km, $L_1$ = 10 km, $L_2$ = 90 km."""

KNOWN = {
    "case": {"altitude_m", "num_modes", "orbits", "num_saves", "rtol", "mode", "max_steps"},
    "law": {
        "kind",
        "initial_length_m",
        "final_length_m",
        "deadline_s",
        "fraction",
        "num_coefficients",
        "start",
    },
    "objective": {
        "pitch_peak",
        "b1_peak",
        "all_modes_peak",
        "pitch_mean_square",
        "roll_peak",
        "terminal_libration",
        "sharpness",
    },
    "constraints": {
        "max_reel_speed_m_s",
        "max_reel_acceleration_m_s2",
        "min_tension_n",
        "weight",
    },
    "optimiser": {"iterations", "history", "max_step"},
}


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
    with open(path, "rb") as file:
        return tomllib.load(file)


def build(config: dict):
    """`(problem, initial_parameters, options)` from a parsed config; raises `ValueError`."""
    for section, keys in config.items():
        if section not in KNOWN:
            raise ValueError(f"config: unknown section [{section}]; known: {sorted(KNOWN)}.")
        unknown = set(keys) - KNOWN[section]
        if unknown:
            raise ValueError(
                f"config: unknown keys {sorted(unknown)} in [{section}]; known: "
                f"{sorted(KNOWN[section])}."
            )
    case = config.get("case", {})
    law = config.get("law", {})
    weights = config.get("objective", {})
    bounds = config.get("constraints", {})
    optimiser = config.get("optimiser", {})
    for name, value in weights.items():
        if name != "sharpness" and not (np.isfinite(value) and value >= 0):
            raise ValueError(
                f"config [objective] {name} = {value}: weights must be finite and >= 0 "
                "(a negative weight would reward the motion the term measures)."
            )
    if "weight" in bounds and not bounds["weight"] >= 0:
        raise ValueError(f"config [constraints] weight = {bounds['weight']}; give a weight >= 0.")

    orbit = KeplerOrbit.circular(float(case.get("altitude_m", 220e3)))
    num_modes = int(case.get("num_modes", 2))
    if num_modes < 2:
        raise ValueError(
            f"config [case] num_modes = {num_modes}; the optimiser runs the flexible "
            "model, use num_modes >= 2."
        )
    system = TetherSystem.shuttle_subsatellite(num_modes=num_modes)
    duration = float(case.get("orbits", 6.0)) * float(orbit.period)

    fraction = float(law.get("fraction", 0.99))
    initial = float(law.get("initial_length_m", PAPER_LAW["initial_length"]))
    final = float(law.get("final_length_m", PAPER_LAW["first"] + PAPER_LAW["second"]))
    deadline = float(law.get("deadline_s", paper_deadline(fraction)))
    kind = law.get("kind")
    start_from_paper = law.get("start", "paper") == "paper"
    penalty = float(bounds.get("weight", 100.0))
    constraint_terms = []
    if kind == "fixed-end-combination":
        parametrisation = FixedEndCombination(initial, final, deadline, fraction)
        first = PAPER_LAW["first"] if start_from_paper else 0.25 * final
        start = parametrisation.parameters_of(first)
    elif kind == "combination":
        parametrisation = CombinationParametrisation(initial, PAPER_LAW["rate"])
        start = parametrisation.parameters_of(
            PAPER_LAW["rate"], PAPER_LAW["first"], PAPER_LAW["second"]
        )
        constraint_terms += [
            terms.FinalLength(final, weight=penalty, tolerance=1e-3),
            terms.Deadline(final, deadline, fraction, weight=penalty),
        ]
    elif kind == "chebyshev":
        parametrisation = ChebyshevParametrisation(
            initial, final, deadline, int(law.get("num_coefficients", 6))
        )
        start = jnp.zeros(parametrisation.num_parameters)
    else:
        raise ValueError(
            f"config [law] kind = {kind!r}; use 'fixed-end-combination', 'combination' or "
            "'chebyshev'."
        )
    sharpness = float(weights.get("sharpness", 16.0))
    objective_terms = [terms.PitchPeak(weights.get("pitch_peak", 1.0), sharpness)]
    if weights.get("b1_peak", 0.05):
        objective_terms.append(terms.ModePeak(weights.get("b1_peak", 0.05), sharpness, mode=1))
    if weights.get("all_modes_peak", 0.0):
        objective_terms.append(terms.ModePeak(weights["all_modes_peak"], sharpness, mode=None))
    if weights.get("pitch_mean_square", 0.0):
        objective_terms.append(terms.PitchMeanSquare(weights["pitch_mean_square"]))
    if weights.get("roll_peak", 0.0):
        objective_terms.append(terms.RollPeak(weights["roll_peak"], sharpness))
    if weights.get("terminal_libration", 0.0):
        objective_terms.append(terms.TerminalLibration(weights["terminal_libration"]))
    if "max_reel_speed_m_s" in bounds:
        constraint_terms.append(terms.ReelSpeedLimit(bounds["max_reel_speed_m_s"], penalty))
    if "max_reel_acceleration_m_s2" in bounds:
        constraint_terms.append(
            terms.ReelAccelerationLimit(bounds["max_reel_acceleration_m_s2"], penalty)
        )
    if "min_tension_n" in bounds:
        constraint_terms.append(terms.TensionFloor(bounds["min_tension_n"], penalty))
    problem = DeploymentProblem(
        system,
        orbit,
        parametrisation,
        terms.Objective(tuple(objective_terms + constraint_terms)),
        duration,
        rtol=float(case.get("rtol", 1e-7)),
        num_saves=int(case.get("num_saves", 600)),
        max_steps=int(case.get("max_steps", 50_000)),
        mode=case.get("mode", "forward"),
    )
    options = dict(
        iterations=int(optimiser.get("iterations", 20)),
        history=optimiser.get("history", "history.jsonl"),
        max_step=float(optimiser.get("max_step", 1.0)),
    )
    return problem, start, options
