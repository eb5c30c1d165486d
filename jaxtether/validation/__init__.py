"""Independent checks of the dynamic models (docs/drag.md, section 10)."""

from .static_drag import StaticDragEquilibrium as StaticDragEquilibrium
from .static_drag import solve_static_drag as solve_static_drag
