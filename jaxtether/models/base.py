"""The interface between a model and the simulation layer (`jaxtether.simulate`).

A model is the fixed description of the system (mjx's "model"); the evolving state is a
flat vector $y$ that the model packs and unpacks. `simulate.solve` integrates any
`AbstractModel`:

- `ModalModel` (nonlinear) and `LinearisedModel` (the paper's comparison mode), both
  `AbstractModalModel`s, whose state is the scaled modal coordinates and rates;
- `control.ClosedLoopModel`, the modal model whose length is a state driven by a
  feedback law (`jaxtether.control`).

The bead model (`models/lumped/`) does not implement it: its state is a pytree of bead
positions with a number of released beads that changes at events, integrated by its own
loop (`models/lumped/simulate.py`), so `pack`/`unpack` of modal coordinates has no
meaning for it.
"""

import abc

import equinox as eqx
from jaxtyping import Array, ArrayLike, Float

from ..orbit import KeplerOrbit
from ..system import TetherSystem


class ModelOutputs(eqx.Module):
    """The saved quantities of one state (SI units).

    **Fields:** `coordinates`, `velocities` ($q$, $\\dot q$, docs/physics.md eq. P1);
    `length` $L$ (m); `tension_shuttle`, `tension_subsatellite` (N); `jacobi` (J);
    `command`: the quantity a feedback law commands (m/s^2 for rate control, N for
    tension control), and `length_rate` $\\dot L$ (m/s), or `None` for a prescribed law.
    """

    coordinates: Float[Array, " coordinates"]
    velocities: Float[Array, " coordinates"]
    length: Float[Array, ""]
    tension_shuttle: Float[Array, ""]
    tension_subsatellite: Float[Array, ""]
    jacobi: Float[Array, ""]
    command: Float[Array, ""] | None = None
    length_rate: Float[Array, ""] | None = None


class AbstractModel(eqx.Module):
    """What `simulate.solve` needs from a model.

    **Fields:** `system` (`TetherSystem`), `orbit` (`KeplerOrbit`).
    """

    system: eqx.AbstractVar[TetherSystem]
    orbit: eqx.AbstractVar[KeplerOrbit]

    @abc.abstractmethod
    def initial_state(
        self, coordinates: Float[Array, " coordinates"], velocities: Float[Array, " coordinates"]
    ) -> Float[Array, " state"]:
        """The state vector $y(0)$ from the modal coordinates $q$ and rates $\\dot q$ (SI)."""

    @abc.abstractmethod
    def vector_field(self, t, y, args=None) -> Float[Array, " state"]:
        """diffrax vector field $dy/dt$."""

    @property
    @abc.abstractmethod
    def switch_times(self) -> Float[Array, " switches"]:
        """Times (s) where the vector field jumps, for the integrator to step onto."""

    @abc.abstractmethod
    def static_strain(
        self, t: ArrayLike, pitch: ArrayLike = 0.0, roll: ArrayLike = 0.0
    ) -> Float[Array, ""]:
        """Quasi-static strain of the straight tether at `pitch`, `roll` (rad), time `t` (s)."""

    @abc.abstractmethod
    def outputs(self, t, y) -> ModelOutputs:
        """The saved quantities at time `t` (s) in state `y`."""
