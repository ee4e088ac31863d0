"""Moved to :mod:`airship_gym.simulation.wind`, which this module re-exports so that
the imports of ``airship_gym.wind`` keep working; new code imports
``airship_gym.simulation.wind``."""

from .simulation import wind as _moved
from .simulation.wind import *  # noqa: F403

__all__ = list(_moved.__all__)


def __getattr__(name: str):
    return getattr(_moved, name)
