"""Mapping between the normalized action in [-1, 1] and the physical actuator commands.

The environments' action space is ``Box(-1, 1, (7,))``. The two engines are commanded by
propeller speed, the way a throttle commands them, and their static thrust goes with its
square; every other entry maps affinely onto the physical range ``[low_i, high_i]`` of the
model (:attr:`AirshipModel.action_low`, :attr:`AirshipModel.action_high`). With
``s_i = (clip(a_i, -1, 1) + 1) / 2``::

    u_i = low_i + s_i**2 (high_i - low_i)      i = 0, 1 (engines: s_i is the speed fraction)
    u_i = low_i + s_i    (high_i - low_i)      otherwise

Reversible engines (a thrust range across zero, ``low_i < 0 < high_i``: the
``actuator_limits="reversible"`` variant) are commanded by a signed propeller speed
``a_i`` itself, forward for ``a_i > 0`` and backwards for ``a_i < 0``::

    u_i = high_i a_i**2     for a_i >= 0
    u_i = low_i  a_i**2     for a_i <  0           i = 0, 1 (reversible engines)

so ``a = 0`` is zero thrust (the propeller stopped), and the map is continuous and monotonic
through it, with the same square-law resolution near zero thrust in both directions as the
one-way map has near its stop. (The one-way formula on a range ``-25 .. 25 N`` would put zero
thrust at ``a = +0.41`` and give it a slope of 35 N per unit there: no fine resolution where
station keeping in light wind needs it.) Which map applies is read from the bounds, so the
AS800's map is unchanged.

For the AS800 defaults, and (last column) for ``actuator_limits="reversible"``:

===  ====================  ==============  ==========================  =====================
idx  actuator              -1 .. +1        physical command            reversible variant
===  ====================  ==============  ==========================  =====================
0    starboard engine      0 .. 25 N       thrust ``25 s_0**2`` N      ``25 a_0 |a_0|`` N
1    port engine           0 .. 25 N       thrust ``25 s_1**2`` N      ``25 a_1 |a_1|`` N
2    vectoring angle       -pi/2 .. +pi/2  rad (0 fwd, +pi/2 up)       -2 pi/3 .. +2 pi/3
3    elevator              -25 .. +25 deg  rad                         same
4    rudder                -25 .. +25 deg  rad                         same
5    aileron               -25 .. +25 deg  rad                         same
6    tail motor thrust     -5 .. +5        N (+ to starboard)          same
===  ====================  ==============  ==========================  =====================

For the one-way engines ``a = 0`` is half speed (a quarter of the maximum thrust, 6.25 N) on
both engines, thrust forward, fins neutral, tail motor off; the engines are off at
``a_0 = a_1 = -1``. Values outside [-1, 1] are clipped; NaN or inf raise ``ValueError``.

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

__all__ = ["SPEED_COMMANDED", "action_to_physical", "default_action_bounds", "physical_to_action",
           "reversible_engines"]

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


def reversible_engines(low) -> bool:
    """Whether the bounds ``low`` (7,) give reversible engines (a thrust range across zero:
    the signed speed map)."""
    return bool(np.asarray(low, dtype=float)[SPEED_COMMANDED[0]] < 0.0)


@njit(cache=True, nogil=True)
def to_physical_into(a, low, high, a_clipped, u):
    """Kernel: clip ``a`` to [-1, 1] into ``a_clipped`` and map it to ``u`` (physical)."""
    for i in range(a_clipped.shape[0]):
        ai = a[i]
        ai = -1.0 if ai < -1.0 else (1.0 if ai > 1.0 else ai)
        a_clipped[i] = ai
        if _SPEED_MASK[i] and low[i] < 0.0:  # reversible: signed speed, 0 = no thrust
            u[i] = (high[i] if ai >= 0.0 else low[i]) * (ai * ai)
            continue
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
    u = lo + f * (hi - lo)
    if reversible_engines(lo):  # signed speed: u = high a^2 (a >= 0), low a^2 (a < 0)
        e = a[..., SPEED_COMMANDED]
        idx = list(SPEED_COMMANDED)
        u[..., SPEED_COMMANDED] = np.where(e >= 0.0, hi[idx], lo[idx]) * (e * e)
    return u


def physical_to_action(u, low=None, high=None, clip: bool = True) -> np.ndarray:
    """The inverse of :func:`action_to_physical`: ``2 f - 1`` with ``f = (u - low) / (high -
    low)``, and ``f = sqrt((u - low) / (high - low))`` for the engines.

    Commands outside the physical range map outside [-1, 1] and are clipped (the actuators
    saturate there anyway); with ``clip=False`` they are not, and an engine command below its
    range maps by the odd extension of the square root, ``f = -sqrt(-(u - low) / (high -
    low))`` (monotonic, so how far past the bound a controller asks stays visible). Raises
    ``ValueError`` for a wrong shape or NaN/inf.

    Reversible engines (``low < 0``): ``a = sqrt(u / high)`` forward, ``-sqrt(u / low)``
    backwards (beyond the range, ``|a| > 1`` with ``clip=False``).
    """
    lo, hi = _bounds(low, high)
    u = as_finite_array(u, "u", N_ACTIONS)
    f = (u - lo) / (hi - lo)
    e = f[..., SPEED_COMMANDED]
    f[..., SPEED_COMMANDED] = np.sign(e) * np.sqrt(np.abs(e))
    a = 2.0 * f - 1.0
    if reversible_engines(lo):
        idx = list(SPEED_COMMANDED)
        t = u[..., SPEED_COMMANDED]
        a[..., SPEED_COMMANDED] = np.where(t >= 0.0, np.sqrt(np.abs(t) / hi[idx]),
                                           -np.sqrt(np.abs(t) / -lo[idx]))
    return np.clip(a, -1.0, 1.0) if clip else a
