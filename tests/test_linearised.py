"""The linearised comparison mode against the nonlinear model."""

import numpy as np
import pytest

import jaxtether as jt

ORBIT = jt.KeplerOrbit.circular(220e3)
SYSTEM = jt.TetherSystem.shuttle_subsatellite(num_modes=1)
LAW = jt.FixedLength(10e3)


def _difference(amplitude_deg):
    state = jt.TetherState(1, pitch=np.deg2rad(amplitude_deg), roll=np.deg2rad(amplitude_deg))
    options = dict(orbits=1.0, rtol=1e-10, atol=1e-10, num_saves=400)
    nonlinear = jt.simulate(SYSTEM, ORBIT, LAW, state, **options)
    linear = jt.simulate(SYSTEM, ORBIT, LAW, state, equations="linearised", **options)
    pitch = np.max(np.abs(np.asarray(nonlinear.pitch) - np.asarray(linear.pitch)))
    roll = np.max(np.abs(np.asarray(nonlinear.roll) - np.asarray(linear.roll)))
    return pitch, roll, linear


def test_linearised_agrees_to_second_order_in_amplitude():
    small_pitch, small_roll, linear = _difference(1.0)
    large_pitch, large_roll, _ = _difference(2.0)
    # The neglected terms are at least quadratic in the amplitude (the pitch-roll
    # coupling 2 Omega sin(roll) roll_rate is quadratic, the pitch's own nonlinearity
    # cubic), so doubling the amplitude multiplies the difference by at least ~4:
    # 3.5 leaves room for the mix. The integration error (1e-10) is far below both.
    assert large_pitch / small_pitch > 3.5, (small_pitch, large_pitch)
    assert large_roll / small_roll > 3.5, (small_roll, large_roll)
    # And it is small: the neglected terms relative to the kept ones are of order the
    # amplitude itself (1.7e-2 rad) times order-one coefficients; measured 0.8 %.
    assert small_pitch < 2e-2 * np.deg2rad(1.0)
    assert linear.succeeded


def test_unknown_equations_rejected():
    with pytest.raises(ValueError, match="equations"):
        jt.simulate(SYSTEM, ORBIT, LAW, duration=10.0, equations="quadratic")
