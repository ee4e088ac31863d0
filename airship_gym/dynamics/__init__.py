"""Airship dynamics: Eq. 23 of Azinheira et al. (2002), compiled once with numba."""

from .layout import ACTION_NAMES, ACTION_UNITS, N_ACTIONS
from .model import STATE_NAMES, AirshipModel

__all__ = ["ACTION_NAMES", "ACTION_UNITS", "N_ACTIONS", "STATE_NAMES", "AirshipModel"]
