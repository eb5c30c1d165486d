"""The paper's cases (Modi & Misra 1979, results section), as ready-made inputs."""

import dataclasses

from .deployment import AbstractDeploymentLaw, CombinationLaw
from .orbit import KeplerOrbit
from .state import TetherState
from .system import TetherSystem


@dataclasses.dataclass(frozen=True)
class Case:
    """One simulation case: what to simulate, for how long, and what the paper says.

    **Fields:** `name`; `title`; `system`; `orbit`; `law`; `initial_state`; `orbits`
    (duration, in orbital periods); `paper` (the paper's statements about the case).
    """

    name: str
    title: str
    system: TetherSystem
    orbit: KeplerOrbit
    law: AbstractDeploymentLaw
    initial_state: TetherState
    orbits: float
    paper: str


def fig2a(num_modes: int = 4) -> Case:
    """Fig. 2(a): in-plane combination deployment, no drag, no initial vibration.

    $c = 5 \\times 10^{-4}$ 1/s, $L_i$ = 1 km, $L_1$ = 10 km, $L_2$ = 90 km, circular orbit
    at 220 km, 6 orbits; the tether starts along the local vertical with its
    quasi-static stretch, moving out at the reel speed.
    """
    return Case(
        name="fig2a",
        title="Fig. 2(a): combination deployment 1 km -> ~100 km, in-plane, no drag",
        system=TetherSystem.shuttle_subsatellite(num_modes=num_modes),
        orbit=KeplerOrbit.circular(220e3),
        law=CombinationLaw(1e3, 5e-4, 10e3, 90e3),
        initial_state=TetherState(num_modes),
        orbits=6.0,
        paper=(
            "pitch attains a maximum of about 23 deg, then becomes quite small towards "
            "the terminal phase; B1 builds up to about 100 m from Coriolis excitation, "
            "then decreases when the deployment rate is reduced"
        ),
    )


CASES = {"fig2a": fig2a}
"""Registry of case builders by name, as used by `jaxtether reproduce`."""
