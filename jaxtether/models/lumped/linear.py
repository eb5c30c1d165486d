"""Small-oscillation frequencies of the bead chain, and continuum references for them.

`docs/validation.md`, section "Frequencies". The chain's frequencies come from the
Jacobian of its vector field at a fixed-length equilibrium (eq. V12); the references
solve the continuum equations of a tether of the same system independently (eqs.
V13-V14), so that the convergence study in the number of beads has a target.
"""

import jax
import jax.numpy as jnp
import numpy as np
import scipy.linalg
import scipy.optimize

from .model import LumpedModel
from .simulate import LumpedState


def _oscillation_frequencies(matrix):
    eigenvalues, eigenvectors = np.linalg.eig(matrix)
    keep = eigenvalues.imag > 1e-12
    order = np.argsort(eigenvalues.imag[keep])
    return eigenvalues.imag[keep][order], eigenvectors[:, keep][:, order]


def chain_frequencies(model: LumpedModel, state: LumpedState, t: float = 0.0) -> dict:
    """Angular frequencies (rad/s) of small motion about a fixed-length equilibrium.

    The linearised vector field (eq. V12) splits exactly into out-of-plane ($x_0$) and
    in-plane ($y_0$, $z_0$) blocks about a vertical equilibrium. In-plane modes are
    classed by the share of their displacement along the local vertical: axial if
    more than half, else pitch (the lowest) or in-plane string modes.

    **Returns:** a dict of ascending arrays: `roll`, `out_of_plane_strings`, `pitch`,
    `axial`, `in_plane_strings`. All beads must be released (`num_released` =
    `max_beads`).
    """
    count = int(state.num_released)
    if count != model.max_beads:
        raise ValueError(
            f"state has {count} beads out of max_beads = {model.max_beads}; linearise a "
            "fixed-length chain whose beads are all released."
        )
    nodes = model.num_nodes
    flat0 = jnp.concatenate([state.positions.ravel(), state.velocities.ravel()])
    num_released = state.num_released

    def field(flat):
        y = (flat[: 3 * nodes].reshape(nodes, 3), flat[3 * nodes :].reshape(nodes, 3))
        rates, accelerations = model.vector_field(jnp.asarray(t), y, num_released)
        return jnp.concatenate([rates.ravel(), accelerations.ravel()])

    jacobian = np.asarray(jax.jacfwd(field)(flat0))

    def block(components):
        index = np.concatenate(
            [np.arange(nodes) * 3 + c for c in components]
            + [3 * nodes + np.arange(nodes) * 3 + c for c in components]
        )
        return jacobian[np.ix_(index, index)], index

    out_matrix, _ = block([0])
    out_frequencies, _ = _oscillation_frequencies(out_matrix)
    in_matrix, _ = block([1, 2])
    in_frequencies, vectors = _oscillation_frequencies(in_matrix)
    vertical = np.sum(np.abs(vectors[:nodes]) ** 2, axis=0)
    along_track = np.sum(np.abs(vectors[nodes : 2 * nodes]) ** 2, axis=0)
    axial = vertical > along_track
    transverse = in_frequencies[~axial]
    return dict(
        roll=out_frequencies[:1],
        out_of_plane_strings=out_frequencies[1:],
        pitch=transverse[:1],
        axial=in_frequencies[axial],
        in_plane_strings=transverse[1:],
    )


def _tidal_tension(system, orbit, length, elements):
    """Static tension (N) at element ends of a straight vertical tether, eq. (V13).

    Per unit mass the net pull away from S at depth $D$ below it is
    $f(D) = \\mu/(R_0 - D)^2 - \\mu/R_0^2 + \\Omega^2 D$ (exact gravity and the
    centrifugal term of the orbital frame, circular orbit; $\\approx 3\\Omega^2 D$);
    the tension at depth $D$ carries $f$ of everything below. S lies
    $h = (m_b L + \\rho L^2/2)/m$ below A (paper eq. 1a). The stretch is ignored: a
    relative error of the order of the strain.
    """
    mu = float(orbit.gravitational_parameter)
    radius = float(orbit.semi_major_axis)
    rate = float(orbit.mean_motion)
    rho = float(system.line_density)
    m_b = float(system.subsatellite_mass)
    total = float(system.total_mass)
    below_shuttle = (m_b * length + 0.5 * rho * length**2) / total
    eta = np.linspace(0.0, length, elements + 1)
    depth = eta - below_shuttle

    def pull(d):
        return mu / (radius - d) ** 2 - mu / radius**2 + rate**2 * d

    # Cumulative trapezoid from B upward: fine enough at the element counts used here.
    loads = rho * pull(depth)
    widths = np.diff(eta)
    segment = 0.5 * (loads[1:] + loads[:-1]) * widths
    from_bottom = np.concatenate([np.cumsum(segment[::-1])[::-1], [0.0]])
    return eta, depth, from_bottom + m_b * pull(depth[-1])


def continuum_out_of_plane_frequencies(system, orbit, length, elements: int = 20000):
    """Out-of-plane frequencies (rad/s) of the continuous tether, eq. (V14).

    $\\rho\\ddot u = (T u')' - \\rho\\,\\mu/(R_0 - D)^3\\,u$ along the tether, with the
    end bodies $m_A = m_a - \\rho L$ at A and $m_b$ at B free to move, and the static
    tension $T$ of eq. (V13). Linear finite elements (row-sum mass), `elements` of
    them: their $O(h^2)$ error is below $10^{-8}$ relative here. Returns the roll
    frequency first, then the string modes.
    """
    eta, depth, tension = _tidal_tension(system, orbit, length, elements)
    mu = float(orbit.gravitational_parameter)
    radius = float(orbit.semi_major_axis)
    rho = float(system.line_density)
    widths = np.diff(eta)
    element_tension = 0.5 * (tension[1:] + tension[:-1])
    springs = element_tension / widths
    masses = np.zeros(elements + 1)
    masses[:-1] += 0.5 * rho * widths
    masses[1:] += 0.5 * rho * widths
    masses[0] += float(system.shuttle_mass) - rho * length
    masses[-1] += float(system.subsatellite_mass)
    diagonal = masses * mu / (radius - depth) ** 3
    diagonal[:-1] += springs
    diagonal[1:] += springs
    scale = 1.0 / np.sqrt(masses)
    eigenvalues = scipy.linalg.eigh_tridiagonal(
        diagonal * scale**2,
        -springs * scale[:-1] * scale[1:],
        eigvals_only=True,
        select="i",
        select_range=(0, 8),
    )
    frequencies = np.sqrt(np.abs(eigenvalues))
    # The lowest is the whole system tilting with the orbit plane (rate Omega): drop
    # it; the next is roll, then the string modes.
    return frequencies[1:]


def continuum_axial_frequencies(system, orbit, length, count: int = 3):
    """Axial frequencies (rad/s) of a uniform elastic rod between the end bodies, eq. (V15).

    $U = a\\cos\\beta\\eta + b\\sin\\beta\\eta$, $\\beta = \\omega/c$,
    $c = \\sqrt{EA/\\rho}$, with $-m_A\\omega^2 U(0) = EA\\,U'(0)$ and
    $m_b\\omega^2 U(L) = EA\\,U'(L)$; the gravity gradient along the vertical lowers
    every $\\omega^2$ by $3\\Omega^2$ (a uniform destabilising stiffness per unit mass).
    """
    ea = float(system.axial_stiffness)
    rho = float(system.line_density)
    m_b = float(system.subsatellite_mass)
    m_a = float(system.shuttle_mass) - rho * length
    speed = np.sqrt(ea / rho)
    rate = float(orbit.mean_motion)

    def determinant(beta):
        omega2 = (beta * speed) ** 2
        # Rows: boundary conditions at A and B on (a, b).
        row_a = [m_a * omega2, ea * beta]
        row_b = [
            m_b * omega2 * np.cos(beta * length) + ea * beta * np.sin(beta * length),
            m_b * omega2 * np.sin(beta * length) - ea * beta * np.cos(beta * length),
        ]
        return row_a[0] * row_b[1] - row_a[1] * row_b[0]

    grid = np.linspace(1e-9, (count + 1) * np.pi / length, 20000)
    values = np.array([determinant(b) for b in grid]) / grid**3
    roots = []
    for i in np.nonzero(np.sign(values[1:]) != np.sign(values[:-1]))[0]:
        root = scipy.optimize.brentq(lambda b: determinant(b) / b**3, grid[i], grid[i + 1])
        roots.append(root)
    omega = np.array(roots[:count]) * speed
    return np.sqrt(omega**2 - 3.0 * rate**2)
