"""The modal model's vector field in plain NumPy and in Numba: a baseline for issue 14.

A port of `jaxtether.models.modal.equations._evaluate` (the closed-form equations of
motion, eq. P12) for the case the SciPy benchmark needs and nothing more:

- the uniform axial strain (`system.axial_strain == "uniform"`), no axial shapes;
- no external forces (no drag, no damping) and `tension_only = False`;
- N >= 1 modes per plane;
- a circular Kepler orbit (radius and anomaly rate constant, their rates zero) and a
  deploying `CombinationLaw` (c > 0), whose L, L', L'' are written out here.

Two implementations of the same arithmetic:

- `rhs(t, y, params)`: vectorised NumPy, a line-by-line translation of the JAX code;
- `rhs_numba(t, y, params)`: the same sums written as explicit loops over nodes and
  modes for `numba.njit` (no temporaries of shape (3, nodes) per line, which is what makes
  small-array NumPy slow). Only this one needs `numba`.

Both take the scaled state of `ModalModel`, y = [q / s, qdot / (Omega s)] (s =
`model.scales`, Omega = `orbit.mean_motion`), and return dy/dt (1/s) like
`ModalModel.vector_field(t, y)`. `parameters(model)` builds `params` from a `ModalModel`;
the quadrature constants come from `jaxtether.models.modal.equations._constants`.

Run `python benchmarks/numpy_equations.py` to check both against the JAX vector field
(max norm-wise relative difference over random states in all three phases of the law).
"""

import math
from typing import NamedTuple

import numpy as np

try:  # numba is a benchmark extra, not a dependency: only `rhs_numba` needs it.
    import numba
    from numba.extending import register_jitable
except ImportError:
    numba = None

    def register_jitable(function):
        return function


class Parameters(NamedTuple):
    """Everything the vector field needs, as floats and float64 arrays (Numba-friendly).

    A `NamedTuple` of scalars and arrays is a valid `numba.njit` argument; no dicts.
    """

    shuttle_mass: float  # m_a (kg), tether on the reel included
    subsatellite_mass: float  # m_b (kg)
    line_density: float  # rho_c (kg/m)
    axial_stiffness: float  # EA (N)
    gravitational_parameter: float  # mu (m^3/s^2)
    radius: float  # R_0 (m), constant on a circular orbit
    anomaly_rate: float  # theta_dot (rad/s), constant on a circular orbit
    mean_motion: float  # Omega (rad/s): the state's rate scale
    initial_length: float  # L_i (m)
    rate: float  # c (1/s), > 0 (deployment)
    first_length: float  # L_1 (m)
    second_length: float  # L_2 (m)
    first_switch: float  # t_1 (s): end of the exponential phase
    second_switch: float  # t_2 (s): end of the uniform phase
    scales: np.ndarray  # s (rad, rad, 1, m, ...): coordinate scales, (3 + 2N,)
    nodes: np.ndarray  # xi_k: Gauss-Legendre nodes and the subsatellite's 1, (K,)
    weights: np.ndarray  # w_k, 0 for the subsatellite, (K,)
    tip: np.ndarray  # 1 at the subsatellite row, else 0, (K,)
    modal: np.ndarray  # [phi_n(xi_k); phi_n'(xi_k)], (2K, N)
    gram_inverse: np.ndarray  # G^{-1}, G = Phi^T diag(w) Phi, (N, N)
    moment_projected: float  # g . G^{-1} g, g = Phi^T w
    outer_projected: np.ndarray  # (G^{-1} g)(G^{-1} g)^T, (N, N)


def parameters(model) -> Parameters:
    """`Parameters` of a `jaxtether.ModalModel` (circular orbit, combination law).

    Raises `ValueError` for a model outside this port (see the module docstring).
    """
    import jaxtether as jt
    from jaxtether.models.modal.equations import _constants

    system, orbit, law = model.system, model.orbit, model.law
    if system.axial_shapes or system.tension_only or model.forces or system.num_modes < 1:
        raise ValueError("the port covers uniform strain, no forces, tension_only=False, N>=1.")
    if not isinstance(law, jt.CombinationLaw) or float(law.rate) <= 0:
        raise ValueError("the port covers a deploying CombinationLaw only.")
    if float(orbit.eccentricity) != 0.0:
        raise ValueError("the port covers a circular orbit only.")
    state = orbit.state(0.0)
    constants = _constants(system.num_modes, system.quadrature_points)
    first, second = (float(t) for t in np.asarray(law.switch_times))
    return Parameters(
        shuttle_mass=float(system.shuttle_mass),
        subsatellite_mass=float(system.subsatellite_mass),
        line_density=float(system.line_density),
        axial_stiffness=float(system.axial_stiffness),
        gravitational_parameter=float(orbit.gravitational_parameter),
        # The orbit's own radius and h / R^2 (equal to the mean motion to round-off), so
        # that the numbers are those of the JAX model.
        radius=float(state.radius),
        anomaly_rate=float(state.anomaly_rate),
        mean_motion=float(orbit.mean_motion),
        initial_length=float(law.initial_length),
        rate=float(law.rate),
        first_length=float(law.first_switch_length),
        second_length=float(law.second_switch_length),
        first_switch=first,
        second_switch=second,
        scales=np.ascontiguousarray(model.scales, dtype=np.float64),
        nodes=np.ascontiguousarray(constants["nodes"], dtype=np.float64),
        weights=np.ascontiguousarray(constants["weights"], dtype=np.float64),
        tip=np.ascontiguousarray(constants["tip"], dtype=np.float64),
        modal=np.ascontiguousarray(constants["modal"], dtype=np.float64),
        gram_inverse=np.ascontiguousarray(constants["gram_inverse"], dtype=np.float64),
        moment_projected=float(constants["moment_projected"]),
        outer_projected=np.ascontiguousarray(constants["outer_projected"], dtype=np.float64),
    )


@register_jitable  # plain Python when called from Python, compiled inside `rhs_numba`
def length_history(t: float, p: Parameters) -> tuple[float, float, float]:
    """L (m), L' (m/s), L'' (m/s^2) of the deploying combination law (eq. 15) at t (s).

    t < t_1: L = L_i e^{c t}; t_1 <= t < t_2: L = L_1 + c L_1 (t - t_1);
    t >= t_2: L = L_1 + L_2 - L_1 e^{-c (t - t_2)}. The same branches (and the same
    half-open intervals) as `CombinationLaw.__call__`.
    """
    c = p.rate
    if t < p.first_switch:
        length = p.initial_length * math.exp(c * t)
        return length, c * length, c * c * length
    if t < p.second_switch:
        return p.first_length + c * p.first_length * (t - p.first_switch), c * p.first_length, 0.0
    decay = math.exp(-c * (t - p.second_switch))
    return (
        p.first_length + p.second_length - p.first_length * decay,
        c * p.first_length * decay,
        -(c * c) * p.first_length * decay,
    )


def _inverse_distance_slope(z):
    """g'(z) = (1 - (1 + z)^{-3/2}) / 2 of eq. (P9), without cancellation."""
    root = np.sqrt(1.0 + z)
    return 0.5 * z * (2.0 + z + root) / ((root + 1.0) * root**3)


def _solve_spd3(matrix, rhs):
    """Solve a symmetric positive definite 3x3 system: Jacobi scaling, then the adjugate.

    The same expression as `equations._solve_spd3`, so the round-off is the same too.
    """
    scale = 1.0 / np.sqrt(np.diagonal(matrix))
    a = matrix * scale[:, None] * scale
    b = rhs * scale
    c00 = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
    c01 = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
    c02 = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
    c11 = a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]
    c12 = a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]
    c22 = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    det = a[0, 0] * c00 + a[0, 1] * c01 + a[0, 2] * c02
    x = np.array(
        [
            c00 * b[0] + c01 * b[1] + c02 * b[2],
            c01 * b[0] + c11 * b[1] + c12 * b[2],
            c02 * b[0] + c12 * b[1] + c22 * b[2],
        ]
    )
    return scale * x / det


def accelerations(t: float, q: np.ndarray, qdot: np.ndarray, p: Parameters) -> np.ndarray:
    """qddot (per s^2) of eq. (P12), vectorised NumPy; q in (rad, rad, 1, m...), qdot per s.

    Variable names follow `equations._evaluate`; see its comments for the physics.
    """
    num_modes = p.modal.shape[1]
    xi = p.nodes
    count = xi.shape[0]
    length, length_rate, length_acceleration = length_history(t, p)
    radius, anomaly_rate = p.radius, p.anomaly_rate
    anomaly_acceleration = 0.0  # circular orbit
    pitch, roll, strain = q[0], q[1], q[2]
    out_modes, in_modes = q[3 : 3 + num_modes], q[3 + num_modes :]
    pitch_rate, roll_rate, strain_rate = qdot[0], qdot[1], qdot[2]
    out_rates, in_rates = qdot[3 : 3 + num_modes], qdot[3 + num_modes :]
    sin_pitch, cos_pitch = math.sin(pitch), math.cos(pitch)
    sin_roll, cos_roll = math.sin(roll), math.cos(roll)
    total_mass = p.shuttle_mass + p.subsatellite_mass
    tether_mass = p.line_density * length
    stretch = 1.0 + strain
    spin = pitch_rate + anomaly_rate
    relative_rate = length_rate / length

    masses = tether_mass * p.weights + p.subsatellite_mass * p.tip
    mass_rates = relative_rate * tether_mass * p.weights

    fields = p.modal @ np.stack([out_modes, in_modes, out_rates, in_rates], 1)
    u, v, u_rate, v_rate = fields[:count].T
    u_slope, v_slope, u_slope_rate, v_slope_rate = fields[count:].T

    along = xi * length * stretch
    along_rate = xi * (length_rate * stretch + length * strain_rate)
    flow = (1.0 - xi) * relative_rate
    flow_rate = (1.0 - xi) * (length_acceleration / length - relative_rate**2)
    positions = np.stack([u, along, v])
    arm = np.stack([v * sin_roll, -v * cos_roll, along * cos_roll - u * sin_roll])
    arm_rate = np.stack(
        [
            v_rate * sin_roll + v * cos_roll * roll_rate,
            v * sin_roll * roll_rate - v_rate * cos_roll,
            (along_rate * cos_roll - along * sin_roll * roll_rate)
            - (u_rate * sin_roll + u * cos_roll * roll_rate),
        ]
    )
    velocities = spin * arm + np.stack(
        [
            roll_rate * along + u_rate + flow * u_slope,
            strain_rate * xi * length + length_rate * stretch - roll_rate * u,
            v_rate + flow * v_slope,
        ]
    )
    accelerations_ = (
        anomaly_acceleration * arm
        + spin * arm_rate
        + np.stack(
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
    first = np.concatenate([velocities, accelerations_, positions]) @ np.stack(
        [masses, mass_rates], 1
    )
    momentum = first[0:3, 0] / total_mass
    momentum_rate = (first[0:3, 1] + first[3:6, 0]) / total_mass
    attachment = -first[6:9, 0] / total_mass

    relative = velocities - momentum[:, None]
    weighted = masses * relative
    drive = mass_rates * relative + masses * (accelerations_ - momentum_rate[:, None])

    # Gravity (eq. P9) at the nodes and at the attachment point A.
    vertical = np.array([sin_roll * cos_pitch, -cos_roll * cos_pitch, sin_pitch])
    points = np.concatenate([positions + attachment[:, None], attachment[:, None]], 1)
    point_masses = np.append(masses, p.shuttle_mass - tether_mass)
    z = (2.0 * (vertical @ points) + np.sum(points**2, axis=0) / radius) / radius
    slope = 2.0 * _inverse_distance_slope(z)
    gradient = ((1.0 - slope) / radius**2) * points - (slope / radius) * vertical[:, None]
    turning = -(slope / radius) * points
    second = np.concatenate([gradient, turning]) @ point_masses
    gravity_scale = p.gravitational_parameter / radius
    pull = gravity_scale * masses * (gradient[:, :count] - second[:3, None] / total_mass)
    turn = gravity_scale * second[3:]
    gravity_pitch = turn @ np.array([-sin_roll * sin_pitch, cos_roll * sin_pitch, cos_pitch])
    gravity_roll = turn[0] * cos_roll * cos_pitch + turn[1] * sin_roll * cos_pitch

    # Elastic energy (eq. P10), uniform strain, tension and compression alike.
    slope_squared = (u_slope**2 + v_slope**2) / length**2
    wi, wj, wk = weighted
    di, dj = drive[0], drive[1]
    node_stretch = 1.0 + strain
    stretched = np.sqrt(node_stretch**2 + slope_squared)
    local = (2.0 * strain + strain**2 + slope_squared) / (stretched + 1.0)
    tension = p.axial_stiffness * p.weights * local / stretched

    xi_length = xi * length
    rows = np.stack(
        [
            -np.sum(drive * arm + weighted * arm_rate, axis=0),
            spin * (wi * v * cos_roll + wj * v * sin_roll - wk * (along * sin_roll + u * cos_roll))
            - (di * along - dj * u)
            - (wi * along_rate - wj * u_rate),
            xi_length * (spin * cos_roll * wk + roll_rate * wi - dj - pull[1])
            + (length_rate * (1.0 - xi)) * wj
            - length * node_stretch * tension,
        ]
    )
    force_rigid = np.sum(rows, axis=1) + np.array([-gravity_pitch, -gravity_roll, 0.0])

    zero = np.zeros_like(xi)
    columns = np.stack(
        [arm, np.stack([along, -u, zero]), np.stack([zero, xi_length, zero])], -1
    )  # (component, node, column)
    mass_columns = masses[:, None] * columns
    column_sums = np.sum(mass_columns, axis=1)
    mass_rigid = (
        np.einsum("cnr,cns->rs", columns, mass_columns) - (column_sums.T @ column_sums) / total_mass
    )

    on_shapes = np.stack(
        [
            -roll_rate * wj - spin * sin_roll * wk - drive[0] - pull[0],
            spin * (sin_roll * wi - cos_roll * wj) - drive[2] - pull[2],
        ],
        1,
    )
    elastic_slope = tension / length
    on_slopes = np.stack(
        [flow * wi - elastic_slope * u_slope, flow * wk - elastic_slope * v_slope], 1
    )
    centred = masses[:, None] * (columns - column_sums[:, None, :] / total_mass)
    zeros = np.zeros((count, 3))
    operand = np.concatenate(
        [
            np.concatenate([on_shapes[:, :1], centred[0], on_shapes[:, 1:], centred[2]], 1),
            np.concatenate([on_slopes[:, :1], zeros, on_slopes[:, 1:], zeros], 1),
        ],
        0,
    )
    rhs_modes = (p.modal.T @ operand).reshape(num_modes, 2, 4)

    ratio = tether_mass / total_mass
    inverse = (
        p.gram_inverse + (ratio / (1.0 - ratio * p.moment_projected)) * p.outer_projected
    ) / tether_mass
    solved = (inverse @ rhs_modes.reshape(num_modes, 8)).reshape(num_modes, 2, 4)
    reduced = np.einsum("nhr,nhs->rs", rhs_modes, solved)
    rigid = _solve_spd3(mass_rigid - reduced[1:, 1:], force_rigid - reduced[1:, 0])
    modal = solved[:, :, 0] - solved[:, :, 1:] @ rigid
    return np.concatenate([rigid, modal.T.reshape(-1)])


def rhs(t: float, y: np.ndarray, params: Parameters) -> np.ndarray:
    """dy/dt (1/s) of the scaled state y = [q / s, qdot / (Omega s)], vectorised NumPy."""
    n = params.scales.shape[0]
    rate_scale = params.mean_motion * params.scales
    q = y[:n] * params.scales
    qdot = y[n:] * rate_scale
    qddot = accelerations(float(t), q, qdot, params)
    return np.concatenate([qdot / params.scales, qddot / rate_scale])


# -- the loop version, for Numba ------------------------------------------------------


def _rhs_loops(t, y, p):
    """dy/dt (1/s) of the scaled state; the same arithmetic as `rhs`, as explicit loops.

    Plain Python on floats and float64 arrays, so that `numba.njit` compiles it; in
    CPython it is correct but slow (thousands of scalar operations).
    """
    num_modes = p.modal.shape[1]
    n = 3 + 2 * num_modes
    count = p.nodes.shape[0]
    scales = p.scales
    omega = p.mean_motion
    q = np.empty(n)
    qdot = np.empty(n)
    for i in range(n):
        q[i] = y[i] * scales[i]
        qdot[i] = y[n + i] * (omega * scales[i])

    length, length_rate, length_acceleration = length_history(t, p)
    radius = p.radius
    anomaly_acceleration = 0.0  # circular orbit
    pitch, roll, strain = q[0], q[1], q[2]
    pitch_rate, roll_rate, strain_rate = qdot[0], qdot[1], qdot[2]
    sin_pitch, cos_pitch = math.sin(pitch), math.cos(pitch)
    sin_roll, cos_roll = math.sin(roll), math.cos(roll)
    total_mass = p.shuttle_mass + p.subsatellite_mass
    tether_mass = p.line_density * length
    stretch = 1.0 + strain
    spin = pitch_rate + p.anomaly_rate
    relative_rate = length_rate / length
    flow_scale = length_acceleration / length - relative_rate * relative_rate

    # Per-node arrays, row c = component (i, j, k).
    masses = np.empty(count)
    mass_rates = np.empty(count)
    u = np.empty(count)
    v = np.empty(count)
    u_slope = np.empty(count)
    v_slope = np.empty(count)
    u_rate = np.empty(count)
    along = np.empty(count)
    along_rate = np.empty(count)
    flow = np.empty(count)
    positions = np.empty((3, count))
    arm = np.empty((3, count))
    arm_rate = np.empty((3, count))
    velocities = np.empty((3, count))
    accelerations_ = np.empty((3, count))
    sum_momentum = np.zeros(3)
    sum_momentum_rate = np.zeros(3)
    sum_position = np.zeros(3)
    for k in range(count):
        xi = p.nodes[k]
        masses[k] = tether_mass * p.weights[k] + p.subsatellite_mass * p.tip[k]
        mass_rates[k] = relative_rate * tether_mass * p.weights[k]
        # Deflections, rates and slopes (eq. P4): one pass over the modes.
        uk = vk = urk = vrk = usk = vsk = usrk = vsrk = 0.0
        for m in range(num_modes):
            phi = p.modal[k, m]
            dphi = p.modal[count + k, m]
            a, b = q[3 + m], q[3 + num_modes + m]
            ar, br = qdot[3 + m], qdot[3 + num_modes + m]
            uk += phi * a
            vk += phi * b
            urk += phi * ar
            vrk += phi * br
            usk += dphi * a
            vsk += dphi * b
            usrk += dphi * ar
            vsrk += dphi * br
        u[k], v[k], u_slope[k], v_slope[k], u_rate[k] = uk, vk, usk, vsk, urk
        s = xi * length * stretch
        s_rate = xi * (length_rate * stretch + length * strain_rate)
        along[k], along_rate[k] = s, s_rate
        fl = (1.0 - xi) * relative_rate
        fl_rate = (1.0 - xi) * flow_scale
        flow[k] = fl
        positions[0, k], positions[1, k], positions[2, k] = uk, s, vk
        a0, a1, a2 = vk * sin_roll, -vk * cos_roll, s * cos_roll - uk * sin_roll
        r0 = vrk * sin_roll + vk * cos_roll * roll_rate
        r1 = vk * sin_roll * roll_rate - vrk * cos_roll
        r2 = (s_rate * cos_roll - s * sin_roll * roll_rate) - (
            urk * sin_roll + uk * cos_roll * roll_rate
        )
        arm[0, k], arm[1, k], arm[2, k] = a0, a1, a2
        arm_rate[0, k], arm_rate[1, k], arm_rate[2, k] = r0, r1, r2
        w0 = spin * a0 + (roll_rate * s + urk + fl * usk)
        w1 = spin * a1 + (strain_rate * xi * length + length_rate * stretch - roll_rate * uk)
        w2 = spin * a2 + (vrk + fl * vsk)
        e0 = (
            anomaly_acceleration * a0 + spin * r0 + (roll_rate * s_rate + fl_rate * usk + fl * usrk)
        )
        e1 = (
            anomaly_acceleration * a1
            + spin * r1
            + (
                strain_rate * xi * length_rate
                + length_acceleration * stretch
                + length_rate * strain_rate
                - roll_rate * urk
            )
        )
        e2 = anomaly_acceleration * a2 + spin * r2 + (fl_rate * vsk + fl * vsrk)
        velocities[0, k], velocities[1, k], velocities[2, k] = w0, w1, w2
        accelerations_[0, k], accelerations_[1, k], accelerations_[2, k] = e0, e1, e2
        for c in range(3):
            sum_momentum[c] += masses[k] * velocities[c, k]
            sum_momentum_rate[c] += (
                mass_rates[k] * velocities[c, k] + masses[k] * (accelerations_[c, k])
            )
            sum_position[c] += masses[k] * positions[c, k]
    momentum = sum_momentum / total_mass
    momentum_rate = sum_momentum_rate / total_mass
    attachment = -sum_position / total_mass

    # Gravity (eq. P9): the nodes, then A itself as point `count`.
    vertical = np.array([sin_roll * cos_pitch, -cos_roll * cos_pitch, sin_pitch])
    gradient = np.empty((3, count))
    second = np.zeros(6)
    for j in range(count + 1):
        if j < count:
            p0 = positions[0, j] + attachment[0]
            p1 = positions[1, j] + attachment[1]
            p2 = positions[2, j] + attachment[2]
            point_mass = masses[j]
        else:
            p0, p1, p2 = attachment[0], attachment[1], attachment[2]
            point_mass = p.shuttle_mass - tether_mass
        z = (
            2.0 * (vertical[0] * p0 + vertical[1] * p1 + vertical[2] * p2)
            + (p0 * p0 + p1 * p1 + p2 * p2) / radius
        ) / radius
        root = math.sqrt(1.0 + z)
        slope = z * (2.0 + z + root) / ((root + 1.0) * root**3)  # 2 g'(z)
        g_scale = (1.0 - slope) / radius**2
        t_scale = slope / radius
        g0 = g_scale * p0 - t_scale * vertical[0]
        g1 = g_scale * p1 - t_scale * vertical[1]
        g2 = g_scale * p2 - t_scale * vertical[2]
        if j < count:
            gradient[0, j], gradient[1, j], gradient[2, j] = g0, g1, g2
        second[0] += point_mass * g0
        second[1] += point_mass * g1
        second[2] += point_mass * g2
        second[3] -= point_mass * t_scale * p0
        second[4] -= point_mass * t_scale * p1
        second[5] -= point_mass * t_scale * p2
    gravity_scale = p.gravitational_parameter / radius
    turn0, turn1, turn2 = (
        gravity_scale * second[3],
        gravity_scale * second[4],
        gravity_scale * (second[5]),
    )
    gravity_pitch = (
        turn0 * (-sin_roll * sin_pitch) + turn1 * (cos_roll * sin_pitch) + turn2 * cos_pitch
    )
    gravity_roll = turn0 * cos_roll * cos_pitch + turn1 * sin_roll * cos_pitch

    # Generalised forces on (pitch, roll, strain), the mass-matrix block and the modal
    # operand, node by node.
    force_rigid = np.array([-gravity_pitch, -gravity_roll, 0.0])
    mass_rigid = np.zeros((3, 3))
    column_sums = np.zeros((3, 3))  # P, (component, column)
    columns = np.empty((3, count, 3))
    on_shapes = np.empty((count, 2))
    on_slopes = np.empty((count, 2))
    for k in range(count):
        xi = p.nodes[k]
        m_k = masses[k]
        wi = m_k * (velocities[0, k] - momentum[0])
        wj = m_k * (velocities[1, k] - momentum[1])
        wk = m_k * (velocities[2, k] - momentum[2])
        d0 = mass_rates[k] * (velocities[0, k] - momentum[0]) + m_k * (
            accelerations_[0, k] - momentum_rate[0]
        )
        d1 = mass_rates[k] * (velocities[1, k] - momentum[1]) + m_k * (
            accelerations_[1, k] - momentum_rate[1]
        )
        d2 = mass_rates[k] * (velocities[2, k] - momentum[2]) + m_k * (
            accelerations_[2, k] - momentum_rate[2]
        )
        pull0 = gravity_scale * m_k * (gradient[0, k] - second[0] / total_mass)
        pull1 = gravity_scale * m_k * (gradient[1, k] - second[1] / total_mass)
        pull2 = gravity_scale * m_k * (gradient[2, k] - second[2] / total_mass)
        uk, vk, s = u[k], v[k], along[k]
        slope_squared = (u_slope[k] ** 2 + v_slope[k] ** 2) / length**2
        stretched = math.sqrt(stretch * stretch + slope_squared)
        local = (2.0 * strain + strain * strain + slope_squared) / (stretched + 1.0)
        tension = p.axial_stiffness * p.weights[k] * local / stretched
        xi_length = xi * length
        force_rigid[0] -= (
            d0 * arm[0, k]
            + wi * arm_rate[0, k]
            + d1 * arm[1, k]
            + wj * arm_rate[1, k]
            + d2 * arm[2, k]
            + wk * arm_rate[2, k]
        )
        force_rigid[1] += (
            spin * (wi * vk * cos_roll + wj * vk * sin_roll - wk * (s * sin_roll + uk * cos_roll))
            - (d0 * s - d1 * uk)
            - (wi * along_rate[k] - wj * u_rate[k])
        )
        force_rigid[2] += (
            xi_length * (spin * cos_roll * wk + roll_rate * wi - d1 - pull1)
            + (length_rate * (1.0 - xi)) * wj
            - length * stretch * tension
        )
        # J's columns: a, (s, -u, 0), (0, xi L, 0).
        columns[0, k, 0], columns[1, k, 0], columns[2, k, 0] = arm[0, k], arm[1, k], arm[2, k]
        columns[0, k, 1], columns[1, k, 1], columns[2, k, 1] = s, -uk, 0.0
        columns[0, k, 2], columns[1, k, 2], columns[2, k, 2] = 0.0, xi_length, 0.0
        for c in range(3):
            for r in range(3):
                column_sums[c, r] += m_k * columns[c, k, r]
                for s_ in range(3):
                    mass_rigid[r, s_] += m_k * columns[c, k, r] * columns[c, k, s_]
        on_shapes[k, 0] = -roll_rate * wj - spin * sin_roll * wk - d0 - pull0
        on_shapes[k, 1] = spin * (sin_roll * wi - cos_roll * wj) - d2 - pull2
        elastic_slope = tension / length
        on_slopes[k, 0] = flow[k] * wi - elastic_slope * u_slope[k]
        on_slopes[k, 1] = flow[k] * wk - elastic_slope * v_slope[k]
    for r in range(3):
        for s_ in range(3):
            for c in range(3):
                mass_rigid[r, s_] -= column_sums[c, r] * column_sums[c, s_] / total_mass

    # Projection onto the modes: rhs_modes[n, h, 0] the force, [n, h, 1:] the coupling
    # M_{A/B, rigid} = sum m phi (J - P / m), plane h = 0 (A, component i), 1 (B, k).
    rhs_modes = np.zeros((num_modes, 2, 4))
    for k in range(count):
        m_k = masses[k]
        for m in range(num_modes):
            phi = p.modal[k, m]
            dphi = p.modal[count + k, m]
            rhs_modes[m, 0, 0] += phi * on_shapes[k, 0] + dphi * on_slopes[k, 0]
            rhs_modes[m, 1, 0] += phi * on_shapes[k, 1] + dphi * on_slopes[k, 1]
            for r in range(3):
                rhs_modes[m, 0, 1 + r] += (
                    phi * m_k * (columns[0, k, r] - column_sums[0, r] / total_mass)
                )
                rhs_modes[m, 1, 1 + r] += (
                    phi * m_k * (columns[2, k, r] - column_sums[2, r] / total_mass)
                )

    # M_AA^{-1} = M_BB^{-1} by Sherman-Morrison, then the 3x3 Schur complement.
    ratio = tether_mass / total_mass
    factor = ratio / (1.0 - ratio * p.moment_projected)
    solved = np.zeros((num_modes, 2, 4))
    for m in range(num_modes):
        for j in range(num_modes):
            inverse = (p.gram_inverse[m, j] + factor * p.outer_projected[m, j]) / tether_mass
            for h in range(2):
                for r in range(4):
                    solved[m, h, r] += inverse * rhs_modes[j, h, r]
    reduced = np.zeros((4, 4))
    for m in range(num_modes):
        for h in range(2):
            for r in range(4):
                for s_ in range(4):
                    reduced[r, s_] += rhs_modes[m, h, r] * solved[m, h, s_]
    schur = np.empty((3, 3))
    right = np.empty(3)
    for r in range(3):
        right[r] = force_rigid[r] - reduced[1 + r, 0]
        for s_ in range(3):
            schur[r, s_] = mass_rigid[r, s_] - reduced[1 + r, 1 + s_]
    rigid = _solve_spd3_loops(schur, right)

    out = np.empty(2 * n)
    for i in range(n):
        out[i] = qdot[i] / scales[i]
    for r in range(3):
        out[n + r] = rigid[r] / (omega * scales[r])
    for m in range(num_modes):
        for h in range(2):
            value = solved[m, h, 0]
            for r in range(3):
                value -= solved[m, h, 1 + r] * rigid[r]
            i = 3 + h * num_modes + m
            out[n + i] = value / (omega * scales[i])
    return out


@register_jitable
def _solve_spd3_loops(matrix, rhs):
    """`_solve_spd3` on scalars (no fancy indexing), for Numba."""
    s0 = 1.0 / math.sqrt(matrix[0, 0])
    s1 = 1.0 / math.sqrt(matrix[1, 1])
    s2 = 1.0 / math.sqrt(matrix[2, 2])
    a00, a01, a02 = matrix[0, 0] * s0 * s0, matrix[0, 1] * s0 * s1, matrix[0, 2] * s0 * s2
    a10, a11, a12 = matrix[1, 0] * s1 * s0, matrix[1, 1] * s1 * s1, matrix[1, 2] * s1 * s2
    a20, a21, a22 = matrix[2, 0] * s2 * s0, matrix[2, 1] * s2 * s1, matrix[2, 2] * s2 * s2
    b0, b1, b2 = rhs[0] * s0, rhs[1] * s1, rhs[2] * s2
    c00 = a11 * a22 - a12 * a21
    c01 = a12 * a20 - a10 * a22
    c02 = a10 * a21 - a11 * a20
    c11 = a00 * a22 - a02 * a20
    c12 = a01 * a20 - a00 * a21
    c22 = a00 * a11 - a01 * a10
    det = a00 * c00 + a01 * c01 + a02 * c02
    out = np.empty(3)
    out[0] = s0 * (c00 * b0 + c01 * b1 + c02 * b2) / det
    out[1] = s1 * (c01 * b0 + c11 * b1 + c12 * b2) / det
    out[2] = s2 * (c02 * b0 + c12 * b1 + c22 * b2) / det
    return out


_compiled = None


def numba_rhs():
    """`_rhs_loops` compiled with `numba.njit` (once per process); call it as
    `f(t, y, params)`. Raises `ImportError` with a one-line message without numba."""
    global _compiled
    if numba is None:
        raise ImportError("numba is not installed; it is a benchmark extra: pip install numba")
    if _compiled is None:
        _compiled = numba.njit(_rhs_loops)
    return _compiled


def bound_numba_rhs(params: Parameters):
    """A compiled `f(t, y)` with `params` frozen into it as compile-time constants.

    Calling `rhs_numba` from Python makes Numba type the whole `Parameters` tuple (eight
    arrays) on every call, about 3 us of dispatch on a 4 us kernel; binding them once,
    as a user would for `solve_ivp`, leaves only (t, y) to check. Compiles on first call.
    """
    kernel = numba_rhs()

    @numba.njit
    def field(t, y):
        return kernel(t, y, params)

    return field


def rhs_numba(t: float, y: np.ndarray, params: Parameters) -> np.ndarray:
    """dy/dt (1/s) of the scaled state, from the Numba-compiled loop version."""
    return numba_rhs()(t, y, params)


# -- the same loops, evaluated symbolically for heyoka ---------------------------------


def heyoka_system(params: Parameters):
    """The ODE of `_rhs_loops` as heyoka expressions: (system, phase parameters).

    `_rhs_loops` is re-bound to globals in which `math` gives heyoka's functions and `np`
    makes object arrays, and run once on the state variables: the same source, so the same
    equations, as an expression graph. The law's three phases share one form,
    L = a + b e^{k t} + d t, with (a, b, k, d) the runtime parameters `par[0..3]`;
    `phases[i]` are their values in phase i (exponential, uniform, exponential approach).
    `system` is a list of (variable, expression) for `heyoka.taylor_adaptive`.
    """
    import types

    import heyoka as hy

    class Functions:
        sin, cos, sqrt, exp = hy.sin, hy.cos, hy.sqrt, hy.exp

    class Arrays:
        @staticmethod
        def empty(shape):
            return np.full(shape, 0.0, dtype=object)

        zeros = empty

        @staticmethod
        def array(values):
            return np.array(values, dtype=object)

    def length_history_symbolic(t, p):
        a, b, k, d = hy.par[0], hy.par[1], hy.par[2], hy.par[3]
        growth = hy.exp(k * t)
        return a + b * growth + d * t, b * k * growth + d, b * k * k * growth

    namespace = dict(globals(), math=Functions, np=Arrays)
    namespace["length_history"] = length_history_symbolic
    namespace["_solve_spd3_loops"] = types.FunctionType(_solve_spd3_loops.__code__, namespace)
    symbolic = types.FunctionType(_rhs_loops.__code__, namespace)
    size = 2 * params.scales.shape[0]
    variables = hy.make_vars(*[f"y{i}" for i in range(size)])
    rates = symbolic(hy.time, np.array(variables, dtype=object), params)
    c, l1 = params.rate, params.first_length
    phases = [
        [0.0, params.initial_length, c, 0.0],
        [l1 - c * l1 * params.first_switch, 0.0, 0.0, c * l1],
        [l1 + params.second_length, -l1 * math.exp(c * params.second_switch), -c, 0.0],
    ]
    return list(zip(variables, rates)), phases


# -- verification against the JAX model ----------------------------------------------


def verify(num_modes: int = 4, samples: int = 6, seed: int = 1) -> dict[str, float]:
    """Max norm-wise relative difference |f - f_jax| / |f_jax| of `rhs` and `rhs_numba`
    against `ModalModel.vector_field` over random states at times in all three phases."""
    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp

    import jaxtether as jt

    model = jt.ModalModel(
        jt.TetherSystem.shuttle_subsatellite(num_modes=num_modes),
        jt.KeplerOrbit.circular(220e3),
        jt.CombinationLaw(1e3, 5e-4, 10e3, 90e3),
    )
    params = parameters(model)
    field = jax.jit(lambda t, y: model.vector_field(t, y))
    compiled = numba_rhs()
    bound = bound_numba_rhs(params)
    rng = np.random.default_rng(seed)
    t1, t2 = params.first_switch, params.second_switch
    # Times inside each phase (and on each switch: the law's intervals are half-open).
    times = [0.0, 0.3 * t1, t1, 0.5 * (t1 + t2), t2, t2 + 5000.0, t2 + 30000.0]
    size = 3 + 2 * num_modes
    worst = {"numpy": 0.0, "numba": 0.0, "numba, bound": 0.0}
    for t in times:
        for _ in range(samples):
            q = rng.normal(size=size) * np.r_[0.3, 0.2, 1e-4, np.full(2 * num_modes, 5.0)]
            qdot = rng.normal(size=size) * np.r_[1e-3, 1e-3, 1e-6, np.full(2 * num_modes, 0.05)]
            y = np.asarray(model.pack(jnp.asarray(q), jnp.asarray(qdot)))
            expected = np.asarray(field(jnp.asarray(t), jnp.asarray(y)))
            norm = np.linalg.norm(expected)
            candidates = {
                "numpy": rhs(t, y, params),
                "numba": compiled(t, y, params),
                "numba, bound": bound(t, y),
            }
            for name, got in candidates.items():
                worst[name] = max(worst[name], float(np.linalg.norm(got - expected) / norm))
    return worst


if __name__ == "__main__":
    errors = verify()
    print(
        "max norm-wise relative difference against ModalModel.vector_field (N = 4, "
        f"42 states, 7 times in all three law phases): NumPy {errors['numpy']:.2e}, "
        f"Numba {errors['numba']:.2e}, Numba with bound parameters {errors['numba, bound']:.2e}"
    )
    if max(errors.values()) >= 1e-12:
        raise SystemExit("FAILED: above 1e-12")
