"""The station-keeping task for the AS800 airship as a Gymnasium environment."""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..dynamics import AirshipModel
from ..dynamics import layout as L
from ..dynamics.layout import ACTION_NAMES, N_ACTIONS
from ..parameters.airship import AirshipParams
from ..parameters.uncertainty import ParameterDistribution
from ..simulation.simulator import MAX_SUBSTEPS, substeps_for
from ..util.validation import (
    InputTypeError,
    check_array,
    check_bool,
    check_choice,
    check_mapping,
    check_pair,
    check_real,
    check_seed,
    describe,
    named,
)
from . import kernels as K
from .avionics import ActuatorModel, SensorModel
from .observation import DEFAULT_SCALES, OBS_DIM, OBS_HIGH, OBS_NAMES
from .rewards import N_TERMS, REWARD_TERMS, RewardWeights
from .sampling import (
    CONTROL_PERIOD,
    Envelope,
    Episode,
    EpisodeConfig,
    check_options,
    episode_model,
    episode_parameter_vector,
    sample_episode,
)

__all__ = ["StationKeepingEnv", "ACTUATOR_OBS_NAMES", "AIRSHIP_OBS", "AIRSHIP_OBS_NAMES",
           "INFO_KEYS", "INTEGRATOR_CLAMP", "INTEGRATOR_ERROR_CLAMP", "INTEGRATOR_SCALE",
           "INTEGRATOR_NAMES", "INTEGRATOR_ZONE", "N_AIRSHIP_OBS", "PRIVILEGED_PREFIX",
           "airship_divisors", "airship_observation", "observation_layout"]

#: Anti-windup: each NED component of the integrated position error is clamped to this, m s.
INTEGRATOR_CLAMP = 30.0
#: The position error entering the integrator is clamped to this per axis, m: starts 10 m
#: away add at most 5 m s per second, so the integrator does not wind up while the airship
#: is still on its way to the station.
INTEGRATOR_ERROR_CLAMP = 5.0
#: The integrator runs only while the measured distance to the station is below this, m
#: (conditional integration; it holds its value outside).
INTEGRATOR_ZONE = 5.0
#: The zone of an integrator that runs everywhere (``integrator_zone=None``), m: beyond any
#: distance an episode reaches.
_EVERYWHERE = 1e12
#: Divisor of the observed integrator entries, m s.
INTEGRATOR_SCALE = 10.0
#: Names of the integrator entries of the ``v1`` observation.
INTEGRATOR_NAMES = ("int_forward", "int_right", "int_down")
#: Names of the observed actuator positions (``observe_actuators=True``).
ACTUATOR_OBS_NAMES = tuple(f"act_{n}" for n in ACTION_NAMES)
#: Names of the disturbance observer's entries (``observe_disturbance=True``): the estimated
#: acceleration the nominal model misses, body axes (surge, sway, heave; roll, pitch, yaw).
DISTURBANCE_NAMES = ("dist_u", "dist_v", "dist_w", "dist_p", "dist_q", "dist_r")
#: Divisors of the disturbance entries: m/s^2 for the three forces, rad/s^2 for the moments.
DISTURBANCE_SCALES = (0.2, 0.2, 0.2, 0.04, 0.04, 0.04)
#: Time constant of the disturbance observer's low-pass filter, s.
DISTURBANCE_TAU = 2.0
#: Prefix of the names of the privileged block's entries (``privileged=True``).
PRIVILEGED_PREFIX = "true_"
#: The drawn airship as an asymmetric critic sees it (``privileged_airship=True``): name,
#: index in the model's parameter vector (:mod:`airship_gym.dynamics.layout`), and the scale
#: of its entry ``(P - P_nominal) / scale``: a fraction of the nominal value for all but the
#: CG offsets (m), each about the half-width of the value's range in ``as800.yaml``, so that
#: the entries of the drawn airships stay within about +/-1.2.
AIRSHIP_OBS = (("mass", L.I_M, "rel", 0.1), ("a_x", L.I_AX, "abs", 0.05),
               ("a_z", L.I_AZ, "abs", 0.1), ("J_x", L.I_JA, "rel", 0.2),
               ("J_y", L.I_JA + 4, "rel", 0.2), ("J_z", L.I_JA + 8, "rel", 0.2),
               ("drag", L.I_QSCD0, "rel", 0.3), ("munk", L.I_ETAK, "abs", 0.2),
               ("fin_efficiency", L.I_FIN_Q, "rel", 0.2), ("fin_slope", L.I_FIN_CLA, "rel", 0.2),
               ("fin_cap", L.I_FIN_CNMAX, "rel", 0.2), ("fin_control", L.I_FIN_CD, "rel", 0.2),
               ("thrust", L.I_TMAX, "rel", 0.1), ("tail_thrust", L.I_TAIL_MAX, "rel", 0.2),
               ("cross_flow", L.I_STRIP + 1, "rel", 0.3))
#: Entries of the airship block (``privileged_airship=True``).
N_AIRSHIP_OBS = len(AIRSHIP_OBS)
#: Names of the airship block's entries.
AIRSHIP_OBS_NAMES = tuple(PRIVILEGED_PREFIX + name for name, *_ in AIRSHIP_OBS)
_AIRSHIP_IDX = np.array([i for _, i, _, _ in AIRSHIP_OBS])


def airship_divisors(P_nominal: np.ndarray) -> np.ndarray:
    """The divisors of the airship block's entries for the nominal parameter vector
    ``P_nominal``: ``scale * |P_nominal|`` for the relative entries, ``scale`` (m) for the
    others."""
    out = np.array([s * abs(float(P_nominal[i])) if kind == "rel" else s
                    for _, i, kind, s in AIRSHIP_OBS])
    if not (np.isfinite(out).all() and (out > 0).all()):
        bad = [AIRSHIP_OBS[k][0] for k in np.flatnonzero(~(np.isfinite(out) & (out > 0)))]
        raise ValueError(f"privileged_airship: the nominal airship has {bad} at zero; their "
                         "entries are relative to the nominal value")
    return out


def airship_observation(P: np.ndarray, P_nominal: np.ndarray, divisors: np.ndarray,
                        out: np.ndarray) -> None:
    """The airship block of the parameter vector ``P`` into ``out``: ``(P - P_nominal) /
    divisors`` at :data:`AIRSHIP_OBS`'s entries, clipped to +/-10; zero on the nominal
    airship."""
    out[:] = np.clip((P[_AIRSHIP_IDX] - P_nominal[_AIRSHIP_IDX]) / divisors, -10.0, 10.0)

_REWARD_KEYS = tuple(f"reward_{t}" for t in REWARD_TERMS)
#: Keys of the ``info`` of :meth:`StationKeepingEnv.step` (``reset`` gives the first four).
INFO_KEYS = ("wind_ned", "distance", "is_success", "diverged", *_REWARD_KEYS)
_F32, _F64 = np.dtype(np.float32), np.dtype(np.float64)


def build_constants(model: AirshipModel, weights: RewardWeights, radius: float,
                    max_distance: float, max_angle: float, dt: float,
                    scales: np.ndarray, actuators: ActuatorModel | None = None,
                    sensors: SensorModel | None = None, command_delay: bool = False,
                    integrator: bool = False,
                    integrator_zone: float | None = INTEGRATOR_ZONE,
                    privileged: bool = False,
                    observe_actuators: bool = False,
                    observe_disturbance: bool = False) -> np.ndarray:
    """The constant vector ``C`` of the compiled step (layout in :mod:`.kernels`);
    ``integrator_zone`` None integrates everywhere; ``observe_actuators`` appends the actuator
    positions after the ``v0`` entries and the integrator, ``observe_disturbance`` the
    disturbance observer's estimate after those (its model ``model``); ``privileged`` appends
    the noise-free observation after the others (``scales`` then lists the entries before
    it)."""
    C = np.zeros(K.C_SIZE)
    C[K.C_LOW:K.C_LOW + 7] = model.action_low
    C[K.C_HIGH:K.C_HIGH + 7] = model.action_high
    C[K.C_REWARD:K.C_REWARD + N_TERMS + 1] = weights.vector(radius)
    C[K.C_MAXDIST] = max_distance
    C[K.C_MAXANGLE] = max_angle
    C[K.C_DT] = dt
    C[K.C_NSUB] = substeps_for(dt)
    C[K.C_FORM] = model._form
    C[K.C_AERO] = model.aero
    C[K.C_SCALES:K.C_SCALES + len(scales)] = scales
    if actuators is not None and not actuators.ideal:
        tau, rate = actuators.normalized(model.action_low, model.action_high)
        C[K.C_ACT_ON] = 1.0
        C[K.C_TAU:K.C_TAU + 7] = tau
        C[K.C_RATE:K.C_RATE + 7] = rate
    C[K.C_DELAY_ON] = float(bool(command_delay))
    if sensors is not None:
        sd = sensors.vector()
        C[K.C_NOISE_ON] = float(bool(np.any(sd > 0)))
        C[K.C_NOISE_SD:K.C_NOISE_SD + len(sd)] = sd
    C[K.C_INT_ON] = float(bool(integrator))
    C[K.C_INT_MAX] = INTEGRATOR_CLAMP
    C[K.C_INT_SCALE] = INTEGRATOR_SCALE
    C[K.C_INT_ERR] = INTEGRATOR_ERROR_CLAMP
    C[K.C_INT_ZONE] = _EVERYWHERE if integrator_zone is None else integrator_zone
    n_actor = OBS_DIM + (K.N_INTEGRATOR if integrator else 0)
    if observe_actuators:
        C[K.C_ACT_OBS] = float(n_actor)
        n_actor += K.N_ACTUATOR_OBS
    if observe_disturbance:
        C[K.C_DOB_OBS] = float(n_actor)
        n_actor += K.N_DISTURBANCE
    C[K.C_DOB_ALPHA] = -math.expm1(-dt / DISTURBANCE_TAU)
    C[K.C_PNOM:K.C_PNOM + K.P_SIZE] = model.P
    C[K.C_PRIV] = float(n_actor) if privileged else 0.0
    C.setflags(write=False)
    return C


def observation_layout(integrator: bool = False, observe_actuators: bool = False,
                       observe_disturbance: bool = False):
    """Names, scales and bounds of the entries a policy acts on: the ``v0`` entries, then the
    integrator's (``integrator``), then the actuator positions (``observe_actuators``), then
    the disturbance estimate (``observe_disturbance``)."""
    names = (OBS_NAMES + (INTEGRATOR_NAMES if integrator else ())
             + (ACTUATOR_OBS_NAMES if observe_actuators else ())
             + (DISTURBANCE_NAMES if observe_disturbance else ()))
    scales = np.concatenate([DEFAULT_SCALES, [INTEGRATOR_SCALE] * (K.N_INTEGRATOR * integrator),
                             [1.0] * (K.N_ACTUATOR_OBS * observe_actuators),
                             list(DISTURBANCE_SCALES) if observe_disturbance else []])
    high = np.concatenate([OBS_HIGH, [10.0] * (K.N_INTEGRATOR * integrator),
                           [1.0] * (K.N_ACTUATOR_OBS * observe_actuators),
                           [10.0] * (K.N_DISTURBANCE * observe_disturbance)])
    return names, scales, high


#: Largest control period, s: the compiled step splits it into RK4 substeps of at most
#: 0.05 s, at most :data:`airship_gym.simulation.simulator.MAX_SUBSTEPS` of them.
MAX_DT = MAX_SUBSTEPS * 0.05
#: Smallest control period, s (a microsecond): the env divides by ``dt`` (actuator rates, the
#: disturbance observer, ``render_fps = 1 / dt``), which a subnormal period overflows.
MIN_DT = 1e-6


class StationKeepingEnv(gym.Env):
    r"""Keep the AS800 robotic airship at a station point in a constant wind.

    ## Description

    The AS800 (AURORA project, 9 m long, 24 m^3) is modelled by the 12-state nonlinear model
    of Azinheira, de Paiva & Bueno, "Influence of Wind Speed on Airship Dynamics" (JGCD 25(6),
    2002), Eq. 23, with a component build-up aerodynamics, two vectored engines on the gondola,
    a lateral tail motor and an X tail (see ``docs/model.md``). A constant wind, drawn per
    episode, blows over the station; the airship must keep its centre of volume (CV) inside a
    sphere of radius ``radius`` about the station, as close to its centre as it can, while
    staying level and calm and spending little thrust. Control runs at ``1 / dt`` Hz (10 Hz)
    with each command held for ``dt`` seconds (RK4 with substeps of at most 0.05 s).

    The air can be turbulent (Dryden, MIL-F-8785C low altitude, carried past the station by
    the mean wind, :mod:`airship_gym.simulation.wind`) and gusty (1-cosine gusts in time); the
    airship can be drawn per episode from the uncertainty of its estimated parameters
    (:class:`airship_gym.parameters.uncertainty.ParameterDistribution`), its actuators can lag
    and be rate-limited, its sensors noisy, its commands delayed one step
    (:mod:`airship_gym.envs.avionics`). ``v0`` has all of this off on its defaults (the bare
    model of the paper); ``v1`` has it on and observes the integrated position error (see
    Version History).

    ## Action Space

    ``Box(-1, 1, (7,), float32)``, mapped onto the physical range of each actuator
    (:func:`airship_gym.envs.actions.action_to_physical`): the engines are commanded by
    propeller speed, thrust ``25 N ((a + 1) / 2)^2``, every other entry affinely. Values
    outside [-1, 1] are clipped; NaN or inf raise ``ValueError``.

    | Num | Action                                   | Min (-1) | Max (+1) | Unit |
    |-----|------------------------------------------|----------|----------|------|
    | 0   | starboard engine (speed; thrust shown)   | 0        | 25       | N    |
    | 1   | port engine (speed; thrust shown)        | 0        | 25       | N    |
    | 2   | common vectoring angle (0 fwd, +90 up)   | -90      | 90       | deg  |
    | 3   | elevator                                 | -25      | 25       | deg  |
    | 4   | rudder                                   | -25      | 25       | deg  |
    | 5   | aileron                                  | -25      | 25       | deg  |
    | 6   | tail motor lateral thrust (+ starboard)  | -5       | 5        | N    |

    (Angles are commanded in rad; the table shows degrees.)

    With ``actuator_limits="reversible"`` (a named variant of the data file's group
    ``actuator_limits``; not the AS800: it measures what reversal is worth) the engines
    reverse, thrust ``25 a |a|`` N from -25 to 25 N (``a = 0`` is zero thrust), and the
    vectoring angle spans -120 to +120 deg; the other limits are unchanged. The variant holds
    for every airship the env flies: its own, the drawn ones and a ``params`` reset option's.
    An unknown name raises ``ValueError`` listing the known ones.

    ## Observation Space

    ``Box(-high, high, (21,), float32)`` (``(24,)`` with ``integrator=True``, the ``v1``
    default), only what the airship's own sensors give (GNSS/INS,
    attitude, gyros, air data) and its previous command; the wind is not observed, it enters
    through the airspeed ``V_a = V - S V_w``. Position and velocity are in the heading frame
    (NED turned by the heading ``psi`` about the vertical: forward, right, down), and ``psi``
    itself is not observed, so the task is symmetric in yaw. Each entry is divided by its scale
    and clipped to its bound (:func:`airship_gym.envs.observation.observe`).

    | Num   | Observation                                         | Scale     | Bound | Unit  |
    |-------|-----------------------------------------------------|-----------|-------|-------|
    | 0-2   | CV position minus station: forward, right, down     | 10        | 10    | m     |
    | 3-5   | inertial velocity of the CV: forward, right, down   | 5         | 10    | m/s   |
    | 6     | sin(roll)                                           | 1         | 1     | -     |
    | 7     | sin(pitch)                                          | 1         | 1     | -     |
    | 8-10  | body rates p, q, r                                  | 0.5       | 10    | rad/s |
    | 11-13 | airspeed in body axes u_a, v_a, w_a                 | 5         | 10    | m/s   |
    | 14-20 | previous normalized action (as applied, clipped)    | 1         | 1     | -     |
    | 21-23 | integrated position error: forward, right, down     | 10        | 10    | m s   |
    | n-n+6 | actuator positions (`observe_actuators=True`)       | 1         | 1     | -     |
    | m-m+5 | disturbance estimate (`observe_disturbance=True`)   | 0.2, 0.04 | 10    | SI    |

    Entries 21-23 (``integrator=True`` only): the time integral of the NED position error,
    run only while the measured distance to the station is below ``integrator_zone`` (5 m;
    it holds outside; None: everywhere), each
    axis' error clamped to 5 m and the integral to +/-30 m s (anti-windup), zero at the
    episode start, turned into the heading frame like the
    position. With ``sensor_noise`` the position, velocity, attitude, rates and air data carry
    white noise (:class:`airship_gym.envs.avionics.SensorModel`; the integrator integrates the
    measured position).

    With ``observe_actuators=True`` the actuators' positions follow (``n`` = 21, or 24 with
    the integrator; names ``act_<action>``), in normalized action units: where the lagged,
    rate-limited engines, vectoring servo, fins and tail motor are at the end of the step, as
    the engines' speed controllers and the servos' feedback report them (exact, no noise; with
    ideal actuators, the command applied in the step, after the delay when there is one).
    Zero, the zero action, at the episode start.

    With ``observe_disturbance=True`` a disturbance observer's estimate follows (``m`` = ``n``,
    or ``n + 7`` with the actuators observed; names ``dist_u .. dist_r``): the acceleration
    of the six body velocities that the nominal airship (the env's ``params``) does not
    explain, in m/s^2 (scale 0.2) and rad/s^2 (scale 0.04). Each step the observer predicts
    the step with the same compiled RK4 from the same state, under the actuators' applied
    command with the nominal thrust gains and the wind of the step (what the air data
    measures); the measured change of the body velocities less the predicted one, per second,
    is low-passed with a time constant of 2 s (``DISTURBANCE_TAU``). Zero at the episode start
    and, on the nominal airship without sensor noise, zero to rounding throughout; a heavier
    or lighter airship, a shifted centre of gravity, other drag, added masses or thrust gains
    show in it as a steady acceleration. With ``sensor_noise`` its velocity and rate inputs
    carry the INS velocity's and the gyros' noise (white, the observation's standard
    deviations, in body axes); the prediction is evaluated at the true state.

    With ``privileged=True`` the noise-free observation follows: entries ``n .. n + 20``
    (``n`` = 21, plus 3 with the integrator and 7 with the actuator positions; names
    ``true_<name>``) are entries 0-20 as they
    would be without sensor noise. They are for a critic in training (an asymmetric
    actor-critic, :mod:`agents.controllers.ppo.asymmetric`), not for a policy: a policy acts on the
    first ``actor_obs_dim`` entries alone. With ``privileged_airship=True`` as well, the drawn
    airship follows that block (15 entries, ``true_mass`` .. ``true_cross_flow``,
    :data:`AIRSHIP_OBS`): each parameter's deviation from the env's ``params``, divided by
    about the half-width of its range (zero on the nominal airship, constant over an
    episode), so that the critic can tell the airships apart.

    ## Rewards

    The sum of seven terms, each returned in ``info`` as ``reward_<term>``
    (:mod:`airship_gym.envs.rewards`), with ``d`` the distance of the CV to the station and
    ``R = radius``::

        position    =  w_position / (1 + d / R)
        attitude    = -w_attitude (phi^2 + theta^2)
        rates       = -w_rates (p^2 + q^2 + r^2)
        energy      = -w_energy (f_s^2 + f_p^2 + f_t^2) / 3     (thrust fractions of max)
        action_rate = -w_action_rate |a - a_prev|^2 / 28
        termination = -w_termination on the terminating step
        velocity    = -w_velocity |V|^2 / (1 + d / R)               (V ground velocity, m/s)

    Defaults ``w = (1.0, 0.5, 1.0, 0.05, 0.05, 20.0, 0.0)``: the velocity term is off. The
    position term prefers the centre (1 there, 0.5 on the radius, still decreasing outside), so
    there is nothing to gain by riding the edge of the radius; a perfect hover at the station
    in still air scores 1 per step, the maximum.

    ## Starting State

    Drawn by :func:`airship_gym.envs.sampling.sample_episode` from ``np_random``: wind speed
    U(0, ``wind_max``) m/s towards a uniform direction (with ``wind_distribution="disc"``, a
    horizontal wind vector uniform over the disc of radius ``wind_max``), vertical wind
    U(-``wind_vertical_max``, ``wind_vertical_max``); the CV at a uniform point of a disc of
    radius ``offset_horizontal`` about the station, vertical offset
    U(-``offset_vertical``, ``offset_vertical``); level, uniform heading, zero rates; at rest or
    (with probability ``drift_probability``) drifting with the wind. With ``randomize=True``
    the airship is drawn per episode too (every range of the parameter file, uniform;
    ``heaviness_range``, ``a_z_range`` and ``parameter_ranges`` replace ranges;
    ``calm_trim_only=True`` mirrors the CG offset ``a_x`` of a drawn airship that has no
    station-keeping trim in calm air to ``-a_x``, which has one:
    :class:`~airship_gym.parameters.ParameterDistribution`). The
    turbulence starts in its stationary distribution, the actuators at the zero action, the
    integrator at zero. ``reset(options=...)`` accepts ``"wind_ned"`` (3,, the mean wind),
    ``"initial_state"`` (12,), ``"params"`` (an ``AirshipParams`` for this episode),
    ``"turbulence"`` and ``"gusts"`` (as the arguments) to replace the drawn values.

    ## Episode End

    Termination: the CV leaves the sphere of ``max_distance`` (100 m) about the station; roll or
    pitch beyond ``max_angle_deg`` (60 deg); or the integration produces a non-finite state
    (the state keeps its last finite value and ``info["diverged"]`` is True).
    The sphere leaves room for the recovery the physics forces: the hull is directionally
    unstable (its Munk yaw moment is about three times the fins'), so an airship broadside to a
    4-5 m/s wind can only turn into it at low airspeed, drifting downwind meanwhile; the
    policies trained so far pass up to 50 m from the station when they recover from such starts,
    so a 50 m sphere cut recoveries off.
    Truncation: only by the ``TimeLimit`` wrapper, ``max_episode_steps = 1200`` (120 s at the
    default ``dt``); pass ``max_episode_steps`` to ``gym.make`` for another length, or use
    :func:`airship_gym.envs.make_station_keeping` with ``episode_seconds``.

    ## Information

    ``wind_ned`` (3,) m/s (the wind of the step: mean, turbulence and gust; at reset the
    wind of the first step), ``distance`` (m, CV to station), ``is_success`` (distance <=
    radius), ``diverged`` (bool) and, after a step, ``reward_position``, ``reward_attitude``,
    ``reward_rates``, ``reward_energy``, ``reward_action_rate``, ``reward_termination``,
    ``reward_velocity`` (they sum to the reward).

    ## Arguments

    ```python
    import gymnasium as gym
    import airship_gym  # registers the id
    env = gym.make("airship_gym/StationKeeping-v0", wind_max=3.0, render_mode="rgb_array")
    ```

    | Parameter           | Default       | Description                                    |
    |---------------------|---------------|------------------------------------------------|
    | `formulation`       | `"kirchhoff"` | torque equation, or `"paper"` (Eq. 21 printed) |
    | `params`            | AS800         | `AirshipParams`                                |
    | `wind_max`          | 5.0           | largest horizontal wind, m/s (see below)       |
    | `wind_distribution` | `"speed"`     | uniform `"speed"`, or uniform wind `"disc"`    |
    | `wind_vertical_max` | 0.5           | largest vertical wind, m/s                     |
    | `dt`                | 0.1           | control period, s (1e-6 to 5000)               |
    | `radius`            | 5.0           | station radius (success, reward scale), m      |
    | `max_distance`      | 100.0         | termination distance, m (see Episode End)      |
    | `max_angle_deg`     | 60.0          | termination roll/pitch, deg                    |
    | `reward_weights`    | see Rewards   | dict of weights or `RewardWeights`             |
    | `offset_horizontal` | 10.0          | largest initial horizontal offset, m           |
    | `offset_vertical`   | 3.0           | largest initial vertical offset, m             |
    | `drift_probability` | 0.5           | chance to start drifting with the wind         |
    | `randomize`         | False         | draw the airship per episode (data file ranges)|
    | `heaviness_range`   | None          | heaviness (m - m_B) / m_B range (file: +/-0.12)|
    | `a_z_range`         | None          | CG below the CV, m (file: 0.5-0.7)             |
    | `parameter_ranges`  | None          | dict field -> (low, high) or None (removed)    |
    | `turbulence`        | None          | None, scale on the handbook sigma, or dict     |
    | `gusts`             | None          | None, `Gust`, `GustDistribution`, dict, True   |
    | `actuators`         | None          | None (ideal), True (as built), dict, model     |
    | `sensor_noise`      | None          | None (exact), True (as built), scale, dict     |
    | `command_delay`     | False         | apply each command one step late               |
    | `integrator`        | False         | observe the integrated position error          |
    | `integrator_zone`   | 5.0           | m; the integrator holds beyond it; None: never |
    | `privileged`        | False         | append the noise-free observation (critics)    |
    | `calm_trim_only`    | False         | draw only airships with a calm-air trim        |
    | `observe_actuators` | False         | observe the actuator positions                 |
    | `observe_disturbance` | False       | observe a disturbance observer's estimate      |
    | `privileged_airship` | False        | append the drawn airship (critics; needs `privileged`) |
    | `actuator_limits`   | None          | None (the airship's own), `"reversible"`       |
    | `render_mode`       | None          | `"rgb_array"` or `"human"`                     |

    ``wind_max`` must stay below 90 % of the thrust-equals-drag bound
    (:func:`airship_gym.envs.sampling.holdable_wind_bound`, 14.8 m/s for the AS800), else
    ``ValueError``: beyond the holdable envelope no policy can keep the station. Likewise
    ``wind_vertical_max`` below 90 % of the bound of full vectored thrust against the hull's
    cross-flow drag (:func:`~airship_gym.envs.sampling.holdable_vertical_wind_bound`, 2.65 m/s
    for the AS800), the starting offsets inside ``max_distance``, the turbulence intensity at
    ``wind_max`` below a third of the holdable wind and gusts within the wind bounds
    (:class:`~airship_gym.envs.sampling.Envelope`).

    Every argument is validated: a wrong type raises ``TypeError`` (booleans are ``True`` or
    ``False`` only, numbers real: ``"0.1"``, ``True`` or complex values are refused), a value
    out of range ``ValueError``; the message names the argument, its value and what is
    allowed. ``reset`` refuses, the same way, a seed that is not an int >= 0, unknown options,
    winds beyond the envelope and starts that are terminal (beyond ``max_distance`` or
    ``max_angle_deg``) or too fast for the compiled step (speed or airspeed above 100 m/s,
    body rates above 20 rad/s); ``step`` an action that is not 7 real numbers.

    ## Version History

    An id is a promise: from 2026-12-25 on, a change that can affect learning results (the
    dynamics, the reward, the observation, the action map, the starting-state distribution, the
    episode end, or the random draws of a seeded episode) registers a new id
    (``StationKeeping-v2``, ...) and leaves the old ones as they are; new arguments that are
    off by default are allowed under the same id. ``tests/airship_gym/envs/test_versions.py``
    pins every id with reference trajectories. Before that rule, both ids were changed in
    place, as listed here (dates UTC, with the revision; ``CHANGELOG.md`` has the same list):

    * v1 (registered 2026-12-16, ``4e8814d``): the robust task. Observes the integrated
      position error (24 entries) and, on its defaults, draws the airship from its
      uncertainty (``randomize=True``), blows the handbook turbulence of each episode's mean
      wind (``turbulence=1.0``) with a 1-cosine gust in half the episodes, and flies the
      actuators and sensors as built (``actuators=True, sensor_noise=True``). Every argument
      can still be set. Its default episodes are those of ``3af22b6`` and after.
    * v1, changed in place 2026-12-16 (``f5def91``, 16 minutes after registration): the
      integrator runs only within 5 m of the station (conditional integration; before, it
      integrated everywhere), and the drawn airship's ranges narrowed (inertias +/-25 % to
      +/-22 %, axial and cross-flow drag +/-35 % to +/-31 %, Munk efficiency 0.6-1.0 to
      0.63-0.97, fin efficiency +/-28 % to +/-21 %, fin lift and control slopes to +/-9 %).
    * v1, changed in place 2026-12-16 (``3af22b6``): the turbulence and sensor-noise normals
      come from a ziggurat instead of Box-Muller: the same distribution, other draws, so a
      seeded episode is not the one it was.
    * v1 and v0, changed in place 2026-12-17 (``8528055``): a finite tail-motor rate limit
      (``actuators={"tail_rate": r}``) slews the tail action at ``r`` per second instead of
      ``2 r``. The as-built tail motor has no rate limit, so neither id's defaults changed.
    * v0 (registered 2026-12-14, ``879137f``): the bare model of the paper. Its default
      episodes are those of ``8448295`` and after.
    * v0, changed in place 2026-12-14 (``34ce70e``): the termination sphere grew from 50 m to
      100 m and the position reward changed from ``1 / (1 + (d / R)^2)`` to
      ``1 / (1 + d / R)``.
    * v0, changed in place 2026-12-15 (``8448295``): the engines are commanded by propeller
      speed, thrust ``25 N ((a + 1) / 2)^2``; before, the thrust was affine in the action,
      ``25 N (a + 1) / 2``.
    * v0, changed in place 2026-12-16 (``4e8814d``): turbulence, gusts, actuators, sensors
      and the integrator were added as arguments, all off by default (v0's default episodes
      unchanged); with ``randomize=True`` (not a default) every parameter of the data file
      is drawn instead of the heaviness in +/-0.05 and ``a_z`` in 0.4-0.8 m only.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    def __init__(self, formulation: str = "kirchhoff", params: AirshipParams | None = None,
                 wind_max: float = 5.0, wind_vertical_max: float = 0.5, dt: float = CONTROL_PERIOD,
                 radius: float = 5.0, max_distance: float = 100.0, max_angle_deg: float = 60.0,
                 reward_weights=None, offset_horizontal: float = 10.0,
                 offset_vertical: float = 3.0, drift_probability: float = 0.5,
                 randomize: bool = False, heaviness_range=None, a_z_range=None,
                 wind_distribution: str = "speed", turbulence=None, gusts=None,
                 actuators=None, sensor_noise=None, command_delay: bool = False,
                 integrator: bool = False, parameter_ranges=None,
                 integrator_zone: float | None = INTEGRATOR_ZONE,
                 privileged: bool = False, calm_trim_only: bool = False,
                 observe_actuators: bool = False, observe_disturbance: bool = False,
                 privileged_airship: bool = False, actuator_limits: str | None = None,
                 render_mode: str | None = None) -> None:
        if render_mode is not None:
            check_choice(render_mode, "render_mode", self.metadata["render_modes"])
        if params is not None and not isinstance(params, AirshipParams):
            raise InputTypeError(f"params must be an AirshipParams or None, got "
                                 f"{describe(params)}")
        if actuator_limits is not None:  # a named variant of the data file's limits
            params = (params if params is not None else AirshipParams.as800()
                      ).with_actuator_limits(actuator_limits)
        #: The named actuator-limit variant the env flies (None: the airship's own limits).
        self.actuator_limits = actuator_limits
        self.model = AirshipModel(params, formulation)
        self.dt = check_real(dt, "dt", low=MIN_DT, high=MAX_DT)
        self.radius = check_real(radius, "radius", low=0.0, low_open=True)
        self.max_distance = check_real(max_distance, "max_distance", low=0.0, low_open=True)
        if self.max_distance <= self.radius:
            raise ValueError(f"max_distance ({max_distance!r}) must exceed radius ({radius!r})")
        max_angle_deg = check_real(max_angle_deg, "max_angle_deg", low=0.0, high=90.0,
                                   low_open=True, high_open=True)
        self.max_angle = math.radians(max_angle_deg)
        with named("reward_weights"):
            self.reward_weights = RewardWeights.coerce(reward_weights)
        randomize = check_bool(randomize, "randomize")
        self.command_delay = check_bool(command_delay, "command_delay")
        self.integrator = check_bool(integrator, "integrator")
        self.privileged = check_bool(privileged, "privileged")
        self.privileged_airship = check_bool(privileged_airship, "privileged_airship")
        if self.privileged_airship and not self.privileged:
            raise ValueError("privileged_airship=True extends the privileged block (the "
                             "critic's noise-free observation): set privileged=True too")
        self.observe_actuators = check_bool(observe_actuators, "observe_actuators")
        self.observe_disturbance = check_bool(observe_disturbance, "observe_disturbance")
        self.integrator_zone = (None if integrator_zone is None else
                                check_real(integrator_zone, "integrator_zone", low=0.0,
                                           low_open=True))
        actuators, sensor_noise = (bool(v) if isinstance(v, np.bool_) else v
                                   for v in (actuators, sensor_noise))
        with named("actuators"):
            self.actuators = ActuatorModel.coerce(actuators)
        with named("sensor_noise"):
            self.sensor_noise = SensorModel.coerce(sensor_noise)
        check_mapping(parameter_ranges, "parameter_ranges")
        calm_trim_only = check_bool(calm_trim_only, "calm_trim_only")
        ranges = {"heaviness_range": heaviness_range, "a_z_range": a_z_range,
                  "parameter_ranges": parameter_ranges,
                  "calm_trim_only": True if calm_trim_only else None}
        if not randomize:
            given = [k for k, v in ranges.items() if v is not None]
            if given:
                raise ValueError(f"{', '.join(given)} = "
                                 f"{', '.join(describe(ranges[k]) for k in given)} needs "
                                 "randomize=True (the ranges the airship is drawn from)")
        if heaviness_range is not None:
            heaviness_range = check_pair(heaviness_range, "heaviness_range", low=-1.0,
                                         low_open=True)
        if a_z_range is not None:
            a_z_range = check_pair(a_z_range, "a_z_range")
        self.parameters = None
        if randomize:
            changes = {}
            given = [(f"parameter_ranges[{k!r}]", k, r)
                     for k, r in (parameter_ranges or {}).items()]
            if heaviness_range is not None:
                given.append(("heaviness_range", "heaviness", heaviness_range))
            if a_z_range is not None:
                given.append(("a_z_range", "a_z", a_z_range))
            for arg, key, r in given:
                if r is not None:  # each range alone first: its error names its argument
                    r = check_pair(r, arg)
                    with named(arg):
                        ParameterDistribution({key: r}, self.model.params)
                changes[key] = r
            with named("randomize"):
                dist = ParameterDistribution.from_file(base=self.model.params)
            with named("calm_trim_only" if calm_trim_only else "randomize"):
                self.parameters = dist.with_ranges(calm_trim_only, **changes)
        self.config = EpisodeConfig(
            wind_max=wind_max, wind_distribution=wind_distribution,
            wind_vertical_max=wind_vertical_max,
            offset_horizontal=offset_horizontal, offset_vertical=offset_vertical,
            drift_probability=drift_probability, randomize=randomize,
            heaviness_range=heaviness_range, a_z_range=a_z_range,
            parameters=self.parameters, turbulence=turbulence, gusts=gusts, dt=self.dt,
            actuator_limits=actuator_limits)
        #: What a reset accepts (winds, gusts, turbulence and starts; see the class docstring).
        self.envelope = Envelope.of(self.model.params, self.max_distance, self.max_angle)
        self.config.check_envelope(self.envelope)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": max(1, round(1.0 / self.dt))}

        self.station = np.zeros(3)
        self.station.setflags(write=False)
        names, scales, high = observation_layout(self.integrator, self.observe_actuators,
                                                 self.observe_disturbance)
        n_obs = len(names)
        #: Entries a policy acts on (the privileged block, when on, follows them).
        self.actor_obs_dim = n_obs
        if self.privileged:
            n_obs += K.N_PRIVILEGED
            scales = np.concatenate([scales, DEFAULT_SCALES])
            names = names + tuple(PRIVILEGED_PREFIX + n for n in OBS_NAMES)
            high = np.concatenate([high, OBS_HIGH])
        if self.privileged_airship:
            #: Where the airship block starts (``privileged_airship=True``), else None.
            self.airship_obs_at = n_obs
            self._airship_div = airship_divisors(self.model.P)
            n_obs += N_AIRSHIP_OBS
            scales = np.concatenate([scales, self._airship_div])
            names = names + AIRSHIP_OBS_NAMES
            high = np.concatenate([high, np.full(N_AIRSHIP_OBS, 10.0)])
        else:
            self.airship_obs_at = None
        self.obs_dim = n_obs
        self.obs_scales = scales
        self.obs_scales.setflags(write=False)
        self.obs_names = names
        self.action_names = ACTION_NAMES
        high = high.astype(np.float32)
        self.observation_space = spaces.Box(-high, high, dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (N_ACTIONS,), dtype=np.float32)

        self._C = build_constants(self.model, self.reward_weights, self.radius,
                                  self.max_distance, self.max_angle, self.dt,
                                  self.obs_scales[:self.actor_obs_dim],
                                  self.actuators, self.sensor_noise, self.command_delay,
                                  self.integrator, self.integrator_zone, self.privileged,
                                  self.observe_actuators, self.observe_disturbance)
        self._E = np.zeros(K.E_SIZE)
        self._R = np.zeros(1, dtype=np.uint64)
        self._work = np.zeros(K.WORK_SHAPE)
        self._obs = np.zeros(n_obs, dtype=np.float32)
        self._P = self.model.P
        self._episode_model: AirshipModel | None = self.model
        self.episode: Episode | None = None
        self._renderer = None
        self._trail: deque | None = None
        self._time = 0.0

    # ------------------------------------------------------------------ properties
    @property
    def state(self) -> np.ndarray:
        """Current state (copy), ``[N, E, D, phi, theta, psi, u, v, w, p, q, r]``."""
        return self._E[K.E_X:K.E_X + 12].copy()

    @property
    def wind_ned(self) -> np.ndarray:
        """This episode's mean wind, NED, m/s (copy)."""
        return self._E[K.E_MEAN:K.E_MEAN + 3].copy()

    @property
    def current_wind_ned(self) -> np.ndarray:
        """The wind of the next step (mean, turbulence and gust), NED, m/s (copy)."""
        return self._E[K.E_WIND:K.E_WIND + 3].copy()

    @property
    def actuator_state(self) -> np.ndarray:
        """Actuator positions in normalized action units (the commands when ideal), copy."""
        return self._E[K.E_ACT:K.E_ACT + 7].copy()

    @property
    def integrated_error(self) -> np.ndarray:
        """Integrated position error, NED, m s (zeros without the integrator), copy."""
        return self._E[K.E_INT:K.E_INT + 3].copy()

    @property
    def prev_action(self) -> np.ndarray:
        """The last applied normalized action, clipped (zeros after reset)."""
        return self._E[K.E_PREV:K.E_PREV + 7].copy()

    @property
    def params(self) -> AirshipParams:
        """This episode's parameters (randomized when ``randomize`` is set)."""
        p = None if self.episode is None else self.episode.params
        return self.model.params if p is None else p

    @property
    def episode_model(self) -> AirshipModel:
        """The model of this episode's airship (:attr:`model` unless randomized or given by
        the ``params`` option); built when first read (the step needs only its parameter
        vector)."""
        if self._episode_model is None:
            self._episode_model = episode_model(self.model, self.episode)
        return self._episode_model

    def set_uncertainty_scale(self, scale: float) -> None:
        """Scale the uncertainty of the next episodes (a curriculum): parameter ranges shrunk
        about the env's airship, a numeric turbulence spec and the gust amplitudes scaled;
        ``scale`` in [0, 1], 1 as configured."""
        import dataclasses

        self.config = dataclasses.replace(self.config, uncertainty_scale=float(scale))

    # ------------------------------------------------------------------ API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode: draw wind and initial state (see the class docstring).

        ``seed``: None or an int >= 0. ``options``: ``"wind_ned"`` (3,) m/s and/or
        ``"initial_state"`` (12,) replace the drawn values; ``"params"``, ``"turbulence"``,
        ``"gusts"`` this episode's airship, turbulence and gust. Both are validated before
        anything changes (:func:`~airship_gym.envs.sampling.check_options`: a wind beyond the
        envelope, a terminal start and the like raise ``ValueError`` naming the option).
        Returns ``(observation, info)``.
        """
        seed = check_seed(seed)
        options = check_options(options, self.config, self.envelope, self.station,
                                self.model.params)
        super().reset(seed=seed)
        ep = sample_episode(self.np_random, self.config, self.station, options,
                            self.model.params, self.envelope)
        self._start(ep)
        info = {"wind_ned": self._E[K.E_WSTEP:K.E_WSTEP + 3].copy(),
                "distance": float(self._E[K.E_DIST]),
                "is_success": bool(self._E[K.E_DIST] <= self.radius), "diverged": False}
        if self.render_mode == "human":
            self.render()
        return self._obs.copy(), info

    def _start(self, ep: Episode) -> None:
        self.episode = ep
        self._episode_model = None
        self._P = episode_parameter_vector(self.model, ep)
        K.start_row(self._E, self._C, self._R, ep, self.station, self._obs, self._work)
        if self.airship_obs_at is not None:  # constant over the episode; no step writes it
            airship_observation(self._P, self.model.P, self._airship_div,
                                self._obs[self.airship_obs_at:])
        self._time = 0.0
        if self.render_mode is not None:
            self._trail = deque([tuple(ep.initial_state[:3])], maxlen=200)

    def step(self, action):
        """Apply ``action`` (normalized, (7,)) for ``dt`` seconds.

        Returns ``(observation, reward, terminated, truncated, info)``; ``truncated`` is always
        False here (the time limit is the ``TimeLimit`` wrapper's). Raises ``ValueError`` for
        a wrong shape or NaN/inf entries, ``TypeError`` for entries that are not real numbers
        (complex, boolean, strings), ``ResetNeeded`` before the first ``reset``.
        """
        a = action
        if type(a) is not np.ndarray or a.shape != (N_ACTIONS,) or (a.dtype is not _F32
                                                                   and a.dtype is not _F64):
            a = self._coerce_action(action)
        if self.episode is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        code = K.env_step(a, self._E, self._C, self._P, self._R, self._work, self._obs)
        if code < 0:
            raise ValueError(f"action contains NaN or inf: {action!r}")
        reward, d, *terms = self._E[K.E_REWARD:K.E_TERMS + N_TERMS].tolist()
        info = {"wind_ned": self._E[K.E_WSTEP:K.E_WSTEP + 3].copy(), "distance": d,
                "is_success": d <= self.radius, "diverged": code == 3,
                **dict(zip(_REWARD_KEYS, terms, strict=True))}
        if self.render_mode is not None:
            self._time += self.dt
            self._trail.append(tuple(self._E[:3].tolist()))
            if self.render_mode == "human":
                self.render()
        return self._obs.copy(), reward, code > 0, False, info

    @staticmethod
    def _coerce_action(action) -> np.ndarray:
        # Off the hot path: only what is not already a float (7,) array comes here.
        return check_array(action, "action", (N_ACTIONS,), finite=False)

    # ------------------------------------------------------------------ rendering
    def render_snapshot(self):
        """What the renderer draws (see :class:`airship_gym.envs.rendering.Snapshot`)."""
        from .actions import action_to_physical
        from .rendering import Snapshot

        E = self._E
        u = action_to_physical(E[K.E_PREV:K.E_PREV + 7], self.model.action_low,
                               self.model.action_high)
        return Snapshot(state=E[:12].copy(), station=np.array(self.station),
                        wind_ned=E[K.E_WSTEP:K.E_WSTEP + 3].copy(), action_physical=u,
                        radius=self.radius, params=self.params,
                        trail=np.array(self._trail) if self._trail else np.empty((0, 3)),
                        time=self._time, distance=float(E[K.E_DIST]))

    def render(self):
        """Draw the scene: an (H, W, 3) uint8 frame for ``"rgb_array"``, a window for
        ``"human"`` (returns None); None with a warning when no render mode is set."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode="
                            "'rgb_array' or 'human' to the constructor or gym.make")
            return None
        if self.episode is None:
            raise gym.error.ResetNeeded("call reset() before render()")
        if self._renderer is None:
            from .rendering import StationKeepingRenderer

            self._renderer = StationKeepingRenderer(render_mode=self.render_mode,
                                                    fps=self.metadata["render_fps"])
        return self._renderer.render(self.render_snapshot())

    def close(self) -> None:
        """Release the renderer (safe to call twice)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state
