"""The quasi-static strain estimate shared by the modal and the bead models (eq. P15)."""

from jaxtyping import Array, ArrayLike, Float

from ..system import TetherSystem


def gravity_gradient_strain(
    system: TetherSystem,
    mean_motion: ArrayLike,
    length: ArrayLike,
    *,
    along: str = "shuttle_end",
) -> Float[Array, ""]:
    """Strain of a straight tether hanging along the local vertical in the gravity gradient.

    The tension at distance $s$ from the subsatellite of a vertical tether at rest in
    the orbital frame is $T(s) = 3\\Omega^2 [m_b L + \\rho_c (L^2 - s^2)/2]$ (gravity
    gradient plus centrifugal force, $3\\Omega^2$ per metre of height; eq. P15 without the
    reel's acceleration). `along = "shuttle_end"` gives its largest value
    $3\\Omega^2 L (m_b + \\rho_c L / 2) / EA$, at the reel; `along = "mean"` its mean over the
    tether $3\\Omega^2 L (m_b + \\rho_c L / 3) / EA$, the uniform strain of the modal model
    closest to that tension distribution. Both are starting points for Newton's method on
    the exact axial equation.

    **Arguments:** `system`; `mean_motion` $\\Omega$ (rad/s); `length` $L$ (m), unstretched.

    **Returns:** the strain (dimensionless).
    """
    # The divisor form (rho L / 2, rho L / 3) is the arithmetic of the three estimates
    # this function replaces, so every result is unchanged bit for bit.
    divisors = {"shuttle_end": 2.0, "mean": 3.0}
    if along not in divisors:
        raise ValueError(f"along = {along!r}; choose 'shuttle_end' or 'mean'.")
    divisor = divisors[along]
    return (
        3.0
        * mean_motion**2
        * length
        * (system.subsatellite_mass + system.line_density * length / divisor)
        / system.axial_stiffness
    )
