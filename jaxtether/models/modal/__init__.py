"""The modal model: librations, one uniform strain and N sine modes per plane."""

from .forces import AbstractGeneralisedForce as AbstractGeneralisedForce
from .forces import ForceContext as ForceContext
from .lagrangian import Prescribed as Prescribed
from .linearised import LinearisedModel as LinearisedModel
from .model import ModalModel as ModalModel
