"""Gradient-based optimisation of deployment laws through the simulation.

Objectives, constraint penalties and hard bounds (`objectives`), law parametrisations
that keep the physical constraints by construction (`parametrisation`; the laws
themselves live in `jaxtether.deployment`), an L-BFGS loop (optax) on the jitted value
and gradient of the objective (`loop`), and a whole design run with its Pareto front,
verification and outputs (`design`, used by `jaxtether optimise`). See
docs/optimisation.md.
"""

from ..deployment import ChebyshevRateLaw as ChebyshevRateLaw
from .design import FixedLaw as FixedLaw
from .design import run_design as run_design
from .loop import DeploymentProblem as DeploymentProblem
from .loop import HistoryError as HistoryError
from .loop import OptimisationResult as OptimisationResult
from .loop import expected_value as expected_value
from .loop import objective_value as objective_value
from .loop import optimise as optimise
from .loop import outcome as outcome
from .loop import read_history as read_history
from .loop import stack_systems as stack_systems
from .loop import value_and_grad as value_and_grad
from .objectives import AbstractConstraint as AbstractConstraint
from .objectives import AbstractTerm as AbstractTerm
from .objectives import Deadline as Deadline
from .objectives import FinalLength as FinalLength
from .objectives import FinalSpeed as FinalSpeed
from .objectives import FinalSpeedLimit as FinalSpeedLimit
from .objectives import ModeMeanSquare as ModeMeanSquare
from .objectives import ModePeak as ModePeak
from .objectives import Objective as Objective
from .objectives import PeakBound as PeakBound
from .objectives import PitchMeanSquare as PitchMeanSquare
from .objectives import PitchPeak as PitchPeak
from .objectives import ReelAccelerationLimit as ReelAccelerationLimit
from .objectives import ReelSpeedLimit as ReelSpeedLimit
from .objectives import Residual as Residual
from .objectives import RollMeanSquare as RollMeanSquare
from .objectives import RollPeak as RollPeak
from .objectives import TensionFloor as TensionFloor
from .objectives import TerminalLibration as TerminalLibration
from .objectives import length_rate as length_rate
from .objectives import signal as signal
from .objectives import smooth_peak as smooth_peak
from .objectives import smooth_peak_where as smooth_peak_where
from .parametrisation import AbstractParametrisation as AbstractParametrisation
from .parametrisation import ChebyshevParametrisation as ChebyshevParametrisation
from .parametrisation import CombinationParametrisation as CombinationParametrisation
from .parametrisation import FixedEndCombination as FixedEndCombination
from .parametrisation import TrackingGainsParametrisation as TrackingGainsParametrisation
from .parametrisation import combination_time_to_fraction as combination_time_to_fraction
