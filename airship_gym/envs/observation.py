"""The station-keeping observation: a pure, compiled function of the state.

What a real airship measures, and nothing else: GNSS/INS position and velocity, attitude,
body rates (gyros) and air data (the airspeed vector from a multi-hole probe or vanes), plus the
previous command. The wind is *not* observed; it enters only through the air data,
``V_a = V - S V_w`` (body axes).

Position and velocity are expressed in the *heading frame*: the NED frame turned about the
vertical by the heading ``psi`` (axes forward, right, down, level). ``psi`` itself is not
observed, so the observation does not change when the whole scene (station offset, velocity,
wind) is turned about the vertical: the task is symmetric in yaw, and in still air the heading is
a neutral direction of the closed loop.

Layout (:data:`OBS_NAMES`; every entry divided by its scale in :data:`DEFAULT_SCALES`, then
clipped to the bounds :data:`OBS_HIGH` of the observation space):

====  ==================  ===========================================  ==========  =====
idx   name                meaning                                      scale       bound
====  ==================  ===========================================  ==========  =====
0     ``pos_forward``     CV position relative to the station, fwd     10 m        10
1     ``pos_right``       ... right (starboard side of the heading)    10 m        10
2     ``pos_down``        ... down                                     10 m        10
3     ``vel_forward``     inertial velocity of the CV, forward         5 m/s       10
4     ``vel_right``       ... right                                    5 m/s       10
5     ``vel_down``        ... down                                     5 m/s       10
6     ``sin_roll``        ``sin(phi)``                                 1           1
7     ``sin_pitch``       ``sin(theta)``                               1           1
8     ``p``               roll rate                                    0.5 rad/s   10
9     ``q``               pitch rate                                   0.5 rad/s   10
10    ``r``               yaw rate                                     0.5 rad/s   10
11    ``airspeed_u``      airspeed ``V_a`` in body axes, x             5 m/s       10
12    ``airspeed_v``      ... y                                        5 m/s       10
13    ``airspeed_w``      ... z                                        5 m/s       10
14-20 ``prev_<action>``   previous normalized action (clipped)         1           1
====  ==================  ===========================================  ==========  =====

Roll and pitch enter as sines: smooth, without a wrap, and one-to-one inside the +/-60 deg
attitude limit of the task. The station-keeping episode ends at 100 m, the position entries' bound,
so they are not clipped inside an episode; clipping only guards states set by hand.

:func:`observe` (float32, what the environments return) and :func:`observe64` (float64, for
finite differences) call the same compiled kernel :func:`observe_into`, which the environment
step, the vector environment and the closed-loop linearization share.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..dynamics import core
from ..dynamics.layout import ACTION_NAMES, N_ACTIONS
from ..util.validation import as_finite_array

__all__ = ["DEFAULT_SCALES", "OBS_DIM", "OBS_HIGH", "OBS_NAMES", "observe", "observe64",
           "observe_into", "observation_bounds"]

OBS_NAMES = ("pos_forward", "pos_right", "pos_down", "vel_forward", "vel_right", "vel_down",
             "sin_roll", "sin_pitch", "p", "q", "r", "airspeed_u", "airspeed_v", "airspeed_w",
             *(f"prev_{n}" for n in ACTION_NAMES))
OBS_DIM = len(OBS_NAMES)
#: Index of the first previous-action entry.
I_PREV = 14

_POS, _VEL, _RATE, _AIR = 10.0, 5.0, 0.5, 5.0
#: Divisor of each observation entry (m, m/s, -, rad/s, m/s, -).
DEFAULT_SCALES = np.array([_POS] * 3 + [_VEL] * 3 + [1.0, 1.0] + [_RATE] * 3 + [_AIR] * 3
                          + [1.0] * N_ACTIONS)
DEFAULT_SCALES.setflags(write=False)
#: Bound of each scaled entry: the observation space is ``Box(-OBS_HIGH, OBS_HIGH)``.
OBS_HIGH = np.array([10.0] * 6 + [1.0, 1.0] + [10.0] * 6 + [1.0] * N_ACTIONS)
OBS_HIGH.setflags(write=False)


@njit(cache=True, nogil=True)
def _clip(v, b):
    return -b if v < -b else (b if v > b else v)


@njit(cache=True, nogil=True)
def observe_into(x, station, wind_ned, prev_action, scales, out):
    """Write the observation of state ``x`` into ``out`` (float32 or float64, (21,)).

    ``station`` (3,) NED, m; ``wind_ned`` (3,) m/s; ``prev_action`` (7,) normalized (clipped to
    [-1, 1] here); ``scales`` (21,) divisors. Computed in float64, cast on store.
    """
    Va, _, S = core.airspeed(x, wind_ned)
    psi = x[5]
    cp, sp = math.cos(psi), math.sin(psi)
    rN, rE, rD = x[0] - station[0], x[1] - station[1], x[2] - station[2]
    # inertial velocity in NED: S^T V
    u, v, w = x[6], x[7], x[8]
    vN = S[0] * u + S[3] * v + S[6] * w
    vE = S[1] * u + S[4] * v + S[7] * w
    vD = S[2] * u + S[5] * v + S[8] * w
    out[0] = _clip((cp * rN + sp * rE) / scales[0], 10.0)
    out[1] = _clip((-sp * rN + cp * rE) / scales[1], 10.0)
    out[2] = _clip(rD / scales[2], 10.0)
    out[3] = _clip((cp * vN + sp * vE) / scales[3], 10.0)
    out[4] = _clip((-sp * vN + cp * vE) / scales[4], 10.0)
    out[5] = _clip(vD / scales[5], 10.0)
    out[6] = _clip(math.sin(x[3]) / scales[6], 1.0)
    out[7] = _clip(math.sin(x[4]) / scales[7], 1.0)
    for k in range(3):
        out[8 + k] = _clip(x[9 + k] / scales[8 + k], 10.0)
        out[11 + k] = _clip(Va[k] / scales[11 + k], 10.0)
    for k in range(7):
        out[14 + k] = _clip(prev_action[k] / scales[14 + k], 1.0)


def _inputs(state, station, wind_ned, prev_action, scales):
    x = as_finite_array(state, "state", 12, allow_batch=False)
    s = as_finite_array(station, "station", 3, allow_batch=False)
    w = as_finite_array(wind_ned, "wind_ned", 3, allow_batch=False)
    a = (np.zeros(N_ACTIONS) if prev_action is None
         else as_finite_array(prev_action, "prev_action", N_ACTIONS, allow_batch=False))
    sc = DEFAULT_SCALES if scales is None else as_finite_array(scales, "scales", OBS_DIM,
                                                                 allow_batch=False)
    if np.any(sc <= 0.0):
        raise ValueError("scales must be positive")
    return x, s, w, a, sc


def observe(state, station=(0.0, 0.0, 0.0), wind_ned=(0.0, 0.0, 0.0),
            prev_action=None, scales=None) -> np.ndarray:
    """The observation (float32, (21,)) the environments return, see the module docstring.

    Parameters
    ----------
    state : array_like (12,)
        ``[N, E, D, phi, theta, psi, u, v, w, p, q, r]``.
    station : array_like (3,)
        Station point, NED, m.
    wind_ned : array_like (3,)
        Wind velocity, NED, m/s (used only for the air data).
    prev_action : array_like (7,), optional
        Previous normalized action in [-1, 1] (clipped); zeros if omitted.
    scales : array_like (21,), optional
        Divisors of the entries; :data:`DEFAULT_SCALES` if omitted.

    Raises
    ------
    ValueError
        For a wrong shape, NaN or inf, or a non-positive scale.
    """
    out = np.empty(OBS_DIM, dtype=np.float32)
    observe_into(*_inputs(state, station, wind_ned, prev_action, scales), out)
    return out


def observe64(state, station=(0.0, 0.0, 0.0), wind_ned=(0.0, 0.0, 0.0),
              prev_action=None, scales=None) -> np.ndarray:
    """:func:`observe` in float64 (same kernel, no rounding to float32): for finite
    differences ``do/dx``. ``observe(...) == observe64(...).astype(np.float32)`` exactly."""
    out = np.empty(OBS_DIM, dtype=np.float64)
    observe_into(*_inputs(state, station, wind_ned, prev_action, scales), out)
    return out


def observation_bounds() -> tuple[np.ndarray, np.ndarray]:
    """``(low, high)`` float32 bounds of the observation space."""
    high = OBS_HIGH.astype(np.float32)
    return -high, high
