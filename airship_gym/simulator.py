"""Moved to :mod:`airship_gym.simulation.simulator`, which this module re-exports so that
the imports of ``airship_gym.simulator`` keep working; new code imports
``airship_gym.simulation.simulator``."""

from .simulation import simulator as _moved
from .simulation.simulator import *  # noqa: F403

__all__ = list(_moved.__all__)


def __getattr__(name: str):
    return getattr(_moved, name)
