"""The closed-form equations of motion (`equations.py`) against the autodiff reference (eq. P12)."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxtether as jt
from jaxtether.models.modal.equations import closed_form_accelerations
from jaxtether.models.modal.lagrangian import kinematics

# Same equations by two routes (nested autodiff vs hand-written derivatives) that differ
# only in the order of floating-point operations; measured: a few 1e-15.
VALUE_RTOL = 1e-12
# Derivatives of those routes: one more level of round-off on terms of different size.
DERIVATIVE_RTOL = 1e-10

ORBIT = jt.KeplerOrbit.circular(220e3)
# Fig. 2(a)'s combination law; at t = 3000 s it is in its exponential phase, with
# L_dot = c L and L_ddot = c^2 L both nonzero.
LAW = jt.CombinationLaw(1e3, 5e-4, 10e3, 90e3)
TIMES = (0.0, 3000.0, 9000.0)


def _model(num_modes, orbit=ORBIT, law=LAW, forces=(), **system):
    return jt.ModalModel(
        jt.TetherSystem.shuttle_subsatellite(num_modes=num_modes, **system), orbit, law, forces
    )


def _random_state(num_modes, seed=0):
    rng = np.random.default_rng(seed)
    n = 3 + 2 * num_modes
    q = rng.normal(size=n) * np.r_[0.3, 0.2, 1e-4, np.full(2 * num_modes, 5.0)]
    qdot = rng.normal(size=n) * np.r_[1e-3, 1e-3, 1e-6, np.full(2 * num_modes, 0.05)]
    return jnp.asarray(q), jnp.asarray(qdot)


_reference = eqx.filter_jit(lambda model, t, q, qdot: model.reference_accelerations(t, q, qdot))
_fast = eqx.filter_jit(closed_form_accelerations)


def _relative_error(model, fast, reference):
    """Norm-wise relative difference, in plain and in the integrator's scaled units.

    The scaled norm (q_ddot / s, docs/physics.md "State scaling") keeps the strain, of
    order 1e-3 smaller, from hiding behind the angles and the metres.
    """
    scales = model.scales
    plain = jnp.linalg.norm(fast - reference) / jnp.linalg.norm(reference)
    scaled = jnp.linalg.norm((fast - reference) / scales) / jnp.linalg.norm(reference / scales)
    return max(float(plain), float(scaled))


def _assert_matches(model, t, q, qdot, what):
    # t as an array: a Python float would be static under filter_jit (one compile per t).
    t = jnp.asarray(t)
    reference = _reference(model, t, q, qdot)
    fast = _fast(model, t, q, qdot)
    error = _relative_error(model, fast, reference)
    assert error < VALUE_RTOL, f"q_ddot differs by {error:.2e} relative ({what}, t = {t})"


@pytest.mark.parametrize("num_modes", [0, 1, 4, 8])
def test_matches_reference_during_deployment(num_modes):
    model = _model(num_modes)
    for seed, t in enumerate(TIMES):
        q, qdot = _random_state(num_modes, seed)
        _assert_matches(model, t, q, qdot, f"N = {num_modes}")
    # The deployment really is on: the explicit time dependence of eq. (P12) is tested.
    history = LAW(3000.0)
    assert float(history.rate) > 0.0 and float(history.acceleration) > 0.0


def test_matches_reference_in_eccentric_orbit():
    # R0 and theta_dot vary (R0_dot, theta_ddot nonzero), during deployment. Same model
    # structure as the N = 4 case above, so the compiled functions are reused.
    orbit = jt.KeplerOrbit.from_perigee_altitude(220e3, 0.1)
    model = _model(4, orbit=orbit)
    for seed, t in enumerate((500.0, 2000.0, 4000.0)):
        q, qdot = _random_state(4, seed)
        state = orbit.state(t)
        assert abs(float(state.radius_rate)) > 1.0
        _assert_matches(model, t, q, qdot, "eccentric orbit")


def test_matches_reference_during_retrieval():
    # L_dot < 0; the uniform law has L_ddot = 0, so this also covers that special case.
    model = _model(1, law=jt.UniformLaw(20e3, -2e-4, 2e3))
    q, qdot = _random_state(1, seed=7)
    _assert_matches(model, 100.0, q, qdot, "retrieval")


def test_matches_reference_with_slack_nodes():
    # tension_only with a compressed mean strain: the transverse slopes keep some nodes
    # taut while the rest go slack (e < 0 clipped to 0, eq. P10).
    model = _model(4, tension_only=True)
    t = 3000.0
    q, qdot = _random_state(4, seed=11)
    values = model.prescribed(t)[0]
    # The strain at which half the nodes are slack: the median local strain at epsilon = 0.
    unstrained = kinematics(model.system, q.at[2].set(0.0), qdot, values).strain_local
    q = q.at[2].set(-jnp.median(unstrained))
    slack = np.asarray(kinematics(model.system, q, qdot, values).strain_local < 0.0)
    assert slack.any() and not slack.all(), "the state should be partly slack"
    _assert_matches(model, t, q, qdot, "tension_only, partly slack")


@pytest.mark.parametrize("num_modes", [1, 4])
def test_matches_reference_with_drag(num_modes):
    # External generalised forces enter both routes through model.generalised_force, but
    # the closed form hands the drag the positions and velocities it found itself
    # (forces.PointKinematics) while the reference lets the drag evaluate its own
    # kinematics (lagrangian.kinematics): this checks the two agree. The air is made 1e6
    # times denser, so that the drag moves q_ddot by a large fraction (asserted) and an
    # error in the shared kinematics could not hide below the tolerance.
    drag = jt.AerodynamicDrag(
        jt.ScaledAtmosphere(jt.PiecewiseExponentialAtmosphere.standard(), 1e6)
    )
    model = _model(num_modes, forces=(drag,))
    q, qdot = _random_state(num_modes, seed=5)
    t = jnp.asarray(3000.0)
    undragged = _fast(_model(num_modes), t, q, qdot)
    dragged = _fast(model, t, q, qdot)
    assert _relative_error(model, dragged, undragged) > 0.1, "the drag should matter here"
    _assert_matches(model, t, q, qdot, "aerodynamic drag")


def test_quadrature_points_override():
    # A coarse quadrature makes the Gram matrix of the modes differ from the identity;
    # the closed form must follow the same quadrature, not the exact integrals.
    model = _model(4, quadrature_points=12)
    q, qdot = _random_state(4, seed=2)
    _assert_matches(model, 3000.0, q, qdot, "12 quadrature points")


def _derivative_error(model, tangent_reference, tangent_fast):
    return _relative_error(model, tangent_fast, tangent_reference)


def test_jvp_matches_reference():
    # Forward-mode derivatives in the coordinates and rates, and in the deployment rate c
    # of the combination law (through L, L_dot, L_ddot: eq. P12's explicit time
    # dependence), the derivative an optimiser of the law takes. One compiled function
    # for both, as compiling the reference's derivatives dominates this test's time.
    num_modes = 2
    model = _model(num_modes)
    t = jnp.asarray(3000.0)
    q, qdot = _random_state(num_modes, seed=3)
    dq, dqdot = _random_state(num_modes, seed=4)

    def reference(m, t_, q_, qdot_):
        return m.reference_accelerations(t_, q_, qdot_)

    @eqx.filter_jit
    def tangents(model, t, q, qdot):
        def in_state(accelerations):
            return jax.jvp(
                lambda q_, qdot_: accelerations(model, t, q_, qdot_), (q, qdot), (dq, dqdot)
            )[1]

        def in_rate(accelerations):
            def of_rate(rate):
                changed = eqx.tree_at(lambda m: m.law.rate, model, rate)
                return accelerations(changed, t, q, qdot)

            rate = model.law.rate
            return jax.jvp(of_rate, (rate,), (jnp.ones_like(rate),))[1]

        return {
            "coordinates": (in_state(reference), in_state(closed_form_accelerations)),
            "law rate": (in_rate(reference), in_rate(closed_form_accelerations)),
        }

    for name, (expected, fast) in tangents(model, t, q, qdot).items():
        assert float(jnp.linalg.norm(expected)) > 0.0
        error = _derivative_error(model, expected, fast)
        assert error < DERIVATIVE_RTOL, f"jvp in the {name} differs by {error:.2e}"


@pytest.mark.slow  # reverse mode through the reference's nested autodiff: ~20 s to compile
def test_reverse_mode_gradient_matches_reference():
    # jax.grad of a scalar of the accelerations, as a gradient-based optimiser uses it.
    num_modes = 1
    model = _model(num_modes)
    t = 3000.0
    q, qdot = _random_state(num_modes, seed=8)
    weights = jnp.asarray(np.random.default_rng(9).normal(size=q.shape)) / model.scales

    @eqx.filter_jit
    def gradients(model, q, qdot):
        def reference(q_):
            return weights @ model.reference_accelerations(t, q_, qdot)

        def fast(q_):
            return weights @ closed_form_accelerations(model, t, q_, qdot)

        return jax.grad(reference)(q), jax.grad(fast)(q)

    reference, fast = gradients(model, q, qdot)
    error = float(jnp.linalg.norm(fast - reference) / jnp.linalg.norm(reference))
    assert error < DERIVATIVE_RTOL, f"grad differs by {error:.2e}"


def test_vmap_and_vector_field():
    # ROUNDOFF-level agreement: batching only reorders floating-point operations.
    num_modes = 2
    model = _model(num_modes)
    states = [_random_state(num_modes, seed) for seed in range(4)]
    times = jnp.asarray([0.0, 1000.0, 3000.0, 9000.0])
    ys = jnp.stack([model.pack(q, qdot) for q, qdot in states])

    def vector_field(model, t, y):
        return model.vector_field(t, y)  # the closed form (ModalModel.accelerations)

    batched = eqx.filter_jit(jax.vmap(vector_field, in_axes=(None, 0, 0)))(model, times, ys)
    # Each sample against the unbatched fast vector field (the route itself is checked
    # against the reference in the tests above).
    single = eqx.filter_jit(vector_field)
    for t, y, row in zip(times, ys, batched):
        expected = single(model, t, y)
        error = float(jnp.linalg.norm(row - expected) / jnp.linalg.norm(expected))
        assert error < VALUE_RTOL, f"vmapped vector field differs by {error:.2e} at t = {t}"
