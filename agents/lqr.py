"""Classical baselines: an LQR scheduled on the wind estimated from air data, and trim-hold.

Both work from the environment's observation alone (no privileged wind):

1. **Wind estimate** from air data, exact for a constant wind: the inertial velocity minus the
   airspeed, both in the heading frame, ``w_h = v_h - R_hb V_a`` with ``R_hb`` the roll-pitch
   rotation from body to heading axes.
2. **Wind frame**: the heading frame turned so that its x axis points into the horizontal wind
   (where the nose should point). The airship's heading relative to it is the heading error.
3. **Schedule**: station-keeping trims (:func:`airship_gym.analysis.trim_station_keeping`,
   nose into a headwind) and LQR gains on a grid of headwind speeds ``0 .. wind_max``,
   interpolated linearly in the estimated horizontal wind speed.

The LQR acts on *virtual* inputs ``v = [F_x, F_z, elevator, rudder, aileron, tail_thrust]``:
the components of the two engines' total thrust (both engines alike), mapped to thrust
``T = hypot(F_x, F_z)`` and vectoring ``mu = atan2(-F_z, F_x)``. This keeps the vertical force
controllable where the trim thrust is zero (calm air), where thrust and vectoring would not be.
The engines cannot push backwards (``F_x < 0`` is cut to 0). ``B`` of the virtual inputs comes
from one-sided differences of the model's right-hand side through that mapping.

Trim-hold applies the scheduled trim command and nothing else: what an open-loop pilot would
set for the measured wind.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_continuous_are

from airship_gym import AirshipModel
from airship_gym.analysis.linearize import linearize
from airship_gym.analysis.trim import trim_station_keeping
from airship_gym.envs.actions import physical_to_action
from airship_gym.envs.observation import DEFAULT_SCALES

__all__ = ["LQRPolicy", "TrimHoldPolicy", "decode_observation", "virtual_to_physical",
           "lqr_gain"]

#: Observation indices (see airship_gym.envs.observation).
_POS, _VEL, _SIN, _RATE, _AIR = slice(0, 3), slice(3, 6), slice(6, 8), slice(8, 11), slice(11, 14)
#: Below this horizontal wind (m/s) the heading reference is the current heading.
CALM = 0.3


def decode_observation(obs: np.ndarray) -> dict[str, np.ndarray]:
    """Physical quantities from (a batch of) observations (N, 21).

    Returns ``pos_h``, ``vel_h`` (heading frame, m, m/s), ``phi``, ``theta`` (rad), ``rates``
    (rad/s), ``airspeed`` (body, m/s) and ``wind_h`` (estimated wind, heading frame, m/s).
    """
    o = np.atleast_2d(np.asarray(obs, dtype=np.float64)) * DEFAULT_SCALES
    phi = np.arcsin(np.clip(o[:, 6], -1, 1))
    theta = np.arcsin(np.clip(o[:, 7], -1, 1))
    va = o[:, _AIR]
    R = _body_to_heading(phi, theta)
    air_h = np.einsum("nij,nj->ni", R, va)
    return {"pos_h": o[:, _POS], "vel_h": o[:, _VEL], "phi": phi, "theta": theta,
            "rates": o[:, _RATE], "airspeed": va, "wind_h": o[:, _VEL] - air_h, "R_hb": R}


def _body_to_heading(phi, theta):
    """``(R1(phi) R2(theta))^T``: body axes to the heading frame, (N, 3, 3)."""
    cf, sf, ct, st = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
    z = np.zeros_like(phi)
    # S = R1(phi) R2(theta) R3(psi); heading -> body is R1 R2; its transpose maps back.
    R12 = np.stack([np.stack([ct, z, -st], -1),
                    np.stack([sf * st, cf, sf * ct], -1),
                    np.stack([cf * st, -sf, cf * ct], -1)], -2)
    return np.transpose(R12, (0, 2, 1))


def virtual_to_physical(v: np.ndarray, n_actions: int = 7) -> np.ndarray:
    """Physical action (..., 7) from virtual inputs (..., 6) ``[F_x, F_z, de, dr, da, T_t]``."""
    v = np.asarray(v, dtype=np.float64)
    fx = np.maximum(v[..., 0], 0.0)
    fz = v[..., 1]
    T = np.hypot(fx, fz)
    mu = np.where(T > 0, np.arctan2(-fz, fx), 0.0)
    u = np.zeros(v.shape[:-1] + (n_actions,))
    u[..., 0] = u[..., 1] = 0.5 * T
    u[..., 2] = mu
    u[..., 3:6] = v[..., 2:5]
    u[..., 6] = v[..., 5]
    return u


def physical_to_virtual(u: np.ndarray) -> np.ndarray:
    """Virtual inputs of a physical action with equal engine thrusts."""
    u = np.asarray(u, dtype=np.float64)
    T = u[..., 0] + u[..., 1]
    return np.stack([T * np.cos(u[..., 2]), -T * np.sin(u[..., 2]), u[..., 3], u[..., 4],
                     u[..., 5], u[..., 6]], -1)


def virtual_B(model: AirshipModel, x, v, wind_ned, h: float = 1e-4) -> np.ndarray:
    """``df/dv`` (12 x 6) by second-order one-sided differences (F_x may not go negative)."""
    f = lambda vv: model.derivatives(x, virtual_to_physical(vv), wind_ned)  # noqa: E731
    f0 = f(v)
    B = np.empty((12, 6))
    for j in range(6):
        e = np.zeros(6)
        e[j] = h * max(1.0, abs(v[j]))
        B[:, j] = (-3 * f0 + 4 * f(v + e) - f(v + 2 * e)) / (2 * e[j])
    return B


#: Bryson weights: 1 / (acceptable deviation)^2.
STATE_SCALE = np.array([2.0, 2.0, 1.0, 0.15, 0.15, 0.3, 0.5, 0.5, 0.5, 0.2, 0.2, 0.2])
INPUT_SCALE = np.array([8.0, 8.0, 0.3, 0.3, 0.3, 3.0])


def lqr_gain(A, B, state_scale=STATE_SCALE, input_scale=INPUT_SCALE) -> np.ndarray:
    """Continuous LQR gain ``K`` (``v = -K x``) with Bryson weights."""
    Q = np.diag(1.0 / np.asarray(state_scale) ** 2)
    R = np.diag(1.0 / np.asarray(input_scale) ** 2)
    P = solve_continuous_are(A, B, Q, R)
    return np.linalg.solve(R, B.T @ P)


@dataclass
class Schedule:
    """Trims and gains on a grid of headwind speeds (nose north, wind from the north)."""

    speeds: np.ndarray  # (G,)
    x_trim: np.ndarray  # (G, 12)
    v_trim: np.ndarray  # (G, 6)
    K: np.ndarray  # (G, 6, 12)
    A: np.ndarray  # (G, 12, 12)
    B: np.ndarray  # (G, 12, 6)

    def at(self, speed: np.ndarray):
        """Interpolated ``(x_trim, v_trim, K)`` for each speed (N,)."""
        s = np.clip(speed, self.speeds[0], self.speeds[-1])
        i = np.clip(np.searchsorted(self.speeds, s) - 1, 0, len(self.speeds) - 2)
        t = ((s - self.speeds[i]) / (self.speeds[i + 1] - self.speeds[i]))[:, None]
        lerp = lambda a: a[i] * (1 - t.reshape((-1,) + (1,) * (a.ndim - 1))) + a[i + 1] * \
            t.reshape((-1,) + (1,) * (a.ndim - 1))  # noqa: E731
        return lerp(self.x_trim), lerp(self.v_trim), lerp(self.K)


def design_schedule(model: AirshipModel | None = None, wind_max: float = 5.0,
                    step: float = 0.5) -> Schedule:
    """Trim and LQR gain at headwinds ``0, step, ..`` up to ``wind_max`` (and one step past)."""
    model = model or AirshipModel()
    speeds = np.arange(0.0, wind_max + step + 1e-9, step)
    xs, vs, Ks, As, Bs = [], [], [], [], []
    for s in speeds:
        wind = np.array([-s, 0.0, 0.0])
        tr = trim_station_keeping(model, wind, heading=0.0)
        A, _ = linearize(model, tr.state, tr.action, wind)
        v0 = physical_to_virtual(tr.action)
        B = virtual_B(model, tr.state, v0, wind)
        xs.append(tr.state)
        vs.append(v0)
        Ks.append(lqr_gain(A, B))
        As.append(A)
        Bs.append(B)
    return Schedule(speeds, np.array(xs), np.array(vs), np.array(Ks), np.array(As),
                    np.array(Bs))


def _wind_frame_state(d: dict, x_trim: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Deviation from trim in the wind frame (N, 12), and the wind speed (N,)."""
    w = d["wind_h"]
    speed = np.hypot(w[:, 0], w[:, 1])
    beta = np.where(speed > CALM, np.arctan2(-w[:, 1], -w[:, 0]), 0.0)  # into the wind
    cb, sb = np.cos(beta), np.sin(beta)
    p = d["pos_h"]
    pos_w = np.stack([cb * p[:, 0] + sb * p[:, 1], -sb * p[:, 0] + cb * p[:, 1], p[:, 2]], -1)
    R_bh = np.transpose(d["R_hb"], (0, 2, 1))
    V_body = np.einsum("nij,nj->ni", R_bh, d["vel_h"])
    x = np.concatenate([pos_w, d["phi"][:, None], d["theta"][:, None], -beta[:, None],
                        V_body, d["rates"]], axis=1)
    dx = x - x_trim
    dx[:, 5] = (dx[:, 5] + math.pi) % (2 * math.pi) - math.pi
    return dx, speed


#: Limits on the deviation the LQR acts on (horizontal position norm m, vertical m, heading
#: rad, velocity m/s): far from trim the linear law would command the wrong thing at full
#: authority; with the limits it flies back at a bounded speed, nose into the wind first.
ERROR_LIMITS = (6.0, 3.0, 0.5, 1.5)


def saturate(dx: np.ndarray, horizontal: float, vertical: float, heading: float,
             speed: float) -> np.ndarray:
    """Deviation with its horizontal position scaled to a norm of at most ``horizontal`` and
    the vertical position, heading and velocity components clipped."""
    dx = dx.copy()
    r = np.hypot(dx[:, 0], dx[:, 1])
    k = np.minimum(1.0, horizontal / np.maximum(r, 1e-12))
    dx[:, 0] *= k
    dx[:, 1] *= k
    dx[:, 2] = np.clip(dx[:, 2], -vertical, vertical)
    dx[:, 5] = np.clip(dx[:, 5], -heading, heading)
    dx[:, 6:9] = np.clip(dx[:, 6:9], -speed, speed)
    return dx


class LQRPolicy:
    """LQR station keeping, gain-scheduled on the wind estimated from air data.

    ``v = v_trim(W) - K(W) sat(dx)``, with ``dx`` the deviation from the headwind trim in the
    wind frame and ``sat`` the limits of :data:`ERROR_LIMITS`.
    """

    def __init__(self, schedule: Schedule, model: AirshipModel, name: str = "lqr",
                 error_limits=ERROR_LIMITS) -> None:
        self.schedule = schedule
        self.model = model
        self.name = name
        self.error_limits = error_limits

    @classmethod
    def design(cls, model: AirshipModel | None = None, wind_max: float = 5.0,
               step: float = 0.5, name: str = "lqr") -> LQRPolicy:
        model = model or AirshipModel()
        return cls(design_schedule(model, wind_max, step), model, name=name)

    def physical_action(self, obs: np.ndarray) -> np.ndarray:
        """Physical command(s) (N, 7) for observation(s)."""
        d = decode_observation(obs)
        speed = np.hypot(d["wind_h"][:, 0], d["wind_h"][:, 1])
        x_t, v_t, K = self.schedule.at(speed)
        dx, _ = _wind_frame_state(d, x_t)
        if self.error_limits is not None:
            dx = saturate(dx, *self.error_limits)
        v = v_t - np.einsum("nij,nj->ni", K, dx)
        return virtual_to_physical(v)

    def act_unclipped(self, obs: np.ndarray) -> np.ndarray:
        """The command in normalized units before clipping to [-1, 1]."""
        obs = np.asarray(obs)
        a = physical_to_action(self.physical_action(obs), self.model.action_low,
                               self.model.action_high, clip=False)
        return a[0] if obs.ndim == 1 else a

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.clip(self.act_unclipped(obs), -1.0, 1.0)


class TrimHoldPolicy(LQRPolicy):
    """The scheduled station-keeping trim command for the estimated wind, no feedback."""

    @classmethod
    def design(cls, model: AirshipModel | None = None, wind_max: float = 5.0,
               step: float = 0.5, name: str = "trim-hold") -> TrimHoldPolicy:
        return super().design(model, wind_max, step, name=name)

    def physical_action(self, obs: np.ndarray) -> np.ndarray:
        d = decode_observation(obs)
        speed = np.hypot(d["wind_h"][:, 0], d["wind_h"][:, 1])
        _, v_t, _ = self.schedule.at(speed)
        return virtual_to_physical(v_t)
