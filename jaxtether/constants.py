"""Earth constants, in SI units, from one cited standard.

All values are those of the World Geodetic System 1984 (WGS-84), as defined in
NIMA Technical Report TR8350.2, "Department of Defense World Geodetic System 1984",
third edition (2000), table 3.1 (defining parameters) and table 3.5 (the rotation rate
used for the rotating atmosphere).
"""

EARTH_GRAVITATIONAL_PARAMETER = 3.986004418e14
"""$\\mu_E$, Earth's gravitational parameter including the atmosphere (m^3/s^2)."""

EARTH_EQUATORIAL_RADIUS = 6378137.0
"""Semi-major axis of the WGS-84 ellipsoid (m)."""

EARTH_FLATTENING = 1.0 / 298.257223563
"""Flattening $f = (a - b) / a$ of the WGS-84 ellipsoid (dimensionless)."""

EARTH_ROTATION_RATE = 7.292115e-5
"""$\\sigma$, Earth's mean angular velocity, and that of the co-rotating air (rad/s)."""
