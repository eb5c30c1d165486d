"""End bodies and tether: the fixed physical description of the system."""

import types
from typing import Any

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from . import _validation

# Kevlar 49 density (kg/m^3), DuPont Kevlar technical guide, used to turn the paper's
# line density into a tether diameter.
_KEVLAR_DENSITY = 1440.0

_PAPER_LINE_DENSITY = 1.5e-3
SHUTTLE_SUBSATELLITE = types.MappingProxyType(
    dict(
        shuttle_mass=2.0e5,
        subsatellite_mass=150.0,
        line_density=_PAPER_LINE_DENSITY,
        axial_stiffness=5.0e4,
        tether_diameter=float(np.sqrt(4.0 * _PAPER_LINE_DENSITY / (np.pi * _KEVLAR_DENSITY))),
        subsatellite_drag_area=float(np.pi * 0.5**2),
    )
)
"""The paper's Shuttle/subsatellite parameters in SI units (`TetherSystem.shuttle_subsatellite`
says where each comes from), as plain floats: reading them builds no array, so a module
can take defaults from them at import without starting JAX (whose CPU devices are fixed
when it starts, `jaxtether.runtime.request_host_devices`)."""


class TetherSystem(eqx.Module):
    """Shuttle (body A), subsatellite (body B) and the tether between them.

    The tether leaves a reel at the Shuttle's attachment point. `shuttle_mass` is the
    Shuttle with its reel and the whole tether, stowed or deployed, so that the total
    mass $m$ = `shuttle_mass` + `subsatellite_mass` stays constant while the tether
    pays out; the mass at the attachment point at time $t$ is
    `shuttle_mass` $- \\rho_c L(t)$ (`docs/physics.md`, eq. P3). The centre of mass S of
    the whole system follows the Keplerian orbit (paper eq. 1a).

    **Fields:**

    - `shuttle_mass`: $m_a$ (kg), finite.
    - `subsatellite_mass`: $m_b$ (kg).
    - `line_density`: $\\rho_c$, mass per unstretched length (kg/m).
    - `axial_stiffness`: $EA$ (N); the paper's stiffness $5 \\times 10^4 / L$ N/m is
      $EA = 5 \\times 10^4$ N.
    - `tether_diameter`: $d_c$ (m), for drag.
    - `subsatellite_drag_area`: $A_b$ (m^2), frontal area, for drag.
    - `num_modes`: $N$, sine modes per transverse plane (static: it fixes shapes).
    - `tension_only`: if true the tether goes slack instead of pushing (static).
    - `quadrature_points`: Gauss-Legendre nodes along the tether (static); `None`
      picks $\\max(24, 6N + 8)$, which integrates the modal products to round-off
      (checked in `tests/test_modal_model.py`).
    - `axial_strain`: `"quasi-static"` (the default): a strain that varies along the
      tether, its variation balancing the instantaneous axial loads (static;
      `docs/physics.md`, eqs. P20-P23); or `"uniform"`: the paper's single strain, one
      tension along the whole tether (`shuttle_subsatellite`, the paper's case, uses it).
    """

    shuttle_mass: Float[Array, ""]
    subsatellite_mass: Float[Array, ""]
    line_density: Float[Array, ""]
    axial_stiffness: Float[Array, ""]
    tether_diameter: Float[Array, ""]
    subsatellite_drag_area: Float[Array, ""]
    num_modes: int = eqx.field(static=True)
    tension_only: bool = eqx.field(static=True)
    quadrature_points: int = eqx.field(static=True)
    axial_strain: str = eqx.field(static=True)

    def __init__(
        self,
        shuttle_mass: ArrayLike,
        subsatellite_mass: ArrayLike,
        line_density: ArrayLike,
        axial_stiffness: ArrayLike,
        tether_diameter: ArrayLike = 1e-3,
        subsatellite_drag_area: ArrayLike = 0.785,
        num_modes: int = 4,
        tension_only: bool = False,
        quadrature_points: int | None = None,
        axial_strain: str = "quasi-static",
    ):
        self.shuttle_mass = jnp.asarray(shuttle_mass, dtype=float)
        self.subsatellite_mass = jnp.asarray(subsatellite_mass, dtype=float)
        self.line_density = jnp.asarray(line_density, dtype=float)
        self.axial_stiffness = jnp.asarray(axial_stiffness, dtype=float)
        self.tether_diameter = jnp.asarray(tether_diameter, dtype=float)
        self.subsatellite_drag_area = jnp.asarray(subsatellite_drag_area, dtype=float)
        if not isinstance(num_modes, (int, np.integer)) or num_modes < 0:
            raise ValueError(f"num_modes = {num_modes!r}; give a whole number of modes >= 0.")
        self.num_modes = int(num_modes)
        self.tension_only = bool(tension_only)
        if quadrature_points is None:
            quadrature_points = max(24, 6 * self.num_modes + 8)
        if quadrature_points < 2:
            raise ValueError(f"quadrature_points = {quadrature_points}; use at least 2.")
        self.quadrature_points = int(quadrature_points)
        if axial_strain not in ("uniform", "quasi-static"):
            raise ValueError(
                f"axial_strain = {axial_strain!r}; use 'uniform' (the paper's single strain)"
                " or 'quasi-static' (a strain that varies along the tether with the loads)."
            )
        self.axial_strain = str(axial_strain)
        if self.axial_shapes >= self.quadrature_points:
            raise ValueError(
                f"axial_strain = 'quasi-static' with num_modes = {self.num_modes} needs more"
                f" than {self.axial_shapes} quadrature points (quadrature_points ="
                f" {self.quadrature_points})."
            )

    def __check_init__(self):
        _validation.require_positive("shuttle_mass", self.shuttle_mass, "kg")
        _validation.require_positive("subsatellite_mass", self.subsatellite_mass, "kg")
        _validation.require_positive("line_density", self.line_density, "kg/m")
        _validation.require_positive("axial_stiffness", self.axial_stiffness, "N")
        _validation.require_positive("tether_diameter", self.tether_diameter, "m")
        _validation.require_nonnegative(
            "subsatellite_drag_area", self.subsatellite_drag_area, "m^2"
        )

    def __repr__(self):
        text = _validation.describe(
            self,
            {
                "shuttle_mass": "kg",
                "subsatellite_mass": "kg",
                "line_density": "kg/m",
                "axial_stiffness": "N",
                "tether_diameter": "m",
                "subsatellite_drag_area": "m^2",
            },
        )
        axial = f", axial_strain={self.axial_strain!r}" if self.axial_shapes else ""
        return text[:-1] + f", num_modes={self.num_modes}{axial}, tension_only={self.tension_only})"

    @property
    def total_mass(self) -> Float[Array, ""]:
        """$m = m_a + m_b$ (kg), constant during deployment."""
        return self.shuttle_mass + self.subsatellite_mass

    @property
    def axial_shapes(self) -> int:
        """$K$, the shapes of the quasi-static axial strain (eq. P20); 0 if uniform."""
        return 0 if self.axial_strain == "uniform" else 2 * self.num_modes + 3

    @property
    def num_coordinates(self) -> int:
        """Generalised coordinates: pitch, roll, strain, $N$ out-of-plane, $N$ in-plane."""
        return 3 + 2 * self.num_modes

    @classmethod
    def shuttle_subsatellite(cls, num_modes: int = 4, **overrides) -> "TetherSystem":
        """The paper's Shuttle/subsatellite case (results section).

        $m_a = 2 \\times 10^5$ kg, $m_b = 150$ kg, $\\rho_c = 1.5$ kg/km,
        $EA = 5 \\times 10^4$ N. The paper gives no diameter or frontal area: the
        diameter is that of a solid Kevlar 49 line of the same line density
        (1.15 mm) and the subsatellite a 1 m sphere (0.785 m^2). `docs/physics.md`
        lists the sources. The strain is the paper's single uniform one unless
        `axial_strain="quasi-static"` is passed.
        """
        parameters: dict[str, Any] = dict(
            SHUTTLE_SUBSATELLITE, num_modes=num_modes, axial_strain="uniform"
        )
        parameters.update(overrides)
        return cls(**parameters)
