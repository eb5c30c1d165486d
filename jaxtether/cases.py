"""The paper's cases (Modi & Misra 1979, results section), shipped as mission files.

Each case is a TOML mission in `jaxtether/missions/`; `jaxtether reproduce CASE` runs
it, and `jaxtether run jaxtether/missions/CASE.toml` is the same thing.
"""

import dataclasses

from .deployment import AbstractDeploymentLaw
from .io.mission import Mission, shipped_mission, shipped_names, with_num_modes
from .orbit import KeplerOrbit
from .state import TetherState
from .system import TetherSystem

PAPER_STATEMENTS = {
    "fig2a": (
        "pitch attains a maximum of about 23 deg, then becomes quite small towards the "
        "terminal phase; B1 builds up to about 100 m from Coriolis excitation, then "
        "decreases when the deployment rate is reduced"
    ),
    "fig2b": (
        "non-zero initial transverse vibrations lead to the superposition of high "
        "frequency vibrations on the results of Fig. 2(a)"
    ),
    "fig2c": (
        "significant librations and transverse deformations of the tether for large L "
        "when aerodynamic drag is taken into account (plotted to a different scale)"
    ),
    "fig3": (
        "out-of-plane motion during the combination deployment: the initial "
        "disturbances decay, then the motion builds up in the terminal phase from the "
        "aerodynamic forces"
    ),
    "fig4": (
        "out-of-plane motion during exponential retrieval 100 km -> 4 km with drag: small "
        "initial libration and vibrations increase during retrieval (roll axis to +-40 "
        "deg, A1 to +-200 m, A2 to +-50 m)"
    ),
}
"""What the paper says of each case (results section and READING-NOTES.md)."""


def names() -> list[str]:
    """The shipped case names."""
    return shipped_names()


def mission(name: str, num_modes: int | None = None) -> Mission:
    """The shipped mission `name`, optionally with another number of modes (initial
    amplitudes truncated or padded with zeros)."""
    loaded = shipped_mission(name)
    if num_modes is not None:
        loaded = with_num_modes(loaded, num_modes)
    return loaded


@dataclasses.dataclass(frozen=True)
class Case:
    """A case as Python objects: `system`, `orbit`, `law`, `initial_state`, `orbits`."""

    name: str
    title: str
    system: TetherSystem
    orbit: KeplerOrbit
    law: AbstractDeploymentLaw
    initial_state: TetherState
    orbits: float
    paper: str


def case(name: str, num_modes: int | None = None) -> Case:
    loaded = mission(name, num_modes)
    return Case(
        name=name,
        title=loaded.output["title"],
        system=loaded.system,
        orbit=loaded.orbit,
        law=loaded.law,
        initial_state=loaded.initial_state,
        orbits=float(loaded.simulation["orbits"]),
        paper=PAPER_STATEMENTS.get(name, ""),
    )


def fig2a(num_modes: int = 4) -> Case:
    """Fig. 2(a): combination deployment 1 km -> ~100 km, in-plane, no drag, 6 orbits."""
    return case("fig2a", num_modes)
