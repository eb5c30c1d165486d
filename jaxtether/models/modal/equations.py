"""The modal model's equations of motion (eq. P12) in closed form.

`ModalModel.accelerations` obtains (P12) by nested automatic differentiation of the
Lagrangian (P11); it is the reference. This module evaluates the same equations with the
derivatives written out by hand, which removes the nested `jacfwd` of a gradient (the
mass matrix) and lets the sums along the tether share one pass over the nodes.

**The structure that is used** (docs/physics.md, eqs. P4-P9). Every point of the system
(the tether's Gauss-Legendre nodes, the subsatellite as a node at $\\xi = 1$ where the
modes vanish, and the attachment point A) has a position $r_k$ relative to A with tether
basis components $(u, s, v)$, $s = \\xi L (1 + \\epsilon)$, that depend on $\\epsilon$,
$A_n$, $B_n$ only, and an inertial velocity (P5-P6) that is affine in $\\dot q$,

$$ W_k = J_k \\dot q + w_{0,k}, \\qquad
J_k = \\big[\\,a_k,\\ (s, -u, 0),\\ (0, \\xi L, 0),\\ \\phi_n e_i,\\ \\phi_n e_k\\,\\big], $$

with $a_k = (v\\sin\\gamma, -v\\cos\\gamma, s\\cos\\gamma - u\\sin\\gamma)$ and
$w_{0,k} = \\dot\\theta a_k + (\\dot\\xi u', \\dot L(1+\\epsilon), \\dot\\xi v')$: the frame
rotation $\\dot\\theta x_0 \\times r$ has the same lever arm as the pitch rate, and nothing
depends on the pitch $\\alpha$ itself. With $\\Pi = \\sum m_k W_k$ and
$D_k = W_k - \\Pi / m$, the kinetic energy (P8) gives

- $\\partial T / \\partial \\dot q = \\sum_k m_k J_k^T D_k$ and
  $M = \\sum_k m_k J_k^T J_k - P^T P / m$ with $P = \\sum_k m_k J_k$;
- $\\partial T / \\partial q = \\sum_k m_k D_k \\cdot \\partial W_k / \\partial q$;
- the momentum drift $d/dt(\\partial T / \\partial \\dot q)$ at $\\ddot q = 0$, through $q$
  and through the prescribed $L, \\dot L, \\dot\\theta$ (the node masses $\\rho_c L w_k$ change
  at $\\dot m_k = m_k \\dot L / L$), is $\\sum_k J_k^T E_k + \\sum_k m_k \\dot J_k^T D_k$ with
  $E_k = \\dot m_k D_k + m_k (\\dot W_k - \\dot\\Pi / m)$.

The potentials (P9), (P10) are differentiated in closed form the same way; their values
are those of `lagrangian.py` exactly (same inverse-square remainder, same local strain).
With the quasi-static strain (P20-P23) the local stretch of (P10) takes the axial
shapes' amplitudes $C^*$, found first from the loads on the shapes (the strain's row
with $\\xi L \\to \\psi_m$) by a fixed number of passes.

**The solve.** The modal blocks of $M$ are constant matrices times $\\rho_c L$:
$M_{AA} = M_{BB} = \\rho_c L (G - (\\rho_c L / m) g g^T)$ with the quadrature Gram matrix
$G = \\Phi^T \\mathrm{diag}(w) \\Phi$ ($\\approx I$) and $g = \\Phi^T w$, and $M_{AB} = 0$.
The coupling blocks $\\sum_k m_k \\phi_n(\\xi_k)(J_k - P/m)$ need only the moments
$\\rho_c L\\,G A$, $\\rho_c L\\,G B$, $\\rho_c L\\,g$ and $\\rho_c L\\,f$ with
$f = \\Phi^T \\mathrm{diag}(w)\\,\\xi$ (docs/physics.md, eq. P12a), so the projection onto the
modes carries the forces alone. The rigid block of $(\\alpha, \\gamma, \\epsilon)$
comes from the same moments and those of $\\xi$ (eq. P12b), with no sum over the nodes.
The inverse of $M_{AA}$ is precomputed up to a rank-one
(Sherman-Morrison) term, so eliminating the modes leaves a $3 \\times 3$ Schur complement
for $(\\alpha, \\gamma, \\epsilon)$, solved in closed form. Every step is
$O(N \\cdot \\text{nodes}) = O(N^2)$.
"""

import functools

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .forces import PointKinematics
from .lagrangian import split_coordinates
from .quadrature import axial_quadrature, modal_quadrature

# Passes of the fixed-point iteration for the quasi-static axial amplitudes (eq. P23).
# Each contracts the error by about the largest squared slope of the bow (0.1 at the
# Fig. 2(c) tether's dense lower end); the 100 km static drag equilibrium's end
# tensions change by 0.9 % from one pass to two, 0.03 % from two to three, and not in
# the printed digits from three to six (docs/physics.md, eq. P23).
AXIAL_ITERATIONS = 3


@functools.cache
def _constants(num_modes: int, num_points: int, axial: bool = False) -> dict[str, np.ndarray]:
    """Per-$N$ constant arrays, as NumPy float64 (folded into the compiled program).

    The node arrays are augmented by one row for the subsatellite at $\\xi = 1$
    (mode shapes zero there, eq. P4; unit tether weight zero).
    """
    nodes, weights, shapes, slopes = modal_quadrature(num_modes, num_points)
    zero_row = np.zeros((1, num_modes))
    shapes_all = np.vstack([shapes, zero_row])
    slopes_all = np.vstack([slopes, zero_row])
    constants = dict(
        nodes=np.append(nodes, 1.0),
        weights=np.append(weights, 0.0),
        tip=np.append(np.zeros_like(nodes), 1.0),
        # The tether's moments of xi, sum w xi and sum w xi^2 (the rigid block, eq. P12b).
        node_moment=np.sum(weights * nodes),
        node_second_moment=np.sum(weights * nodes**2),
        # One matrix for all interpolations (shapes and slopes at once) and, transposed,
        # for all projections back onto the modes: one product each way per evaluation.
        modal=np.vstack([shapes_all, slopes_all]),
    )
    if axial:
        # The axial shapes s_m (strain) and psi_m (displacement) of eq. (P20), with the
        # subsatellite's row: s_m(1), psi_m(1) = 0.
        strains, displacements, ends = axial_quadrature(num_modes, num_points)
        constants.update(
            axial_strains=np.vstack([strains, ends[1:]]),
            axial_displacements=np.vstack([displacements, np.zeros((1, strains.shape[1]))]),
        )
    if num_modes:
        gram = shapes.T @ (weights[:, None] * shapes)
        moment = shapes.T @ weights
        first_moment = shapes.T @ (weights * nodes)
        gram_inverse = np.linalg.inv(gram)
        projected = gram_inverse @ moment
        constants.update(
            # The interpolation to the nodes with the Gram matrix below it, so that the
            # same product gives G A and G B for the coupling blocks (eq. P12a).
            interpolation=np.vstack([constants["modal"], gram]),
            moment=moment,
            first_moment=first_moment,
            gram_inverse=gram_inverse,
            projected=projected,
            moment_projected=np.asarray(moment @ projected),
            outer_projected=np.outer(projected, projected),
        )
    return constants


def _inverse_distance_slope(z):
    """$g'(z) = \\tfrac12 (1 - (1 + z)^{-3/2})$ of eq. (P9), without cancellation.

    With $r = \\sqrt{1 + z}$: $r^3 - 1 = (r - 1)(r^2 + r + 1)$ and $r - 1 = z / (r + 1)$.
    """
    root = jnp.sqrt(1.0 + z)
    return 0.5 * z * (2.0 + z + root) / ((root + 1.0) * root**3)


def _solve_spd3(matrix, rhs):
    """Solve a symmetric positive definite $3 \\times 3$ system in closed form.

    Jacobi scaling to unit diagonal (the rows mix N m and N m per unit strain, with
    magnitudes $m_b L^2$), then the adjugate: one fused elementwise expression instead
    of a LAPACK call or an unrolled factorisation, whose chains of scalar kernels would
    cost more than the arithmetic at this size. The error grows with the condition number
    of the scaled matrix as for any direct solve; the tests see ~1e-15 relative.
    """
    scale = 1.0 / jnp.sqrt(jnp.diagonal(matrix))
    a = matrix * scale[:, None] * scale
    b = rhs * scale
    c00 = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
    c01 = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
    c02 = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
    c11 = a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]
    c12 = a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]
    c22 = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    det = a[0, 0] * c00 + a[0, 1] * c01 + a[0, 2] * c02
    x = jnp.stack(
        [
            c00 * b[0] + c01 * b[1] + c02 * b[2],
            c01 * b[0] + c11 * b[1] + c12 * b[2],
            c02 * b[0] + c12 * b[1] + c22 * b[2],
        ]
    )
    return scale * x / det


def closed_form_accelerations(
    model, t: ArrayLike, q: Float[Array, " coordinates"], qdot: Float[Array, " coordinates"]
) -> Float[Array, " coordinates"]:
    """$\\ddot q$ from Lagrange's equations (eq. P12), with closed-form derivatives.

    The same equations as `AbstractModalModel.reference_accelerations` (the
    automatic-differentiation reference), for the same model and coordinates (eq. P1), including
    `tension_only` systems and the external forces `model.generalised_force`.
    Differentiable (`jax.grad`, `jax.jvp`) and batchable (`jax.vmap`).

    **Arguments:**

    - `model`: a `ModalModel`.
    - `t`: time (s).
    - `q`: coordinates (rad, rad, 1, m, ..., m).
    - `qdot`: their rates (per second).

    **Returns:** $\\ddot q$ (per second squared).
    """
    return _evaluate(model, t, q, qdot, axial_only=False)


def closed_form_axial_amplitudes(
    model, t: ArrayLike, q: Float[Array, " coordinates"], qdot: Float[Array, " coordinates"]
) -> Float[Array, " shapes"]:
    """The quasi-static axial amplitudes $C^*$ (m) of eq. (P22), in closed form.

    The same quantity as `AbstractModalModel.reference_axial_amplitudes`; for a system
    with `axial_strain = "quasi-static"` (`axial_shapes` $= K > 0$).
    """
    if not model.system.axial_shapes:
        raise ValueError(
            "closed_form_axial_amplitudes: the system has the uniform strain (no axial"
            " shapes); build it with axial_strain='quasi-static'."
        )
    return _evaluate(model, t, q, qdot, axial_only=True)


def _evaluate(model, t, q, qdot, axial_only: bool):
    system = model.system
    num_modes = system.num_modes
    constants = _constants(num_modes, system.quadrature_points, bool(system.axial_shapes))
    xi = constants["nodes"]
    count = xi.shape[0]
    values, rates = model.prescribed(t)
    length, length_rate = values.length, values.length_rate
    length_acceleration = rates.length_rate
    radius, anomaly_rate = values.radius, values.anomaly_rate
    pitch, roll, strain, out_modes, in_modes = split_coordinates(q, num_modes)
    pitch_rate, roll_rate, strain_rate, out_rates, in_rates = split_coordinates(qdot, num_modes)
    sin_pitch, cos_pitch = jnp.sin(pitch), jnp.cos(pitch)
    sin_roll, cos_roll = jnp.sin(roll), jnp.cos(roll)
    total_mass = system.total_mass
    tether_mass = system.line_density * length
    stretch = 1.0 + strain
    spin = pitch_rate + anomaly_rate  # alpha_dot + theta_dot: the lever arms are shared
    relative_rate = length_rate / length

    # Node masses (eq. P3), the subsatellite last; only the tether's change with L, at
    # dm/dt = m L_dot / L.
    masses = tether_mass * constants["weights"] + system.subsatellite_mass * constants["tip"]
    mass_rates = relative_rate * tether_mass * constants["weights"]

    # Deflections u, v, their rates and xi-slopes at the nodes (eq. P4), and G A, G B
    # (eq. P12a), in one product.
    if num_modes:
        fields = constants["interpolation"] @ jnp.stack(
            [out_modes, in_modes, out_rates, in_rates], 1
        )
        u, v, u_rate, v_rate = fields[:count].T
        u_slope, v_slope, u_slope_rate, v_slope_rate = fields[count : 2 * count].T
        gram_out, gram_in = fields[2 * count :, :2].T  # G A, G B
    else:
        u = v = u_rate = v_rate = u_slope = v_slope = u_slope_rate = v_slope_rate = 0.0 * xi

    # -- velocities (eqs. P5, P6) and their rates at qddot = 0, components (i, j, k) ----
    along = xi * length * stretch  # s
    along_rate = xi * (length_rate * stretch + length * strain_rate)
    # Material flow xi_dot = (1 - xi) L_dot / L (eq. P5) and its time derivative.
    flow = (1.0 - xi) * relative_rate
    flow_rate = (1.0 - xi) * (length_acceleration / length - relative_rate**2)
    positions = jnp.stack([u, along, v])
    # Lever arm a_k of the pitch rate and of the orbital rate about x0 (eq. P6), and
    # its rate of change.
    arm = jnp.stack([v * sin_roll, -v * cos_roll, along * cos_roll - u * sin_roll])
    arm_rate = jnp.stack(
        [
            v_rate * sin_roll + v * cos_roll * roll_rate,
            v * sin_roll * roll_rate - v_rate * cos_roll,
            (along_rate * cos_roll - along * sin_roll * roll_rate)
            - (u_rate * sin_roll + u * cos_roll * roll_rate),
        ]
    )
    velocities = spin * arm + jnp.stack(
        [
            roll_rate * along + u_rate + flow * u_slope,
            strain_rate * xi * length + length_rate * stretch - roll_rate * u,
            v_rate + flow * v_slope,
        ]
    )
    accelerations = (
        rates.anomaly_rate * arm
        + spin * arm_rate
        + jnp.stack(
            [
                roll_rate * along_rate + flow_rate * u_slope + flow * u_slope_rate,
                strain_rate * xi * length_rate
                + length_acceleration * stretch
                + length_rate * strain_rate
                - roll_rate * u_rate,
                flow_rate * v_slope + flow * v_slope_rate,
            ]
        )
    )
    # All mass-weighted sums of this phase in one product: momentum Pi, the masses'
    # part of its rate, and the first moment that places A (eq. P7).
    first = jnp.concatenate([velocities, accelerations, positions]) @ jnp.stack(
        [masses, mass_rates], 1
    )
    momentum = first[0:3, 0] / total_mass
    momentum_rate = (first[0:3, 1] + first[3:6, 0]) / total_mass
    attachment = -first[6:9, 0] / total_mass

    # Two-body reduction (eq. P8): D_k = W_k - Pi / m; F = m D; and
    # E = m_dot D + m (W_dot - Pi_dot / m), the drift's factor of J.
    relative = velocities - momentum[:, None]
    weighted = masses * relative
    drive = mass_rates * relative + masses * (accelerations - momentum_rate[:, None])

    # -- gravity (eq. P9) at the nodes and at the attachment point A -------------------
    vertical = jnp.stack([sin_roll * cos_pitch, -cos_roll * cos_pitch, sin_pitch])  # y0
    points = jnp.concatenate([positions + attachment[:, None], attachment[:, None]], 1)
    point_masses = jnp.concatenate([masses, (system.shuttle_mass - tether_mass)[None]])
    z = (2.0 * (vertical @ points) + jnp.sum(points**2, axis=0) / radius) / radius
    slope = 2.0 * _inverse_distance_slope(z)
    # d/dR of s^2/2 - g(z) per unit mu m / R0; and -2 g'(z) R / R0, the factor of d y0.
    gradient = ((1.0 - slope) / radius**2) * points - (slope / radius) * vertical[:, None]
    turning = -(slope / radius) * points
    second = jnp.concatenate([gradient, turning]) @ point_masses
    gravity_scale = values.gravitational_parameter / radius
    pull = gravity_scale * masses * (gradient[:, :count] - second[:3, None] / total_mass)
    turn = gravity_scale * second[3:]
    # d y0 / d alpha and d y0 / d gamma (eq. P2 projected on the tether basis).
    gravity_pitch = turn @ jnp.stack([-sin_roll * sin_pitch, cos_roll * sin_pitch, cos_pitch])
    gravity_roll = turn[0] * cos_roll * cos_pitch + turn[1] * sin_roll * cos_pitch

    # -- elastic energy (eq. P10) ---------------------------------------------------
    # External forces, given the points' positions and velocities relative to S found
    # above (forces.PointKinematics): the subsatellite is the last node, A the last point.
    points_kinematics = None
    if model.forces:
        points_kinematics = PointKinematics(
            positions=points.T,
            velocities=jnp.concatenate([relative, -momentum[:, None]], 1).T,
        )
    external = model.generalised_force(t, q, qdot, points_kinematics)

    slope_squared = (u_slope**2 + v_slope**2) / length**2
    wi, wj, wk = weighted
    di, dj = drive[0], drive[1]

    def elastic(node_strain):
        """Weighted tension EA w e / (1 + e) at the nodes for the stretch 1 + node_strain."""
        node_stretch = 1.0 + node_strain
        stretched = jnp.sqrt(node_stretch**2 + slope_squared)
        local = (2.0 * node_strain + node_strain**2 + slope_squared) / (stretched + 1.0)
        if system.tension_only:
            local = jnp.maximum(local, 0.0)
        # EA L w e de/dq: de/d(epsilon) = (1 + epsilon) / sqrt(.), de/d(u_y^2) = 1 / (2 sqrt(.)).
        return node_stretch, system.axial_stiffness * constants["weights"] * local / stretched

    node_stretch, tension = elastic(strain)
    if system.axial_shapes:
        # Quasi-static axial amplitudes C* (eq. P22): the loads on the shapes psi_m
        # (the rows of the strain with xi L -> psi_m and L -> s_m, eq. P12), with the
        # positions of the uniform strain, balance the elastic load; solved by the
        # fixed-point iteration of eq. (P23) with the straight tether's stiffness EA / L
        # (orthonormal shapes), which contracts by about the squared slope per pass.
        axial_load = (
            constants["axial_displacements"].T
            @ (roll_rate * wi + spin * cos_roll * wk - dj - pull[1])
            + constants["axial_strains"].T @ (flow * wj)
            + external[3 + 2 * num_modes :]
        )
        axial = jnp.zeros_like(axial_load)
        for _ in range(AXIAL_ITERATIONS):
            residual = axial_load - constants["axial_strains"].T @ (node_stretch * tension)
            axial = axial + (length / system.axial_stiffness) * residual
            node_stretch, tension = elastic(strain + (constants["axial_strains"] @ axial) / length)
        if axial_only:
            return axial

    # -- generalised forces on pitch, roll, strain (eq. P12), node by node -------------
    # Each row: dT/dq - d/dt(dT/dqdot) - dU_g/dq - dU_e/dq, with dW/d(alpha) = 0,
    # dW/d(gamma) = spin (v cos, v sin, -s sin - u cos), dW/d(epsilon) = xi L (gamma_dot,
    # 0, spin cos) + (0, L_dot, 0); J's columns (a, (s, -u, 0), (0, xi L, 0)) and their
    # rates (a_dot, (s_dot, -u_dot, 0), (0, xi L_dot, 0)).
    xi_length = xi * length
    rows = jnp.stack(
        [
            -jnp.sum(drive * arm + weighted * arm_rate, axis=0),
            spin * (wi * v * cos_roll + wj * v * sin_roll - wk * (along * sin_roll + u * cos_roll))
            - (di * along - dj * u)
            - (wi * along_rate - wj * u_rate),
            xi_length * (spin * cos_roll * wk + roll_rate * wi - dj - pull[1])
            + (length_rate * (1.0 - xi)) * wj
            - length * node_stretch * tension,
        ]
    )
    force_rigid = (
        jnp.sum(rows, axis=1)
        + jnp.stack([-gravity_pitch, -gravity_roll, jnp.zeros_like(gravity_roll)])
        + external[:3]
    )

    # -- mass matrix, pitch/roll/strain block: sum_k m_k J_k^T J_k - P^T P / m --------
    # J's rigid columns a = (v sin, -v cos, s cos - u sin), (s, -u, 0), (0, xi L, 0)
    # are affine in u, v and xi, s = xi L (1 + epsilon), so each entry is a sum of the
    # moments below (eq. P12b): of the mode shapes as in (P12a), with the same
    # quadrature, and of xi, with the subsatellite at xi = 1.
    stretched_length = length * stretch  # s / xi
    mass_xi = tether_mass * constants["node_moment"] + system.subsatellite_mass
    mass_xi_squared = tether_mass * constants["node_second_moment"] + system.subsatellite_mass
    if num_modes:
        first_moment = constants["first_moment"]
        mass_u, mass_v = tether_mass * (constants["moment"] @ jnp.stack([out_modes, in_modes], 1))
        mass_xi_u, mass_xi_v = tether_mass * (first_moment @ jnp.stack([out_modes, in_modes], 1))
        mass_uu = tether_mass * (out_modes @ gram_out)
        mass_vv = tether_mass * (in_modes @ gram_in)
        mass_uv = tether_mass * (out_modes @ gram_in)
    else:
        mass_u = mass_v = mass_xi_u = mass_xi_v = mass_uu = mass_vv = mass_uv = 0.0
    entry_00 = (
        mass_vv
        + (stretched_length * cos_roll) ** 2 * mass_xi_squared
        - 2.0 * stretched_length * cos_roll * sin_roll * mass_xi_u
        + sin_roll**2 * mass_uu
    )
    entry_01 = stretched_length * sin_roll * mass_xi_v + cos_roll * mass_uv
    entry_02 = -length * cos_roll * mass_xi_v
    entry_11 = stretched_length**2 * mass_xi_squared + mass_uu
    entry_12 = -length * mass_xi_u
    entry_22 = length**2 * mass_xi_squared
    nothing = jnp.zeros_like(mass_xi)
    arm_along = stretched_length * cos_roll * mass_xi - sin_roll * mass_u  # sum m (s cos - u sin)
    column_sums = jnp.stack(  # P, (component, column)
        [
            jnp.stack([sin_roll * mass_v, stretched_length * mass_xi, nothing]),
            jnp.stack([-cos_roll * mass_v, -mass_u, length * mass_xi]),
            jnp.stack([arm_along, nothing, nothing]),
        ]
    )
    mass_rigid = (
        jnp.stack(
            [
                jnp.stack([entry_00, entry_01, entry_02]),
                jnp.stack([entry_01, entry_11, entry_12]),
                jnp.stack([entry_02, entry_12, entry_22]),
            ]
        )
        - (column_sums.T @ column_sums) / total_mass
    )

    if not num_modes:
        return _solve_spd3(mass_rigid, force_rigid)

    # -- modal rows: one projection onto phi_n and phi_n' ---------------------------
    # Out-of-plane A_n: dT/dA = sum m D.(phi (0, -gamma_dot, -spin sin) + flow phi' e_i);
    # in-plane B_n: dT/dB = sum m D.(phi spin (sin, -cos, 0) + flow phi' e_k).
    on_shapes = jnp.stack(
        [
            -roll_rate * wj - spin * sin_roll * wk - drive[0] - pull[0],
            spin * (sin_roll * wi - cos_roll * wj) - drive[2] - pull[2],
        ],
        1,
    )
    elastic_slope = tension / length
    on_slopes = jnp.stack(
        [flow * wi - elastic_slope * u_slope, flow * wk - elastic_slope * v_slope], 1
    )
    on_modes = constants["modal"].T @ jnp.concatenate([on_shapes, on_slopes], 0)  # (modes, 2)
    # The coupling blocks M_{A, rigid}, M_{B, rigid} = sum m phi (J - P / m) (the
    # two-body term folded in) from the mode shapes' moments, eq. (P12a): J's i
    # components are (v sin, s, 0) and its k components (s cos - u sin, 0, 0), with
    # sum m phi v = rho L G B, sum m phi s = rho L (s / xi) f, sum m phi = rho L g.
    moment = constants["moment"]
    coupling_out = tether_mass * jnp.stack(
        [
            sin_roll * gram_in - moment * column_sums[0, 0] / total_mass,
            stretched_length * constants["first_moment"] - moment * column_sums[0, 1] / total_mass,
            jnp.zeros(num_modes),
        ],
        1,
    )
    coupling_in = tether_mass * jnp.stack(
        [
            cos_roll * stretched_length * constants["first_moment"]
            - sin_roll * gram_out
            - moment * column_sums[2, 0] / total_mass,
            jnp.zeros(num_modes),
            jnp.zeros(num_modes),
        ],
        1,
    )
    # (mode, plane A/B, [force, M_rigid columns]), external forces added to the force.
    external_modes = jnp.stack(
        [external[3 : 3 + num_modes], external[3 + num_modes : 3 + 2 * num_modes]], 1
    )
    rhs_modes = jnp.concatenate(
        [(on_modes + external_modes)[:, :, None], jnp.stack([coupling_out, coupling_in], 1)], 2
    )

    # -- eliminate the modes: M_AA^{-1} = M_BB^{-1} by Sherman-Morrison ---------------
    # (G - c g g^T)^{-1} = G^{-1} + c h h^T / (1 - c g.h), h = G^{-1} g, c = rho L / m.
    ratio = tether_mass / total_mass
    inverse = (
        constants["gram_inverse"]
        + (ratio / (1.0 - ratio * constants["moment_projected"])) * constants["outer_projected"]
    ) / tether_mass
    solved = (inverse @ rhs_modes.reshape(num_modes, 8)).reshape(num_modes, 2, 4)
    # Schur complement on (alpha, gamma, epsilon): M_RR - M_RA M_AA^{-1} M_AR (both planes).
    reduced = jnp.einsum("nhr,nhs->rs", rhs_modes, solved)  # (4, 4)
    rigid = _solve_spd3(mass_rigid - reduced[1:, 1:], force_rigid - reduced[1:, 0])
    modal = solved[:, :, 0] - solved[:, :, 1:] @ rigid  # (mode, plane)
    return jnp.concatenate([rigid, modal.T.reshape(-1)])
