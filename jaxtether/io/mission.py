"""Mission files: a TOML description of one simulation, strictly validated.

Units are in the key names (`_kg`, `_m`, `_km`, `_deg`, `_per_s`, `_N`, ...); angles in
files are degrees, lengths of tethers kilometres, and the package converts them to SI.
Every key is listed in `SCHEMA` below with its type, whether it is required, and its
allowed range; anything else is an error that names the key path, the value and what is
allowed. `docs/missions.md` documents the format with an example.
"""

import dataclasses
import datetime
import importlib.resources
import math
import pathlib
import tomllib
from collections.abc import Callable
from typing import Any

import equinox as eqx
import numpy as np
import tomli_w

from ..constants import EARTH_EQUATORIAL_RADIUS
from ..defaults import DEFAULT_ATOL, DEFAULT_MAX_STEPS, DEFAULT_RTOL, MISSION_NUM_SAVES
from ..deployment import (
    ChebyshevRateLaw,
    CombinationLaw,
    ExponentialLaw,
    FixedLength,
    UniformLaw,
)
from ..orbit import KeplerOrbit
from ..solvers import DEFAULT_SOLVER, SOLVERS, solver_named
from ..state import TetherState
from ..system import SHUTTLE_SUBSATELLITE, TetherSystem


class MissionError(ValueError):
    """A mission file is malformed; the message names the key path."""


@dataclasses.dataclass(frozen=True)
class Key:
    """One allowed key: its type(s), whether required, a range check, and its meaning."""

    kind: type | tuple[type, ...]
    required: bool = False
    default: object = None
    check: Callable[[Any], bool] | None = None
    allowed: str = ""
    doc: str = ""


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _positive(value) -> bool:
    return value > 0


def _nonnegative(value) -> bool:
    return value >= 0


NUMBER = (int, float)
# Defaults of [system] are the paper's Shuttle/subsatellite preset (plain floats: no
# array is built at import, which would start JAX).
_PRESET = SHUTTLE_SUBSATELLITE
PRESCRIBED_LAW_TYPES = ("uniform", "exponential", "combination", "fixed", "chebyshev_rate")
FEEDBACK_LAW_TYPES = ("tracking", "rupp_tension")
LAW_TYPES = PRESCRIBED_LAW_TYPES + FEEDBACK_LAW_TYPES
ATMOSPHERES = ("none", "exponential", "exponential_fit", "table", "msis")
# The keys of [atmosphere] read by model = "msis" only (jaxtether.msis); the first four
# are required, since pymsis would otherwise download the space-weather history.
MSIS_REQUIRED_KEYS = ("date", "f107_sfu", "f107a_sfu", "ap")
MSIS_KEYS = (
    *MSIS_REQUIRED_KEYS,
    "latitude_deg",
    "longitude_deg",
    "grid_lower_altitude_km",
    "grid_upper_altitude_km",
    "grid_spacing_km",
)


def _parse_date(value) -> datetime.datetime | None:
    """A TOML date, date-time or ISO 8601 string as a UTC `datetime`; None if it is none."""
    if isinstance(value, str):
        try:
            value = datetime.datetime.fromisoformat(value)
        except ValueError:
            return None
    if isinstance(value, datetime.datetime):
        if value.tzinfo is not None:
            value = value.astimezone(datetime.UTC).replace(tzinfo=None)
        return value
    if isinstance(value, datetime.date):
        return datetime.datetime(value.year, value.month, value.day)
    return None


SCHEMA: dict[str, dict[str, Key]] = {
    "system": {
        "shuttle_mass_kg": Key(
            NUMBER,
            default=2.0e5,
            check=_positive,
            allowed="> 0",
            doc="Shuttle with reel and whole tether",
        ),
        "subsatellite_mass_kg": Key(NUMBER, default=150.0, check=_positive, allowed="> 0"),
        "line_density_kg_per_m": Key(NUMBER, default=1.5e-3, check=_positive, allowed="> 0"),
        "axial_stiffness_N": Key(NUMBER, default=5.0e4, check=_positive, allowed="> 0", doc="EA"),
        "tether_diameter_m": Key(
            NUMBER, default=_PRESET["tether_diameter"], check=_positive, allowed="> 0"
        ),
        "subsatellite_drag_area_m2": Key(
            NUMBER,
            default=_PRESET["subsatellite_drag_area"],
            check=_nonnegative,
            allowed=">= 0",
        ),
        "num_modes": Key(
            int, default=4, check=lambda n: 0 <= n <= 32, allowed="a whole number 0..32"
        ),
        "tension_only": Key(bool, default=False),
        "axial_strain": Key(
            str,
            default="quasi-static",
            check=lambda s: s in ("uniform", "quasi-static"),
            allowed="'uniform' or 'quasi-static'",
            doc="one that varies along the tether with the loads (docs/physics.md, eqs."
            " P20-P23), or the paper's single uniform strain",
        ),
        "damping_time_s": Key(
            NUMBER,
            default=0.0,
            check=_nonnegative,
            allowed=">= 0",
            doc="Kelvin-Voigt retardation time of the tether material (eq. P18)",
        ),
    },
    "orbit": {
        "perigee_altitude_km": Key(
            NUMBER,
            check=lambda h: 80 <= h <= 40000,
            allowed="80 .. 40000 km",
            doc="perigee above the equatorial radius",
        ),
        "altitude_km": Key(
            NUMBER,
            check=lambda h: 80 <= h <= 40000,
            allowed="80 .. 40000 km",
            doc="semi-major axis minus the equatorial radius",
        ),
        "eccentricity": Key(
            NUMBER, default=0.0, check=lambda e: 0 <= e < 0.9, allowed="0 <= e < 0.9"
        ),
        "inclination_deg": Key(
            NUMBER, default=0.0, check=lambda i: 0 <= i <= 180, allowed="0 .. 180 deg"
        ),
        "argument_of_perigee_deg": Key(
            NUMBER, default=0.0, check=math.isfinite, allowed="a finite angle"
        ),
        "initial_true_anomaly_deg": Key(
            NUMBER, default=0.0, check=math.isfinite, allowed="a finite angle"
        ),
    },
    "law": {
        "type": Key(
            str, required=True, check=lambda s: s in LAW_TYPES, allowed=" | ".join(LAW_TYPES)
        ),
        "initial_length_km": Key(NUMBER, required=True, check=_positive, allowed="> 0"),
        "rate_per_s": Key(
            NUMBER, check=lambda c: c != 0 and abs(c) < 1.0, allowed="nonzero, |c| < 1 1/s"
        ),
        "final_length_km": Key(NUMBER, check=_positive, allowed="> 0"),
        "orbits_to_final": Key(
            NUMBER, check=_positive, allowed="> 0", doc="eq. (14): sets rate_per_s"
        ),
        "first_switch_length_km": Key(NUMBER, check=_positive, allowed="> 0"),
        "second_switch_length_km": Key(NUMBER, check=_positive, allowed="> 0"),
        "deadline_s": Key(
            NUMBER, check=_positive, allowed="> 0", doc="chebyshev_rate: L = final at this time"
        ),
        "coefficients": Key(list, allowed="a list of 1..32 finite numbers (Chebyshev a_1..a_K)"),
        "end_order": Key(
            int,
            check=lambda p: p in (0, 2, 3, 4),
            allowed="0 (abrupt stop), 2, 3 or 4 (smooth stop)",
        ),
        "start_order": Key(
            int,
            check=lambda q: q in (0, 2, 3, 4),
            allowed="0 (abrupt start, the default), 2, 3 or 4 (smooth start)",
        ),
        # Feedback laws (jaxtether.control; docs/missions.md "Closed-loop missions").
        "reference": Key(
            str,
            check=lambda s: s in PRESCRIBED_LAW_TYPES,
            allowed=" | ".join(PRESCRIBED_LAW_TYPES),
            doc="tracking: the reference law, with its keys in [law]",
        ),
        **{
            name: Key(NUMBER, check=math.isfinite, allowed="a finite number")
            for name in (
                "length_gain",
                "rate_gain",
                "pitch_gain",
                "pitch_rate_gain",
                "roll_gain",
                "reference_pitch_deg",
                "initial_rate_m_per_s",
                "feedforward_gain",
            )
        },
        "axial_damping_ratio": Key(
            NUMBER, check=_nonnegative, allowed=">= 0 (tracking: eq. R11; default off)"
        ),
        "target_length_km": Key(
            list,
            check=lambda v: len(v) > 0 and all(_is_number(x) and x > 0 for x in v),
            allowed="a list of lengths > 0 km, one per phase",
        ),
        "gains": Key(
            list,
            check=lambda v: (
                len(v) > 0
                and all(
                    isinstance(row, list)
                    and len(row) == 3
                    and all(_is_number(x) and math.isfinite(x) for x in row)
                    for row in v
                )
            ),
            allowed="a list of [k_length, k_rate, k_equilibrium], one per phase",
        ),
        "phase_end_orbits": Key(
            list,
            check=lambda v: (
                all(_is_number(x) and x > 0 for x in v) and all(a < b for a, b in zip(v, v[1:]))
            ),
            allowed="increasing times > 0 in orbits, one fewer than the phases",
        ),
    },
    "reel": {
        "effective_mass_kg": Key(NUMBER, default=10.0, check=_positive, allowed="> 0"),
        "viscous_friction_N_s_per_m": Key(NUMBER, default=0.0, check=_nonnegative, allowed=">= 0"),
        "coulomb_friction_N": Key(NUMBER, default=0.0, check=_nonnegative, allowed=">= 0"),
        "coulomb_speed_m_per_s": Key(NUMBER, default=0.01, check=_positive, allowed="> 0"),
        "max_speed_m_per_s": Key(NUMBER, check=_positive, allowed="> 0 (default: no limit)"),
        "max_acceleration_m_per_s2": Key(
            NUMBER, check=_positive, allowed="> 0 (default: no limit)"
        ),
        "min_tension_N": Key(NUMBER, default=0.0, check=math.isfinite, allowed="finite"),
        "speed_time_constant_s": Key(NUMBER, default=10.0, check=_positive, allowed="> 0"),
        "floor_mass_kg": Key(NUMBER, check=_positive, allowed="> 0 (default: floor off)"),
    },
    "atmosphere": {
        "model": Key(
            str,
            default="none",
            check=lambda s: s in ATMOSPHERES,
            allowed=" | ".join(ATMOSPHERES),
        ),
        "reference_density_kg_per_m3": Key(NUMBER, check=_positive, allowed="> 0"),
        "scale_height_km": Key(NUMBER, check=_positive, allowed="> 0"),
        "reference_altitude_km": Key(NUMBER, check=math.isfinite, allowed="finite"),
        "fit_lower_altitude_km": Key(
            NUMBER, default=120.0, check=lambda h: 0 <= h < 1000, allowed="0 .. 1000 km"
        ),
        "fit_upper_altitude_km": Key(
            NUMBER, default=140.0, check=lambda h: 0 < h <= 1000, allowed="0 .. 1000 km"
        ),
        "density_scale": Key(NUMBER, default=1.0, check=_nonnegative, allowed=">= 0"),
        "tether_drag_coefficient": Key(NUMBER, default=2.2, check=_nonnegative, allowed=">= 0"),
        "subsatellite_drag_coefficient": Key(
            NUMBER, default=2.2, check=_nonnegative, allowed=">= 0"
        ),
        # model = "msis" (jaxtether.msis, docs/drag.md section 2): no defaults, so that
        # the normalised tables of the other models do not grow these keys.
        "date": Key(
            (str, datetime.date),
            check=lambda d: _parse_date(d) is not None,
            allowed="a UTC date and time, e.g. 2019-12-15T12:00:00 (TOML or ISO 8601 text)",
        ),
        "f107_sfu": Key(
            NUMBER,
            check=lambda f: 50 <= f <= 400,
            allowed="50 .. 400 sfu (daily F10.7 of the previous day)",
        ),
        "f107a_sfu": Key(
            NUMBER, check=lambda f: 50 <= f <= 400, allowed="50 .. 400 sfu (81-day mean F10.7)"
        ),
        "ap": Key(NUMBER, check=lambda a: 0 <= a <= 400, allowed="0 .. 400 (daily Ap)"),
        "latitude_deg": Key(
            NUMBER, check=lambda x: -90 <= x <= 90, allowed="-90 .. 90 deg (default 0)"
        ),
        "longitude_deg": Key(
            NUMBER, check=lambda x: -180 <= x <= 360, allowed="-180 .. 360 deg (default 0)"
        ),
        "grid_lower_altitude_km": Key(
            NUMBER, check=lambda h: 0 <= h < 2000, allowed="0 .. 2000 km (default 80)"
        ),
        "grid_upper_altitude_km": Key(
            NUMBER, check=lambda h: 0 < h <= 2000, allowed="0 .. 2000 km (default 1000)"
        ),
        "grid_spacing_km": Key(
            NUMBER, check=lambda d: 0.01 <= d <= 50, allowed="0.01 .. 50 km (default 1)"
        ),
        "rotating": Key(bool, default=True, doc="air co-rotates with the Earth"),
        "wind": Key(
            str,
            default="exact",
            check=lambda s: s in ("exact", "centre_of_mass"),
            allowed="exact | centre_of_mass",
        ),
    },
    "initial_state": {
        "pitch_deg": Key(
            NUMBER, default=0.0, check=lambda a: abs(a) < 90, allowed="|pitch| < 90 deg"
        ),
        "roll_deg": Key(
            NUMBER, default=0.0, check=lambda a: abs(a) < 90, allowed="|roll| < 90 deg"
        ),
        "pitch_rate_deg_per_s": Key(NUMBER, default=0.0, check=math.isfinite, allowed="finite"),
        "roll_rate_deg_per_s": Key(NUMBER, default=0.0, check=math.isfinite, allowed="finite"),
        "strain": Key(
            (str, float, int),
            default="static",
            check=lambda s: s == "static" or (not isinstance(s, str) and abs(s) < 0.1),
            allowed="'static' or a number with |strain| < 0.1",
        ),
        "start_at_reference": Key(
            bool,
            default=False,
            doc="add the drag equilibrium pitch (eqs. 10-11) at the initial length to pitch_deg",
        ),
        "start_at_equilibrium": Key(
            bool,
            default=False,
            doc="start at rest at the static equilibrium of eq. (P16); pitch_deg, "
            "roll_deg, in_plane_m and out_of_plane_m are added to it",
        ),
        "in_plane_m": Key(list, default=[], allowed="a list of N numbers (B_n, m)"),
        "out_of_plane_m": Key(list, default=[], allowed="a list of N numbers (A_n, m)"),
    },
    "simulation": {
        "orbits": Key(NUMBER, check=lambda n: 0 < n <= 1000, allowed="0 < orbits <= 1000"),
        "duration_s": Key(NUMBER, check=lambda d: 0 < d <= 1e8, allowed="0 < duration <= 1e8 s"),
        "num_saves": Key(
            int,
            default=MISSION_NUM_SAVES,
            check=lambda n: 2 <= n <= 1_000_000,
            allowed="2 .. 1000000",
        ),
        "equations": Key(
            str,
            default="nonlinear",
            check=lambda s: s in ("nonlinear", "linearised"),
            allowed="nonlinear | linearised",
        ),
        "rtol": Key(
            float,
            default=DEFAULT_RTOL,
            check=lambda r: 1e-14 <= r <= 1e-2,
            allowed="1e-14 .. 1e-2",
        ),
        "atol": Key(
            float,
            default=DEFAULT_ATOL,
            check=lambda r: 1e-14 <= r <= 1e-2,
            allowed="1e-14 .. 1e-2",
        ),
        "max_steps": Key(
            int, default=DEFAULT_MAX_STEPS, check=lambda n: 10 <= n <= 10**8, allowed="10 .. 1e8"
        ),
        "solver": Key(
            str,
            default=DEFAULT_SOLVER,
            check=lambda s: s in SOLVERS,
            allowed=" | ".join(SOLVERS),
            doc="the integrator; rk4 for loose tolerances (docs/integrators.md)",
        ),
    },
    "output": {
        "name": Key(
            str,
            default="mission",
            check=lambda s: s.isidentifier(),
            allowed="a file stem of letters, digits and _",
        ),
        "title": Key(str, default=""),
        "plane": Key(
            str,
            default="in",
            check=lambda s: s in ("in", "out"),
            allowed="in (pitch, B_n) | out (roll, A_n)",
        ),
        "formats": Key(
            list,
            default=["png", "csv", "json", "netcdf"],
            check=lambda f: (
                all(isinstance(x, str) for x in f)
                and set(f) <= {"png", "svg", "csv", "json", "netcdf"}
            ),
            allowed="a subset of png, svg, csv, json, netcdf",
        ),
    },
}
REQUIRED_SECTIONS = ("orbit", "law", "simulation")


def _type_name(kind) -> str:
    kinds = kind if isinstance(kind, tuple) else (kind,)
    names = {
        int: "integer",
        float: "number",
        str: "string",
        bool: "true/false",
        list: "list",
        datetime.date: "date-time",
    }
    return " or ".join(dict.fromkeys(names[k] for k in kinds))


def _check_value(path: str, key: Key, value):
    kinds = key.kind if isinstance(key.kind, tuple) else (key.kind,)
    # TOML booleans are Python ints; a number key must not accept true/false.
    is_bool = isinstance(value, bool)
    if (is_bool and bool not in kinds) or not isinstance(value, kinds):
        raise MissionError(
            f"{path} = {value!r}: expected {_type_name(key.kind)}"
            + (f" ({key.allowed})" if key.allowed else "")
        )
    if isinstance(value, float) and not math.isfinite(value):
        raise MissionError(f"{path} = {value!r}: must be finite ({key.allowed or 'a number'})")
    if key.check is not None and not key.check(value):
        raise MissionError(f"{path} = {value!r}: out of range; allowed: {key.allowed}")


def _shown(name: str) -> str:
    """A key as written in a message: bare if plain, else quoted with escapes (so that a
    key holding control characters cannot break the one-line message)."""
    return name if name.isidentifier() else repr(name)


def validate(raw: dict) -> dict:
    """Check a parsed mission against `SCHEMA`; return it with defaults filled in."""
    if not isinstance(raw, dict):
        raise MissionError("mission: the file must be a TOML table of sections")
    for section in raw:
        if section not in SCHEMA:
            raise MissionError(
                f"{_shown(section)}: unknown section; allowed sections: {', '.join(SCHEMA)}"
            )
    for section in REQUIRED_SECTIONS:
        if section not in raw:
            raise MissionError(
                f"{section}: missing section (required: {', '.join(REQUIRED_SECTIONS)})"
            )
    normalised = {}
    for section, keys in SCHEMA.items():
        given = raw.get(section, {})
        if not isinstance(given, dict):
            raise MissionError(f"{section} = {given!r}: expected a table [{section}]")
        for name in given:
            if name not in keys:
                raise MissionError(
                    f"{section}.{_shown(name)}: unknown key; allowed keys in [{section}]: "
                    + ", ".join(keys)
                )
        values = {}
        for name, key in keys.items():
            path = f"{section}.{name}"
            if name in given:
                _check_value(path, key, given[name])
                values[name] = given[name]
            elif key.required:
                raise MissionError(
                    f"{path}: missing required key ({key.allowed or _type_name(key.kind)})"
                )
            elif key.default is not None:
                values[name] = key.default
        normalised[section] = values
    _check_consistency(normalised)
    if normalised["law"]["type"] not in FEEDBACK_LAW_TYPES:
        # A normalised table holds [reel] with its defaults; a prescribed law ignores the
        # reel, so only a [reel] that says something else is an error, and the section is
        # left out, so that a normalised prescribed mission reads back the same.
        defaults = {
            name: key.default for name, key in SCHEMA["reel"].items() if key.default is not None
        }
        given = raw.get("reel", {})
        if any(name not in defaults or defaults[name] != value for name, value in given.items()):
            raise MissionError(
                "reel: the [reel] section is read by feedback laws only (law.type = "
                + " | ".join(FEEDBACK_LAW_TYPES)
                + "); remove it or choose a feedback law"
            )
        normalised.pop("reel", None)
    return normalised


def _check_consistency(mission: dict) -> None:
    law = mission["law"]
    orbit = mission["orbit"]
    if ("perigee_altitude_km" in orbit) == ("altitude_km" in orbit):
        raise MissionError(
            "orbit.perigee_altitude_km: give exactly one of orbit.perigee_altitude_km or "
            "orbit.altitude_km (semi-major axis minus the equatorial radius)"
        )
    state = mission["initial_state"]
    if state["start_at_equilibrium"] and state["start_at_reference"]:
        raise MissionError(
            "initial_state.start_at_equilibrium: give start_at_equilibrium or "
            "start_at_reference, not both (the equilibrium already includes the drag pitch)"
        )
    if state["start_at_equilibrium"] and state["strain"] != "static":
        raise MissionError(
            "initial_state.strain: the equilibrium sets the strain; leave strain = 'static' "
            "with start_at_equilibrium"
        )
    rate = "orbits_to_final" if "orbits_to_final" in mission["law"] else "rate_per_s"
    if "orbits_to_final" in mission["law"] and "rate_per_s" in mission["law"]:
        raise MissionError("law.orbits_to_final: give rate_per_s or orbits_to_final, not both")
    prescribed_needs = {
        "uniform": (rate, "final_length_km"),
        "exponential": (rate, "final_length_km"),
        "combination": ("rate_per_s", "first_switch_length_km", "second_switch_length_km"),
        "fixed": (),
        "chebyshev_rate": ("final_length_km", "deadline_s", "coefficients", "end_order"),
    }
    optional = ()
    if law["type"] == "tracking":
        if "reference" not in law:
            raise MissionError(
                "law.reference: missing; a tracking law needs its reference law type ("
                + " | ".join(PRESCRIBED_LAW_TYPES)
                + ") and that law's keys in [law]"
            )
        needs = ("reference", *prescribed_needs[law["reference"]])
        optional = (
            *(("start_order",) if law["reference"] == "chebyshev_rate" else ()),
            "length_gain",
            "rate_gain",
            "pitch_gain",
            "pitch_rate_gain",
            "roll_gain",
            "reference_pitch_deg",
            "feedforward_gain",
            "axial_damping_ratio",
        )
    elif law["type"] == "rupp_tension":
        needs = ("target_length_km", "gains")
        optional = ("phase_end_orbits", "initial_rate_m_per_s")
        phases = len(law.get("gains", []))
        if "gains" in law and len(law.get("target_length_km", [])) != phases:
            raise MissionError(
                f"law.target_length_km: give one length per phase ({phases}, as law.gains)"
            )
        if "gains" in law and len(law.get("phase_end_orbits", [])) != phases - 1:
            raise MissionError(
                f"law.phase_end_orbits: give {phases - 1} times (one fewer than the phases "
                "in law.gains)"
            )
    else:
        needs = prescribed_needs[law["type"]]
        optional = ("start_order",) if law["type"] == "chebyshev_rate" else ()
    for name in needs:
        if name not in law:
            raise MissionError(f"law.{name}: missing; a {law['type']} law needs {', '.join(needs)}")
    extra = sorted(set(law) - {"type", "initial_length_km", *needs, *optional})
    if extra:
        uses = ", ".join(("initial_length_km", *needs, *optional))
        raise MissionError(f"law.{extra[0]}: not used by a {law['type']} law (it uses {uses})")
    coefficients = law.get("coefficients", [])
    if "coefficients" in law and not (
        1 <= len(coefficients) <= 32
        and all(
            isinstance(c, NUMBER) and not isinstance(c, bool) and math.isfinite(c)
            for c in coefficients
        )
    ):
        raise MissionError(
            f"law.coefficients = {coefficients!r}: give a list of 1..32 finite numbers"
        )
    atmosphere = mission["atmosphere"]
    if atmosphere["model"] == "exponential":
        for name in ("reference_density_kg_per_m3", "scale_height_km", "reference_altitude_km"):
            if name not in atmosphere:
                raise MissionError(f"atmosphere.{name}: missing; an exponential model needs it")
    if atmosphere["model"] == "msis":
        for name in MSIS_REQUIRED_KEYS:
            if name not in atmosphere:
                raise MissionError(
                    f"atmosphere.{name}: missing; model = 'msis' needs "
                    f"{', '.join(MSIS_REQUIRED_KEYS)} (give the indices: pymsis would "
                    "otherwise download the space-weather history)"
                )
        lower = atmosphere.get("grid_lower_altitude_km", _msis_defaults()[0])
        upper = atmosphere.get("grid_upper_altitude_km", _msis_defaults()[1])
        spacing = atmosphere.get("grid_spacing_km", _msis_defaults()[2])
        if upper < lower + 2 * spacing:
            raise MissionError(
                f"atmosphere.grid_upper_altitude_km = {upper!r}: must be at least "
                f"grid_lower_altitude_km + 2 grid_spacing_km = {lower + 2 * spacing:g} km "
                "(3 nodes)"
            )
    else:
        for name in MSIS_KEYS:
            if name in atmosphere:
                raise MissionError(
                    f"atmosphere.{name}: used only by model = 'msis' (the model is "
                    f"{atmosphere['model']!r}); remove it or set atmosphere.model = 'msis'"
                )
    if atmosphere["fit_upper_altitude_km"] <= atmosphere["fit_lower_altitude_km"]:
        raise MissionError(
            "atmosphere.fit_upper_altitude_km: must exceed atmosphere.fit_lower_altitude_km"
        )
    simulation = mission["simulation"]
    if ("orbits" in simulation) == ("duration_s" in simulation):
        raise MissionError(
            "simulation.orbits: give exactly one of simulation.orbits or simulation.duration_s"
        )
    modes = mission["system"]["num_modes"]
    for name in ("in_plane_m", "out_of_plane_m"):
        amplitudes = mission["initial_state"][name]
        path = f"initial_state.{name}"
        if amplitudes and len(amplitudes) != modes:
            raise MissionError(f"{path} = {amplitudes!r}: needs {modes} values (system.num_modes)")
        for value in amplitudes:
            if isinstance(value, bool) or not isinstance(value, NUMBER) or not math.isfinite(value):
                raise MissionError(
                    f"{path} = {amplitudes!r}: every entry must be a finite number (m)"
                )
        length = law["initial_length_km"] * 1e3
        largest = max((abs(value) for value in amplitudes), default=0.0)
        if largest > length:
            raise MissionError(
                f"{path} = {amplitudes!r}: an amplitude of {largest:g} m exceeds the initial "
                f"tether length {length:g} m (law.initial_length_km); give amplitudes below it"
            )


@dataclasses.dataclass(frozen=True)
class Mission:
    """A validated mission: the normalised table and the package objects built from it."""

    table: dict
    system: TetherSystem
    orbit: KeplerOrbit
    law: object
    initial_state: TetherState
    forces: tuple = ()
    reel: object = None
    limits: object = None

    @property
    def model(self):
        """The nonlinear model of the mission: a `ClosedLoopModel` for a feedback law
        (with the mission's reel and limits), else a `ModalModel`, with its forces."""
        from ..control import AbstractFeedbackLaw, ClosedLoopModel
        from ..models.modal import ModalModel

        if isinstance(self.law, AbstractFeedbackLaw):
            return ClosedLoopModel(
                self.system, self.orbit, self.law, self.forces, self.reel, self.limits
            )
        return ModalModel(self.system, self.orbit, self.law, self.forces)

    @property
    def drag(self):
        """The mission's `AerodynamicDrag` (always first in `forces`), or `None`."""
        from ..models.modal.drag import AerodynamicDrag

        if self.forces and isinstance(self.forces[0], AerodynamicDrag):
            return self.forces[0]
        return None

    @property
    def simulation(self) -> dict:
        return self.table["simulation"]

    @property
    def output(self) -> dict:
        return self.table["output"]

    def simulate_options(self) -> dict:
        """Keyword arguments for `jaxtether.simulate`."""
        simulation = self.simulation
        options = dict(
            num_saves=simulation["num_saves"],
            rtol=simulation["rtol"],
            atol=simulation["atol"],
            max_steps=simulation["max_steps"],
            solver=solver_named(simulation["solver"]),
            equations=simulation["equations"],
            forces=self.forces,
        )
        if self.reel is not None:
            options.update(reel=self.reel, limits=self.limits)
        if "orbits" in simulation:
            options["orbits"] = float(simulation["orbits"])
        else:
            options["duration"] = float(simulation["duration_s"])
        return options


def _build(table: dict) -> Mission:
    system_table = table["system"]
    try:
        system = TetherSystem(
            shuttle_mass=system_table["shuttle_mass_kg"],
            subsatellite_mass=system_table["subsatellite_mass_kg"],
            line_density=system_table["line_density_kg_per_m"],
            axial_stiffness=system_table["axial_stiffness_N"],
            tether_diameter=system_table["tether_diameter_m"],
            subsatellite_drag_area=system_table["subsatellite_drag_area_m2"],
            num_modes=system_table["num_modes"],
            tension_only=system_table["tension_only"],
            axial_strain=system_table["axial_strain"],
        )
        orbit_table = table["orbit"]
        angles = dict(
            inclination=np.deg2rad(orbit_table["inclination_deg"]),
            argument_of_perigee=np.deg2rad(orbit_table["argument_of_perigee_deg"]),
            initial_true_anomaly=np.deg2rad(orbit_table["initial_true_anomaly_deg"]),
        )
        if "altitude_km" in orbit_table:
            orbit = KeplerOrbit(
                EARTH_EQUATORIAL_RADIUS + orbit_table["altitude_km"] * 1e3,
                orbit_table["eccentricity"],
                **angles,
            )
        else:
            orbit = KeplerOrbit.from_perigee_altitude(
                orbit_table["perigee_altitude_km"] * 1e3, orbit_table["eccentricity"], **angles
            )
    except ValueError as error:
        raise MissionError(f"system/orbit: {error}") from error
    law_table = table["law"]
    kind = law_table["type"]
    try:
        law = _law(kind, law_table, orbit, system)
    except ValueError as error:
        raise MissionError(f"law: {error}") from error
    reel, limits = _reel(table) if kind in FEEDBACK_LAW_TYPES else (None, None)
    state_table = table["initial_state"]
    modes = system.num_modes
    strain = state_table["strain"]
    drag = _forces(table["atmosphere"])
    # Drag first, then the material damping: code that varies the drag takes forces[0].
    forces = drag + _damping(system_table)
    pitch = np.deg2rad(state_table["pitch_deg"])
    if state_table["start_at_reference"]:
        if not drag:
            raise MissionError(
                "initial_state.start_at_reference: needs drag ([atmosphere] model other "
                "than 'none'); without drag the reference is the local vertical"
            )
        from ..reference import reference_state

        initial = float(law.initial_length)
        pitch = pitch + float(reference_state(system, orbit, drag[0], initial).pitch)
    initial_state = TetherState(
        modes,
        pitch=pitch,
        roll=np.deg2rad(state_table["roll_deg"]),
        pitch_rate=np.deg2rad(state_table["pitch_rate_deg_per_s"]),
        roll_rate=np.deg2rad(state_table["roll_rate_deg_per_s"]),
        strain=None if strain == "static" else float(strain),
        in_plane=state_table["in_plane_m"] or None,
        out_of_plane=state_table["out_of_plane_m"] or None,
    )
    if state_table["start_at_equilibrium"]:
        initial_state = _at_equilibrium(initial_state, system, orbit, law, forces, reel, limits)
    return Mission(table, system, orbit, law, initial_state, forces, reel, limits)


@eqx.filter_jit
def _static_equilibrium(model, guess):
    # Compiled (once per model structure): op by op, the Newton loop with its Jacobian
    # takes minutes.
    return model.static_equilibrium(0.0, guess)


def _at_equilibrium(offsets, system, orbit, law, forces, reel, limits):
    """`offsets` (pitch, roll, A_n, B_n) added to the static equilibrium (eq. P16) at t = 0."""
    from ..control import AbstractFeedbackLaw, ClosedLoopModel
    from ..models.modal import AerodynamicDrag, ModalModel

    if isinstance(law, AbstractFeedbackLaw):
        model = ClosedLoopModel(system, orbit, law, forces, reel, limits)
    else:
        model = ModalModel(system, orbit, law, forces)
    guess = 0.0
    if forces and isinstance(forces[0], AerodynamicDrag):
        from ..reference import reference_state

        guess = float(reference_state(system, orbit, forces[0], float(law.initial_length)).pitch)
    equilibrium = _static_equilibrium(model, guess)
    residual = float(equilibrium.residual)
    # Converged roots leave ~1e-14 (3e-14 for the Fig. 4 tether at N = 4); 1e-9
    # separates them from a Newton iteration that wandered (no equilibrium near the
    # straight tether's).
    if not np.isfinite(residual) or residual > 1e-9:
        raise MissionError(
            "initial_state.start_at_equilibrium: no static equilibrium found near the "
            f"straight tether's (residual {residual:.3g}); the loads may lay the tether "
            "flat. Start from start_at_reference or a given pitch instead."
        )
    for name in ("pitch", "roll"):
        angle = float(getattr(equilibrium, name))
        if abs(angle) >= np.pi / 2:
            raise MissionError(
                f"initial_state.start_at_equilibrium: the equilibrium {name} is "
                f"{np.rad2deg(angle):.1f} deg, beyond the horizontal."
            )
    return eqx.tree_at(
        lambda s: (s.pitch, s.roll, s.strain, s.out_of_plane, s.in_plane),
        offsets,
        (
            equilibrium.pitch + offsets.pitch,
            equilibrium.roll + offsets.roll,
            equilibrium.strain,
            equilibrium.out_of_plane + offsets.out_of_plane,
            equilibrium.in_plane + offsets.in_plane,
        ),
        is_leaf=lambda x: x is None,
    )


def _prescribed_law(kind: str, law_table: dict, orbit: KeplerOrbit):
    """The prescribed law of type `kind` from the [law] keys (SI inside)."""
    initial = law_table["initial_length_km"] * 1e3
    if kind == "fixed":
        return FixedLength(initial)
    if kind == "chebyshev_rate":
        return ChebyshevRateLaw(
            initial,
            law_table["final_length_km"] * 1e3,
            law_table["deadline_s"],
            np.asarray(law_table["coefficients"], dtype=float),
            law_table["end_order"],
            start_order=law_table.get("start_order", 0),
        )
    if kind == "combination":
        return CombinationLaw(
            initial,
            law_table["rate_per_s"],
            law_table["first_switch_length_km"] * 1e3,
            law_table["second_switch_length_km"] * 1e3,
        )
    family = UniformLaw if kind == "uniform" else ExponentialLaw
    final = law_table["final_length_km"] * 1e3
    if "orbits_to_final" in law_table:
        return family.from_orbits(initial, final, law_table["orbits_to_final"], orbit.mean_motion)
    return family(initial, law_table["rate_per_s"], final)


def _law(kind: str, law_table: dict, orbit: KeplerOrbit, system: TetherSystem):
    """The [law]: a prescribed law, or a feedback law of `jaxtether.control`."""
    from ..control import AxialDamping, RuppTensionLaw, TrackingLaw

    if kind == "tracking":
        reference = _prescribed_law(law_table["reference"], law_table, orbit)
        damping = None
        if "axial_damping_ratio" in law_table:
            damping = AxialDamping(
                law_table["axial_damping_ratio"],
                system.axial_stiffness,
                system.subsatellite_mass,
            )
        gains = {
            name: law_table[name]
            for name in ("length_gain", "rate_gain", "pitch_gain", "pitch_rate_gain", "roll_gain")
            if name in law_table
        }
        return TrackingLaw(
            reference,
            orbit.mean_motion,
            reference_pitch=np.deg2rad(law_table.get("reference_pitch_deg", 0.0)),
            feedforward=law_table.get("feedforward_gain"),
            axial_damping=damping,
            **gains,
        )
    if kind == "rupp_tension":
        return RuppTensionLaw(
            system.subsatellite_mass,
            orbit.mean_motion,
            law_table["gains"],
            np.asarray(law_table["target_length_km"], dtype=float) * 1e3,
            law_table["initial_length_km"] * 1e3,
            law_table.get("initial_rate_m_per_s", 0.0),
            np.asarray(law_table.get("phase_end_orbits", []), dtype=float) * float(orbit.period),
        )
    return _prescribed_law(kind, law_table, orbit)


def _reel(table: dict):
    """The `Reel` and `ReelLimits` of the [reel] section (feedback laws only)."""
    from ..control import Reel, ReelLimits

    reel_table = table["reel"]
    reel = Reel(
        reel_table["effective_mass_kg"],
        reel_table["viscous_friction_N_s_per_m"],
        reel_table["coulomb_friction_N"],
        reel_table["coulomb_speed_m_per_s"],
    )
    limits = ReelLimits(
        max_speed=reel_table.get("max_speed_m_per_s", np.inf),
        max_acceleration=reel_table.get("max_acceleration_m_per_s2", np.inf),
        min_tension=reel_table["min_tension_N"],
        speed_time_constant=reel_table["speed_time_constant_s"],
        floor_mass=reel_table.get("floor_mass_kg", np.inf),
    )
    return reel, limits


def _msis_defaults() -> tuple[float, float, float]:
    from ..msis import (
        DEFAULT_HIGHEST_ALTITUDE_KM,
        DEFAULT_LOWEST_ALTITUDE_KM,
        DEFAULT_SPACING_KM,
    )

    return DEFAULT_LOWEST_ALTITUDE_KM, DEFAULT_HIGHEST_ALTITUDE_KM, DEFAULT_SPACING_KM


def msis_inputs(atmosphere_table: dict):
    """The `jaxtether.msis.MSISInputs` of an [atmosphere] table with model = "msis"."""
    from ..msis import MSISInputs

    lower, upper, spacing = _msis_defaults()
    date = _parse_date(atmosphere_table["date"])
    assert date is not None  # validated
    return MSISInputs(
        date=date,
        f107=float(atmosphere_table["f107_sfu"]),
        f107_average=float(atmosphere_table["f107a_sfu"]),
        ap=float(atmosphere_table["ap"]),
        latitude=float(atmosphere_table.get("latitude_deg", 0.0)),
        longitude=float(atmosphere_table.get("longitude_deg", 0.0)),
        lowest_altitude=float(atmosphere_table.get("grid_lower_altitude_km", lower)),
        highest_altitude=float(atmosphere_table.get("grid_upper_altitude_km", upper)),
        spacing=float(atmosphere_table.get("grid_spacing_km", spacing)),
    )


def atmosphere_metadata(table: dict) -> dict:
    """The [atmosphere] section as JSON-ready values, for the outputs' metadata; with
    model = "msis" also the NRLMSIS inputs as used (`MSISInputs.metadata`: UTC date,
    indices, place, grid, versions)."""
    section = dict(table["atmosphere"])
    if section["model"] == "msis":
        inputs = msis_inputs(section)
        section["date"] = inputs.utc.isoformat()
        section["msis"] = inputs.metadata()
    return section


def _damping(system_table: dict) -> tuple:
    """The tether's material damping (`system.damping_time_s` > 0), or none."""
    if system_table["damping_time_s"] == 0.0:
        return ()
    from ..models.modal.damping import MaterialDamping

    return (MaterialDamping(system_table["damping_time_s"]),)


def _forces(atmosphere_table: dict) -> tuple:
    """The drag force of the [atmosphere] section, or none."""
    from ..atmosphere import (
        ExponentialAtmosphere,
        PiecewiseExponentialAtmosphere,
        ScaledAtmosphere,
        fit_exponential,
    )
    from ..constants import EARTH_ROTATION_RATE
    from ..models.modal.drag import AerodynamicDrag

    model = atmosphere_table["model"]
    if model == "none":
        return ()
    if model == "table":
        atmosphere = PiecewiseExponentialAtmosphere.standard()
    elif model == "msis":
        from ..msis import msis_atmosphere

        try:
            atmosphere = msis_atmosphere(msis_inputs(atmosphere_table))
        except ImportError as error:
            raise MissionError(f"atmosphere.model = 'msis': {error}") from error
        except ValueError as error:
            raise MissionError(f"atmosphere: {error}") from error
    elif model == "exponential_fit":
        atmosphere = fit_exponential(
            PiecewiseExponentialAtmosphere.standard(),
            atmosphere_table["fit_lower_altitude_km"] * 1e3,
            atmosphere_table["fit_upper_altitude_km"] * 1e3,
        )
    else:
        atmosphere = ExponentialAtmosphere(
            atmosphere_table["reference_density_kg_per_m3"],
            atmosphere_table["scale_height_km"] * 1e3,
            atmosphere_table["reference_altitude_km"] * 1e3,
        )
    if atmosphere_table["density_scale"] != 1.0:
        atmosphere = ScaledAtmosphere(atmosphere, atmosphere_table["density_scale"])
    drag = AerodynamicDrag(
        atmosphere,
        tether_drag_coefficient=atmosphere_table["tether_drag_coefficient"],
        subsatellite_drag_coefficient=atmosphere_table["subsatellite_drag_coefficient"],
        rotation_rate=EARTH_ROTATION_RATE if atmosphere_table["rotating"] else 0.0,
        wind=atmosphere_table["wind"],
    )
    return (drag,)


def loads_mission(text: str) -> Mission:
    """Parse and validate a mission from TOML text."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise MissionError(f"mission: not valid TOML: {error}") from error
    return _build(validate(raw))


def with_overrides(mission: Mission, overrides: dict) -> Mission:
    """A copy of `mission` with `{"section.key": value}` replaced, re-validated."""
    table = {section: dict(values) for section, values in mission.table.items()}
    for path, value in overrides.items():
        section, key = path.split(".")
        table[section][key] = value
    return _build(validate(table))


def with_num_modes(mission: Mission, num_modes: int) -> Mission:
    """A copy of `mission` with `num_modes` sine modes per plane; the initial amplitudes
    follow, truncated or padded with zeros."""
    overrides: dict = {"system.num_modes": num_modes}
    for key in ("in_plane_m", "out_of_plane_m"):
        amplitudes = list(mission.table["initial_state"].get(key, []))
        if amplitudes:
            overrides[f"initial_state.{key}"] = (amplitudes + [0.0] * num_modes)[:num_modes]
    return with_overrides(mission, overrides)


def shipped_names() -> list[str]:
    """The names of the missions shipped in `jaxtether/missions/` (the paper's cases)."""
    folder = importlib.resources.files("jaxtether") / "missions"
    return sorted(
        p.name.removesuffix(".toml") for p in folder.iterdir() if p.name.endswith(".toml")
    )


def shipped_mission(name: str) -> Mission:
    """The shipped mission `name` (see `shipped_names`)."""
    if name not in shipped_names():
        raise MissionError(f"unknown case {name!r}; known cases: {', '.join(shipped_names())}")
    return loads_mission(
        (importlib.resources.files("jaxtether") / "missions" / f"{name}.toml").read_text()
    )


def load_mission(path) -> Mission:
    """Parse and validate a mission file."""
    path = pathlib.Path(path)
    try:
        data = path.read_bytes()
    except OSError as error:
        raise MissionError(f"{path}: cannot read the mission file ({error.strerror})") from error
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise MissionError(
            f"mission: not UTF-8 text (byte {error.start} is {data[error.start]:#04x}); "
            "save the file as UTF-8, as TOML requires"
        ) from error
    return loads_mission(text)


def resolve_mission(reference: str, relative_to=None) -> Mission:
    """The mission a job config names by its top-level `mission = "..."` key.

    `reference` is a path to a mission file, relative to the directory of the config file
    `relative_to` (or to the working directory when `relative_to` is None), or the name of
    a shipped case (`"fig2a"`, see `shipped_names()`). A path is tried first, so a
    user's own `fig2a.toml` beside the config wins over the shipped case of that name.
    """
    if not isinstance(reference, str) or not reference:
        raise MissionError(
            f"mission = {reference!r}: give the path of a mission file (relative to the "
            "config file) or the name of a shipped case"
        )
    base = pathlib.Path(relative_to).parent if relative_to is not None else pathlib.Path()
    path = base / reference
    if path.is_file():
        return load_mission(path)
    if reference in shipped_names():
        return shipped_mission(reference)
    raise MissionError(
        f"mission = {reference!r}: no file {path} and no shipped case of that name "
        f"(shipped cases: {', '.join(shipped_names())})"
    )


def dumps_mission(mission: Mission) -> str:
    """The mission's normalised table as TOML (defaults written out)."""
    return tomli_w.dumps(mission.table)


def save_mission(mission: Mission, path) -> pathlib.Path:
    path = pathlib.Path(path)
    path.write_text(dumps_mission(mission))
    return path
