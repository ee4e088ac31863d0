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

The LQI (:class:`LQIPolicy`) is the same schedule designed on the trim linearization augmented
with the integrated position error (three integrator states, its memory), so that a constant
force error (a heavy or light airship, drag, thrust) leaves no steady offset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_continuous_are

from agents.controllers.base import Memoryless, check_memory
from airship_gym import AirshipModel
from airship_gym.analysis.linearize import linearize
from airship_gym.analysis.trim import trim_station_keeping
from airship_gym.envs.actions import physical_to_action
from airship_gym.envs.observation import DEFAULT_SCALES, OBS_DIM

__all__ = ["LQRPolicy", "LQIPolicy", "TrimHoldPolicy", "decode_observation",
           "virtual_to_physical", "lqr_gain", "lqi_gain", "augment", "design_schedule",
           "design_lqi_schedule", "INTEGRAL_SCALE", "INTEGRAL_FORCE"]

#: Observation indices (see airship_gym.envs.observation).
_POS, _VEL, _SIN, _RATE, _AIR = slice(0, 3), slice(3, 6), slice(6, 8), slice(8, 11), slice(11, 14)
#: Below this horizontal wind (m/s) the heading reference is the current heading.
CALM = 0.3


def decode_observation(obs: np.ndarray) -> dict[str, np.ndarray]:
    """Physical quantities from (a batch of) observations (N, 21) or longer.

    Only the first :data:`~airship_gym.envs.observation.OBS_DIM` (21) entries are read, so
    observations that carry extra entries at the end decode alike.

    Returns ``pos_h``, ``vel_h`` (heading frame, m, m/s), ``phi``, ``theta`` (rad), ``rates``
    (rad/s), ``airspeed`` (body, m/s) and ``wind_h`` (estimated wind, heading frame, m/s).

    Raises
    ------
    ValueError
        If ``obs`` has fewer than 21 entries (along its last axis) or more than 2 dimensions.
    """
    o = np.atleast_2d(np.asarray(obs, dtype=np.float64))
    if o.ndim != 2 or o.shape[1] < OBS_DIM:
        raise ValueError(f"obs must have shape ({OBS_DIM},) or (N, {OBS_DIM}) (extra entries "
                         f"after the first {OBS_DIM} are ignored), got {np.shape(obs)}")
    o = o[:, :OBS_DIM] * DEFAULT_SCALES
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
    """Continuous LQR gain ``K`` (``v = -K x``) with Bryson weights.

    Where the pair is not stabilizable (the calm hover: with no airspeed the fins do nothing
    and the tail motor alone moves the sideways motion, the roll and the yaw, so two
    combinations of them cannot be moved, :func:`airship_gym.analysis.controllable_rank` 10 of
    12), the Riccati equation has no stabilizing solution and is solved on the controllable
    subspace (:func:`controllable_basis`), as :func:`lqi_gain` does; the uncontrollable
    directions get no feedback and their two poles stay at 0.
    """
    Q = np.diag(1.0 / np.asarray(state_scale) ** 2)
    R = np.diag(1.0 / np.asarray(input_scale) ** 2)
    return _care_gain(np.asarray(A, dtype=np.float64), np.asarray(B, dtype=np.float64), Q, R)


def _care_gain(A, B, Q, R) -> np.ndarray:
    """``R^-1 B' P`` of the stabilizing Riccati solution; on the controllable subspace where
    the pair is not controllable (decided by the rank, not by whether the solver happens to
    return on an ill-posed problem, so the gain is the same whatever the LAPACK rounding)."""
    T = controllable_basis(A, B)
    if T.shape[1] == A.shape[0]:
        P = solve_continuous_are(A, B, Q, R)
        return np.linalg.solve(R, B.T @ P)
    Br = T.T @ B
    P = solve_continuous_are(T.T @ A @ T, Br, T.T @ Q @ T, R)
    return np.linalg.solve(R, Br.T @ P) @ T.T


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
        return _interpolate(self.speeds, speed, self.x_trim, self.v_trim, self.K)


def _interpolate(speeds: np.ndarray, speed: np.ndarray, *tables: np.ndarray):
    """Each table (G, ...) interpolated linearly at ``speed`` (N,), clipped to the grid."""
    s = np.clip(speed, speeds[0], speeds[-1])
    i = np.clip(np.searchsorted(speeds, s) - 1, 0, len(speeds) - 2)
    t = (s - speeds[i]) / (speeds[i + 1] - speeds[i])
    out = []
    for a in tables:
        tt = t.reshape((-1,) + (1,) * (a.ndim - 1))
        out.append(a[i] * (1 - tt) + a[i + 1] * tt)
    return tuple(out)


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


class LQRPolicy(Memoryless):
    """LQR station keeping, gain-scheduled on the wind estimated from air data.

    ``v = v_trim(W) - K(W) sat(dx)``, with ``dx`` the deviation from the headwind trim in the
    wind frame and ``sat`` the limits of :data:`ERROR_LIMITS`. Memoryless: ``memory_size`` 0,
    ``reset()`` does nothing.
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


# ----------------------------------------------------------------------------- LQI
#: Bryson scale of each integrator state (along the wind, across it, vertical; m s): the
#: integral of the position error the design treats as acceptable, ``Q_i = 1 / scale^2``.
#: The integral gains follow as about ``INPUT_SCALE / scale``: 0.16 N per m s on ``F_x``,
#: 0.03-0.06 N per m s on the tail motor, 0.4 N per m s on ``F_z`` (0.27 at 5 m/s). Chosen
#: on the ``small`` suite (docs/agents.md, "LQI"): smaller scales stiffen the state gain too
#: and lose the nominal airship (5 m s everywhere: TWR5 after 30 s 0.21 even with the
#: integrators held at zero).
INTEGRAL_SCALE = (50.0, 50.0, 20.0)
#: Anti-windup: the largest force (N) each integrator may command, along the wind (``F_x``),
#: across it (tail motor) and vertically (``F_z``); the clamp ``xi_max`` of each integrator
#: state follows from its largest gain on that input (see :class:`LQIPolicy`).
INTEGRAL_FORCE = (10.0, 2.5, 35.0)
#: Virtual input through which each integrator acts: ``F_x``, tail motor, ``F_z``.
_INTEGRAL_INPUT = (0, 5, 1)


def augment(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The trim linearization augmented with the integrated position error.

    With ``xi`` the integral of the position deviation ``dx[:3]`` (the first three states,
    wind frame), ``xi' = C dx`` with ``C = [I_3, 0]``::

        A_a = [[A, 0], [C, 0]],   B_a = [[B], [0]]      (n + 3 states)
    """
    A = np.asarray(A, dtype=np.float64)
    B = np.asarray(B, dtype=np.float64)
    n = A.shape[0]
    if A.shape != (n, n) or B.ndim != 2 or B.shape[0] != n or n < 3:
        raise ValueError(f"A must be square (n >= 3) and B have n rows, got A {A.shape}, "
                         f"B {B.shape}")
    C = np.zeros((3, n))
    C[:, :3] = np.eye(3)
    Aa = np.block([[A, np.zeros((n, 3))], [C, np.zeros((3, 3))]])
    Ba = np.vstack([B, np.zeros((3, B.shape[1]))])
    return Aa, Ba


def controllable_basis(A: np.ndarray, B: np.ndarray, rel_tol: float = 1e-8) -> np.ndarray:
    """Orthonormal basis (n, r) of the controllable subspace of ``(A, B)``.

    Block Krylov iteration ``B, A B, A^2 B, ..`` with each new block orthogonalized against the
    basis so far; a direction counts when its singular value exceeds ``rel_tol ||A||``. At the
    AS800's calm hover the two uncontrollable directions come out at 1e-16 against 0.2 and up.
    """
    A = np.asarray(A, dtype=np.float64)
    B = np.asarray(B, dtype=np.float64)
    n = A.shape[0]
    U, s, _ = np.linalg.svd(B, full_matrices=False)
    if s.size == 0 or s[0] == 0.0:
        return np.zeros((n, 0))
    basis = U[:, s > rel_tol * s[0]]
    new = basis
    tol = rel_tol * max(np.linalg.norm(A, 2), 1e-300)
    while new.shape[1] and basis.shape[1] < n:
        W = A @ new
        for _ in range(2):  # twice: classical Gram-Schmidt loses orthogonality once
            W -= basis @ (basis.T @ W)
        U, s, _ = np.linalg.svd(W, full_matrices=False)
        new = U[:, s > tol]
        basis = np.hstack([basis, new])
    return basis[:, :n]


def lqi_gain(A, B, state_scale=STATE_SCALE, input_scale=INPUT_SCALE,
             integral_scale=INTEGRAL_SCALE) -> np.ndarray:
    """Continuous LQR gain ``K = [K_x, K_i]`` (6 x 15) of the augmented linearization.

    ``v = -K_x dx - K_i xi`` minimises ``int dx' Q dx + xi' Q_i xi + v' R v`` for
    :func:`augment`'s model, Bryson weights as :func:`lqr_gain` plus ``Q_i = 1 /
    integral_scale^2``. Where the augmented pair is not stabilizable (calm air: at a fixed
    heading the sideways position, and so its integral, cannot be moved), the Riccati
    equation is solved on the controllable subspace (:func:`controllable_basis`) and the
    uncontrollable directions get no feedback: their poles stay at 0, as in the LQR.

    Raises
    ------
    ValueError
        If ``integral_scale`` is not one positive finite number or three.
    """
    xs = np.broadcast_to(np.asarray(integral_scale, dtype=np.float64), (3,)).copy() \
        if np.ndim(integral_scale) <= 1 and np.size(integral_scale) in (1, 3) else None
    if xs is None or not np.all(np.isfinite(xs) & (xs > 0)):
        raise ValueError(f"integral_scale must be a positive number or three of them (m s), "
                         f"got {integral_scale!r}")
    Aa, Ba = augment(A, B)
    Q = np.diag(1.0 / np.concatenate([np.asarray(state_scale, dtype=np.float64), xs]) ** 2)
    R = np.diag(1.0 / np.asarray(input_scale, dtype=np.float64) ** 2)
    return _care_gain(Aa, Ba, Q, R)


@dataclass
class LQISchedule:
    """The LQR schedule's trims with the gains of the augmented design: ``K`` on the state
    deviation (G, 6, 12), ``K_i`` on the integrators (G, 6, 3)."""

    speeds: np.ndarray  # (G,)
    x_trim: np.ndarray  # (G, 12)
    v_trim: np.ndarray  # (G, 6)
    K: np.ndarray  # (G, 6, 12)
    K_i: np.ndarray  # (G, 6, 3)
    A: np.ndarray  # (G, 12, 12)
    B: np.ndarray  # (G, 12, 6)
    integral_scale: np.ndarray  # (3,)

    def at(self, speed: np.ndarray):
        """Interpolated ``(x_trim, v_trim, K, K_i)`` for each speed (N,)."""
        return _interpolate(self.speeds, speed, self.x_trim, self.v_trim, self.K, self.K_i)

    def integral_limit(self, force=INTEGRAL_FORCE) -> np.ndarray:
        """The clamp ``xi_max`` (3,), m s, at which integrator ``j`` alone commands ``force[j]``
        (N) on its input (``F_x``, tail motor, ``F_z``) at the grid wind of its largest
        gain."""
        f = np.asarray(force, dtype=np.float64) if np.size(force) in (1, 3) else None
        if f is None or f.ndim > 1 or not np.all(np.isfinite(f) & (f > 0)):
            raise ValueError(f"force must be a positive number or three of them (N), got "
                             f"{force!r}")
        gain = np.array([np.max(np.abs(self.K_i[:, r, j]))
                         for j, r in enumerate(_INTEGRAL_INPUT)])
        return np.broadcast_to(f, (3,)) / np.maximum(gain, 1e-12)

    def closed_loop(self, i: int) -> np.ndarray:
        """``A_a - B_a K_a`` (15 x 15) of grid point ``i``: the augmented linear loop."""
        Aa, Ba = augment(self.A[i], self.B[i])
        return Aa - Ba @ np.concatenate([self.K[i], self.K_i[i]], axis=1)


def design_lqi_schedule(schedule: Schedule, integral_scale=INTEGRAL_SCALE) -> LQISchedule:
    """Augmented LQR gains (:func:`lqi_gain`) on the trims and linearizations of an LQR
    :class:`Schedule` (:func:`design_schedule`)."""
    Ks = np.array([lqi_gain(A, B, integral_scale=integral_scale)
                   for A, B in zip(schedule.A, schedule.B, strict=True)])
    xs = np.broadcast_to(np.asarray(integral_scale, dtype=np.float64), (3,)).copy()
    return LQISchedule(schedule.speeds, schedule.x_trim, schedule.v_trim, Ks[:, :, :12],
                       Ks[:, :, 12:], schedule.A, schedule.B, xs)


class LQIPolicy:
    """The LQR with integral action (LQI), scheduled on the wind estimated from air data.

    With ``dx_k`` the deviation from the headwind trim in the wind frame (as
    :class:`LQRPolicy`), ``e_k`` its position part after the limits of :data:`ERROR_LIMITS`
    (the CV's offset from the station in the wind frame, at most 6 m horizontally and 3 m
    vertically) and ``xi_k`` the three integrator states (the policy's memory, m s)::

        v_k      = v_trim(W) - K(W) sat(dx_k) - K_i(W) xi_k
        xi_{k+1} = clip(xi_k + dt z_k e_k, -xi_max, xi_max)

    ``K, K_i`` come from one continuous LQR design on the augmented trim linearization
    (:func:`augment`, :func:`lqi_gain`, Bryson scale :data:`INTEGRAL_SCALE` on the
    integrators) at every grid wind, interpolated in the estimated wind speed like the LQR's.
    At an equilibrium of the loop ``e = 0``: no steady offset, whatever constant force error
    (buoyancy, drag, thrust) the integrators have to hold.

    Anti-windup, two parts:

    - the clamp ``xi_max`` (m s) of each integrator is where it alone commands the force of
      :data:`INTEGRAL_FORCE` on its input at its largest scheduled gain: 10 N along the wind
      (``F_x``; about 6 N is the whole trim drag at 5 m/s), 2.5 N across it (half the tail
      motor) and 35 N vertically (a 12 % buoyancy error, 70 % of the engines' 50 N). With the
      default weights that is ``xi_max = (62.5, 41.7, 87.5)`` m s. Beyond it an integrator
      would only store error that must be unwound later;
    - ``z_k = (z_h, z_h, 1)``: with ``horizontal_zone`` the two horizontal integrators run
      only while the law is linear horizontally (``z_h = 1`` when the horizontal offset is
      below 6 m, the heading error below 0.5 rad and each velocity deviation below 1.5 m/s,
      the limits of :data:`ERROR_LIMITS`), so the turn into the wind and the flight back from
      a far start wind nothing up; the vertical one always integrates. Measured on the
      ``small`` suite (docs/agents.md, "LQI"), the plain clamp alone lets the long horizontal
      transients wind the integrators up, and since the engines cannot push backwards an
      overshoot upwind is undone only by the wind's drag: in 1.6 m/s the airship swings up
      to 13 m upwind.

    Memory: ``memory_size`` 3, ``reset()`` zeroes it; ``act(obs)`` returns the action of
    ``(obs, xi_k)`` and advances to ``xi_{k+1}``, a deterministic function of the two;
    ``act_unclipped``, ``physical_action`` and ``next_memory`` evaluate the law at the current
    memory (or a given one) without advancing it. On a batch of ``N`` observations the memory
    holds one row per observation, ``(N, 3)``; a ``(3,)`` memory (as after ``reset``) is shared
    by every row of the first batch.

    Parameters
    ----------
    schedule : LQISchedule
    model : AirshipModel
        Sets the action limits of the normalization.
    dt : float
        Control period, s (the env's, 0.1).
    integral_limit : float or array_like (3,), optional
        The clamp ``xi_max``, m s; by default ``schedule.integral_limit()``.
    horizontal_zone : bool
        Integrate the horizontal error only inside the linear region (see above); ``False``
        gives the plain clamp.
    name : str
    error_limits : tuple or None
        As :class:`LQRPolicy`.
    """

    memory_size = 3

    def __init__(self, schedule: LQISchedule, model: AirshipModel, dt: float = 0.1,
                 integral_limit=None, horizontal_zone: bool = True, name: str = "lqi",
                 error_limits=ERROR_LIMITS) -> None:
        if not (isinstance(dt, (int, float, np.floating, np.integer))
                and not isinstance(dt, bool) and math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive finite number (s), got {dt!r}")
        if integral_limit is None:
            integral_limit = schedule.integral_limit()
        lim = np.asarray(integral_limit, dtype=np.float64) \
            if np.ndim(integral_limit) <= 1 and np.size(integral_limit) in (1, 3) else None
        if lim is None or not np.all(np.isfinite(lim) & (lim > 0)):
            raise ValueError(f"integral_limit must be a positive number or three of them (m s), "
                             f"got {integral_limit!r}")
        self.schedule = schedule
        self.model = model
        self.dt = float(dt)
        self.integral_limit = np.broadcast_to(lim, (3,)).copy()
        self.horizontal_zone = bool(horizontal_zone)
        self.name = name
        self.error_limits = error_limits
        self._xi = np.zeros(3)

    @classmethod
    def design(cls, model: AirshipModel | None = None, wind_max: float = 5.0,
               step: float = 0.5, integral_scale=INTEGRAL_SCALE, dt: float = 0.1,
               integral_force=INTEGRAL_FORCE, integral_limit=None,
               horizontal_zone: bool = True, name: str = "lqi",
               schedule: Schedule | None = None) -> LQIPolicy:
        """Design on the trims of :func:`design_schedule` (or of a given LQR ``schedule``);
        the clamp is ``integral_limit`` (m s) if given, else the one of ``integral_force``
        (:meth:`LQISchedule.integral_limit`)."""
        model = model or AirshipModel()
        base = schedule if schedule is not None else design_schedule(model, wind_max, step)
        sch = design_lqi_schedule(base, integral_scale)
        if integral_limit is None:
            integral_limit = sch.integral_limit(integral_force)
        return cls(sch, model, dt=dt, integral_limit=integral_limit,
                   horizontal_zone=horizontal_zone, name=name)

    # ------------------------------------------------------------------ memory
    def reset(self) -> None:
        """Zero the integrators (the start of an episode)."""
        self._xi = np.zeros(3)

    def get_memory(self) -> np.ndarray:
        """The integrator states ``xi`` (m s), a float64 copy: (3,), or (N, 3) after a batch."""
        return self._xi.copy()

    def set_memory(self, memory) -> None:
        """Set ``xi`` ((3,) or (N, 3), finite; ``ValueError`` otherwise). Values beyond the
        clamp are accepted as given (the next step clamps)."""
        self._xi = check_memory(memory, 3, batch=True)

    # ------------------------------------------------------------------ the law
    def _memory_for(self, n: int, single: bool, memory) -> np.ndarray:
        xi = self._xi if memory is None else check_memory(memory, 3, batch=True)
        if xi.ndim == 1:
            return np.tile(xi, (n, 1))
        if single or xi.shape[0] != n:
            raise ValueError(f"memory holds {xi.shape[0]} rows, the observation "
                             f"{'is a single one' if single else f'{n} rows'}: call reset() "
                             f"or set_memory() first")
        return xi

    def _law(self, obs: np.ndarray, memory=None) -> tuple[np.ndarray, np.ndarray, bool]:
        """Virtual command (N, 6), next memory (N, 3), and whether ``obs`` was a single one."""
        obs = np.asarray(obs)
        single = obs.ndim == 1
        d = decode_observation(obs)
        n = d["pos_h"].shape[0]
        xi = self._memory_for(n, single, memory)
        speed = np.hypot(d["wind_h"][:, 0], d["wind_h"][:, 1])
        x_t, v_t, K, K_i = self.schedule.at(speed)
        dx, _ = _wind_frame_state(d, x_t)
        h, _, hd, sp = self.error_limits if self.error_limits is not None else ERROR_LIMITS
        linear = (np.hypot(dx[:, 0], dx[:, 1]) < h) & (np.abs(dx[:, 5]) < hd) \
            & np.all(np.abs(dx[:, 6:9]) < sp, axis=1)
        if self.error_limits is not None:
            dx = saturate(dx, *self.error_limits)
        step = self.dt * dx[:, :3]
        if self.horizontal_zone:
            step[:, :2] *= linear[:, None]
        v = v_t - np.einsum("nij,nj->ni", K, dx) - np.einsum("nij,nj->ni", K_i, xi)
        lim = self.integral_limit
        xi_next = np.clip(xi + step, -lim, lim)
        return v, xi_next, single

    def virtual_action(self, obs: np.ndarray, memory=None) -> np.ndarray:
        """Virtual command(s) ``v`` (N, 6) at the current memory (or ``memory``), not
        advancing."""
        return self._law(obs, memory)[0]

    def physical_action(self, obs: np.ndarray, memory=None) -> np.ndarray:
        """Physical command(s) (N, 7) at the current memory (or ``memory``), not advancing."""
        return virtual_to_physical(self._law(obs, memory)[0])

    def act_unclipped(self, obs: np.ndarray, memory=None) -> np.ndarray:
        """The command in normalized units before clipping, at the current memory (or
        ``memory``); does not advance the memory."""
        v, _, single = self._law(obs, memory)
        a = physical_to_action(virtual_to_physical(v), self.model.action_low,
                               self.model.action_high, clip=False)
        return a[0] if single else a

    def next_memory(self, obs: np.ndarray, memory=None) -> np.ndarray:
        """``xi_{k+1} = g(xi_k, o_k)`` without changing the policy's memory."""
        _, xi_next, single = self._law(obs, memory)
        return xi_next[0] if single else xi_next

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Normalized action(s) for ``obs`` at the current memory; advances the memory."""
        v, xi_next, single = self._law(obs)
        a = physical_to_action(virtual_to_physical(v), self.model.action_low,
                               self.model.action_high, clip=False)
        self._xi = xi_next[0] if single else xi_next
        return np.clip(a[0] if single else a, -1.0, 1.0)
