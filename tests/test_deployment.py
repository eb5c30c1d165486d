"""Deployment laws: eqs. (12), (14), (15)-(16) and their validation."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxtether as jt

OMEGA = 1.1779772273141492e-3  # mean motion of the 220 km circular orbit (rad/s)

LAWS = [
    jt.UniformLaw(1e3, 1e-4, 5e3),
    jt.UniformLaw(5e3, -2e-5, 1e3),
    jt.ExponentialLaw(1e3, 2e-4, 20e3),
    jt.ExponentialLaw(100e3, -1e-4, 4e3),
    jt.CombinationLaw(1e3, 5e-4, 10e3, 90e3),
    jt.CombinationLaw(100e3, -5e-4, 10e3, 4e3),
]


@pytest.mark.parametrize("law", LAWS, ids=lambda law: type(law).__name__)
def test_rates_are_derivatives_of_length(law):
    # L_dot and L_ddot given in closed form must equal the automatic derivatives of L(t)
    # away from the switches (round-off of a few ulps).
    switches = np.asarray(law.switch_times)
    times = np.linspace(1.0, 1.5 * switches[-1], 37)
    times = times[np.min(np.abs(times[:, None] - switches[None, :]), axis=1) > 1.0]
    for t in times:
        history = law(t)
        np.testing.assert_allclose(
            jax.grad(lambda s: law(s).length)(t), history.rate, rtol=1e-10, atol=1e-12
        )
        np.testing.assert_allclose(
            jax.grad(lambda s: law(s).rate)(t), history.acceleration, rtol=1e-10, atol=1e-14
        )


def test_combination_law_matches_reading_notes():
    law = jt.CombinationLaw(1e3, 5e-4, 10e3, 90e3)
    first, second = np.asarray(law.switch_times)
    # t1 = ln(L1/Li)/c and t2 = t1 + (L2 - L1)/(c L1), by eq. (15); exact arithmetic.
    np.testing.assert_allclose(first, np.log(10.0) / 5e-4, rtol=1e-14)
    np.testing.assert_allclose(second, first + 80e3 / 5.0, rtol=1e-14)
    for t in (first, second):
        before, after = law(t - 1e-6), law(t + 1e-6)
        # L and L_dot are continuous at the switches: across the 2e-6 s gap they change
        # by rate * 2e-6 s (1e-5 m) and acceleration * 2e-6 s (5e-9 m/s).
        np.testing.assert_allclose(before.length, after.length, atol=2e-5)
        np.testing.assert_allclose(before.rate, after.rate, atol=1e-8)
    np.testing.assert_allclose(law(first).length, 10e3, rtol=1e-12)
    np.testing.assert_allclose(law(second).length, 90e3, rtol=1e-12)
    # Third phase: L -> L1 + L2 with time constant 1/c; at t2 + 20/c it is within
    # L1 exp(-20) of the limit.
    late = law(second + 20.0 / 5e-4)
    np.testing.assert_allclose(late.length, 100e3, atol=10e3 * np.exp(-20) * 1.01)
    assert float(late.rate) > 0.0


def test_retrieval_combination_stays_positive():
    law = jt.CombinationLaw(100e3, -5e-4, 10e3, 4e3)
    lengths = jax.vmap(lambda t: law(t).length)(jnp.linspace(0.0, 2e5, 2001))
    assert np.all(np.diff(np.asarray(lengths)) <= 0.0)
    assert float(jnp.min(lengths)) > 0.0


@pytest.mark.parametrize("family", [jt.UniformLaw, jt.ExponentialLaw])
@pytest.mark.parametrize("initial, final", [(1e3, 20e3), (100e3, 4e3)])
def test_from_orbits_reaches_final_length_after_n_orbits(family, initial, final):
    # Eq. (14): the law built for n orbits reaches L_f at t = 2 pi n / Omega.
    law = family.from_orbits(initial, final, 2.5, OMEGA)
    duration = 2.5 * 2 * np.pi / OMEGA
    np.testing.assert_allclose(law.switch_times[0], duration, rtol=1e-12)
    np.testing.assert_allclose(law(duration).length, final, rtol=1e-12)
    assert float(law(duration + 100.0).rate) == 0.0


def test_law_is_differentiable_in_parameters():
    def length_at(params):
        rate, first, second = params
        return jt.CombinationLaw(1e3, rate, first, second)(15000.0).length

    params = jnp.array([5e-4, 10e3, 90e3])
    gradient = jax.grad(length_at)(params)
    steps = np.array([1e-9, 1e-2, 1e-2])
    for k in range(3):
        bump = jnp.zeros(3).at[k].set(steps[k])
        central = (length_at(params + bump) - length_at(params - bump)) / (2 * steps[k])
        # Smooth in each parameter inside a phase: central differences agree to 1e-6.
        np.testing.assert_allclose(gradient[k], central, rtol=1e-6)


def test_vmap_over_laws():
    rates = jnp.linspace(3e-4, 7e-4, 8)
    laws = jax.vmap(lambda c: jt.CombinationLaw(1e3, c, 10e3, 90e3))(rates)
    batched = jax.vmap(lambda law: law(10000.0).length)(laws)
    looped = [jt.CombinationLaw(1e3, c, 10e3, 90e3)(10000.0).length for c in rates]
    np.testing.assert_allclose(batched, np.array(looped), rtol=1e-14)


NAN = float("nan")


@pytest.mark.parametrize(
    "build, match",
    [
        (lambda: jt.UniformLaw(1e3, 0.0, 5e3), "rate = 0"),
        (lambda: jt.ExponentialLaw(1e3, 0.0, 5e3), "rate = 0"),
        (lambda: jt.CombinationLaw(1e3, 0.0, 10e3, 90e3), "rate = 0"),
        (lambda: jt.CombinationLaw(1e3, 5e-4, 90e3, 10e3), "L2 .* <= .*L1"),
        (lambda: jt.CombinationLaw(1e3, 5e-4, 10e3, 10e3), "L2 .* <= .*L1"),
        (lambda: jt.CombinationLaw(20e3, 5e-4, 10e3, 90e3), "initial_length < L1"),
        (lambda: jt.CombinationLaw(1e3, -5e-4, 10e3, 90e3), "retrieval"),
        (lambda: jt.UniformLaw(0.0, 1e-4, 5e3), "initial_length"),
        (lambda: jt.ExponentialLaw(-1e3, 1e-4, 5e3), "initial_length"),
        (lambda: jt.UniformLaw(5e3, -1e-4, 0.0), "passes through zero length"),
        (lambda: jt.UniformLaw(5e3, -1e-4, -2e3), "passes through zero length"),
        (lambda: jt.ExponentialLaw(1e3, -1e-4, 5e3), "never reaches"),
        (lambda: jt.UniformLaw(5e3, 1e-4, 1e3), "never reaches"),
        (lambda: jt.UniformLaw(1e3, NAN, 5e3), "rate"),
        (lambda: jt.CombinationLaw(1e3, 5e-4, NAN, 90e3), "first_switch_length"),
        (lambda: jt.FixedLength(NAN), "initial_length"),
    ],
)
def test_invalid_law_raises(build, match):
    with pytest.raises(ValueError, match=match):
        build()


def test_combination_law_gradient_finite_long_after_the_switches():
    # The inactive third-phase branch must not overflow: at t2 + 1e6 s, exp(c L1/L2 t)
    # of the retrieval branch would be exp(1e3) for this deployment.
    law_rate = 1e-2

    def length(rate):
        return jt.CombinationLaw(1e3, rate, 10e3, 90e3)(1e6).length

    assert np.isfinite(float(jax.grad(length)(law_rate)))
    np.testing.assert_allclose(length(law_rate), 100e3, rtol=1e-12)
