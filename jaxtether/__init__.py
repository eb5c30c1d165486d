"""jaxtether: differentiable deployment dynamics of tethered two-body systems.

The model is that of V. J. Modi and A. K. Misra (1979), "On the deployment dynamics of
tether connected two-body systems", Acta Astronautica 6, 1183-1197: 3-D pitch and roll,
one uniform axial strain and N sine modes per transverse plane, on a Keplerian orbit.
Importing the package enables float64 in JAX: the physics needs it.
"""

import jax

jax.config.update("jax_enable_x64", True)

from . import cases as cases  # noqa: E402
from . import constants as constants  # noqa: E402
from . import montecarlo as montecarlo  # noqa: E402
from . import optimise as optimise  # noqa: E402
from .atmosphere import AbstractAtmosphere as AbstractAtmosphere  # noqa: E402
from .atmosphere import ExponentialAtmosphere as ExponentialAtmosphere  # noqa: E402
from .atmosphere import PiecewiseExponentialAtmosphere as PiecewiseExponentialAtmosphere  # noqa: E402
from .atmosphere import ScaledAtmosphere as ScaledAtmosphere  # noqa: E402
from .atmosphere import fit_exponential as fit_exponential  # noqa: E402
from .atmosphere import geodetic_altitude as geodetic_altitude  # noqa: E402
from .deployment import AbstractDeploymentLaw as AbstractDeploymentLaw  # noqa: E402
from .deployment import ChebyshevRateLaw as ChebyshevRateLaw  # noqa: E402
from .deployment import CombinationLaw as CombinationLaw  # noqa: E402
from .deployment import ExponentialLaw as ExponentialLaw  # noqa: E402
from .deployment import FixedLength as FixedLength  # noqa: E402
from .deployment import LengthHistory as LengthHistory  # noqa: E402
from .deployment import UniformLaw as UniformLaw  # noqa: E402
from .models.base import AbstractModel as AbstractModel  # noqa: E402
from .models.lumped import LumpedModel as LumpedModel  # noqa: E402
from .models.lumped import LumpedState as LumpedState  # noqa: E402
from .models.lumped import simulate_lumped as simulate_lumped  # noqa: E402
from .models.lumped import solve_lumped as solve_lumped  # noqa: E402
from .models.modal import AbstractGeneralisedForce as AbstractGeneralisedForce  # noqa: E402
from .models.modal import AbstractModalModel as AbstractModalModel  # noqa: E402
from .models.modal import AerodynamicDrag as AerodynamicDrag  # noqa: E402
from .models.modal import ForceContext as ForceContext  # noqa: E402
from .models.modal import LinearisedModel as LinearisedModel  # noqa: E402
from .models.modal import ModalModel as ModalModel  # noqa: E402
from .orbit import KeplerOrbit as KeplerOrbit  # noqa: E402
from .orbit import OrbitState as OrbitState  # noqa: E402
from .orbit import mean_anomaly_from_true as mean_anomaly_from_true  # noqa: E402
from .reference import ReferenceState as ReferenceState  # noqa: E402
from .reference import reference_state as reference_state  # noqa: E402
from .simulate import SimulationError as SimulationError  # noqa: E402
from .simulate import SimulationResult as SimulationResult  # noqa: E402
from .simulate import simulate as simulate  # noqa: E402
from .simulate import solve as solve  # noqa: E402
from .state import TetherState as TetherState  # noqa: E402
from .system import TetherSystem as TetherSystem  # noqa: E402

__version__ = "0.1.0"
