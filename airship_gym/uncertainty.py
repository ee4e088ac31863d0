"""Moved to :mod:`airship_gym.parameters.uncertainty`, which this module re-exports so that
the imports of ``airship_gym.uncertainty`` keep working; new code imports
``airship_gym.parameters.uncertainty``."""

from .parameters import uncertainty as _moved
from .parameters.uncertainty import *  # noqa: F403

__all__ = list(_moved.__all__)


def __getattr__(name: str):
    return getattr(_moved, name)
