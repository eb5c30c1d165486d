"""Feedback laws for deployment and retrieval (docs/physics.md, "Closed-loop reeling")."""

from typing import ClassVar, Literal

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from ..deployment import AbstractDeploymentLaw
from .base import AbstractFeedbackLaw, Observation


def _array(value) -> Float[Array, "..."]:
    return jnp.asarray(value, dtype=float)


class RuppTensionLaw(AbstractFeedbackLaw):
    """Rupp-type tension control, scheduled by phase (tension control, eq. R5).

    $T_c = m\\,\\Omega^2 \\big[k_L (L - L_c) + k_v \\dot L / \\Omega + k_e L_c\\big]$ with the
    gains $(k_L, k_v, k_e)$ and the commanded length $L_c$ of the current phase.

    Source: C. C. Rupp, "A tether tension control law for tethered subsatellites deployed
    along local vertical", NASA TM X-64963 (dated 1971 in later reference lists), and
    the patent of C. C. Rupp and R. R. Kissel, "Tetherline system for orbiting
    satellites" (NTIS report 1976, US patent 1978), whose abstract describes a reel
    tension "which takes into account the instantaneous length of the line, rate of
    change of the length of the line, and certain constants which vary depending upon
    the mode of operation, deployment, retrieval, or station keeping". The memo's own
    text was not available to this project: the form above (a tension linear in the
    length error and the rate, about the gravity-gradient tension $3 m \\Omega^2 L_c$ at
    $k_e = 3$) is the one that abstract describes; the gain values are ours, not Rupp's.
    For a straight radial tether it gives
    $\\ddot L = \\Omega^2 (3 - k_L)(L - L_c) - k_v \\Omega \\dot L + \\Omega^2 (3 - k_e) L_c$
    (eq. R6): stable for $k_L > 3$, $k_v > 0$.

    **Fields:**

    - `mass`: $m$ (kg), the subsatellite's; `mean_motion`: $\\Omega$ (rad/s).
    - `gains`: shape `(phases, 3)`, $(k_L, k_v, k_e)$ per phase (dimensionless).
    - `target_length`: shape `(phases,)`, $L_c$ (m) per phase.
    - `phase_end_times`: shape `(phases - 1,)`, increasing times (s) at which a phase ends.
    - `start_length`, `start_rate`: $L(0)$ (m), $\\dot L(0)$ (m/s).
    """

    mode: ClassVar[Literal["rate", "tension"]] = "tension"
    mass: Float[Array, ""]
    mean_motion: Float[Array, ""]
    gains: Float[Array, "phases 3"]
    target_length: Float[Array, " phases"]
    phase_end_times: Float[Array, " switches"]
    start_length: Float[Array, ""]
    start_rate: Float[Array, ""]

    def __init__(
        self,
        mass: ArrayLike,
        mean_motion: ArrayLike,
        gains: ArrayLike,
        target_length: ArrayLike,
        start_length: ArrayLike,
        start_rate: ArrayLike = 0.0,
        phase_end_times: ArrayLike = (),
    ):
        self.mass = _array(mass)
        self.mean_motion = _array(mean_motion)
        self.gains = jnp.atleast_2d(_array(gains))
        self.target_length = jnp.atleast_1d(_array(target_length))
        self.phase_end_times = jnp.reshape(_array(phase_end_times), (-1,))
        self.start_length = _array(start_length)
        self.start_rate = _array(start_rate)

    def __check_init__(self):
        phases = self.gains.shape[0]
        if self.gains.shape != (phases, 3):
            raise ValueError(
                f"RuppTensionLaw.gains has shape {self.gains.shape}; give (phases, 3): "
                "k_length, k_rate, k_equilibrium per phase."
            )
        if self.target_length.shape != (phases,):
            raise ValueError(
                f"RuppTensionLaw.target_length has shape {self.target_length.shape}; give "
                f"one length per phase ({phases})."
            )
        if self.phase_end_times.shape != (phases - 1,):
            raise ValueError(
                f"RuppTensionLaw.phase_end_times has shape {self.phase_end_times.shape}; "
                f"give phases - 1 = {phases - 1} increasing times."
            )

    @property
    def initial_length(self):
        return self.start_length

    @property
    def initial_rate(self):
        return self.start_rate

    @property
    def initial_acceleration(self):
        # The reel's acceleration follows from the tension balance (R2), not known
        # before the strain is: the quasi-static start assumes none.
        return jnp.zeros_like(self.start_rate)

    @property
    def switch_times(self):
        return self.phase_end_times

    def phase(self, t) -> Array:
        """Index of the phase at time `t` (s)."""
        return jnp.searchsorted(self.phase_end_times, t, side="right")

    def __call__(self, t, observation: Observation) -> Float[Array, ""]:
        phase = self.phase(t)
        k_length, k_rate, k_equilibrium = self.gains[phase]
        target = self.target_length[phase]
        omega = self.mean_motion
        return (
            self.mass
            * omega**2
            * (
                k_length * (observation.length - target)
                + k_rate * observation.length_rate / omega
                + k_equilibrium * target
            )
        )


class AxialDamping(eqx.Module):
    """Damping of the tether's axial vibration through the reel (rate control, eq. R11).

    $\\ddot L_c \\mathrel{+}= 2\\zeta\\,\\omega_a L\\dot\\epsilon$ with the axial frequency
    $\\omega_a = \\sqrt{EA / (m_b L)}$ of the subsatellite on the stretched tether: the
    reel pays out while the strain grows, so its speed follows the stretch $L\\epsilon$
    like a dashpot between the reel and the ground, and the axial oscillation of the
    stretch decays with damping ratio $\\zeta$ (docs/physics.md, R11). The schedule in
    $\\omega_a$ keeps the ratio the same at every length; a constant gain would
    over-damp the long tether, whose reel would then follow the slow change of the
    quasi-static strain by kilometres.

    **Fields:** `damping_ratio` $\\zeta$ (dimensionless); `axial_stiffness` $EA$ (N);
    `mass` $m_b$ (kg), the subsatellite's.
    """

    damping_ratio: Float[Array, ""]
    axial_stiffness: Float[Array, ""]
    mass: Float[Array, ""]

    def __init__(self, damping_ratio: ArrayLike, axial_stiffness: ArrayLike, mass: ArrayLike):
        self.damping_ratio = _array(damping_ratio)
        self.axial_stiffness = _array(axial_stiffness)
        self.mass = _array(mass)

    def frequency(self, length) -> Float[Array, ""]:
        """$\\omega_a$ (rad/s) at the unstretched length `length` (m)."""
        return jnp.sqrt(self.axial_stiffness / (self.mass * length))

    def acceleration(self, observation: Observation) -> Float[Array, ""]:
        """The reel acceleration (m/s^2) of eq. (R11)."""
        length = observation.length
        return 2.0 * self.damping_ratio * self.frequency(length) * length * observation.strain_rate


class TrackingLaw(AbstractFeedbackLaw):
    """A reference trajectory plus feedback on length, rate and libration (rate control).

    Any prescribed law $L_r(t)$ is the reference (eq. R7):
    $\\ddot L_c = \\ddot L_r + k_L \\Omega^2 (L_r - L) + k_v \\Omega (\\dot L_t - \\dot L)$,
    tracking the target rate
    $\\dot L_t = \\dot L_r + L\\,\\Omega\\,[k_\\alpha (\\alpha - \\alpha_r)
    + k_{\\dot\\alpha} \\dot\\alpha / \\Omega
    + k_\\gamma ((\\dot\\gamma / \\Omega)^2 - 4\\gamma^2)]$.

    Why these terms (docs/physics.md eqs. R8-R9): in the pitch equation the Coriolis
    term $2(\\dot L / L)(\\Omega + \\dot\\alpha)$ makes the relative rate $\\dot L / L$ a
    direct control of the pitch: $k_{\\dot\\alpha} > 0$ damps it (damping ratio about
    $k_{\\dot\\alpha} / \\sqrt 3$), $k_\\alpha > 0$ stiffens it. The roll is reached only
    through the damping term $2(\\dot L / L)\\dot\\gamma$: its libration energy changes
    at $-2 (\\dot L / L) \\dot\\gamma^2$, so paying out while $\\dot\\gamma^2$ is large and
    reeling in at the extremes ($k_\\gamma > 0$; the bracket has zero mean over a roll
    cycle at frequency $2\\Omega$) removes roll energy that a retrieval otherwise pumps
    in (amplitude $\\propto 1/L$).

    **Fields:**

    - `reference`: an `AbstractDeploymentLaw`, the reference $L_r(t)$.
    - `mean_motion`: $\\Omega$ (rad/s).
    - `length_gain` $k_L$, `rate_gain` $k_v$, `pitch_gain` $k_\\alpha$,
      `pitch_rate_gain` $k_{\\dot\\alpha}$, `roll_gain` $k_\\gamma$ (dimensionless).
    - `reference_pitch`: $\\alpha_r$ (rad), e.g. the drag equilibrium.
    - `feedforward`: $k_f$ (dimensionless, default `None`: off), the weight of the
      feedforward $k_f\\, d/dt[L\\Omega k_\\gamma(\\ldots)]$ of the roll part of
      $\\dot L_t$ (eq. R10), with the roll acceleration of (R8). With $k_f = 1$ the reel
      follows the roll modulation without the lag of the rate loop, so `rate_gain` can
      stay low (a rate loop slow against the string and axial modes) while the roll
      term, at $4\\Omega$, still acts in phase.
    - `axial_damping`: an `AxialDamping` (default `None`: off), eq. (R11), added to
      the command: damps the axial vibration that a retrieval otherwise lets grow into
      compression (docs/missions.md).
    """

    mode: ClassVar[Literal["rate", "tension"]] = "rate"
    reference: AbstractDeploymentLaw
    mean_motion: Float[Array, ""]
    length_gain: Float[Array, ""]
    rate_gain: Float[Array, ""]
    pitch_gain: Float[Array, ""]
    pitch_rate_gain: Float[Array, ""]
    roll_gain: Float[Array, ""]
    reference_pitch: Float[Array, ""]
    feedforward: Float[Array, ""] | None
    axial_damping: AxialDamping | None

    def __init__(
        self,
        reference: AbstractDeploymentLaw,
        mean_motion: ArrayLike,
        length_gain: ArrayLike = 1.0,
        rate_gain: ArrayLike = 10.0,
        pitch_gain: ArrayLike = 0.0,
        pitch_rate_gain: ArrayLike = 0.0,
        roll_gain: ArrayLike = 0.0,
        reference_pitch: ArrayLike = 0.0,
        feedforward: ArrayLike | None = None,
        axial_damping: AxialDamping | None = None,
    ):
        self.reference = reference
        self.mean_motion = _array(mean_motion)
        self.length_gain = _array(length_gain)
        self.rate_gain = _array(rate_gain)
        self.pitch_gain = _array(pitch_gain)
        self.pitch_rate_gain = _array(pitch_rate_gain)
        self.roll_gain = _array(roll_gain)
        self.reference_pitch = _array(reference_pitch)
        self.feedforward = None if feedforward is None else _array(feedforward)
        self.axial_damping = axial_damping

    @property
    def initial_length(self):
        return self.reference.initial_length

    @property
    def initial_rate(self):
        return self.reference(0.0).rate

    @property
    def initial_acceleration(self):
        return self.reference(0.0).acceleration

    @property
    def switch_times(self):
        return self.reference.switch_times

    def target_rate(self, t, observation: Observation) -> Float[Array, ""]:
        """$\\dot L_t$ (m/s), eq. (R7)."""
        omega = self.mean_motion
        libration = (
            self.pitch_gain * (observation.pitch - self.reference_pitch)
            + self.pitch_rate_gain * observation.pitch_rate / omega
            + self.roll_gain * ((observation.roll_rate / omega) ** 2 - 4.0 * observation.roll**2)
        )
        return self.reference(t).rate + observation.length * omega * libration

    def roll_rate_derivative(self, observation: Observation) -> Float[Array, ""]:
        """$d/dt$ of the roll part of $\\dot L_t$ (m/s^2), eq. (R10).

        $\\frac{d}{dt}\\big[L\\Omega k_\\gamma B\\big]
        = \\Omega k_\\gamma (\\dot L B + L \\dot B)$ with
        $B = (\\dot\\gamma/\\Omega)^2 - 4\\gamma^2$ and the roll acceleration of the rigid
        equation (R8), $\\ddot\\gamma = -2(\\dot L/L)\\dot\\gamma - 4\\Omega^2\\gamma$.
        """
        omega = self.mean_motion
        length, rate = observation.length, observation.length_rate
        roll, roll_rate = observation.roll, observation.roll_rate
        roll_acceleration = -2.0 * (rate / length) * roll_rate - 4.0 * omega**2 * roll
        bracket = (roll_rate / omega) ** 2 - 4.0 * roll**2
        bracket_dot = 2.0 * roll_rate * roll_acceleration / omega**2 - 8.0 * roll * roll_rate
        return omega * self.roll_gain * (rate * bracket + length * bracket_dot)

    def __call__(self, t, observation: Observation) -> Float[Array, ""]:
        reference = self.reference(t)
        omega = self.mean_motion
        command = (
            reference.acceleration
            + self.length_gain * omega**2 * (reference.length - observation.length)
            + self.rate_gain * omega * (self.target_rate(t, observation) - observation.length_rate)
        )
        # The feedforward and the axial damping are skipped (not multiplied by zero)
        # when off, so that the laws without them compute exactly what they did before
        # they existed.
        if self.feedforward is not None:
            command = command + self.feedforward * self.roll_rate_derivative(observation)
        if self.axial_damping is not None:
            command = command + self.axial_damping.acceleration(observation)
        return command
