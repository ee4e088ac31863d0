"""Compiled environment step: physics, reward, termination and observation in one call.

The single environment calls :func:`env_step` once per step, the vector environment calls
:func:`vec_step` once per step for all airships; both run the same per-airship
:func:`step_core`, which calls the model's RK4 (:func:`airship_gym.dynamics.core.rk4`), the
action mapping, :func:`~airship_gym.envs.rewards.reward_terms_into` and
:func:`~airship_gym.envs.observation.observe_into`. Python keeps only what is cheap there.

Few array arguments (numba's call overhead grows with each one), so the per-airship data lives in
one float64 row ``E`` and the constants in one vector ``C``:

``E`` (row of :data:`E_SIZE`): state (12) | previous clipped action (7) | wind NED (3) |
station (3) | outputs: reward, distance, the six reward terms.

``C`` (:data:`C_SIZE`): action low (7) | action high (7) | reward weights and radius (7) |
max distance | max roll/pitch | dt | RK4 substeps | formulation | aero mode | observation
scales (21).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..dynamics import core
from .actions import to_physical_into
from .observation import OBS_DIM, observe_into
from .rewards import N_TERMS, reward_terms_into

# E row
E_X = 0
E_PREV = 12
E_WIND = 19
E_STATION = 22
E_REWARD = 25
E_DIST = 26
E_TERMS = 27
E_SIZE = E_TERMS + N_TERMS
# C vector
C_LOW = 0
C_HIGH = 7
C_REWARD = 14
C_MAXDIST = 21
C_MAXANGLE = 22
C_DT = 23
C_NSUB = 24
C_FORM = 25
C_AERO = 26
C_SCALES = 27
C_SIZE = C_SCALES + OBS_DIM
#: Shape of the scratch array of :func:`step_core`.
WORK_SHAPE = (8, 12)

#: Return codes of :func:`step_core`.
RUNNING, OUT_OF_RANGE, ATTITUDE, DIVERGED, BAD_ACTION = 0, 1, 2, 3, -1


@njit(cache=True, nogil=True)
def termination_code(x, station, max_distance, max_angle):
    """``OUT_OF_RANGE`` beyond ``max_distance`` (m) from the station, ``ATTITUDE`` if
    ``|phi|`` or ``|theta|`` exceeds ``max_angle`` (rad), else ``RUNNING``."""
    dN, dE, dD = x[0] - station[0], x[1] - station[1], x[2] - station[2]
    if dN * dN + dE * dE + dD * dD > max_distance * max_distance:
        return OUT_OF_RANGE
    if abs(x[3]) > max_angle or abs(x[4]) > max_angle:
        return ATTITUDE
    return RUNNING


@njit(cache=True, nogil=True)
def step_core(a, E, C, P, work, obs):
    """One control step of one airship, in place on ``E`` and ``obs``; returns a code.

    ``BAD_ACTION`` if ``a`` holds NaN/inf (nothing changes). Otherwise: clip and map the
    action, integrate ``dt`` with RK4; if the new state is non-finite keep the last finite one
    and return ``DIVERGED``; else the termination code of the new state. Reward terms (with the
    termination penalty on any code > 0) and the observation (with the clipped action as the
    previous action) are written in all these cases.
    """
    for i in range(a.shape[0]):
        if not math.isfinite(a[i]):
            return BAD_ACTION
    x = E[E_X:E_X + 12]
    prev = E[E_PREV:E_PREV + 7]
    wind = E[E_WIND:E_WIND + 3]
    station = E[E_STATION:E_STATION + 3]
    xn = work[5]
    ac = work[6, :7]
    u = work[7, :7]
    to_physical_into(a, C[C_LOW:C_LOW + 7], C[C_HIGH:C_HIGH + 7], ac, u)
    for i in range(12):
        xn[i] = x[i]
    ok = core.rk4(xn, u, wind, P, int(C[C_FORM]), int(C[C_AERO]), C[C_DT], int(C[C_NSUB]),
                  work[:5])
    if ok:
        for i in range(12):
            x[i] = xn[i]
        code = termination_code(x, station, C[C_MAXDIST], C[C_MAXANGLE])
    else:
        code = DIVERGED
    terms = E[E_TERMS:E_TERMS + N_TERMS]
    total, d = reward_terms_into(x, station, ac, prev, code > 0, C[C_REWARD:C_REWARD + 7], terms)
    E[E_REWARD] = total
    E[E_DIST] = d
    for i in range(7):
        prev[i] = ac[i]
    observe_into(x, station, wind, prev, C[C_SCALES:C_SCALES + OBS_DIM], obs)
    return code


@njit(cache=True, nogil=True)
def env_step(a, E, C, P, work, obs):
    """:func:`step_core` for the single environment (``E`` (E_SIZE,), ``obs`` (21,))."""
    return step_core(a, E, C, P, work, obs)


def start_row(E, C, initial_state, wind_ned, station, obs) -> None:
    """Lay out a fresh episode in row ``E`` (state, wind, station; the rest zero) and write its
    reset observation into ``obs``: the single and the vector environment both start here."""
    E[:] = 0.0
    E[E_X:E_X + 12] = initial_state
    E[E_WIND:E_WIND + 3] = wind_ned
    E[E_STATION:E_STATION + 3] = station
    observe_row(E, C, obs)


@njit(cache=True, nogil=True)
def observe_row(E, C, obs):
    """Observation of the airship in row ``E`` (reset observations)."""
    observe_into(E[E_X:E_X + 12], E[E_STATION:E_STATION + 3], E[E_WIND:E_WIND + 3],
                 E[E_PREV:E_PREV + 7], C[C_SCALES:C_SCALES + OBS_DIM], obs)
    dN = E[0] - E[E_STATION]
    dE = E[1] - E[E_STATION + 1]
    dD = E[2] - E[E_STATION + 2]
    E[E_DIST] = math.sqrt(dN * dN + dE * dE + dD * dD)


@njit(cache=True, nogil=True)
def vec_step(A, E, C, P, obs, active, codes):
    """:func:`step_core` for every row ``i`` with ``active[i]``; ``A`` (N, 7) actions, ``E``
    (N, E_SIZE), ``P`` (N, SIZE) parameter vectors, ``obs`` (N, 21), ``codes`` (N,) int8 out.

    Releases the GIL: the vector environment runs it on disjoint row ranges from several
    threads. (Python threads rather than numba's ``prange``: OpenMP workers spin-wait, which
    on a machine busy with other processes made a 1024-airship step up to 3x slower than one
    thread, and a 64-airship step 40x slower.)
    """
    work = np.empty(WORK_SHAPE)
    for i in range(E.shape[0]):
        if active[i]:
            codes[i] = step_core(A[i], E[i], C, P[i], work, obs[i])
        else:
            codes[i] = RUNNING


@njit(cache=True, nogil=True)
def vec_observe(E, C, obs, mask):
    """:func:`observe_row` for the rows with ``mask[i]``."""
    for i in range(E.shape[0]):
        if mask[i]:
            observe_row(E[i], C, obs[i])
