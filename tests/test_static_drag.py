"""The static drag equilibrium of a string (docs/drag.md, section 10, eqs. D17-D22)."""

import numpy as np
import pytest

import jaxtether as jt
from jaxtether.atmosphere import ExponentialAtmosphere, ScaledAtmosphere
from jaxtether.models.modal.drag import AerodynamicDrag
from jaxtether.validation import solve_static_drag

SYSTEM = jt.TetherSystem.shuttle_subsatellite(num_modes=4)
ORBIT = jt.KeplerOrbit.circular(220e3)
# Fig. 2(c)'s eq. (6b) fit, docs/drag.md section 8.
AIR = ExponentialAtmosphere(2.283e-8, 10.83e3, 120e3)


def test_without_drag_the_string_hangs_straight_with_the_tidal_tension():
    length = 20e3
    solution = solve_static_drag(SYSTEM, ORBIT, None, length, rtol=1e-10)
    rate_squared = float(ORBIT.mean_motion) ** 2
    mass, line_density = float(SYSTEM.subsatellite_mass), float(SYSTEM.line_density)
    # Symmetry: nothing pushes along the track.
    assert abs(solution.pitch) < 1e-12 and solution.max_deflection < 1e-6
    # Hill's linear tide: T_B = 3 Omega^2 m_b |Y_B| (Y_B below S) and
    # T_A - T_B = (3/2) rho Omega^2 L^2 (the Shuttle is 16 m above S). The exact gravity
    # and the stretch change these by O(L / R) = 3e-3 and O(e) = 3e-4: 5e-3 bounds both.
    depth = -solution.position[0, 0]
    assert solution.shuttle_position[0] + depth > length  # stretched
    assert np.isclose(solution.tension_subsatellite, 3 * rate_squared * mass * depth, rtol=5e-3)
    assert np.isclose(
        solution.tension_shuttle - solution.tension_subsatellite,
        1.5 * line_density * rate_squared * length**2,
        rtol=5e-3,
    )
    # The centre-of-mass condition places the Shuttle (eq. D21) to round-off.
    assert solution.residual < 1e-6


def test_weak_drag_bows_the_string_in_proportion_and_trails_it():
    # Linear response: with the density scaled by 1/4 the along-track load, the chord's
    # trail angle and the bow scale by 1/4 to first order; the quadratic remainder is of
    # the order of the pitch itself (~1e-3 rad at 20 km), so 1 % bounds it.
    length = 20e3
    full = solve_static_drag(SYSTEM, ORBIT, AerodynamicDrag(AIR), length, rtol=1e-10)
    weak = solve_static_drag(
        SYSTEM, ORBIT, AerodynamicDrag(ScaledAtmosphere(AIR, 0.25)), length, rtol=1e-10
    )
    assert full.pitch > 0  # the subsatellite trails
    assert full.max_deflection > 0.5
    assert np.isclose(weak.pitch, 0.25 * full.pitch, rtol=1e-2)
    assert np.isclose(weak.max_deflection, 0.25 * full.max_deflection, rtol=1e-2)
    # Drag along the track barely changes the tidal tension (second order): 1e-4.
    assert np.isclose(weak.tension_shuttle, full.tension_shuttle, rtol=1e-4)


def test_static_drag_rejects_an_orbit_it_does_not_model():
    with pytest.raises(ValueError, match="circular equatorial"):
        solve_static_drag(SYSTEM, jt.KeplerOrbit.circular(220e3, inclination=0.5), None, 1e4)
