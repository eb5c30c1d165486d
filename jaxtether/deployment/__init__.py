"""Deployment and retrieval laws $L(t)$ (paper eqs. 12-16)."""

from .base import AbstractDeploymentLaw as AbstractDeploymentLaw
from .base import LengthHistory as LengthHistory
from .chebyshev import ChebyshevRateLaw as ChebyshevRateLaw
from .combination import CombinationLaw as CombinationLaw
from .exponential import ExponentialLaw as ExponentialLaw
from .fixed import FixedLength as FixedLength
from .uniform import UniformLaw as UniformLaw
