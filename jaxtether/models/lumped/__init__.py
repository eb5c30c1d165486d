"""The lumped-mass (bead) tether model: an independent check on the modal model.

`docs/validation.md` derives it and compares it with the modal model.
"""

from .model import LumpedModel as LumpedModel
from .model import relative_gravity as relative_gravity
from .simulate import LumpedState as LumpedState
from .simulate import equilibrium_state as equilibrium_state
from .simulate import simulate_lumped as simulate_lumped
from .simulate import solve_lumped as solve_lumped
from .simulate import state_from_modal as state_from_modal
