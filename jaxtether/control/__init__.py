"""Closed-loop deployment and retrieval: feedback laws, the reel, the closed-loop model.

A feedback law sees the state (`Observation`) and commands the reel: its acceleration
(rate control) or the tension it holds (tension control, through the `Reel` equation,
docs/physics.md eqs. R1-R4). `ClosedLoopModel` adds the length and its rate to the modal
state; `jaxtether.simulate` builds it when it is given a feedback law instead of a
prescribed one, so prescribed laws keep their state vector and results.
"""

from .base import AbstractFeedbackLaw as AbstractFeedbackLaw
from .base import Observation as Observation
from .base import Reel as Reel
from .base import ReelLimits as ReelLimits
from .laws import AxialDamping as AxialDamping
from .laws import RuppTensionLaw as RuppTensionLaw
from .laws import TrackingLaw as TrackingLaw
from .model import ClosedLoopModel as ClosedLoopModel
from .model import HeldLength as HeldLength
