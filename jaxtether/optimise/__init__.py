"""Gradient-based optimisation of deployment laws through the simulation.

Objectives and constraint penalties (`objectives`), law parametrisations that keep the
physical constraints by construction (`parametrisation`, `laws`), and an L-BFGS loop
(optax) on the jitted value and gradient of the objective (`loop`). See
docs/optimisation.md.
"""

import sys
import types

from .command import main as main
from .laws import ChebyshevRateLaw as ChebyshevRateLaw
from .loop import DeploymentProblem as DeploymentProblem
from .loop import OptimisationResult as OptimisationResult
from .loop import expected_value as expected_value
from .loop import objective_value as objective_value
from .loop import optimise as optimise
from .loop import read_history as read_history
from .loop import stack_systems as stack_systems
from .loop import value_and_grad as value_and_grad
from .objectives import AbstractConstraint as AbstractConstraint
from .objectives import AbstractTerm as AbstractTerm
from .objectives import Deadline as Deadline
from .objectives import FinalLength as FinalLength
from .objectives import ModeMeanSquare as ModeMeanSquare
from .objectives import ModePeak as ModePeak
from .objectives import Objective as Objective
from .objectives import PitchMeanSquare as PitchMeanSquare
from .objectives import PitchPeak as PitchPeak
from .objectives import ReelAccelerationLimit as ReelAccelerationLimit
from .objectives import ReelSpeedLimit as ReelSpeedLimit
from .objectives import RollMeanSquare as RollMeanSquare
from .objectives import RollPeak as RollPeak
from .objectives import TensionFloor as TensionFloor
from .objectives import TerminalLibration as TerminalLibration
from .objectives import smooth_peak as smooth_peak
from .parametrisation import AbstractParametrisation as AbstractParametrisation
from .parametrisation import ChebyshevParametrisation as ChebyshevParametrisation
from .parametrisation import CombinationParametrisation as CombinationParametrisation
from .parametrisation import FixedEndCombination as FixedEndCombination
from .parametrisation import combination_time_to_fraction as combination_time_to_fraction


class _CallableModule(types.ModuleType):
    """This package, callable: `jaxtether.optimise(problem, parameters, ...)` runs `optimise`.

    The package and its main function share the name `optimise`; binding the function
    to `jaxtether.optimise` would hide the package's other names (`jaxtether.optimise.
    PitchPeak`), so the package itself forwards calls to the function instead.
    """

    def __call__(self, *args, **kwargs):
        return optimise(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
