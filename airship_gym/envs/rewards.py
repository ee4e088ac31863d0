"""Station-keeping reward: named terms that sum to the reward.

With ``d`` the distance (m) from the CV to the station, ``R`` the station radius (m), ``phi``,
``theta`` roll and pitch (rad), ``omega = (p, q, r)`` (rad/s), ``a`` the clipped normalized
action and ``a_prev`` the previous one, the reward of a step is the sum of

==================  =====================================================  ==============
term                formula                                                default weight
==================  =====================================================  ==============
``position``        ``+w_position / (1 + d / R)``                          1.0
``attitude``        ``-w_attitude (phi^2 + theta^2)``                      0.5 / rad^2
``rates``           ``-w_rates (p^2 + q^2 + r^2)``                         1.0 / (rad/s)^2
``energy``          ``-w_energy (f_s^2 + f_p^2 + f_t^2) / 3``              0.05
``action_rate``     ``-w_action_rate sum_i (a_i - a_prev,i)^2 / 28``       0.05
``termination``     ``-w_termination`` on the step that terminates         20.0
``velocity``        ``-w_velocity |V|^2 / (1 + d / R)``                    0 (off)
==================  =====================================================  ==============

``f_s = (a_0 + 1) / 2`` and ``f_p = (a_1 + 1) / 2`` are the engines' propeller speeds as
fractions of the maximum (so ``f_s^2``, ``f_p^2`` are their thrust fractions,
:mod:`airship_gym.envs.actions`; with reversible engines, whose command is the signed speed,
``f_s = |a_0|`` and ``f_p = |a_1|``), ``f_t = |a_6|`` the tail motor's thrust fraction;
``(a_i - a_prev,i)^2 / 28`` averages the squared change over the 7 entries, each at most 4.
``V = (u, v, w)`` is the CV's inertial velocity (its norm the ground speed, m/s): the
``velocity`` term charges speed near the station with the position term's shape (the full
weight per (m/s)^2 at the station, half on the radius), so that a policy learns to arrive
slowly rather than to swing through the station; far out it costs little. It is off by
default, so the rewards of the registered tasks are unchanged.

The position term is 1 at the station, 0.5 on the radius and still decreasing outside it
(0.17 at 25 m, 0.09 at 50 m): it always pays to move towards the centre, so a policy cannot
farm a flat in-radius bonus by riding the edge, and an airship carried far downwind still feels
which way the station lies: its pull falls off as ``1 / d^2``. (With ``1 / (1 + (d / R)^2)``,
whose pull falls off as ``1 / d^3``, PPO in the 100 m sphere learned far more slowly: after 10M
timesteps three of four runs did not hold the station at all.)

A perfect hover at the station in still air (zero thrust, level, at rest, constant command)
scores the maximum, 1 per step; leaving the 100 m sphere ends the episode with a -20 penalty
and forfeits the remaining ~1 per step.
"""

from __future__ import annotations

import math
from dataclasses import astuple, dataclass, fields

import numpy as np
from numba import njit

from ..dynamics.layout import N_ACTIONS
from ..util.validation import as_finite_array

__all__ = ["REWARD_TERMS", "RewardWeights", "reward_terms", "reward_terms_into"]

REWARD_TERMS = ("position", "attitude", "rates", "energy", "action_rate", "termination",
                "velocity")
N_TERMS = len(REWARD_TERMS)


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward terms (all >= 0; see the module docstring for the formula).

    Attributes
    ----------
    position : float
        Peak of the position term (at the station).
    attitude : float
        Per rad^2 of ``phi^2 + theta^2``.
    rates : float
        Per (rad/s)^2 of ``p^2 + q^2 + r^2``.
    energy : float
        On the mean squared thrust fraction of the three motors.
    action_rate : float
        On the mean squared change of the normalized action.
    termination : float
        Penalty on the step that terminates the episode (not on truncation).
    velocity : float
        Per (m/s)^2 of ground speed at the station, falling off as the position term does
        (0 by default: off).
    """

    position: float = 1.0
    attitude: float = 0.5
    rates: float = 1.0
    energy: float = 0.05
    action_rate: float = 0.05
    termination: float = 20.0
    velocity: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
                raise ValueError(f"RewardWeights.{f.name} must be a number, got {v!r}")
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"RewardWeights.{f.name} must be finite and >= 0, got {v!r}")

    @classmethod
    def coerce(cls, value) -> RewardWeights:
        """``value`` as weights: ``None`` (defaults), a :class:`RewardWeights` or a mapping of
        some of the names (the rest default). Unknown names raise ``ValueError``."""
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        if isinstance(value, dict):
            unknown = set(value) - {f.name for f in fields(cls)}
            if unknown:
                raise ValueError(f"unknown reward weights {sorted(unknown)}; "
                                 f"valid: {list(REWARD_TERMS)}")
            return cls(**value)
        raise ValueError(f"reward_weights must be None, a dict or RewardWeights, got {value!r}")

    def vector(self, radius: float) -> np.ndarray:
        """Packed for the kernel: the weights in :data:`REWARD_TERMS` order, then the radius."""
        return np.array([*astuple(self), float(radius)])


@njit(cache=True, nogil=True)
def reward_terms_into(x, station, a, a_prev, terminated, w, out, reversible):
    """Kernel: write the terms (:data:`REWARD_TERMS` order) into ``out``; return their sum
    and the distance.

    ``x`` state (12,), ``station`` (3,), ``a``/``a_prev`` clipped normalized actions (7,),
    ``terminated`` bool, ``w`` = ``RewardWeights.vector(radius)`` (``N_TERMS + 1``,),
    ``reversible`` whether the engines are commanded by signed speed (reversible engines).
    """
    dN, dE, dD = x[0] - station[0], x[1] - station[1], x[2] - station[2]
    d = math.sqrt(dN * dN + dE * dE + dD * dD)
    q = d / w[N_TERMS]
    out[0] = w[0] / (1.0 + q)
    out[1] = -w[1] * (x[3] * x[3] + x[4] * x[4])
    out[2] = -w[2] * (x[9] * x[9] + x[10] * x[10] + x[11] * x[11])
    if reversible:
        fs = abs(a[0])
        fp = abs(a[1])
    else:
        fs = 0.5 * (a[0] + 1.0)
        fp = 0.5 * (a[1] + 1.0)
    ft = a[6]
    out[3] = -w[3] * (fs * fs + fp * fp + ft * ft) / 3.0
    s = 0.0
    for i in range(a.shape[0]):
        di = a[i] - a_prev[i]
        s += di * di
    out[4] = -w[4] * s / 28.0
    out[5] = -w[5] if terminated else 0.0
    # off (weight 0) it is exactly 0, also on a diverged state's overflowing speed
    out[6] = -w[6] * (x[6] * x[6] + x[7] * x[7] + x[8] * x[8]) / (1.0 + q) if w[6] > 0 else 0.0
    total = out[0] + out[1] + out[2] + out[3] + out[4] + out[5] + out[6]
    return total, d


def reward_terms(state, action, prev_action, station=(0.0, 0.0, 0.0), terminated=False,
                 weights=None, radius=5.0, reversible: bool = False) -> dict[str, float]:
    """The named reward terms of one step (they sum to the reward).

    Parameters
    ----------
    state : array_like (12,)
        State after the step.
    action, prev_action : array_like (7,)
        Normalized action of this step and of the previous one (both clipped to [-1, 1]).
    station : array_like (3,)
        Station point, NED, m.
    terminated : bool
        Whether this step terminates the episode.
    weights : RewardWeights or dict, optional
        Term weights; the defaults if omitted.
    radius : float
        Station radius ``R``, m.
    reversible : bool
        Reversible engines (signed speed command; ``actuator_limits="reversible"``): the
        energy term charges ``|a_0|``, ``|a_1|`` as the speed fractions.
    """
    x = as_finite_array(state, "state", 12, allow_batch=False)
    s = as_finite_array(station, "station", 3, allow_batch=False)
    a = np.clip(as_finite_array(action, "action", N_ACTIONS, allow_batch=False), -1, 1)
    ap = np.clip(as_finite_array(prev_action, "prev_action", N_ACTIONS, allow_batch=False),
                 -1, 1)
    if not (math.isfinite(radius) and radius > 0):
        raise ValueError(f"radius must be positive, got {radius!r}")
    out = np.empty(N_TERMS)
    if not isinstance(reversible, (bool, np.bool_)):
        raise TypeError(f"reversible must be True or False, got {reversible!r}")
    reward_terms_into(x, s, a, ap, bool(terminated), RewardWeights.coerce(weights).vector(radius),
                      out, bool(reversible))
    return dict(zip(REWARD_TERMS, out.tolist(), strict=True))
