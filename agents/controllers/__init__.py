"""Station-keeping controllers behind one interface (:mod:`.base`: :class:`~.base.Controller`,
the memory, the optional linearization of the closed-loop check) and a registry by name
(:mod:`.registry`: :func:`~.registry.make_controller`, :func:`~.registry.load_policy`); the
controllers: PPO (:mod:`.ppo`), LQR, LQI and trim-hold (:mod:`.lqr`), MPC (:mod:`.mpc`)."""

from .base import Controller
from .registry import REGISTRY, load_policy, make_controller, register

__all__ = ["Controller", "REGISTRY", "load_policy", "make_controller", "register"]
