"""Station-keeping controllers behind one interface (:class:`~.base.Controller`) and a
registry by name (:func:`~.registry.make_controller`)."""

from .base import Controller
from .registry import REGISTRY, make_controller, register

__all__ = ["Controller", "REGISTRY", "make_controller", "register"]
