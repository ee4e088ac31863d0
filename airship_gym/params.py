"""Moved to :mod:`airship_gym.parameters.airship`, which this module re-exports so that
the imports of ``airship_gym.params`` keep working; new code imports
``airship_gym.parameters.airship``."""

from .parameters import airship as _moved
from .parameters.airship import *  # noqa: F403

__all__ = list(_moved.__all__)


def __getattr__(name: str):
    return getattr(_moved, name)
