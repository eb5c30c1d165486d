"""Material damping of the tether: a Kelvin-Voigt tension, as a generalised force.

The paper's tether is perfectly elastic, so nothing in the model removes the energy of
its axial and string vibrations. A real braided tether dissipates some of it in the
material. The simplest model of that is Kelvin-Voigt: the tension is
$EA\\,(e + \\tau\\, De/Dt)$, with $e$ the local strain of eq. (P10) and $De/Dt$ its rate
following the material (docs/physics.md, eqs. P17-P19).
"""

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ... import _validation
from .forces import AbstractGeneralisedForce, ForceContext
from .lagrangian import local_strain, split_coordinates
from .quadrature import axial_quadrature, modal_quadrature


class MaterialDamping(AbstractGeneralisedForce):
    """The damping part $EA\\,\\tau\\, De/Dt$ of a Kelvin-Voigt tension (eq. P18).

    $Q_i = -EA\\,\\tau\\,L \\int_0^1 \\frac{De}{Dt}\\,\\frac{\\partial e}{\\partial q_i}\\,
    d\\xi$: the virtual work of the damping tension through the strain's variation, with
    the material rate $De/Dt = \\partial_q e\\,\\dot q + \\partial_L e\\,\\dot L +
    \\partial_\\xi e\\,\\dot\\xi$ and $\\dot\\xi = (1 - \\xi)\\dot L / L$ (a material point
    keeps its unstretched distance $(1 - \\xi) L$ from the subsatellite while the reel
    moves; eq. P17). Its power is $-EA\\,\\tau L \\int (De/Dt)\\,\\partial_q e\\,\\dot q\\,
    d\\xi$, which at fixed length is $-EA\\,\\tau L \\int (De/Dt)^2 d\\xi \\le 0$.

    With `tension_only` the force acts only where the local strain is positive: a slack
    stretch of tether carries no force, elastic or viscous.

    For a small axial oscillation of a straight tether at fixed length the damping
    ratio is $\\zeta = \\omega_a \\tau / 2$ at the axial frequency $\\omega_a$
    (eq. P19), whatever the mass that oscillates; `tests/test_damping.py` measures it.

    **Fields:**

    - `retardation_time`: $\\tau$ (s), finite and $\\ge 0$; 0 is no damping.
    """

    retardation_time: Float[Array, ""]

    def __init__(self, retardation_time: ArrayLike):
        self.retardation_time = jnp.asarray(retardation_time, dtype=float)

    def __check_init__(self):
        _validation.require_nonnegative("retardation_time", self.retardation_time, "s")

    def __call__(
        self,
        t: Float[Array, ""],
        coordinates: Float[Array, " coordinates"],
        velocities: Float[Array, " coordinates"],
        context: ForceContext,
    ) -> Float[Array, " coordinates"]:
        # Written out (eq. P18) rather than differentiated: this runs inside every
        # right-hand side evaluation. tests/test_damping.py holds it equal to the
        # virtual work of the damping tension computed by automatic differentiation.
        system = context.system
        num_modes = system.num_modes
        nodes, weights, shapes, slopes = modal_quadrature(num_modes, system.quadrature_points)
        wavenumbers = np.pi * np.arange(1, num_modes + 1)
        curvatures = -shapes * wavenumbers**2  # d(slope)/dxi of the sine modes
        length, length_rate = context.length.length, context.length.rate
        _, _, strain, out_of_plane, in_plane = split_coordinates(coordinates, num_modes)
        _, _, strain_rate, out_of_plane_rate, in_plane_rate = split_coordinates(
            velocities, num_modes
        )
        # Slopes d/dxi at the nodes, their rates, and their xi-derivatives (eq. P17).
        u, v = slopes @ out_of_plane, slopes @ in_plane
        u_rate, v_rate = slopes @ out_of_plane_rate, slopes @ in_plane_rate
        u_xi, v_xi = curvatures @ out_of_plane, curvatures @ in_plane
        slope_squared = (u**2 + v**2) / length**2
        stretched = jnp.sqrt((1.0 + strain) ** 2 + slope_squared)  # 1 + e (eq. P10)
        xi_rate = (1.0 - nodes) * length_rate / length
        slope_squared_rate = (
            2.0 * (u * (u_rate + xi_rate * u_xi) + v * (v_rate + xi_rate * v_xi)) / length**2
            - 2.0 * slope_squared * length_rate / length
        )
        material_rate = ((1.0 + strain) * strain_rate + 0.5 * slope_squared_rate) / stretched
        if system.tension_only:
            # A slack stretch of tether carries no force, elastic or viscous.
            local = local_strain(strain, slope_squared)
            material_rate = jnp.where(local > 0.0, material_rate, 0.0)
        # Q_i = -EA tau L sum_k w_k (De/Dt)_k de_k/dq_i, with de/d(epsilon) = (1 + eps) / r
        # and de/dA_n = u S_kn / (r L^2) (B_n with v); the angles do not enter e.
        weighted = weights * material_rate / stretched
        scale = system.axial_stiffness * self.retardation_time
        parts = [
            jnp.zeros(2),
            (-scale * length * (1.0 + strain) * jnp.sum(weighted))[None],
            -scale / length * (slopes.T @ (weighted * u)),
            -scale / length * (slopes.T @ (weighted * v)),
        ]
        if system.axial_shapes:
            # On the axial shapes (eq. P22): de/dC_m = (1 + eps) s_m / (r L).
            axial_strains, _, _ = axial_quadrature(num_modes, system.quadrature_points)
            parts.append(-scale * (1.0 + strain) * (axial_strains.T @ weighted))
        return jnp.concatenate(parts)
