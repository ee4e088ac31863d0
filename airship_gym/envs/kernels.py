"""Compiled environment step: physics, wind, actuators, reward, termination and observation.

The single environment calls :func:`env_step` once per step, the vector environment calls
:func:`vec_step` once per step for all airships; both run the same per-airship
:func:`step_core`, which calls the model's RK4 (:func:`airship_gym.dynamics.core.rk4`), the
action mapping, the actuator model (:func:`airship_gym.envs.avionics.actuator_response`), the
turbulence and gust kernels of :mod:`airship_gym.simulation.wind`,
:func:`~airship_gym.envs.rewards.reward_terms_into` and
:func:`~airship_gym.envs.observation.observe_into`. Python keeps only what is cheap there.

The wind enters the dynamics in one place: ``E[E_WIND]``, written here as the mean wind plus
the turbulence plus the gust of the step, then held over the step by the RK4.

Few array arguments (numba's call overhead grows with each one), so the per-airship data lives in
one float64 row ``E``, its random generator in one uint64 entry of ``R`` and the constants in one
vector ``C``:

``E`` (row of :data:`E_SIZE`): state (12) | previous clipped action (7) | wind NED of the next
step (3) | station (3) | outputs: reward, distance, the reward terms | mean wind (3) |
time (1) | turbulence on (1) and filter state (5) | gust (6) | actuator positions (7,
normalized; with ideal actuators the command applied in the last step) | delayed command (7)
| integrated position error (3, NED, m s) | thrust gains of engines and tail (2) | wind of the
last step (3) | turbulence coefficients | disturbance estimate (6, body axes, m/s^2 and
rad/s^2) | the observer's velocity noise of the last measurement (6).

``C`` (:data:`C_SIZE`): action low (7) | action high (7) | reward weights and radius
(``N_TERMS + 1``) | max distance | max roll/pitch | dt | RK4 substeps | formulation | aero
mode | observation scales (31) | actuators on | command delay on | sensor noise on |
integrator on | integrator clamp (m s) | integrator scale (m s) | integrator error clamp (m) |
integrator zone (m) | actuator lags (7) and
rates (7) | noise standard deviations (14) | offset of the privileged block in the observation
(0: none) | offset of the observed actuator positions (0: none) | offset of the disturbance
estimate (0: none) | the observer's filter coefficient | the observer's parameter vector (the
nominal airship).

With the turbulence, the actuators, the delay, the noise and the integrator off (``v0`` on its
defaults), the step is the bare model's, to the last bit.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..dynamics import core
from ..dynamics.layout import SIZE as P_SIZE
from ..simulation.wind import (
    GUST_SIZE,
    TURB_COEF_SIZE,
    TURB_NOISE,
    TURB_STATES,
    gust_factor_at,
    turbulence_advance_at,
    turbulence_init,
    turbulence_velocity_at,
)
from . import rng
from .actions import to_physical_into
from .avionics import N_NOISE, actuator_response
from .observation import OBS_DIM, observe_into
from .rewards import N_TERMS, reward_terms_into

#: Entries of the integrated position error in the observation (``v1``).
N_INTEGRATOR = 3
#: Entries of the observed actuator positions (``observe_actuators=True``).
N_ACTUATOR_OBS = 7
#: Entries of the disturbance observer's estimate (``observe_disturbance=True``).
N_DISTURBANCE = 6
#: Largest observation before the privileged block: the ``v0`` entries, the integrator, the
#: actuator positions and the disturbance estimate.
MAX_OBS_DIM = OBS_DIM + N_INTEGRATOR + N_ACTUATOR_OBS + N_DISTURBANCE
#: Entries of the privileged block (``privileged=True``): the noise-free ``v0`` observation.
N_PRIVILEGED = OBS_DIM

# E row
E_X = 0
E_PREV = 12
E_WIND = 19
E_STATION = 22
E_REWARD = 25
E_DIST = 26
E_TERMS = 27
E_MEAN = E_TERMS + N_TERMS
E_TIME = E_MEAN + 3
E_TON = E_TIME + 1
E_TS = E_TON + 1
E_GUST = E_TS + TURB_STATES
E_ACT = E_GUST + GUST_SIZE
E_DELAY = E_ACT + 7
E_INT = E_DELAY + 7
E_GAIN = E_INT + N_INTEGRATOR
E_WSTEP = E_GAIN + 2
E_TC = E_WSTEP + 3
E_DOB = E_TC + TURB_COEF_SIZE
E_DN = E_DOB + N_DISTURBANCE
E_SIZE = E_DN + N_DISTURBANCE
# C vector
C_LOW = 0
C_HIGH = 7
C_REWARD = 14
C_MAXDIST = C_REWARD + N_TERMS + 1
C_MAXANGLE = C_MAXDIST + 1
C_DT = C_MAXANGLE + 1
C_NSUB = C_DT + 1
C_FORM = C_NSUB + 1
C_AERO = C_FORM + 1
C_SCALES = C_AERO + 1
C_ACT_ON = C_SCALES + MAX_OBS_DIM
C_DELAY_ON = C_ACT_ON + 1
C_NOISE_ON = C_DELAY_ON + 1
C_INT_ON = C_NOISE_ON + 1
C_INT_MAX = C_INT_ON + 1
C_INT_SCALE = C_INT_MAX + 1
C_INT_ERR = C_INT_SCALE + 1
C_INT_ZONE = C_INT_ERR + 1
C_TAU = C_INT_ZONE + 1
C_RATE = C_TAU + 7
C_NOISE_SD = C_RATE + 7
C_PRIV = C_NOISE_SD + N_NOISE
C_ACT_OBS = C_PRIV + 1
C_DOB_OBS = C_ACT_OBS + 1
C_DOB_ALPHA = C_DOB_OBS + 1
C_PNOM = C_DOB_ALPHA + 1
C_SIZE = C_PNOM + P_SIZE
#: Shape of the scratch array of :func:`step_core`: rows 0-4 RK4, 5 next state, 6 clipped
#: action, 7 physical command, 8 applied (actuator-mean) action, 9 turbulence normals and a
#: wind vector, 10-11 sensor normals, 12 scratch of the action map, 13 the command the
#: disturbance observer assumes, 14 its predicted state.
WORK_SHAPE = (15, 12)
_W_DOB_U = 13
_W_DOB_X = 14
_W_TURB_NOISE = 9
_W_NOISE = 10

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
def wind_of_time(E, out):
    """Mean wind plus turbulence (of the current filter state) plus gust (at the current time)
    of row ``E`` into ``out`` (3,)."""
    if E[E_TON] != 0.0:
        out[0], out[1], out[2] = turbulence_velocity_at(E, E_TS, E, E_TC)
    else:
        for i in range(3):
            out[i] = 0.0
    if E[E_GUST] != 0.0 or E[E_GUST + 1] != 0.0 or E[E_GUST + 2] != 0.0:
        f = gust_factor_at(E, E_GUST, E[E_TIME])
        if f != 0.0:
            for i in range(3):
                out[i] += f * E[E_GUST + i]
    for i in range(3):
        out[i] += E[E_MEAN + i]


@njit(cache=True, nogil=True)
def measure_into(E, C, R, work, obs):
    """The observation of row ``E`` into ``obs``: the bare observation of the state, its copy
    into the privileged block (when on), the actuator positions (when observed, exact), then
    (when on) the sensor noise and the integrated position error. Updates nothing but ``obs``
    and the generator ``R`` (which draws the noise)."""
    x = E[E_X:E_X + 12]
    station = E[E_STATION:E_STATION + 3]
    scales = C[C_SCALES:C_SCALES + MAX_OBS_DIM]
    observe_into(x, station, E[E_WIND:E_WIND + 3], E[E_PREV:E_PREV + 7], scales, obs)
    if C[C_PRIV] != 0.0:  # the privileged block: the bare observation, before any noise
        off = int(C[C_PRIV])
        for k in range(OBS_DIM):
            obs[off + k] = obs[k]
    if C[C_ACT_OBS] != 0.0:  # the actuator positions, normalized action units
        off = int(C[C_ACT_OBS])
        for k in range(N_ACTUATOR_OBS):
            obs[off + k] = _clip(E[E_ACT + k] / scales[off + k], 1.0)
    if C[C_DOB_OBS] != 0.0:  # the disturbance observer's estimate, body axes
        off = int(C[C_DOB_OBS])
        for k in range(N_DISTURBANCE):
            obs[off + k] = _clip(E[E_DOB + k] / scales[off + k], 10.0)
    noisy = C[C_NOISE_ON] != 0.0
    if not (noisy or C[C_INT_ON] != 0.0):
        return
    psi = x[5]
    cp, sp = math.cos(psi), math.sin(psi)  # once for both
    if noisy:  # indexed in place (no array views: this runs every step)
        sd = C_NOISE_SD
        # position: measured NED error (noise of the horizontal axes isotropic), rotated
        mN = x[0] - station[0] + C[sd] * work[_W_NOISE, 0]
        mE = x[1] - station[1] + C[sd + 1] * work[_W_NOISE, 1]
        mD = x[2] - station[2] + C[sd + 2] * work[_W_NOISE, 2]
        obs[0] = _clip((cp * mN + sp * mE) / scales[0], 10.0)
        obs[1] = _clip((-sp * mN + cp * mE) / scales[1], 10.0)
        obs[2] = _clip(mD / scales[2], 10.0)
        for k in range(3, 14):
            obs[k] = _clip(obs[k] + C[sd + k] * work[_W_NOISE + k // 12, k % 12] / scales[k],
                           1.0 if (k == 6 or k == 7) else 10.0)
    if C[C_INT_ON] != 0.0:
        iN, iE, iD = E[E_INT], E[E_INT + 1], E[E_INT + 2]
        obs[OBS_DIM] = _clip((cp * iN + sp * iE) / scales[OBS_DIM], 10.0)
        obs[OBS_DIM + 1] = _clip((-sp * iN + cp * iE) / scales[OBS_DIM + 1], 10.0)
        obs[OBS_DIM + 2] = _clip(iD / scales[OBS_DIM + 2], 10.0)


@njit(cache=True, nogil=True)
def _clip(v, b):
    return -b if v < -b else (b if v > b else v)


@njit(cache=True, nogil=True)
def draw_sensor_noise(C, R, work):
    """Draw this step's sensor normals into the scratch rows (when the noise is on)."""
    if C[C_NOISE_ON] != 0.0:  # 12 normals in the first row, the rest in the next
        for k in range(N_NOISE):
            work[_W_NOISE + k // 12, k % 12] = rng.normal(R)


@njit(cache=True, nogil=True)
def integrate_error(E, C, work):
    """Advance the integrated position error by one step (when on): the measured error of
    each NED axis, clamped to +/- ``C_INT_ERR``, times dt; the sum clamped to +/- ``C_INT_MAX``
    (anti-windup). Conditional integration (anti-windup too): while the measured distance to
    the station exceeds ``C_INT_ZONE`` the integrator holds, so the way in from a distant
    start does not wind it up."""
    if C[C_INT_ON] == 0.0:
        return
    dt = C[C_DT]
    emax = C[C_INT_ERR]
    imax = C[C_INT_MAX]
    noise = C[C_NOISE_ON] != 0.0
    d2 = 0.0
    for i in range(3):
        ei = E[E_X + i] - E[E_STATION + i]
        if noise:
            ei += C[C_NOISE_SD + i] * work[_W_NOISE, i]
        work[_W_TURB_NOISE, 9 + i] = ei
        d2 += ei * ei
    if d2 > C[C_INT_ZONE] * C[C_INT_ZONE]:
        return  # conditional integration: hold outside the zone
    for i in range(3):
        E[E_INT + i] = _clip(E[E_INT + i] + dt * _clip(work[_W_TURB_NOISE, 9 + i], emax), imax)


@njit(cache=True, nogil=True)
def step_core(a, E, C, P, R, work, obs):
    """One control step of one airship, in place on ``E``, ``R`` and ``obs``; returns a code.

    ``BAD_ACTION`` if ``a`` holds NaN/inf (nothing changes). Otherwise: clip and map the
    action (through the command delay and the actuators when on), integrate ``dt`` with RK4 in
    the wind of the step; if the new state is non-finite keep the last finite one and return
    ``DIVERGED``; else the termination code of the new state. Then the turbulence, the gust
    clock and the integrator advance, and the reward terms (with the termination penalty on
    any code > 0) and the observation (with the clipped action as the previous action) are
    written in all these cases.
    """
    for i in range(a.shape[0]):
        if not math.isfinite(a[i]):
            return BAD_ACTION
    x = E[E_X:E_X + 12]
    prev = E[E_PREV:E_PREV + 7]
    wind = E[E_WIND:E_WIND + 3]
    station = E[E_STATION:E_STATION + 3]
    low = C[C_LOW:C_LOW + 7]
    high = C[C_HIGH:C_HIGH + 7]
    xn = work[5]
    ac = work[6, :7]
    u = work[7, :7]
    to_physical_into(a, low, high, ac, u)
    delay = C[C_DELAY_ON] != 0.0
    act = C[C_ACT_ON] != 0.0
    if delay or act:
        applied = work[8, :7]
        for i in range(7):
            c = ac[i]
            if delay:
                c = E[E_DELAY + i]
                E[E_DELAY + i] = ac[i]
            if act:
                a1, mean = actuator_response(E[E_ACT + i], c, C[C_TAU + i], C[C_RATE + i],
                                             C[C_DT])
                E[E_ACT + i] = a1
                c = mean
            else:
                E[E_ACT + i] = c  # ideal: the actuator is where it was sent
            applied[i] = c
        to_physical_into(applied, low, high, work[12, :7], u)  # (clipped copy unused)
    else:
        for i in range(7):
            E[E_ACT + i] = ac[i]
    dob = C[C_DOB_OBS] != 0.0
    if dob:  # the observer assumes the nominal thrust gains: the command before them
        for i in range(7):
            work[_W_DOB_U, i] = u[i]
    g_eng, g_tail = E[E_GAIN], E[E_GAIN + 1]
    if g_eng != 1.0:
        u[0] *= g_eng
        u[1] *= g_eng
    if g_tail != 1.0:
        u[6] *= g_tail
    for i in range(3):
        E[E_WSTEP + i] = wind[i]
    for i in range(12):
        xn[i] = x[i]
    ok = core.rk4(xn, u, wind, P, int(C[C_FORM]), int(C[C_AERO]), C[C_DT], int(C[C_NSUB]),
                  work[:5])
    if dob and ok:  # the observer's prediction: the nominal airship from the same state
        xp = work[_W_DOB_X]
        for i in range(12):
            xp[i] = x[i]
        core.rk4(xp, work[_W_DOB_U, :7], wind, C[C_PNOM:C_PNOM + P_SIZE], int(C[C_FORM]),
                 int(C[C_AERO]), C[C_DT], int(C[C_NSUB]), work[:5])
    if ok:
        for i in range(12):
            x[i] = xn[i]
        code = termination_code(x, station, C[C_MAXDIST], C[C_MAXANGLE])
    else:
        code = DIVERGED
    # the wind of the next step: turbulence advanced, gust clock moved on
    E[E_TIME] += C[C_DT]
    gusty = E[E_GUST] != 0.0 or E[E_GUST + 1] != 0.0 or E[E_GUST + 2] != 0.0
    if E[E_TON] != 0.0:
        n0 = rng.normal(R)
        n1 = rng.normal(R)
        n2 = rng.normal(R)
        n3 = rng.normal(R)
        n4 = rng.normal(R)
        turbulence_advance_at(E, E_TS, E, E_TC, n0, n1, n2, n3, n4)
    if E[E_TON] != 0.0 or gusty:
        wind_of_time(E, wind)
    terms = E[E_TERMS:E_TERMS + N_TERMS]
    total, d = reward_terms_into(x, station, ac, prev, code > 0,
                                 C[C_REWARD:C_REWARD + N_TERMS + 1], terms, low[0] < 0.0)
    E[E_REWARD] = total
    E[E_DIST] = d
    for i in range(7):
        prev[i] = ac[i]
    draw_sensor_noise(C, R, work)
    if dob and ok:
        update_disturbance(E, C, work)
    integrate_error(E, C, work)
    measure_into(E, C, R, work, obs)
    return code


@njit(cache=True, nogil=True)
def _velocity_noise(C, work, i):
    """The disturbance observer's measurement noise on body velocity ``i`` (0-5: u, v, w, p,
    q, r) in this step: the INS velocity's and the gyros' normals of the observation."""
    if C[C_NOISE_ON] == 0.0:
        return 0.0
    k = 3 + i if i < 3 else 5 + i  # observation entries 3-5 (velocity) and 8-10 (rates)
    return C[C_NOISE_SD + k] * work[_W_NOISE + k // 12, k % 12]


@njit(cache=True, nogil=True)
def store_velocity_noise(E, C, work):
    """Keep this step's velocity and rate noise for the observer's next residual."""
    for i in range(N_DISTURBANCE):
        E[E_DN + i] = _velocity_noise(C, work, i)


@njit(cache=True, nogil=True)
def update_disturbance(E, C, work):
    """Advance the disturbance observer by one step.

    The residual of the step is the measured change of the six body velocities (u, v, w, p,
    q, r) less the change the nominal airship (``C_PNOM``) predicts from the same state under
    the same command and air data (``work[_W_DOB_X]``, with the nominal thrust gains), per
    second: ``r = (nu_meas[k+1] - nu_meas[k] - (nu_pred[k+1] - nu[k])) / dt``, an
    acceleration. On the nominal airship and without noise it is zero to rounding. The
    estimate is ``r`` low-passed: ``d += alpha (r - d)``, ``alpha = 1 - exp(-dt / tau)``.
    """
    dt = C[C_DT]
    alpha = C[C_DOB_ALPHA]
    xp = work[_W_DOB_X]
    for i in range(N_DISTURBANCE):
        n_new = _velocity_noise(C, work, i)
        r = (E[E_X + 6 + i] + n_new - xp[6 + i] - E[E_DN + i]) / dt
        E[E_DOB + i] += alpha * (r - E[E_DOB + i])
        E[E_DN + i] = n_new


@njit(cache=True, nogil=True)
def env_step(a, E, C, P, R, work, obs):
    """:func:`step_core` for the single environment (``E`` (E_SIZE,), ``R`` (1,) uint64,
    ``obs`` (obs_dim,))."""
    return step_core(a, E, C, P, R, work, obs)


def start_row(E, C, R, episode, station, obs, work) -> None:
    """Lay out a fresh episode in row ``E`` and write its reset observation into ``obs``: the
    single and the vector environment both start here.

    ``episode`` (:class:`~airship_gym.envs.sampling.Episode`) gives the initial state, the
    mean wind, the turbulence coefficients (or None), the gust (packed, or None), the thrust
    gains and the seed of the row's generator ``R``. The actuators and the delayed command
    start at the zero action (the previous action the first observation shows), the
    integrator at zero, and the turbulence in its stationary distribution.
    """
    E[:] = 0.0
    E[E_X:E_X + 12] = episode.initial_state
    E[E_MEAN:E_MEAN + 3] = episode.wind_ned
    E[E_STATION:E_STATION + 3] = station
    E[E_GAIN:E_GAIN + 2] = episode.gains
    rng.seed_state(R, episode.noise_seed)
    if episode.turbulence_coefficients is not None:
        E[E_TON] = 1.0
        E[E_TC:E_TC + TURB_COEF_SIZE] = episode.turbulence_coefficients
        _init_turbulence(E, R, work)
    if episode.packed_gust is not None:
        E[E_GUST:E_GUST + GUST_SIZE] = episode.packed_gust
    observe_row(E, C, R, work, obs)


@njit(cache=True, nogil=True)
def _init_turbulence(E, R, work):
    tn = work[_W_TURB_NOISE]
    rng.normals_into(R, tn, 0, TURB_NOISE)
    turbulence_init(E[E_TS:E_TS + TURB_STATES], E[E_TC:E_TC + TURB_COEF_SIZE], tn)


@njit(cache=True, nogil=True)
def observe_row(E, C, R, work, obs):
    """Reset observation of the airship in row ``E``: the wind of the first step, the
    distance, and the (noisy) observation."""
    wind_of_time(E, work[_W_TURB_NOISE, 6:9])
    for i in range(3):
        E[E_WIND + i] = work[_W_TURB_NOISE, 6 + i]
        E[E_WSTEP + i] = E[E_WIND + i]
    dN = E[0] - E[E_STATION]
    dE = E[1] - E[E_STATION + 1]
    dD = E[2] - E[E_STATION + 2]
    E[E_DIST] = math.sqrt(dN * dN + dE * dE + dD * dD)
    draw_sensor_noise(C, R, work)
    if C[C_DOB_OBS] != 0.0:
        store_velocity_noise(E, C, work)
    measure_into(E, C, R, work, obs)


@njit(cache=True, nogil=True)
def vec_step(A, E, C, P, R, obs, active, codes):
    """:func:`step_core` for every row ``i`` with ``active[i]``; ``A`` (N, 7) actions, ``E``
    (N, E_SIZE), ``P`` (N, SIZE) parameter vectors, ``R`` (N, 1) uint64 generators, ``obs``
    (N, obs_dim), ``codes`` (N,) int8 out.

    Releases the GIL: the vector environment runs it on disjoint row ranges from several
    threads. (Python threads rather than numba's ``prange``: OpenMP workers spin-wait, which
    on a machine busy with other processes made a 1024-airship step up to 3x slower than one
    thread, and a 64-airship step 40x slower.)
    """
    work = np.empty(WORK_SHAPE)
    for i in range(E.shape[0]):
        if active[i]:
            codes[i] = step_core(A[i], E[i], C, P[i], R[i], work, obs[i])
        else:
            codes[i] = RUNNING
