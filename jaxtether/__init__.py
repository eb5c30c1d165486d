"""jaxtether: differentiable deployment dynamics of tethered two-body systems.

The model is that of V. J. Modi and A. K. Misra (1979), "On the deployment dynamics of
tether connected two-body systems", Acta Astronautica 6, 1183-1197: 3-D pitch and roll,
a mean axial strain (with a quasi-static non-uniform part, or uniform as in the paper)
and N sine modes per transverse plane, on a Keplerian orbit.
Importing the package enables float64 in JAX: the physics needs it.

The public names below are imported on first use (module `__getattr__`), so that
`import jaxtether` and the command line start without the simulation stack, pandas,
optax or the Monte Carlo tools; `from jaxtether import simulate` works as usual.
"""

import importlib
import sys
import types
from typing import TYPE_CHECKING

import jax

jax.config.update("jax_enable_x64", True)

__version__ = "0.1.0"

# Public name -> the module (relative to this package) that defines it.
_EXPORTS = {
    "AbstractAtmosphere": ".atmosphere",
    "ExponentialAtmosphere": ".atmosphere",
    "PiecewiseExponentialAtmosphere": ".atmosphere",
    "ScaledAtmosphere": ".atmosphere",
    "TabulatedAtmosphere": ".atmosphere",
    "fit_exponential": ".atmosphere",
    "geodetic_altitude": ".atmosphere",
    "AbstractDeploymentLaw": ".deployment",
    "ChebyshevRateLaw": ".deployment",
    "CombinationLaw": ".deployment",
    "ExponentialLaw": ".deployment",
    "FixedLength": ".deployment",
    "LengthHistory": ".deployment",
    "UniformLaw": ".deployment",
    "AbstractModel": ".models.base",
    "LumpedModel": ".models.lumped",
    "LumpedState": ".models.lumped",
    "simulate_lumped": ".models.lumped",
    "solve_lumped": ".models.lumped",
    "AbstractGeneralisedForce": ".models.modal",
    "AbstractModalModel": ".models.modal",
    "AerodynamicDrag": ".models.modal",
    "ForceContext": ".models.modal",
    "LinearisedModel": ".models.modal",
    "MaterialDamping": ".models.modal",
    "ModalModel": ".models.modal",
    "KeplerOrbit": ".orbit",
    "OrbitState": ".orbit",
    "mean_anomaly_from_true": ".orbit",
    "ReferenceState": ".reference",
    "reference_state": ".reference",
    "SimulationResult": ".result",
    "SimulationError": ".result",
    "simulate": ".simulate",
    "solve": ".simulate",
    "ClassicalRungeKutta": ".solvers",
    "TetherState": ".state",
    "TetherSystem": ".system",
}
# Subpackages and modules reachable as attributes (`jaxtether.montecarlo`, ...).
_SUBMODULES = (
    "analytic",
    "atmosphere",
    "cases",
    "cli",
    "constants",
    "control",
    "deployment",
    "io",
    "models",
    "montecarlo",
    "msis",
    "optimise",
    "orbit",
    "plotting",
    "reference",
    "result",
    "runtime",
    "solvers",
    "state",
    "system",
)

__all__ = sorted([*_EXPORTS, *_SUBMODULES])


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name], __name__), name)
    elif name in _SUBMODULES:
        value = importlib.import_module(f".{name}", __name__)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__():
    return sorted([*globals(), *__all__])


class _Package(types.ModuleType):
    """This package's module type: `jaxtether.simulate` stays the function.

    Python's import system binds a submodule as an attribute of its package once it is
    imported; the module `jaxtether.simulate` would then hide the function `simulate` of
    the same name (before the package imported its names lazily, the order of its own
    imports settled this). A module's class may be a subclass of `types.ModuleType`
    (Python reference, "Customizing module attribute access").
    """

    def __setattr__(self, name, value):
        if name in _EXPORTS and isinstance(value, types.ModuleType):
            return  # the public object of that name is looked up by __getattr__
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


if TYPE_CHECKING:  # the same names, for static type checkers
    from . import cases as cases
    from . import constants as constants
    from . import io as io
    from . import montecarlo as montecarlo
    from . import optimise as optimise
    from . import plotting as plotting
    from . import runtime as runtime
    from . import solvers as solvers
    from .atmosphere import AbstractAtmosphere as AbstractAtmosphere
    from .atmosphere import ExponentialAtmosphere as ExponentialAtmosphere
    from .atmosphere import PiecewiseExponentialAtmosphere as PiecewiseExponentialAtmosphere
    from .atmosphere import ScaledAtmosphere as ScaledAtmosphere
    from .atmosphere import TabulatedAtmosphere as TabulatedAtmosphere
    from .atmosphere import fit_exponential as fit_exponential
    from .atmosphere import geodetic_altitude as geodetic_altitude
    from .deployment import AbstractDeploymentLaw as AbstractDeploymentLaw
    from .deployment import ChebyshevRateLaw as ChebyshevRateLaw
    from .deployment import CombinationLaw as CombinationLaw
    from .deployment import ExponentialLaw as ExponentialLaw
    from .deployment import FixedLength as FixedLength
    from .deployment import LengthHistory as LengthHistory
    from .deployment import UniformLaw as UniformLaw
    from .models.base import AbstractModel as AbstractModel
    from .models.lumped import LumpedModel as LumpedModel
    from .models.lumped import LumpedState as LumpedState
    from .models.lumped import simulate_lumped as simulate_lumped
    from .models.lumped import solve_lumped as solve_lumped
    from .models.modal import AbstractGeneralisedForce as AbstractGeneralisedForce
    from .models.modal import AbstractModalModel as AbstractModalModel
    from .models.modal import AerodynamicDrag as AerodynamicDrag
    from .models.modal import ForceContext as ForceContext
    from .models.modal import LinearisedModel as LinearisedModel
    from .models.modal import MaterialDamping as MaterialDamping
    from .models.modal import ModalModel as ModalModel
    from .orbit import KeplerOrbit as KeplerOrbit
    from .orbit import OrbitState as OrbitState
    from .orbit import mean_anomaly_from_true as mean_anomaly_from_true
    from .reference import ReferenceState as ReferenceState
    from .reference import reference_state as reference_state
    from .result import SimulationError as SimulationError
    from .result import SimulationResult as SimulationResult
    from .simulate import simulate as simulate
    from .simulate import solve as solve
    from .solvers import ClassicalRungeKutta as ClassicalRungeKutta
    from .state import TetherState as TetherState
    from .system import TetherSystem as TetherSystem
