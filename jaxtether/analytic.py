"""Closed-form librations for the degenerate case (docs/analytic.md).

The paper (after eq. 16) notes exact solutions for negligible vibration in a circular
orbit under uniform or exponential deployment, citing Modi and Misra (1978). This module
derives them for the *degenerate model*: a rigid, massless tether carrying the
subsatellite, $m_a \\gg m_b$, gravity-gradient torque, circular orbit of rate $\\Omega$.
Its librations obey (docs/analytic.md, eqs. A1-A2)

$$ \\ddot\\alpha\\cos^2\\gamma - 2(\\Omega + \\dot\\alpha)\\dot\\gamma\\sin\\gamma\\cos\\gamma
 + 2\\tfrac{\\dot L}{L}(\\Omega + \\dot\\alpha)\\cos^2\\gamma
 + 3\\Omega^2 \\sin\\alpha\\cos\\alpha\\cos^2\\gamma = 0, $$
$$ \\ddot\\gamma + 2\\tfrac{\\dot L}{L}\\dot\\gamma
 + [(\\Omega + \\dot\\alpha)^2 + 3\\Omega^2\\cos^2\\alpha]\\sin\\gamma\\cos\\gamma = 0, $$

and, linearised about the local vertical,
$\\ddot\\alpha + 2(\\dot L/L)\\dot\\alpha + 3\\Omega^2\\alpha = -2(\\dot L/L)\\Omega$,
$\\ddot\\gamma + 2(\\dot L/L)\\dot\\gamma + 4\\Omega^2\\gamma = 0$ (A3). Angles are
jaxtether's: deviations from the downward vertical, signs as in docs/physics.md.
"""

import diffrax
import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from .deployment import AbstractDeploymentLaw


def exponential_pitch(t, rate, mean_motion, pitch0=0.0, pitch_rate0=0.0):
    """Linearised pitch (rad) under $\\dot L = c L$ (eq. A4): constant coefficients.

    $\\alpha = \\alpha_s + e^{-ct}(a\\cos\\omega t + b\\sin\\omega t)$ with
    $\\alpha_s = -2c/(3\\Omega)$, $\\omega = \\sqrt{3\\Omega^2 - c^2}$. Requires
    $c^2 < 3\\Omega^2$. `t` (s), `rate` $c$ (1/s), `mean_motion` $\\Omega$ (rad/s),
    `pitch_rate0` (rad/s).
    """
    steady = -2.0 * rate / (3.0 * mean_motion)
    return steady + _damped(
        t, rate, jnp.sqrt(3.0 * mean_motion**2 - rate**2), pitch0 - steady, pitch_rate0
    )


def exponential_roll(t, rate, mean_motion, roll0=0.0, roll_rate0=0.0):
    """Linearised roll (rad) under $\\dot L = c L$ (eq. A5).

    $\\gamma = e^{-ct}(a\\cos\\omega t + b\\sin\\omega t)$, $\\omega = \\sqrt{4\\Omega^2 - c^2}$.
    """
    return _damped(t, rate, jnp.sqrt(4.0 * mean_motion**2 - rate**2), roll0, roll_rate0)


def _damped(t, rate, frequency, start, start_rate):
    cosine = start
    sine = (start_rate + rate * start) / frequency
    decay = jnp.exp(-rate * t)
    return decay * (cosine * jnp.cos(frequency * t) + sine * jnp.sin(frequency * t))


def uniform_pitch(t, rate, mean_motion, pitch0=0.0, pitch_rate0=0.0):
    """Linearised pitch (rad) under $L = L_i(1 + ct)$ (eq. A7).

    With $s = 1 + ct$ the equation becomes $(s\\alpha)'' + k^2 (s\\alpha) = -2\\Omega/c$,
    $k = \\sqrt3\\,\\Omega/c$: the solutions are spherical Bessel functions of order zero
    of $k s$, $\\sin(ks)/s$ and $\\cos(ks)/s$, about the particular solution
    $-2c/(3\\Omega s)$.
    """
    k = jnp.sqrt(3.0) * mean_motion / rate
    particular = -2.0 * rate / (3.0 * mean_motion)
    return _spherical(t, rate, k, pitch0, pitch_rate0, particular)


def uniform_roll(t, rate, mean_motion, roll0=0.0, roll_rate0=0.0):
    """Linearised roll (rad) under $L = L_i(1 + ct)$ (eq. A8), $k = 2\\Omega/c$."""
    return _spherical(t, rate, 2.0 * mean_motion / rate, roll0, roll_rate0, 0.0)


def _spherical(t, rate, k, start, start_rate, particular):
    s = 1.0 + rate * t
    # u = s * angle; u(1) = start, du/ds(1) = start + start_rate / c.
    cosine = start - particular
    sine = (start + start_rate / rate) / k
    phase = k * (s - 1.0)
    return (particular + cosine * jnp.cos(phase) + sine * jnp.sin(phase)) / s


class DegenerateLibration(eqx.Module):
    """The degenerate model's equations (A1-A3) as a diffrax vector field.

    State: (pitch, roll, pitch rate, roll rate) in rad and rad/s.

    **Fields:** `law`, `mean_motion` $\\Omega$ (rad/s), `linear` (static): the
    linearised equations (A3) instead of (A1-A2).
    """

    law: AbstractDeploymentLaw
    mean_motion: Float[Array, ""]
    linear: bool = eqx.field(static=True, default=True)

    def __call__(self, t, y, args=None):
        pitch, roll, pitch_rate, roll_rate = y
        history = self.law(t)
        relative = history.rate / history.length
        omega = self.mean_motion
        if self.linear:
            pitch_acceleration = -2.0 * relative * (omega + pitch_rate) - 3.0 * omega**2 * pitch
            roll_acceleration = -2.0 * relative * roll_rate - 4.0 * omega**2 * roll
        else:
            spin = omega + pitch_rate
            pitch_acceleration = (
                2.0 * spin * roll_rate * jnp.tan(roll)
                - 2.0 * relative * spin
                - 3.0 * omega**2 * jnp.sin(pitch) * jnp.cos(pitch)
            )
            roll_acceleration = -2.0 * relative * roll_rate - (
                spin**2 + 3.0 * omega**2 * jnp.cos(pitch) ** 2
            ) * jnp.sin(roll) * jnp.cos(roll)
        return jnp.stack([pitch_rate, roll_rate, pitch_acceleration, roll_acceleration])


@eqx.filter_jit
def simulate_degenerate(
    law: AbstractDeploymentLaw,
    mean_motion: ArrayLike,
    duration: ArrayLike,
    initial: Float[ArrayLike, " 4"],
    *,
    linear: bool = True,
    num_saves: int = 200,
    rtol: float = 1e-12,
    atol: float = 1e-14,
) -> tuple[Float[Array, " times"], Float[Array, "times 4"]]:
    """Integrate the degenerate model; returns (times (s), states (rad, rad/s))."""
    field = DegenerateLibration(law, jnp.asarray(mean_motion, dtype=float), linear)
    times = jnp.linspace(0.0, jnp.asarray(duration, dtype=float), num_saves)
    switches = law.switch_times
    solution = diffrax.diffeqsolve(
        diffrax.ODETerm(field),
        diffrax.Dopri8(),
        t0=0.0,
        t1=times[-1],
        dt0=None,
        y0=jnp.asarray(initial, dtype=float),
        saveat=diffrax.SaveAt(ts=times),
        stepsize_controller=diffrax.ClipStepSizeController(
            diffrax.PIDController(rtol=rtol, atol=atol),
            jump_ts=switches if switches.shape[0] > 0 else None,
        ),
        max_steps=100_000,
    )
    return solution.ts, solution.ys
