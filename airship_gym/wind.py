"""Wind models the simulator queries. The dynamics assume a wind constant in NED (Eq. 36-37)."""

from __future__ import annotations

import numpy as np

from .validation import as_finite_array

__all__ = ["ConstantWind", "NoWind"]


class ConstantWind:
    """A wind constant in the NED frame.

    Parameters
    ----------
    velocity_ned : array_like (3,)
        Wind velocity (m/s) in NED: ``(V_N, V_E, V_D)``; the air *moves towards* this direction
        (a wind "from the north" at 3 m/s is ``(-3, 0, 0)``).
    """

    def __init__(self, velocity_ned=(0.0, 0.0, 0.0)) -> None:
        v = as_finite_array(velocity_ned, "velocity_ned", 3, allow_batch=False).copy()
        v.setflags(write=False)
        self._v = v

    @classmethod
    def from_speed_direction(cls, speed: float, from_deg: float, vertical: float = 0.0):
        """Wind of horizontal ``speed`` (m/s) blowing *from* compass bearing ``from_deg``."""
        b = np.radians(from_deg)
        return cls((-speed * np.cos(b), -speed * np.sin(b), vertical))

    def velocity_ned(self, t: float = 0.0, position_ned=None) -> np.ndarray:
        """Wind velocity at time ``t`` and position (ignored: constant), (3,) m/s."""
        return self._v

    def __repr__(self) -> str:
        return f"ConstantWind({self._v.tolist()})"


class NoWind(ConstantWind):
    """Still air."""

    def __init__(self) -> None:
        super().__init__((0.0, 0.0, 0.0))

    def __repr__(self) -> str:
        return "NoWind()"
