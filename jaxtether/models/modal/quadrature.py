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
