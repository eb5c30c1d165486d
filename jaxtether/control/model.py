"""The closed-loop model: the modal model with the length and its rate as states."""

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from ..deployment import AbstractDeploymentLaw, LengthHistory
from ..models.base import AbstractModel, ModelOutputs
from ..models.modal import AbstractGeneralisedForce, ModalModel, StaticEquilibrium
from ..orbit import KeplerOrbit
from ..system import TetherSystem
from .base import AbstractFeedbackLaw, Observation, Reel, ReelLimits


class HeldLength(AbstractDeploymentLaw):
    """$L$, $\\dot L$, $\\ddot L$ held at given values for one vector-field evaluation.

    The closed-loop model evaluates the modal equations (P12) with the length taken
    from its state: this "law" hands them the current values at any time.
    **Fields:** `length` (m), `rate` (m/s), `acceleration` (m/s^2).
    """

    length: Float[Array, ""]
    rate: Float[Array, ""]
    acceleration: Float[Array, ""]

    @property
    def initial_length(self):
        return self.length

    @property
    def switch_times(self):
        return jnp.zeros((0,))

    def __call__(self, t: ArrayLike) -> LengthHistory:
        return LengthHistory(self.length, self.rate, self.acceleration)


class ClosedLoopModel(AbstractModel):
    """The nonlinear modal model with the reel in the loop (docs/physics.md eqs. R1-R4).

    State: $y = [y_{modal},\\ L / \\ell,\\ \\dot L / (\\Omega \\ell)]$, the modal model's
    scaled state followed by the length and its rate in units of the initial length
    $\\ell$ (so the integrator's tolerance on them is relative). The law's command gives
    $\\ddot L$: directly under rate control (eq. R1), through the `Reel` (eq. R2) under
    tension control; `limits` bound it (eqs. R3-R4).

    **Fields:** `system`, `orbit`, `forces` (as `ModalModel`); `law` (an
    `AbstractFeedbackLaw`); `reel` (a `Reel`, used under tension control); `limits`
    (`ReelLimits`).
    """

    system: TetherSystem
    orbit: KeplerOrbit
    law: AbstractFeedbackLaw
    forces: tuple[AbstractGeneralisedForce, ...] = ()
    reel: Reel = eqx.field(default_factory=Reel)
    limits: ReelLimits = eqx.field(default_factory=ReelLimits)

    @property
    def command_name(self) -> str:
        """The CSV column name (with unit) of the commanded quantity."""
        return {"rate": "reel_acceleration_m_per_s2", "tension": "reel_tension_N"}[self.law.mode]

    @property
    def length_scale(self) -> Float[Array, ""]:
        return jax.lax.stop_gradient(self.law.initial_length)

    def modal(self, length: LengthHistory) -> ModalModel:
        """The modal model at the given length, rate and acceleration."""
        held = HeldLength(length.length, length.rate, length.acceleration)
        return ModalModel(self.system, self.orbit, held, self.forces)

    def _split(self, y):
        scale = self.length_scale
        length = y[-2] * scale
        rate = y[-1] * (self.orbit.mean_motion * scale)
        return y[:-2], length, rate

    def control(self, t, y) -> tuple[Float[Array, ""], Float[Array, ""], ModalModel]:
        """The command, the resulting $\\ddot L$ (m/s^2), and the modal model at `t`, `y`."""
        modal_state, length, rate = self._split(y)
        at_rest = self.modal(LengthHistory(length, rate, jnp.zeros_like(length)))
        q, qdot = at_rest.unpack(modal_state)
        # The tensions of eq. (P14) depend on the length, not on its acceleration; with
        # axial shapes, their quasi-static loads (eq. P22) are taken at zero reel
        # acceleration, the one value known before the command.
        tension_a, tension_b = at_rest.end_tensions(t, q, qdot)
        observation = Observation(
            time=t,
            length=length,
            length_rate=rate,
            pitch=q[0],
            roll=q[1],
            pitch_rate=qdot[0],
            roll_rate=qdot[1],
            tension_shuttle=tension_a,
            tension_subsatellite=tension_b,
            strain=q[2],
            strain_rate=qdot[2],
        )
        command = self.law(t, observation)
        if self.law.mode == "tension":
            command = self.limits.tension(command)
            acceleration = self.reel.acceleration(tension_a, command, rate)
        else:
            acceleration = command
        acceleration = self.limits.acceleration(acceleration, rate, tension_a)
        return command, acceleration, self.modal(LengthHistory(length, rate, acceleration))

    # -- the simulation interface (`AbstractModel`) ----------------------------------
    def initial_state(self, coordinates, velocities) -> Float[Array, " state"]:
        length = self.law.initial_length
        rate = self.law.initial_rate
        modal = self.modal(LengthHistory(length, rate, jnp.zeros_like(length)))
        scale = self.length_scale
        extra = jnp.stack([length / scale, rate / (self.orbit.mean_motion * scale)])
        return jnp.concatenate([modal.pack(coordinates, velocities), extra])

    def vector_field(self, t, y, args=None) -> Float[Array, " state"]:
        _, acceleration, modal = self.control(t, y)
        modal_state, _, rate = self._split(y)
        scale = self.length_scale
        extra = jnp.stack([rate / scale, acceleration / (self.orbit.mean_motion * scale)])
        return jnp.concatenate([modal.vector_field(t, modal_state), extra])

    @property
    def switch_times(self) -> Float[Array, " switches"]:
        return self.law.switch_times

    def static_strain(self, t, pitch=0.0, roll=0.0) -> Float[Array, ""]:
        """Eq. (P15) at the initial length, rate and the law's initial acceleration."""
        law = self.law
        modal = self.modal(
            LengthHistory(law.initial_length, law.initial_rate, law.initial_acceleration)
        )
        return modal.static_strain(t, pitch, roll)

    def static_equilibrium(self, t, pitch=0.0) -> StaticEquilibrium:
        """Eq. (P16) at the initial length, rate and the law's initial acceleration."""
        law = self.law
        modal = self.modal(
            LengthHistory(law.initial_length, law.initial_rate, law.initial_acceleration)
        )
        return modal.static_equilibrium(t, pitch)

    def outputs(self, t, y) -> ModelOutputs:
        command, _, modal = self.control(t, y)
        modal_state, length, rate = self._split(y)
        q, qdot = modal.unpack(modal_state)
        tension_a, tension_b = modal.end_tensions(t, q, qdot)
        return ModelOutputs(
            coordinates=q,
            velocities=qdot,
            length=length,
            tension_shuttle=tension_a,
            tension_subsatellite=tension_b,
            jacobi=modal.jacobi_integral(t, q, qdot),
            command=command,
            length_rate=rate,
        )
