"""Mapping between the normalized action in [-1, 1] and the physical actuator commands.

The environments' action space is ``Box(-1, 1, (7,))``. The two engines are commanded by
propeller speed, the way a throttle commands them, and their static thrust goes with its
square; every other entry maps affinely onto the physical range ``[low_i, high_i]`` of the
model (:attr:`AirshipModel.action_low`, :attr:`AirshipModel.action_high`). With
``s_i = (clip(a_i, -1, 1) + 1) / 2``::

    u_i = low_i + s_i**2 (high_i - low_i)      i = 0, 1 (engines: s_i is the speed fraction)
    u_i = low_i + s_i    (high_i - low_i)      otherwise

For the AS800 defaults:

===  ====================  =================  ========================================
idx  actuator              -1 .. +1           physical command
===  ====================  =================  ========================================
0    starboard engine      0 .. 25 N          thrust ``25 s_0**2`` N
1    port engine           0 .. 25 N          thrust ``25 s_1**2`` N
2    vectoring angle       -pi/2 .. +pi/2     rad (0 fwd, +pi/2 up)
3    elevator              -25 .. +25 deg     rad
4    rudder                -25 .. +25 deg     rad
5    aileron               -25 .. +25 deg     rad
6    tail motor thrust     -5 .. +5           N (+ to starboard)
===  ====================  =================  ========================================

so ``a = 0`` is half speed (a quarter of the maximum thrust, 6.25 N) on both engines, thrust
forward, fins neutral, tail motor off; the engines are off at ``a_0 = a_1 = -1``. Values
outside [-1, 1] are clipped; NaN or inf raise ``ValueError``.

Why the square: holding station in 1-2 m/s of wind takes 0.2-0.9 N of the engines' 50 N. With
thrust proportional to the command, that is within 2 % of the range of the engines' stop, the
command's resolution is coarse there and the least command swing hits the bound; policies then
settle into small limit cycles instead of an equilibrium. With the speed command, 0.23 N on
one engine is ``a = -0.81``, and the thrust gain ``d u / d a = (high - low) s`` falls with the
thrust, a schedule with the wind built into the actuator (at 5 m/s, 2.9 N per engine, it is
about that of the affine map). At ``a = -1`` the map has zero slope on both sides of the clip.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..dynamics.layout import N_ACTIONS, action_bounds
from ..parameters.airship import AirshipParams
from ..util.validation import as_finite_array

__all__ = ["SPEED_COMMANDED", "action_to_physical", "default_action_bounds", "physical_to_action"]

#: Entries commanded by propeller speed (thrust ~ speed squared): the two engines.
SPEED_COMMANDED = (0, 1)
#: The same as a mask over the action (read by the compiled kernel as a constant).
_SPEED_MASK = np.isin(np.arange(N_ACTIONS), SPEED_COMMANDED)
_SPEED_MASK.setflags(write=False)

_DEFAULT_BOUNDS: tuple[np.ndarray, np.ndarray] | None = None


def default_action_bounds() -> tuple[np.ndarray, np.ndarray]:
    """Physical ``(low, high)`` action bounds of the default AS800 (read-only arrays)."""
    global _DEFAULT_BOUNDS
    if _DEFAULT_BOUNDS is None:
        low, high = action_bounds(AirshipParams.as800())
        low.setflags(write=False)
        high.setflags(write=False)
        _DEFAULT_BOUNDS = (low, high)
    return _DEFAULT_BOUNDS


def _bounds(low, high):
    if low is None and high is None:
        return default_action_bounds()
    if low is None or high is None:
        raise ValueError("give both low and high, or neither")
    lo = as_finite_array(low, "low", N_ACTIONS, allow_batch=False)
    hi = as_finite_array(high, "high", N_ACTIONS, allow_batch=False)
    if np.any(hi <= lo):
        raise ValueError("high must exceed low in every entry")
    return lo, hi


@njit(cache=True, nogil=True)
def to_physical_into(a, low, high, a_clipped, u):
    """Kernel: clip ``a`` to [-1, 1] into ``a_clipped`` and map it to ``u`` (physical)."""
    for i in range(a_clipped.shape[0]):
        ai = a[i]
        ai = -1.0 if ai < -1.0 else (1.0 if ai > 1.0 else ai)
        a_clipped[i] = ai
        f = (ai + 1.0) * 0.5
        if _SPEED_MASK[i]:
            f = f * f
        u[i] = low[i] + f * (high[i] - low[i])


def action_to_physical(action, low=None, high=None) -> np.ndarray:
    """Physical actuator commands (float64) from a normalized action.

    Parameters
    ----------
    action : array_like (7,) or (N, 7)
        Normalized action; clipped to [-1, 1].
    low, high : array_like (7,), optional
        Physical bounds (e.g. ``model.action_low, model.action_high``); the AS800's if omitted.

    Raises
    ------
    ValueError
        For a wrong shape or NaN/inf entries.
    """
    lo, hi = _bounds(low, high)
    a = np.clip(as_finite_array(action, "action", N_ACTIONS), -1.0, 1.0)
    f = (a + 1.0) * 0.5
    f[..., SPEED_COMMANDED] **= 2
    return lo + f * (hi - lo)


def physical_to_action(u, low=None, high=None, clip: bool = True) -> np.ndarray:
    """The inverse of :func:`action_to_physical`: ``2 f - 1`` with ``f = (u - low) / (high -
    low)``, and ``f = sqrt((u - low) / (high - low))`` for the engines.

    Commands outside the physical range map outside [-1, 1] and are clipped (the actuators
    saturate there anyway); with ``clip=False`` they are not, and an engine command below its
    range maps by the odd extension of the square root, ``f = -sqrt(-(u - low) / (high -
    low))`` (monotonic, so how far past the bound a controller asks stays visible). Raises
    ``ValueError`` for a wrong shape or NaN/inf.
    """
    lo, hi = _bounds(low, high)
    u = as_finite_array(u, "u", N_ACTIONS)
    f = (u - lo) / (hi - lo)
    e = f[..., SPEED_COMMANDED]
    f[..., SPEED_COMMANDED] = np.sign(e) * np.sqrt(np.abs(e))
    a = 2.0 * f - 1.0
    return np.clip(a, -1.0, 1.0) if clip else a
