"""NRLMSIS 2.1 through `pymsis`, tabulated once into a differentiable profile (eq. D16).

NRLMSIS (Emmert et al. 2021, "NRLMSIS 2.0: A whole-atmosphere empirical model of
temperature and neutral species densities", Earth and Space Science 8, e2020EA001321;
version 2.1 adds NO) gives the total mass density as a function of date and time,
geodetic latitude, longitude and altitude, and the solar (F10.7) and geomagnetic (Ap)
indices. The Fortran model cannot be traced by JAX, so `msis_atmosphere` calls it once,
on a uniform altitude grid at one place and time, and returns a `TabulatedAtmosphere`:
$\\ln\\rho$ and its altitude slope at the nodes, cubic Hermite in between. A simulation
then sees a density that depends on the geodetic altitude only (as the other models of
`jaxtether.atmosphere`), frozen at the chosen date, latitude and longitude: the day-night
and latitude variation along the orbit is not followed (docs/drag.md, section 2).

`pymsis` is an optional dependency (`pip install "jaxtether[msis]"`). The indices are
always passed explicitly: without them `pymsis` would download the space-weather
history.
"""

import dataclasses
import datetime

import numpy as np

from .atmosphere import TabulatedAtmosphere

MSIS_VERSION = 2.1
"""The NRLMSIS version `msis_atmosphere` asks `pymsis` for."""

# The uniform grid of the default profile (km): the lowest tether altitude of the
# paper's cases is ~120 km; 1000 km is the top of the other standard table. At 1 km
# spacing the cubic Hermite interpolant of ln(rho) is within 1e-5 of NRLMSIS between
# the nodes (tests/test_atmosphere.py measures it at random altitudes).
DEFAULT_LOWEST_ALTITUDE_KM = 80.0
DEFAULT_HIGHEST_ALTITUDE_KM = 1000.0
DEFAULT_SPACING_KM = 1.0


@dataclasses.dataclass(frozen=True)
class MSISInputs:
    """What NRLMSIS is evaluated for: time, place, indices and the altitude grid.

    **Fields:**

    - `date`: UTC date and time (`datetime.datetime`; a time-zone-aware one is converted
      to UTC).
    - `f107`: daily 10.7 cm solar radio flux of the previous day (sfu,
      1e-22 W m^-2 Hz^-1), 50..400.
    - `f107_average`: its 81-day running mean centred on the date (sfu), 50..400.
    - `ap`: daily planetary geomagnetic index Ap, 0..400 (used for all seven of
      NRLMSIS's ap inputs, with the daily-Ap switch).
    - `latitude`: geodetic latitude (deg), -90..90; `longitude`: (deg), -180..360.
    - `lowest_altitude`, `highest_altitude`, `spacing`: the grid (km); at least 3
      nodes, lowest >= 0 km.
    """

    date: datetime.datetime
    f107: float
    f107_average: float
    ap: float
    latitude: float = 0.0
    longitude: float = 0.0
    lowest_altitude: float = DEFAULT_LOWEST_ALTITUDE_KM
    highest_altitude: float = DEFAULT_HIGHEST_ALTITUDE_KM
    spacing: float = DEFAULT_SPACING_KM

    def __post_init__(self):
        if not isinstance(self.date, datetime.datetime):
            raise ValueError(
                f"date = {self.date!r}: give a datetime.datetime (UTC), e.g. "
                "datetime.datetime(2019, 12, 15, 12)"
            )
        ranges = {
            "f107": (50.0, 400.0, "sfu"),
            "f107_average": (50.0, 400.0, "sfu"),
            "ap": (0.0, 400.0, ""),
            "latitude": (-90.0, 90.0, "deg"),
            "longitude": (-180.0, 360.0, "deg"),
        }
        for name, (low, high, unit) in ranges.items():
            value = getattr(self, name)
            if not (np.isfinite(value) and low <= value <= high):
                raise ValueError(
                    f"{name} = {value!r}: out of range; give {low:g} .. {high:g} {unit}".rstrip()
                )
        if not (np.isfinite(self.lowest_altitude) and self.lowest_altitude >= 0):
            raise ValueError(f"lowest_altitude = {self.lowest_altitude!r} km: give >= 0 km")
        if not (np.isfinite(self.spacing) and self.spacing > 0):
            raise ValueError(f"spacing = {self.spacing!r} km: give a spacing > 0 km")
        if not (
            np.isfinite(self.highest_altitude)
            and self.highest_altitude >= self.lowest_altitude + 2 * self.spacing
        ):
            raise ValueError(
                f"highest_altitude = {self.highest_altitude!r} km: give at least "
                f"lowest_altitude + 2 spacing = {self.lowest_altitude + 2 * self.spacing:g} km "
                "(3 nodes)"
            )

    @property
    def utc(self) -> datetime.datetime:
        """`date` in UTC, without time zone."""
        if self.date.tzinfo is None:
            return self.date
        return self.date.astimezone(datetime.UTC).replace(tzinfo=None)

    def grid_km(self) -> np.ndarray:
        """The altitude nodes (km): uniform from `lowest_altitude`, up to and including
        the last node not above `highest_altitude` (to round-off)."""
        count = int(np.floor((self.highest_altitude - self.lowest_altitude) / self.spacing + 1e-9))
        return self.lowest_altitude + self.spacing * np.arange(count + 1)

    def metadata(self) -> dict:
        """The inputs as JSON-ready numbers and strings, with the model and its version."""
        import pymsis

        return {
            "model": "NRLMSIS",
            "msis_version": MSIS_VERSION,
            "pymsis_version": pymsis.__version__,
            "date_utc": self.utc.isoformat(),
            "f107_sfu": float(self.f107),
            "f107a_sfu": float(self.f107_average),
            "ap": float(self.ap),
            "latitude_deg": float(self.latitude),
            "longitude_deg": float(self.longitude),
            "grid_lower_altitude_km": float(self.lowest_altitude),
            "grid_upper_altitude_km": float(self.grid_km()[-1]),
            "grid_spacing_km": float(self.spacing),
        }


def _require_pymsis():
    try:
        import pymsis
    except ImportError as error:
        raise ImportError(
            "the NRLMSIS atmosphere needs the optional package pymsis; install it with "
            "pip install 'jaxtether[msis]' (or pip install pymsis)"
        ) from error
    return pymsis


def msis_density(inputs: MSISInputs, altitudes_km) -> np.ndarray:
    """NRLMSIS total mass density (kg/m^3) at geodetic `altitudes_km` (km), straight
    from `pymsis`, for the time, place and indices of `inputs` (no interpolation)."""
    pymsis = _require_pymsis()
    altitudes_km = np.atleast_1d(np.asarray(altitudes_km, dtype=float))
    output = pymsis.calculate(
        np.datetime64(inputs.utc, "s"),
        inputs.longitude,
        inputs.latitude,
        altitudes_km,
        f107s=[inputs.f107],
        f107as=[inputs.f107_average],
        aps=[[inputs.ap] * 7],
        version=MSIS_VERSION,
        # Switch 9 = 1: the daily Ap alone (the 3-hourly history is not given).
        geomagnetic_activity=1,
    )
    return np.asarray(output[..., pymsis.Variable.MASS_DENSITY], dtype=float).reshape(
        altitudes_km.shape
    )


def msis_atmosphere(inputs: MSISInputs) -> TabulatedAtmosphere:
    """The NRLMSIS density of `inputs` on its grid, as a `TabulatedAtmosphere` (eq. D16).

    The slopes $\\mathrm{d}\\ln\\rho/\\mathrm{d}h$ at the nodes are the second-order
    finite differences of the tabulated $\\ln\\rho$ (one-sided at the ends).

    **Raises:** `ImportError` naming the extra if `pymsis` is missing; `ValueError` if
    NRLMSIS returns a non-positive or non-finite density.
    """
    grid = inputs.grid_km()
    density = msis_density(inputs, grid)
    if not np.all(np.isfinite(density) & (density > 0)):
        raise ValueError(
            f"NRLMSIS returned a non-positive or non-finite density on the grid "
            f"{grid[0]:g}..{grid[-1]:g} km; check the inputs {inputs.metadata()}"
        )
    return TabulatedAtmosphere(
        lowest_altitude=grid[0] * 1e3,
        altitude_spacing=inputs.spacing * 1e3,
        log_densities=np.log(density),
    )
