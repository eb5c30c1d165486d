"""Gauss-Legendre nodes along the tether and the sine modes sampled on them."""

import functools

import numpy as np


@functools.cache
def modal_quadrature(num_modes: int, num_points: int):
    """Nodes and weights on $\\xi = y / L \\in [0, 1]$ with the mode shapes there.

    **Returns:** `(nodes, weights, shapes, slopes)` as NumPy constants:
    `nodes`, `weights` of shape `(num_points,)`; `shapes[k, n-1]` is
    $\\phi_n(\\xi_k) = \\sqrt 2 \\sin(n \\pi \\xi_k)$ (paper eq. 4) and `slopes[k, n-1]`
    is $d\\phi_n / d\\xi$ at $\\xi_k$, both of shape `(num_points, num_modes)`.
    """
    unit_nodes, unit_weights = np.polynomial.legendre.leggauss(num_points)
    nodes = 0.5 * (unit_nodes + 1.0)
    weights = 0.5 * unit_weights
    wavenumbers = np.pi * np.arange(1, num_modes + 1)
    shapes = np.sqrt(2.0) * np.sin(np.outer(nodes, wavenumbers))
    slopes = np.sqrt(2.0) * wavenumbers * np.cos(np.outer(nodes, wavenumbers))
    return nodes, weights, shapes, slopes


def end_slopes(num_modes: int):
    """$d\\phi_n / d\\xi$ at the Shuttle end ($\\xi = 0$) and subsatellite end ($\\xi = 1$)."""
    wavenumbers = np.pi * np.arange(1, num_modes + 1)
    at_shuttle = np.sqrt(2.0) * wavenumbers
    at_subsatellite = at_shuttle * (-1.0) ** np.arange(1, num_modes + 1)
    return at_shuttle, at_subsatellite


def num_axial_shapes(num_modes: int) -> int:
    """$K = 2N + 3$ axial shapes for $N$ transverse modes per plane (eq. P20)."""
    return 2 * num_modes + 3


@functools.cache
def axial_quadrature(num_modes: int, num_points: int):
    """The axial strain shapes of eq. (P20) on the quadrature nodes, and at the ends.

    The raw shapes are $P_1, P_2, P_3$ (Legendre polynomials of $2\\xi - 1$: the tidal
    tension is quadratic along a straight tether, its rate of change cubic) and
    $\\cos(j\\pi\\xi)$, $j = 1..2N$ (the span of the slope terms $u_\\xi^2 + v_\\xi^2$ of
    $N$ sine modes); all have zero mean, so the displacement $\\psi = \\int_0^\\xi s$
    vanishes at both ends and the mean strain stays $\\epsilon$. They are
    orthonormalised in the quadrature's inner product $\\sum_k w_k s_m s_n$ (a QR
    factorisation, once), so that the straight tether's axial stiffness is
    $(EA/L)\\,I$.

    **Returns:** `(strains, displacements, ends)` as NumPy constants: `strains[k, m]`
    $= s_m(\\xi_k)$ and `displacements[k, m]` $= \\psi_m(\\xi_k)$, shape
    `(num_points, K)`; `ends[0]`, `ends[1]`: $s_m$ at the Shuttle end ($\\xi = 0$) and
    at the subsatellite end ($\\xi = 1$).
    """
    nodes, weights, _, _ = modal_quadrature(0, num_points)
    raw_strains, raw_displacements = _raw_axial_shapes(nodes, num_modes)
    _, triangle = np.linalg.qr(np.sqrt(weights)[:, None] * raw_strains)
    inverse = np.linalg.inv(triangle)
    end_strains, _ = _raw_axial_shapes(np.array([0.0, 1.0]), num_modes)
    return raw_strains @ inverse, raw_displacements @ inverse, end_strains @ inverse


def _raw_axial_shapes(xi, num_modes: int):
    """Strains and displacements of the raw shapes of `axial_quadrature` at `xi`."""
    xi = np.asarray(xi, dtype=float)
    legendre = np.polynomial.legendre.legvander(2.0 * xi - 1.0, 4)
    degrees = np.arange(1, 4)
    # int_0^xi P_m(2s - 1) ds = [P_{m+1} - P_{m-1}](2 xi - 1) / (2 (2m + 1)).
    polynomial_strains = legendre[:, 1:4]
    polynomial_displacements = (legendre[:, 2:5] - legendre[:, 0:3]) / (2.0 * (2.0 * degrees + 1))
    wavenumbers = np.pi * np.arange(1, 2 * num_modes + 1)
    cosine_strains = np.cos(np.outer(xi, wavenumbers))
    cosine_displacements = np.sin(np.outer(xi, wavenumbers)) / wavenumbers
    return (
        np.hstack([polynomial_strains, cosine_strains]),
        np.hstack([polynomial_displacements, cosine_displacements]),
    )
