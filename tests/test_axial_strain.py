"""The quasi-static non-uniform axial strain (docs/physics.md, eqs. P20-P23)."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import jaxtether as jt
from jaxtether import io
from jaxtether.atmosphere import ExponentialAtmosphere
from jaxtether.models.modal.equations import (
    closed_form_accelerations,
    closed_form_axial_amplitudes,
)
from jaxtether.reference import reference_state
from jaxtether.validation import solve_static_drag

ORBIT = jt.KeplerOrbit.circular(220e3)
# Fig. 2(a)'s combination law; at t = 3000 s in its exponential phase (L_dot, L_ddot > 0).
LAW = jt.CombinationLaw(1e3, 5e-4, 10e3, 90e3)
# Fig. 2(c)'s eq. (6b) air (docs/drag.md, section 8).
AIR = ExponentialAtmosphere(2.283e-8, 10.83e3, 120e3)
# Two routes to the same numbers (hand-written derivatives against nested automatic
# differentiation of the extended Lagrangian, eq. P22), differing in the order of the
# floating-point operations only; measured 1e-16 to 1e-15.
VALUE_RTOL = 1e-12


def _system(num_modes, **options):
    return jt.TetherSystem.shuttle_subsatellite(
        num_modes=num_modes, axial_strain="quasi-static", **options
    )


def _random_state(num_modes, seed):
    rng = np.random.default_rng(seed)
    n = 3 + 2 * num_modes
    q = rng.normal(size=n) * np.r_[0.3, 0.2, 1e-4, np.full(2 * num_modes, 5.0)]
    qdot = rng.normal(size=n) * np.r_[1e-3, 1e-3, 1e-6, np.full(2 * num_modes, 0.05)]
    return jnp.asarray(q), jnp.asarray(qdot)


@eqx.filter_jit
def _both_routes(model, t, q, qdot):
    return (
        closed_form_accelerations(model, t, q, qdot),
        model.reference_accelerations(t, q, qdot),
        closed_form_axial_amplitudes(model, t, q, qdot),
        model.reference_axial_amplitudes(t, q, qdot),
    )


def _relative(a, b):
    return float(jnp.linalg.norm(a - b) / jnp.linalg.norm(b))


@pytest.mark.parametrize(
    "num_modes, forces, options",
    [
        (4, (), {}),
        # Drag and the Kelvin-Voigt tension load the shapes too (Q_C of eq. P22), and a
        # tension-only tether clips the strain the iteration (P23) works on.
        (2, "drag and damping", {"tension_only": True}),
    ],
    ids=["N=4", "N=2, drag, damping, tension-only"],
)
def test_closed_form_matches_the_extended_lagrangian(num_modes, forces, options):
    if forces:
        forces = (jt.AerodynamicDrag(AIR), jt.MaterialDamping(0.5))
    model = jt.ModalModel(_system(num_modes, **options), ORBIT, LAW, forces)
    for seed, t in enumerate((0.0, 3000.0)):
        q, qdot = _random_state(num_modes, seed)
        fast, reference, axial, axial_reference = _both_routes(model, jnp.asarray(t), q, qdot)
        # Scaled units (docs/physics.md, state scaling): the strain row is not hidden.
        scales = model.scales
        assert _relative(fast / scales, reference / scales) < VALUE_RTOL
        assert _relative(axial, axial_reference) < VALUE_RTOL
        # The shapes carry a real load: amplitudes of metres (strain 1e-4 over the tether).
        assert float(jnp.max(jnp.abs(axial))) > 0.1


def _equilibrium(system, length, drag):
    """The modal static equilibrium (eq. P16) at a fixed length and its end tensions."""
    forces = (drag,) if drag is not None else ()
    model = jt.ModalModel(system, ORBIT, jt.FixedLength(length), forces)
    guess = 0.0 if drag is None else float(reference_state(system, ORBIT, drag, length).pitch)
    root = model.static_equilibrium(0.0, guess)
    assert float(root.residual) < 1e-9
    n = system.num_coordinates
    q = jnp.concatenate(
        [jnp.stack([root.pitch, root.roll, root.strain]), root.out_of_plane, root.in_plane]
    )
    tension_shuttle, tension_subsatellite = model.end_tensions(0.0, q, jnp.zeros(n))
    xi = np.linspace(0.0, 1.0, 4001)
    modes = np.arange(1, system.num_modes + 1)
    bow = np.sqrt(2.0) * np.sin(np.pi * np.outer(xi, modes)) @ np.asarray(root.in_plane)
    return float(tension_shuttle), float(tension_subsatellite), float(np.max(np.abs(bow)))


def test_tidal_tension_of_a_straight_tether():
    # 20 km at rest, no drag: the string's boundary-value solution (docs/drag.md, D17-D22;
    # an independent SciPy shooting solution) has T_A - T_B = (3/2) rho Omega^2 L^2 of
    # the tide (1.25 N, 9 % of the tension). The shapes P_1, P_2 span that parabola and
    # P_3 the O(L / R) remainder, so the quasi-static strain gives both end tensions to
    # the BVP's own accuracy (measured 2e-5 relative); 1e-3 is a tenth of the tidal
    # variation's 1 % and 30x below the uniform strain's error, checked to be there.
    length = 20e3
    exact = solve_static_drag(_system(4), ORBIT, None, length, rtol=1e-10)
    shuttle, subsatellite, _ = _equilibrium(_system(4), length, None)
    assert shuttle == pytest.approx(exact.tension_shuttle, rel=1e-3)
    assert subsatellite == pytest.approx(exact.tension_subsatellite, rel=1e-3)
    uniform = jt.TetherSystem.shuttle_subsatellite(num_modes=4)
    shuttle_uniform, subsatellite_uniform, _ = _equilibrium(uniform, length, None)
    assert abs(shuttle_uniform / exact.tension_shuttle - 1.0) > 0.02
    assert abs(subsatellite_uniform / exact.tension_subsatellite - 1.0) > 0.05


def test_drag_bow_and_end_tensions_at_100_km():
    # Issue 15's static targets at the Fig. 2(c) 100 km tether in the Fig. 2(c) air:
    # largest deflection from the chord within 5 % of the string's BVP, end tensions
    # within 1 % (measured at N = 4: +2.3 %, -0.2 %, -0.9 %; the uniform strain: -33 %,
    # -17 %, +98 %, docs/drag.md section 10).
    length = 100e3
    drag = jt.AerodynamicDrag(AIR)
    exact = solve_static_drag(_system(4), ORBIT, drag, length)
    shuttle, subsatellite, bow = _equilibrium(_system(4), length, drag)
    assert bow == pytest.approx(exact.max_deflection, rel=0.05)
    assert shuttle == pytest.approx(exact.tension_shuttle, rel=0.01)
    assert subsatellite == pytest.approx(exact.tension_subsatellite, rel=0.01)


def test_mission_key_and_bad_values():
    text = io.dumps_mission(io.shipped_mission("fig2a"))
    assert 'axial_strain = "uniform"' in text  # the paper's model, written out
    text = text.replace('axial_strain = "uniform"', 'axial_strain = "quasi-static"')
    mission = io.loads_mission(text)
    assert mission.system.axial_strain == "quasi-static"
    assert mission.system.axial_shapes == 2 * 4 + 3
    assert io.loads_mission(io.dumps_mission(mission)).table == mission.table
    with pytest.raises(io.MissionError, match="system.axial_strain"):
        io.loads_mission(text.replace('"quasi-static"', '"linear"'))
    with pytest.raises(ValueError, match="axial_strain"):
        jt.TetherSystem.shuttle_subsatellite(axial_strain="varying")
