"""The closed-loop pole check: linearize "airship + policy" at its equilibrium in a constant wind.

The loop the environment runs is sampled at ``dt``. Its state is

    z_k = (x_k, a_{k-1}, m_k)      sizes n_x (12: the airship), 7, n_m (the policy's memory)

with ``x`` the plant state, ``a_{k-1}`` the previous normalized action (the observation holds
it) and ``m`` the policy's memory (``memory_size``; none for a memoryless policy). One step:

    o_k     = obs(x_k, a_{k-1})                 ClosedLoop.obs  (the env's observation)
    a_k     = pi(o_k, m_k)                      the policy, clipped to [-1, 1]
    m_{k+1} = g(m_k, o_k)                       the policy's memory update
    x_{k+1} = phi(x_k, a_k)                     ClosedLoop.phi  (the env's plant step)

``phi`` is the model's RK4 step over ``dt`` under the env's action map (the compiled function
the environments call), ``obs`` the compiled observation. A policy with memory follows the
memory interface: ``memory_size``, ``get_memory()``, ``set_memory(m)``, and ``act(obs)``
advancing the memory deterministically, so ``set_memory(m); a = act(o); m' = get_memory()``
gives ``a = pi(o, m)`` and ``m' = g(m, o)``. (For PPO: the Gaussian mean of the
``VecNormalize``-scaled observation.)

**The one-step Jacobian** ``dz_{k+1} = M dz_k`` has the blocks, in the order of ``z``,

    M = [[Phi_x + Phi_a Pi_o O_x,   Phi_a Pi_o O_a,   Phi_a Pi_m],
         [Pi_o O_x,                 Pi_o O_a,         Pi_m      ],
         [G_o O_x,                  G_o O_a,          G_m       ]]

with ``Phi_x, Phi_a`` (n_x x n_x, n_x x 7) of the plant step, ``O_x, O_a`` (21 x n_x, 21 x 7)
of the observation (central differences of the compiled functions), ``Pi_o, Pi_m``
(7 x 21, 7 x n_m) and ``G_o, G_m`` (n_m x 21, n_m x n_m) of the policy: for a memoryless PPO
policy ``Pi_o`` by torch autograd through the network and its ``VecNormalize`` scaling, for
every other policy all four by central differences of the memory interface. The poles are
``s = log(mu) / dt`` for the eigenvalues ``mu`` of ``M`` (``12 + 7 + n_m`` of them).

**Plant-side states** (actuator lags, an integrator the environment puts in the observation)
extend ``x``: construct with ``n_plant > 12`` and override :meth:`ClosedLoop.phi` and
:meth:`ClosedLoop.obs` (the env's compiled step and observation) and
:meth:`ClosedLoop.plant_state` (the plant state at a trim). The first 12 entries of ``x`` stay
the airship's; the new rows and columns join the first block of ``M``, the residual and the
mode groups (``"plant"``) without any other change.

The check

1. finds the closed-loop equilibrium ``z*``: simulate the loop until it settles, then polish
   with a least-squares root finder on all the residuals
   ``[(phi(x, a) - x) / dt, a - pi(o, m), (g(m, o) - m) / dt]`` (per-second rates for the
   plant and the memory); reports the residual and the offset from the station (with integral
   action the offset vanishes: a check of the plumbing);
2. linearizes it (``M`` above);
3. names each mode by its participation factors ``p_ki = |w_ik v_ki|`` (left and right
   eigenvectors ``w_i, v_i``, normalized per mode, summed per degree of freedom; they do not
   depend on the states' units): the mode's ``dof`` is the airship degree of freedom with the
   largest share, or ``"actuator memory"`` / ``"controller memory"`` / ``"plant"`` where the
   airship's states together take less than :data:`MIN_AIRSHIP_SHARE`;
4. compares with two open loops: the airship at the station-keeping trim for the same wind
   (:func:`airship_gym.analysis.trim_station_keeping`), and the airship at the closed loop's
   own equilibrium with its command ``u* = u(a*)`` held (``open_loop_held``); and with the
   LQR closed loop, if given;
5. verifies the linearization against small perturbations simulated on the nonlinear loop (1 deg
   of pitch with 0.1 m/s of sway, and a tenth of that: a right Jacobian makes the error shrink).

The pass rule (``docs/closed-loop.md``; the constants in one place below): every closed-loop
mode except the heading symmetry of calm air (an eigenvalue ``mu = 1`` along the rotation of
the whole scene about the station, heading and position offset together; one pole, reported as
a symmetry) **decays** with ``Re s <= -DECAY_RATE_MIN`` (0.01 1/s: a time constant of 100 s
at most), and every oscillatory mode is **damped** with ``zeta >= ZETA_MIN`` (0.04, the
phugoid's Level 1 minimum of MIL-F-8785C 3.2.1.2, the least demanding modal minimum of the
handbook). Reported beside it, not judged: the **gain margin**, the interval of ``k`` about 1
over which the loop stays stable (spectral radius below 1) with the controller's output
sensitivity ``Pi_o, Pi_m`` scaled by ``k`` (:func:`loop_matrix`, :func:`gain_margin`; whether
it covers ``[0.5, 2]``, the classical 6 dB); the **delay margin**, the largest number of extra
whole steps of command delay, a shift register between the controller and the plant, that
keeps it stable (:func:`delay_margin`); both work on the loop's own Jacobian blocks
(:class:`LoopBlocks`), so they hold for controllers with memory and plant-side states alike.
The **former rule** (every pole ``Re s < 0``, and the least damped mode named pitch (roll)
better damped than the least damped open-loop one, the open loop taken *at the closed-loop
equilibrium with u\\* held*) is reported as ``old_rule``, and the open loop is compared mode
by mode (``open_loop_comparison``: per degree of freedom, the least damped closed-loop mode
against the open loop held at the equilibrium and at the trim): information, not judged.
Where an actuator sits at the edge of a bound at ``z*`` (a clipped action,
engines off) the loop is not differentiable and the linearization says nothing; where a
memory state sits on its clamp (``memory_bounds``: anti-windup active) the policy has lost
that integral action. Such winds are reported as saturated, not passed or failed.
Observation entries clipped by ``VecNormalize`` at ``z*`` are reported too, and so is the
controllable rank of the open-loop trim's linearization: below 12 (calm air at neutral
buoyancy, where the trim thrust is zero and no input moves heave and surge) no feedback that is
smooth at the equilibrium can make the wind pass, and the reasons say so.

Nothing here assumes the nominal airship: ``check_policy(..., model=...)`` runs the check on
any :class:`~airship_gym.AirshipModel` (e.g. a heavier one, for a policy trained on the
nominal), with its own trims, bounds and open loops.
"""

from __future__ import annotations

import contextlib
import math
import sys
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
from scipy.optimize import least_squares

from airship_gym import AirshipModel
from airship_gym.analysis.linearize import controllable_rank, linearize
from airship_gym.analysis.trim import trim_station_keeping
from airship_gym.dynamics import ACTION_NAMES, STATE_NAMES, core
from airship_gym.envs.actions import action_to_physical, physical_to_action
from airship_gym.envs.observation import OBS_NAMES, observe64
from airship_gym.simulation.simulator import substeps_for

__all__ = ["ClosedLoop", "LoopBlocks", "WindCase", "default_sweep", "check_policy",
           "discrete_poles_to_s", "SETTLE_SECONDS", "DECAY_RATE_MIN", "ZETA_MIN",
           "HANDBOOK_MINIMA", "GAIN_MARGIN_REQUIRED", "GAIN_SCAN", "DELAY_MAX_STEPS",
           "participation", "memory_size", "analyse_loop", "loop_matrix", "gain_margin",
           "delay_margin", "modal_criteria", "damping_criterion", "summary_table",
           "plot_pole_maps"]

#: A saturated command whose unclipped value lies less than this beyond the bound (normalized
#: units) is "at the edge": the loop is not differentiable there.
EDGE = 0.01
#: Residual norm above which the loop is taken to have no equilibrium (it keeps moving).
NO_EQUILIBRIUM = 1e-5
#: Below this total participation of the airship's states a mode is named after the memory
#: (or plant) states that carry it.
MIN_AIRSHIP_SHARE = 0.1
#: Directions of the sweep: the wind blows *from* this bearing relative to the initial
#: heading (north). The observation is yaw-symmetric, so all directions should agree.
#: Time the loop is simulated from the open-loop trim before its equilibrium is polished, s.
SETTLE_SECONDS = 300.0
DIRECTIONS = {"headwind": 0.0, "quartering": 45.0, "crosswind": 90.0}

# ----------------------------------------------------------------------------- the pass rule
#: Every mode but a documented symmetry must decay: ``Re s <= -DECAY_RATE_MIN`` (1/s), a time
#: constant of 100 s at most.
DECAY_RATE_MIN = 0.01
#: Every oscillatory mode must have a damping ratio of at least this: MIL-F-8785C 3.2.1.2,
#: the phugoid's Level 1 minimum, the least demanding modal minimum of the handbook (the others,
#: for comparison, in :data:`HANDBOOK_MINIMA`; why this one in ``docs/closed-loop.md``).
ZETA_MIN = 0.04
#: The handbook's other minima (MIL-F-8785C, Level 1 and category B unless said), reported
#: for comparison, not judged: written for piloted aeroplanes, most of them are out of reach of
#: an airship's pendulum modes near zero airspeed.
HANDBOOK_MINIMA = {
    "phugoid damping ratio (3.2.1.2, Level 1)": 0.04,
    "short-period damping ratio (3.2.2.1.2, Level 1, category B: 0.30 to 2.00)": 0.30,
    "Dutch roll damping ratio (3.3.1.1, Level 1, category B)": 0.08,
    "Dutch roll zeta * omega_n, 1/s (3.3.1.1, Level 1, category B)": 0.15,
    "Dutch roll damping ratio (3.3.1.1, Level 2)": 0.02,
    "Dutch roll zeta * omega_n, 1/s (3.3.1.1, Level 2)": 0.05,
    "roll-mode time constant, s, at most (3.3.1.2, Level 1, category B)": 1.4,
    "spiral time to double amplitude, s, at least (3.3.1.3, Level 1, category B)": 20.0,
}
#: The gain margin asked for: the loop stays stable with its feedback scaled by any ``k`` in
#: this interval (the classical 6 dB either way).
GAIN_MARGIN_REQUIRED = (0.5, 2.0)
#: The gain scan: from ``k = 1`` down to the first value and up to the second, in steps of
#: :data:`GAIN_STEP`, each edge then bisected to :data:`GAIN_TOL`.
GAIN_SCAN = (0.0, 4.0)
GAIN_STEP = 0.01
GAIN_TOL = 1e-6
#: The delay scan: 0, 1, .., DELAY_MAX_STEPS extra whole steps of command delay.
DELAY_MAX_STEPS = 20
#: A discrete loop is stable when its spectral radius (the calm-air symmetry left out) is
#: below ``1 - STABLE_TOL``.
STABLE_TOL = 1e-9
#: Degree of freedom of each airship state (state order of STATE_NAMES).
AIRSHIP_DOFS = ("surge", "sway", "heave", "roll", "pitch", "heading") * 2
N_ACT = len(ACTION_NAMES)


@dataclass(frozen=True)
class WindCase:
    """One wind of the sweep."""

    speed: float
    direction: str
    wind_ned: tuple

    @property
    def label(self) -> str:
        return f"{self.direction} {self.speed:g} m/s"


def default_sweep(wind_max: float = 5.0, step: float = 1.0, directions=DIRECTIONS,
                  vertical: float = 0.0) -> list[WindCase]:
    """Winds ``0, step, .., wind_max`` from each direction (calm air once)."""
    cases = [WindCase(0.0, "calm", (0.0, 0.0, vertical))]
    for s in np.arange(step, wind_max + 1e-9, step):
        for name, bearing in directions.items():
            b = math.radians(bearing)
            cases.append(WindCase(float(s), name, (-s * math.cos(b), -s * math.sin(b),
                                                   vertical)))
    return cases


def discrete_poles_to_s(mu: np.ndarray, dt: float) -> np.ndarray:
    """Continuous-equivalent poles ``log(mu) / dt`` (``mu = 0`` maps to ``-inf``).

    The inverse of ``mu = exp(s dt)`` for ``|Im s| < pi / dt`` (the Nyquist band); a real
    negative ``mu`` maps onto its edge, ``Im s = pi / dt``.
    """
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive finite number of seconds, got {dt!r}")
    mu = np.asarray(mu, dtype=complex)
    out = np.full(mu.shape, -np.inf + 0j)
    nz = np.abs(mu) > 0
    out[nz] = np.log(mu[nz]) / dt
    return out


def _swing_period(y: np.ndarray, dt: float) -> float | None:
    """Mean spacing of the upward crossings of ``y``'s mean, s (None with fewer than two, or
    for a signal that does not move)."""
    y = np.asarray(y, dtype=np.float64) - float(np.mean(y))
    if not np.any(np.abs(y) > 1e-12):
        return None
    up = np.flatnonzero((y[:-1] < 0.0) & (y[1:] >= 0.0))
    if len(up) < 2:
        return None
    return float((up[-1] - up[0]) / (len(up) - 1) * dt)


def _damping(s: np.ndarray) -> np.ndarray:
    wn = np.abs(s)
    return np.where(wn > 1e-12, -s.real / np.maximum(wn, 1e-300), 1.0)


def memory_size(policy) -> int:
    """The policy's ``memory_size`` (0 if it has none)."""
    n = getattr(policy, "memory_size", 0) or 0
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise ValueError(f"policy.memory_size must be a non-negative int, got {n!r}")
    if n and not all(hasattr(policy, k) for k in ("get_memory", "set_memory")):
        raise TypeError(f"a policy with memory_size {n} needs get_memory() and set_memory(m)")
    return int(n)


def _memory_bounds(policy, n: int):
    """``(low, high)`` of the memory, from ``memory_bounds`` (``b`` for ``|m| <= b``, or a
    ``(low, high)`` pair), or ``None``."""
    b = getattr(policy, "memory_bounds", None)
    if b is None or n == 0:
        return None
    b = np.asarray(b, dtype=np.float64)
    if b.shape == (n,):
        return -np.abs(b), np.abs(b)
    if b.shape == (2, n):
        return b[0], b[1]
    raise ValueError(f"policy.memory_bounds must have shape ({n},) or (2, {n}), got {b.shape}")


def participation(M) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eigenvalues, right eigenvectors and participation factors of a square matrix.

    Returns ``(mu, V, P)`` with ``P[k, i] = |w_ik v_ki| / sum_k |w_ik v_ki|``: the share of
    state ``k`` in mode ``i`` (``w_i``, ``v_i`` its left and right eigenvectors; each column of
    ``P`` sums to 1). The products do not change when a state is rescaled, so no weights
    between positions, angles and commands are needed.
    """
    M = np.asarray(M, dtype=np.float64)
    if M.ndim != 2 or M.shape[0] != M.shape[1] or M.shape[0] == 0:
        raise ValueError(f"M must be a non-empty square matrix, got shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise ValueError("M contains NaN or inf")
    mu, W, V = scipy.linalg.eig(M, left=True, right=True)
    P = np.abs(W) * np.abs(V)
    tot = P.sum(axis=0)
    lost = tot < 1e-14  # left and right vectors on disjoint states: use the right one
    P[:, lost] = np.abs(V[:, lost]) ** 2
    return mu, V, P / P.sum(axis=0)


class ClosedLoop:
    """The sampled loop of the environment with a given policy, in a constant wind.

    Parameters
    ----------
    policy
        Has ``act(obs)``; memoryless PPO policies also ``normalize``, ``normalize_unclipped``,
        ``normalizer_scale`` and ``torch_mean``
        (autograd). Policies with memory have ``memory_size``, ``get_memory``, ``set_memory``
        (see the module notes) and optionally ``memory_bounds`` and ``memory_names``.
    model : AirshipModel
        The plant (formulation, parameters, actuator bounds).
    wind_ned : array_like (3,)
    dt : float
        Control period (the env's, 0.1 s).
    station : array_like (3,)
    n_plant : int
        Size of the plant state ``x``: 12 (the airship) unless a subclass adds plant-side
        states in :meth:`phi` and :meth:`obs`.
    """

    def __init__(self, policy, model: AirshipModel, wind_ned, dt: float = 0.1,
                 station=(0.0, 0.0, 0.0), n_plant: int = 12) -> None:
        if not isinstance(model, AirshipModel):
            raise ValueError(f"model must be an AirshipModel, got {type(model).__name__}")
        if not hasattr(policy, "act"):
            raise TypeError(f"policy must have act(obs), got {type(policy).__name__}")
        if isinstance(n_plant, bool) or not isinstance(n_plant, (int, np.integer)) \
                or n_plant < 12:
            raise ValueError(f"n_plant must be an int of at least 12, got {n_plant!r}")
        if n_plant != 12 and (type(self).phi is ClosedLoop.phi
                              or type(self).obs is ClosedLoop.obs):
            raise ValueError(f"n_plant = {n_plant} needs phi() and obs() of the extended "
                             "plant: subclass ClosedLoop and override both")
        self.policy = policy
        self.model = model
        self.wind = np.ascontiguousarray(wind_ned, dtype=np.float64)
        if self.wind.shape != (3,) or not np.all(np.isfinite(self.wind)):
            raise ValueError(f"wind_ned must be 3 finite numbers, got {wind_ned!r}")
        self.dt = float(dt)
        self.nsub = substeps_for(self.dt)
        self.station = np.asarray(station, dtype=np.float64)
        self._work = np.empty((5, 12))
        self.low, self.high = model.action_low, model.action_high
        self.n_plant = int(n_plant)
        self.n_mem = memory_size(policy)
        self.n = self.n_plant + N_ACT + self.n_mem
        self.memory_bounds = _memory_bounds(policy, self.n_mem)
        names = getattr(policy, "memory_names", None)
        self.memory_names = (list(names) if names is not None and len(names) == self.n_mem
                             else [f"m{i}" for i in range(self.n_mem)])

    # ------------------------------------------------------------------ layout
    def split(self, z):
        """``(x, a_prev, m)`` views of ``z``."""
        z = np.asarray(z, dtype=np.float64)
        if z.shape != (self.n,):
            raise ValueError(f"z must have shape ({self.n},) (plant {self.n_plant}, action "
                             f"{N_ACT}, memory {self.n_mem}), got {z.shape}")
        nx = self.n_plant
        return z[:nx], z[nx:nx + N_ACT], z[nx + N_ACT:]

    def state_groups(self) -> list[str]:
        """The group of each entry of ``z`` for the mode names: the airship's degree of
        freedom, ``"plant"`` (plant-side states past the airship's 12), ``"actuator memory"``
        (``a_prev``) or ``"controller memory"`` (``m``)."""
        return (list(AIRSHIP_DOFS) + ["plant"] * (self.n_plant - 12)
                + ["actuator memory"] * N_ACT + ["controller memory"] * self.n_mem)

    # ------------------------------------------------------------------ plant side
    def phi(self, x, a) -> np.ndarray:
        """One env step of the plant under normalized action ``a``."""
        y = np.array(x, dtype=np.float64)
        u = action_to_physical(a, self.low, self.high)
        core.rk4(y, u, self.wind, self.model.P, self.model._form, self.model.aero, self.dt,
                 self.nsub, self._work)
        return y

    def obs(self, x, a_prev) -> np.ndarray:
        """The env's observation (float64) of plant state ``x`` after action ``a_prev``."""
        return observe64(x[:12], self.station, self.wind, a_prev)

    def plant_state(self, x_airship, u) -> np.ndarray:
        """The plant state at an airship trim ``x_airship`` under physical command ``u``."""
        return np.asarray(x_airship, dtype=np.float64)

    # ------------------------------------------------------------------ controller side
    def controller(self, o, m=None) -> tuple[np.ndarray, np.ndarray]:
        """``(pi(o, m), g(m, o))``: the action (clipped to [-1, 1]) and the next memory."""
        p = self.policy
        if self.n_mem:
            p.set_memory(np.array(m, dtype=np.float64))
            a = np.asarray(p.act(o), dtype=np.float64)
            m_next = np.asarray(p.get_memory(), dtype=np.float64).reshape(self.n_mem)
        else:
            a = np.asarray(p.act(o), dtype=np.float64)
            m_next = np.empty(0)
        return np.clip(a, -1.0, 1.0), m_next

    def pi(self, o, m=None) -> np.ndarray:
        """Policy action on a float64 observation (clipped to [-1, 1])."""
        return self.controller(o, m)[0]

    def raw_action(self, o, m=None) -> np.ndarray | None:
        """The policy's command before clipping to [-1, 1] (None if it cannot tell)."""
        p = self.policy
        if not hasattr(p, "act_unclipped"):
            return None
        if self.n_mem:
            p.set_memory(np.array(m, dtype=np.float64))
        return np.asarray(p.act_unclipped(o), dtype=np.float64)

    def initial_state(self, x_airship, u) -> np.ndarray:
        """``z0`` at a trim: the plant there, its command as the previous action, the memory
        as the policy's ``reset()`` leaves it."""
        a0 = physical_to_action(u, self.low, self.high)
        m0 = np.empty(0)
        if self.n_mem:
            if hasattr(self.policy, "reset"):
                self.policy.reset()
            m0 = np.asarray(self.policy.get_memory(), dtype=np.float64).reshape(self.n_mem)
        return np.concatenate([self.plant_state(x_airship, u), a0, m0])

    # ------------------------------------------------------------------ loop
    def step(self, z) -> np.ndarray:
        """``z_{k+1}`` from ``z_k = (x_k, a_{k-1}, m_k)``."""
        x, a_prev, m = self.split(z)
        a, m_next = self.controller(self.obs(x, a_prev), m)
        return np.concatenate([self.phi(x, a), a, m_next])

    def simulate(self, z0, steps: int) -> np.ndarray:
        """Trajectory of ``z`` (steps + 1, n)."""
        zs = [np.asarray(z0, dtype=np.float64)]
        for _ in range(steps):
            zs.append(self.step(zs[-1]))
        return np.array(zs)

    def residual(self, z) -> np.ndarray:
        """``[(phi(x, a) - x) / dt, a - pi(o(x, a), m), (g(m, o) - m) / dt]``: zero at an
        equilibrium (an RK4 step of a plant at rest leaves it there, and near the rest point
        only there)."""
        x, a, m = self.split(z)
        a_new, m_new = self.controller(self.obs(x, a), m)
        return np.concatenate([(self.phi(x, a) - x) / self.dt, a - a_new,
                               (m_new - m) / self.dt])

    def equilibrium(self, z0, settle_seconds: float = SETTLE_SECONDS) -> dict[str, Any]:
        """Settle from ``z0``, then polish; returns ``z``, residual norms and the offset."""
        nx = self.n_plant
        steps = int(round(settle_seconds / self.dt))
        traj = self.simulate(z0, steps)
        diverged = not np.all(np.isfinite(traj))
        if diverged:  # keep the last finite point
            traj = traj[:int(np.argmin(np.all(np.isfinite(traj), axis=1)))]
        z_settled = traj[-1]
        drift = float(np.max(np.abs(traj[max(0, len(traj) - 11), :nx] - z_settled[:nx])))
        tail = traj[-min(len(traj), int(round(100.0 / self.dt))):]
        amplitude = float(np.max(np.linalg.norm(tail[:, :3] - tail[:, :3].mean(axis=0),
                                                axis=1)))
        # half the peak-to-peak swing of each command over the same 100 s
        act = tail[:, nx:nx + N_ACT]
        action_amplitude = 0.5 * (act.max(axis=0) - act.min(axis=0))
        period = _swing_period(act[:, int(np.argmax(action_amplitude))], self.dt) \
            if len(act) > 2 else None
        res_settled = float(np.linalg.norm(self.residual(z_settled)))
        if not np.isfinite(res_settled):
            res_settled = math.inf
        z, res_polished = z_settled, res_settled
        if not diverged:
            sol = least_squares(self.residual, z_settled, method="lm", xtol=1e-14,
                                ftol=1e-14, gtol=1e-14, max_nfev=200 * self.n)
            r = float(np.linalg.norm(self.residual(sol.x)))
            if r <= res_settled:  # keep the better point
                z, res_polished = sol.x, r
        offset = z[:3] - self.station
        return {"z": z, "residual": res_polished, "residual_settled": res_settled,
                "drift_last_second": drift, "settle_amplitude": amplitude,
                "settle_action_amplitude": action_amplitude.tolist(),
                "settle_period": period,
                "offset": float(np.linalg.norm(offset)), "offset_ned": offset.tolist(),
                "diverged": diverged}

    # ------------------------------------------------------------------ linearization
    def _torch_jacobian(self, o) -> np.ndarray:
        """``dpi/do`` (7 x 21) of a memoryless PPO policy by autograd, with its scaling and
        the clipping of observation and action."""
        import torch

        p = self.policy
        # the policy reads the first n entries (a v0 policy in an env that observes more)
        n = int(getattr(p, "obs_dim", o.size))
        on = o[:n]
        scale = p.normalizer_scale()
        if p.obs_mean is not None:
            inside = (np.abs(p.normalize_unclipped(on)) < p.clip_obs).astype(np.float64)
        else:
            inside = np.ones(n)
        zt = torch.as_tensor(p.normalize(on)).reshape(1, -1)
        Jm = torch.autograd.functional.jacobian(lambda t: p.torch_mean(t)[0], zt)
        Jm = Jm.reshape(N_ACT, n).double().numpy()
        with torch.no_grad():
            a_raw = p.torch_mean(zt)[0].double().numpy()
        J = np.zeros((N_ACT, o.size))
        J[:, :n] = Jm * (scale * inside)[None, :]
        J[np.abs(a_raw) >= 1.0, :] = 0.0  # clipped outputs do not move
        return J

    def _torch_jacobian_stacked(self, o, m):
        """``(Pi_o, Pi_m, G_o, G_m)`` of a PPO policy on stacked frames (memory: the older
        normalized frames, oldest first) by autograd: the network is float32, where central
        differences of 1e-6 are below its resolution."""
        import torch

        p = self.policy
        n, k = int(p.obs_dim), int(p.frame_stack)
        nm = (k - 1) * n
        on = o[:n]
        scale = p.normalizer_scale()
        if p.obs_mean is not None:
            inside = (np.abs(p.normalize_unclipped(on)) < p.clip_obs).astype(np.float64)
        else:
            inside = np.ones(n)
        x = np.concatenate([np.asarray(m, dtype=np.float32), p.normalize(on)])
        xt = torch.as_tensor(x).reshape(1, -1)
        J = torch.autograd.functional.jacobian(lambda t: p.torch_mean(t)[0], xt)
        J = J.reshape(N_ACT, k * n).double().numpy()
        with torch.no_grad():
            a_raw = p.torch_mean(xt)[0].double().numpy()
        d_new = scale * inside  # d normalize(o) / d o
        Pi_o = np.zeros((N_ACT, o.size))
        Pi_o[:, :n] = J[:, nm:] * d_new[None, :]
        Pi_m = J[:, :nm].copy()
        clipped = np.abs(a_raw) >= 1.0  # clipped outputs do not move
        Pi_o[clipped, :] = 0.0
        Pi_m[clipped, :] = 0.0
        G_o = np.zeros((nm, o.size))
        G_o[nm - n + np.arange(n), np.arange(n)] = d_new
        G_m = np.eye(nm, k=n)  # each frame takes the place of the one before it
        return Pi_o, Pi_m, G_o, G_m

    def policy_jacobians(self, o, m=None):
        """``(Pi_o, Pi_m, G_o, G_m)`` at ``(o, m)``: the derivatives of the action (7 x 21,
        7 x n_m) and of the next memory (n_m x 21, n_m x n_m), clipping included."""
        nm = self.n_mem
        m = np.empty(0) if m is None else np.asarray(m, dtype=np.float64)
        if nm and getattr(self.policy, "frame_stack", 1) > 1 and hasattr(self.policy,
                                                                         "torch_mean"):
            return self._torch_jacobian_stacked(np.asarray(o, dtype=np.float64), m)
        if nm == 0 and all(hasattr(self.policy, k) for k in (
                "torch_mean", "normalize", "normalize_unclipped", "normalizer_scale")):
            return self._torch_jacobian(o), np.zeros((N_ACT, 0)), np.zeros((0, o.size)), \
                np.zeros((0, 0))
        if nm == 0 and hasattr(self.policy, "act_unclipped"):
            # the unclipped command is smooth; the rows of clipped outputs are zeroed below
            def fun(oo, mm):
                return np.asarray(self.policy.act_unclipped(oo), dtype=np.float64), mm

            a_raw = fun(o, m)[0]
        else:
            fun, a_raw = self.controller, None

        def cols(vary, v):
            """Central differences of ``vary(v) -> (a, m')`` over the entries of ``v``."""
            da, dm = np.zeros((N_ACT, v.size)), np.zeros((nm, v.size))
            for j in range(v.size):
                h = 1e-6 * max(1.0, abs(v[j]))
                vp, vm = v.copy(), v.copy()
                vp[j] += h
                vm[j] -= h
                (ap, mp), (am, mn) = vary(vp), vary(vm)
                da[:, j] = (ap - am) / (2 * h)
                dm[:, j] = (mp - mn) / (2 * h)
            return da, dm

        Pi_o, G_o = cols(lambda oo: fun(oo, m), np.asarray(o, dtype=np.float64))
        Pi_m, G_m = cols(lambda mm: fun(o, mm), m)
        if a_raw is not None:
            Pi_o[np.abs(a_raw) >= 1.0, :] = 0.0
        return Pi_o, Pi_m, G_o, G_m

    def jacobian_blocks(self, z) -> LoopBlocks:
        """The blocks of ``M`` at ``z`` (:class:`LoopBlocks`): the plant step's, the
        observation's and the policy's Jacobians, before they are put together."""
        x, a_prev, m = self.split(z)
        o = self.obs(x, a_prev)
        a, _ = self.controller(o, m)

        def cdiff(fun, v, h):
            cols = []
            for j in range(v.size):
                e = np.zeros_like(v)
                e[j] = h * max(1.0, abs(v[j]))
                cols.append((fun(v + e) - fun(v - e)) / (2 * e[j]))
            return np.array(cols).T

        x, a_prev = x.copy(), a_prev.copy()
        O_x = cdiff(lambda xx: self.obs(xx, a_prev), x, 1e-6)
        O_a = cdiff(lambda aa: self.obs(x, aa), a_prev, 1e-6)
        P_x = cdiff(lambda xx: self.phi(xx, a), x, 1e-6)
        P_a = cdiff(lambda aa: self.phi(x, aa), a, 1e-6)
        Pi_o, Pi_m, G_o, G_m = self.policy_jacobians(o, m)
        return LoopBlocks(P_x, P_a, O_x, O_a, Pi_o, Pi_m, G_o, G_m)

    def jacobian(self, z) -> np.ndarray:
        """``M = dz_{k+1} / dz_k`` (n x n) at ``z``: the blocks of the module notes."""
        return loop_matrix(self.jacobian_blocks(z))


@dataclass(frozen=True)
class LoopBlocks:
    """The Jacobian blocks of one step of the loop at an equilibrium (module notes).

    ``P_x`` (n_x x n_x), ``P_a`` (n_x x n_a): the plant step; ``O_x`` (n_o x n_x), ``O_a``
    (n_o x n_a): the observation; ``Pi_o`` (n_a x n_o), ``Pi_m`` (n_a x n_m): the controller's
    output; ``G_o`` (n_m x n_o), ``G_m`` (n_m x n_m): its memory update. Nothing here needs
    the airship's sizes: :func:`loop_matrix` takes any consistent set (a scalar plant too).
    """

    P_x: np.ndarray
    P_a: np.ndarray
    O_x: np.ndarray
    O_a: np.ndarray
    Pi_o: np.ndarray
    Pi_m: np.ndarray
    G_o: np.ndarray
    G_m: np.ndarray

    def __post_init__(self):
        for name in ("P_x", "P_a", "O_x", "O_a", "Pi_o", "Pi_m", "G_o", "G_m"):
            v = np.asarray(getattr(self, name), dtype=np.float64)
            if v.ndim != 2:
                raise ValueError(f"LoopBlocks.{name} must be a 2-d array, got shape {v.shape}")
            object.__setattr__(self, name, v)
        nx, na = self.P_a.shape
        no, nm = self.O_x.shape[0], self.G_m.shape[0]
        want = {"P_x": (nx, nx), "O_x": (no, nx), "O_a": (no, na), "Pi_o": (na, no),
                "Pi_m": (na, nm), "G_o": (nm, no), "G_m": (nm, nm)}
        for name, shape in want.items():
            if getattr(self, name).shape != shape:
                raise ValueError(f"LoopBlocks.{name} must have shape {shape} (plant {nx}, "
                                 f"action {na}, observation {no}, memory {nm}), got "
                                 f"{getattr(self, name).shape}")

    @property
    def sizes(self) -> tuple[int, int, int]:
        """``(n_x, n_a, n_m)``."""
        return self.P_a.shape[0], self.P_a.shape[1], self.G_m.shape[0]


def loop_matrix(blocks: LoopBlocks, gain: float = 1.0, delay: int = 0) -> np.ndarray:
    """The one-step Jacobian of the loop, its controller output scaled by ``gain`` and the
    command reaching the plant ``delay`` whole steps late.

    ``gain`` multiplies the controller's output sensitivity (``Pi_o`` and ``Pi_m``: the
    feedback scaled about the equilibrium, the memory update untouched); ``delay`` puts a shift
    register between the controller and the plant, so that the plant steps on ``a_{k-d}``
    while the observation still holds the controller's own last command ``a_{k-1}`` (as the
    env's ``command_delay`` does). The state is ``(x, a_prev, m, a_{k-2}, .., a_{k-d})``:
    ``d = 1`` reuses ``a_prev``, each further step adds ``n_a`` states. ``gain = 1, delay = 0``
    is the loop's own ``M``.

    Raises
    ------
    ValueError
        For a non-finite gain or a delay that is not a non-negative int.
    """
    if not isinstance(blocks, LoopBlocks):
        raise TypeError(f"blocks must be LoopBlocks, got {type(blocks).__name__}")
    gain = float(gain)
    if not math.isfinite(gain):
        raise ValueError(f"gain must be finite, got {gain!r}")
    if isinstance(delay, bool) or not isinstance(delay, (int, np.integer)) or delay < 0:
        raise ValueError(f"delay must be a non-negative int of steps, got {delay!r}")
    b = blocks
    nx, na, nm = b.sizes
    n = nx + na + nm + max(int(delay) - 1, 0) * na
    ix, ia, im = slice(0, nx), slice(nx, nx + na), slice(nx + na, nx + na + nm)
    act = np.zeros((na, n))  # d a_k in terms of d z_k
    act[:, ix] = gain * (b.Pi_o @ b.O_x)
    act[:, ia] = gain * (b.Pi_o @ b.O_a)
    act[:, im] = gain * b.Pi_m
    M = np.zeros((n, n))
    M[ix, ix] = b.P_x
    M[ia] = act
    M[im, ix] = b.G_o @ b.O_x
    M[im, ia] = b.G_o @ b.O_a
    M[im, im] = b.G_m
    if delay == 0:
        M[ix] += b.P_a @ act
    elif delay == 1:
        M[ix, ia] += b.P_a
    else:
        reg = nx + na + nm  # a_{k-2} .. a_{k-d}, n_a each
        M[reg:reg + na, ia] = np.eye(na)  # a_{k-2}' = a_{k-1}
        for j in range(1, delay - 1):
            M[reg + j * na:reg + (j + 1) * na, reg + (j - 1) * na:reg + j * na] = np.eye(na)
        M[ix, reg + (delay - 2) * na:reg + (delay - 1) * na] += b.P_a
    return M


# ----------------------------------------------------------------------------- mode naming
def _mode_rows(s: np.ndarray, P: np.ndarray, groups: list[str]) -> list[dict]:
    """One row per pole: ``s``, natural frequency, damping, the degree of freedom named by the
    participation factors ``P`` (states x modes) and the share of each group."""
    names = list(dict.fromkeys(groups))
    G = np.array([[g == name for g in groups] for name in names], dtype=np.float64)
    shares = G @ P  # groups x modes
    dofs = [k for k, nm in enumerate(names) if nm in AIRSHIP_DOFS]
    other = [k for k, nm in enumerate(names) if nm not in AIRSHIP_DOFS]
    rows = []
    for k in range(len(s)):
        sk = s[k]
        wn = float(abs(sk)) if np.isfinite(sk.real) else float("inf")
        sh = shares[:, k]
        if sh[dofs].sum() >= MIN_AIRSHIP_SHARE or not other:
            dof = names[dofs[int(np.argmax(sh[dofs]))]]
        else:
            dof = names[other[int(np.argmax(sh[other]))]]
        rows.append({"s": [float(sk.real), float(sk.imag)], "wn": wn,
                     "zeta": float(_damping(np.array([sk]))[0]) if np.isfinite(wn) else 1.0,
                     "dof": dof, "oscillatory": bool(abs(sk.imag) > 1e-6),
                     "participation": {nm: round(float(sh[i]), 3)
                                       for i, nm in enumerate(names) if sh[i] >= 0.005}})
    return rows


def _open_loop_at(model: AirshipModel, x, u, wind) -> dict[str, Any]:
    A, B = linearize(model, x, u, wind)
    ev, _, P = participation(A)
    return {"poles": ev, "modes": _mode_rows(ev, P, list(AIRSHIP_DOFS)),
            "controllable_rank": controllable_rank(A, B)}


def _open_loop(model: AirshipModel, wind) -> dict[str, Any]:
    """The open loop at the station-keeping trim. Where the airship has none (a wind beyond
    its envelope), ``trim_error`` says why, and the loop starts from the station, level and
    nose into the wind, under the mid-range command (``a = 0``)."""
    try:
        tr = trim_station_keeping(model, wind)
    except ValueError as err:
        x = np.zeros(12)
        x[5] = math.atan2(-wind[1], -wind[0]) if math.hypot(wind[0], wind[1]) > 0 else 0.0
        u = action_to_physical(np.zeros(N_ACT), model.action_low, model.action_high)
        return {"trim_state": x, "trim_action": u, "saturated": [], "poles": np.empty(0),
                "modes": [], "controllable_rank": None, "trim_error": str(err)}
    return {"trim_state": tr.state, "trim_action": tr.action, "saturated": list(tr.saturated),
            "trim_error": None, **_open_loop_at(model, tr.state, tr.action, wind)}


def analyse_loop(loop: ClosedLoop, z0, settle_seconds: float = SETTLE_SECONDS,
                 verify_seconds: float = 20.0) -> dict[str, Any]:
    """Equilibrium, poles, modes, the open loop held there and the linearization check."""
    eq = loop.equilibrium(z0, settle_seconds)
    z = eq["z"]
    blocks = loop.jacobian_blocks(z)
    M = loop_matrix(blocks)
    mu, vecs, P = participation(M)
    s = discrete_poles_to_s(mu, loop.dt)
    x, a, m = loop.split(z)
    o = loop.obs(x, a)
    raw = loop.raw_action(o, m)
    saturated = [ACTION_NAMES[i] for i in range(N_ACT) if abs(a[i]) >= 1.0 - 1e-6]
    # On a bound with margin, the clip is locally constant and the loop smooth; at the edge
    # (raw command within EDGE of the bound, or unknown) it is not differentiable.
    edge = [ACTION_NAMES[i] for i in range(N_ACT) if abs(a[i]) >= 1.0 - 1e-6
            and (raw is None or abs(raw[i]) - 1.0 < EDGE)]
    mem_sat = []
    if loop.memory_bounds is not None:
        lo, hi = loop.memory_bounds
        tol = 1e-9 * np.maximum(1.0, np.maximum(np.abs(lo), np.abs(hi)))
        mem_sat = [loop.memory_names[i] for i in range(loop.n_mem)
                   if m[i] <= lo[i] + tol[i] or m[i] >= hi[i] - tol[i]]
    plant_saturated = getattr(loop, "plant_saturated", None)
    if plant_saturated is not None:  # e.g. the env's integrator on its clamp
        mem_sat = mem_sat + list(plant_saturated(x))
    clipped_obs = []
    p = loop.policy
    if getattr(p, "obs_mean", None) is not None:
        names = getattr(loop, "obs_names", OBS_NAMES)
        zn = p.normalize_unclipped(o)
        clipped_obs = [names[i] for i in np.flatnonzero(np.abs(zn) >= p.clip_obs)]
    # linear prediction against the nonlinear loop: 1 deg pitch, 0.1 m/s sway, and a tenth of
    # that (where the Jacobian is right, the error of the linear prediction shrinks with it)
    n = int(round(verify_seconds / loop.dt))
    nx = loop.n_plant
    errs = []
    for scale in (1.0, 0.1):
        dz = np.zeros(loop.n)
        dz[4] = math.radians(1.0) * scale
        dz[7] = 0.1 * scale
        nonlin = loop.simulate(z + dz, n) - z
        lin = [dz]
        for _ in range(n):
            lin.append(M @ lin[-1])
        lin = np.array(lin)
        errs.append(float(np.sqrt(np.mean((nonlin[:, :nx] - lin[:, :nx]) ** 2))
                          / max(1e-12, np.sqrt(np.mean(lin[:, :nx] ** 2)))))
    u_held = action_to_physical(a, loop.low, loop.high)
    held = _open_loop_at(loop.model, x[:12], u_held, loop.wind)
    return {"z": z, "equilibrium": {k: v for k, v in eq.items() if k != "z"},
            "mu": mu, "s": s, "modes": _mode_rows(s, P, loop.state_groups()),
            "saturated": saturated, "saturated_at_edge": edge, "memory_saturated": mem_sat,
            "raw_action": None if raw is None else raw.tolist(),
            "clipped_observations": clipped_obs, "linearization_rms_error": errs[0],
            "linearization_rms_error_tenth": errs[1], "eigvecs": vecs, "M": M,
            "blocks": blocks,
            "open_loop_held": held}


def _rotation_generator(z: np.ndarray, station) -> np.ndarray:
    """Tangent of turning the whole scene about the vertical through the station: position
    ``(N, E) -> (-(E - E_s), N - N_s)``, heading ``+1``; body-axis quantities, the action
    memory and the controller memory do not change. In calm air this is an exact neutral
    direction of the loop."""
    g = np.zeros(len(z))
    g[0] = -(z[1] - station[1])
    g[1] = z[0] - station[0]
    g[5] = 1.0
    return g / np.linalg.norm(g)


def _mode_ref(row: dict | None) -> dict | None:
    return None if row is None else {"s": row["s"], "zeta": row["zeta"],
                                     "wn": row.get("wn"), "dof": row.get("dof"),
                                     "participation": row.get("participation")}


def _least_damped(rows: list[dict], dof: str) -> dict | None:
    named = [r for r in rows if r["dof"] == dof]
    return min(named, key=lambda r: r["zeta"]) if named else None


def damping_criterion(dof: str, closed: list[dict], held: list[dict],
                      trim: list[dict]) -> dict[str, Any]:
    """The ``dof`` damping criterion of the former rule (reported as ``old_rule``, not judged).

    The least damped closed-loop mode named ``dof`` must be better damped than the least
    damped one of the open loop at the same equilibrium with its command held; the comparison
    with the trim's open loop is reported beside it, not judged.

    Parameters
    ----------
    dof : str
        ``"pitch"`` or ``"roll"`` (any name of :data:`AIRSHIP_DOFS`).
    closed, held, trim : list of dict
        Mode rows (``dof``, ``zeta``, ``s``, ``participation``) of the closed loop (the
        calm-air symmetry left out), of the open loop at the closed loop's equilibrium with its
        command held, and of the open loop at the trim.

    Returns
    -------
    dict
        ``name``, ``passed``, ``reason`` (None if passed), ``open_loop`` (which one was
        judged), ``closed_loop_mode``, ``open_loop_mode``, ``open_loop_trim_mode`` (the modes
        compared, or None) and ``passed_against_trim``. A criterion that cannot be evaluated
        (no mode named ``dof`` on either side) fails, and its reason says so.
    """
    if dof not in AIRSHIP_DOFS:
        raise ValueError(f"dof must be one of {sorted(set(AIRSHIP_DOFS))}, got {dof!r}")
    c, h, t = (_least_damped(r, dof) for r in (closed, held, trim))
    out = {"name": f"{dof} damping", "open_loop": "equilibrium, command held",
           "closed_loop_mode": _mode_ref(c), "open_loop_mode": _mode_ref(h),
           "open_loop_trim_mode": _mode_ref(t),
           "passed_against_trim": None if c is None or t is None else c["zeta"] > t["zeta"]}
    if c is None or h is None:
        side = "closed-loop" if c is None else "open-loop (equilibrium, command held)"
        out.update(passed=False, reason=f"{dof} damping cannot be evaluated: no {side} mode "
                   f"has {dof} as its largest airship participation")
    elif not c["zeta"] > h["zeta"]:
        out.update(passed=False, reason=f"{dof} damping {c['zeta']:.3f} not above open loop "
                   f"{h['zeta']:.3f} (at the equilibrium, command held)")
    else:
        out.update(passed=True, reason=None)
    return out


def modal_criteria(modes: list[dict], decay_rate_min: float = DECAY_RATE_MIN,
                   zeta_min: float = ZETA_MIN) -> list[dict[str, Any]]:
    """The two judged criteria of the check on a loop's modes.

    **decay**: every mode has ``Re s <= -decay_rate_min``; **damping**: every oscillatory mode
    (``|Im s| > 1e-6`` rad/s) has ``zeta >= zeta_min``. Both bounds are inclusive.

    Parameters
    ----------
    modes : list of dict
        Mode rows (``s``, ``zeta``, ``wn``, ``dof``, ``oscillatory``) with the documented
        symmetries already left out.
    decay_rate_min, zeta_min : float
        :data:`DECAY_RATE_MIN` and :data:`ZETA_MIN` unless told.

    Returns
    -------
    list of dict
        ``[decay, damping]``, each with ``name``, ``judged`` (True), ``threshold``, ``value``
        (the slowest mode's real part; the least damped oscillation's damping ratio, None if
        the loop has no oscillatory mode), ``mode`` (that mode), ``passed`` and ``reason``
        (None if passed).
    """
    if not modes:
        raise ValueError("modes must hold at least one mode row")
    for name, v in (("decay_rate_min", decay_rate_min), ("zeta_min", zeta_min)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
    slow = max(modes, key=lambda r: r["s"][0])
    re = float(slow["s"][0])
    ok = re <= -decay_rate_min
    decay = {"name": "decay", "judged": True, "threshold": -float(decay_rate_min),
             "value": re, "mode": _mode_ref(slow), "passed": bool(ok),
             "reason": None if ok else
             (f"slowest mode ({slow['dof']}) has Re s = {re:.4f} 1/s, not <= "
              f"{-decay_rate_min:g} (time constant {_time_constant(re)})")}
    osc = [r for r in modes if r["oscillatory"]]
    if not osc:
        damping = {"name": "damping", "judged": True, "threshold": float(zeta_min),
                   "value": None, "mode": None, "passed": True, "reason": None}
    else:
        low = min(osc, key=lambda r: r["zeta"])
        z = float(low["zeta"])
        ok = z >= zeta_min
        damping = {"name": "damping", "judged": True, "threshold": float(zeta_min),
                   "value": z, "mode": _mode_ref(low), "passed": bool(ok),
                   "reason": None if ok else
                   (f"least damped oscillation ({low['dof']}, {abs(low['s'][1]):.2f} rad/s) "
                    f"has damping ratio {z:.3f}, not >= {zeta_min:g}")}
    return [decay, damping]


def _time_constant(re: float) -> str:
    return "infinite: it does not decay" if re >= 0 else f"{-1.0 / re:.3g} s"


def _radius(M: np.ndarray, sym: np.ndarray | None, sym_tol: float = 1e-6) -> float:
    """Spectral radius of ``M``; with ``sym`` (a unit vector, zero-padded to ``M``'s size),
    the one eigenvalue within ``sym_tol`` of 1 whose eigenvector lies along it is left out
    (the calm-air heading symmetry, neutral at every gain and delay)."""
    if sym is None:
        return float(np.max(np.abs(np.linalg.eigvals(M))))
    g = np.zeros(len(M))
    g[:len(sym)] = sym
    mu, V = np.linalg.eig(M)
    drop = _symmetric_pole(mu, V, g, sym_tol)
    keep = np.abs(np.delete(mu, drop)) if drop is not None else np.abs(mu)
    return float(np.max(keep)) if keep.size else 0.0


def _symmetric_pole(mu, V, g, sym_tol: float = 1e-6) -> int | None:
    """Index of the symmetry's eigenvalue: of those within ``sym_tol`` of 1 whose eigenvector
    lies along ``g`` (``|<g, v>| >= 0.99``, unit vectors), the one nearest 1. Only one: a
    second such pole (a slow mode whose eigenvector is nearly the same turn, e.g. an undamped
    yaw rate) is a mode of the loop, judged like any other."""
    g = np.asarray(g) / np.linalg.norm(g)
    best, out = math.inf, None
    for k in np.flatnonzero(np.abs(mu - 1.0) < sym_tol):
        if abs(np.vdot(g, V[:, k] / np.linalg.norm(V[:, k]))) >= 0.99 \
                and abs(mu[k] - 1.0) < best:
            best, out = abs(mu[k] - 1.0), int(k)
    return out


def _stable(M, sym) -> bool:
    return _radius(M, sym) < 1.0 - STABLE_TOL


def gain_margin(blocks: LoopBlocks, sym: np.ndarray | None = None, scan=GAIN_SCAN,
                step: float = GAIN_STEP, tol: float = GAIN_TOL,
                required=GAIN_MARGIN_REQUIRED) -> dict[str, Any]:
    """The interval of feedback gains ``k`` about 1 over which the loop stays stable.

    ``A(k)`` is :func:`loop_matrix` with the controller's output sensitivity scaled by ``k``
    (``k = 1``: the loop itself). From ``k = 1`` the scan walks down to ``scan[0]`` and up to
    ``scan[1]`` in steps of ``step`` until the loop turns unstable (spectral radius ``>= 1 -``
    :data:`STABLE_TOL`, the symmetry ``sym`` left out), then bisects that step to ``tol``. An
    unstable sliver narrower than ``step`` can be missed.

    Returns
    -------
    dict
        ``low``, ``high`` (the edges, None if the loop is unstable at ``k = 1``),
        ``low_at_scan_limit`` / ``high_at_scan_limit`` (stable up to the scan's end: the
        margin is at least that), ``low_db``, ``high_db`` (``20 log10 k``; None at ``k = 0``),
        ``required``, ``covers_required`` (``low < required[0]`` and ``high > required[1]``),
        ``scan``, ``step``, ``tol``.
    """
    if not isinstance(blocks, LoopBlocks):
        raise TypeError(f"blocks must be LoopBlocks, got {type(blocks).__name__}")
    lo, hi = (float(v) for v in scan)
    if not (0.0 <= lo < 1.0 < hi and math.isfinite(hi)):
        raise ValueError(f"scan must be (low, high) with 0 <= low < 1 < high, got {scan!r}")
    if not (0 < step and 0 < tol < step):
        raise ValueError(f"step and tol must satisfy 0 < tol < step, got {step!r}, {tol!r}")
    r0, r1 = (float(v) for v in required)
    out = {"required": [r0, r1], "scan": [lo, hi], "step": step, "tol": tol}

    def stable(k):
        return _stable(loop_matrix(blocks, gain=k), sym)

    if not stable(1.0):
        return {**out, "low": None, "high": None, "low_at_scan_limit": False,
                "high_at_scan_limit": False, "low_db": None, "high_db": None,
                "covers_required": False}

    def edge(direction, limit):
        k_in = 1.0
        while True:
            k = k_in + direction * step
            if direction * (k - limit) >= 0:
                if stable(limit):
                    return limit, True
                k_out = limit
                break
            if not stable(k):
                k_out = k
                break
            k_in = k
        while abs(k_out - k_in) > tol:
            mid = 0.5 * (k_in + k_out)
            if stable(mid):
                k_in = mid
            else:
                k_out = mid
        return 0.5 * (k_in + k_out), False

    (k_lo, lo_lim), (k_hi, hi_lim) = edge(-1.0, lo), edge(1.0, hi)

    def db(k):
        return None if k <= 0 else 20.0 * math.log10(k)

    return {**out, "low": float(k_lo), "high": float(k_hi), "low_at_scan_limit": lo_lim,
            "high_at_scan_limit": hi_lim, "low_db": db(k_lo), "high_db": db(k_hi),
            "covers_required": bool(k_lo < r0 and k_hi > r1)}


def delay_margin(blocks: LoopBlocks, sym: np.ndarray | None = None,
                 max_steps: int = DELAY_MAX_STEPS, dt: float = 0.1) -> dict[str, Any]:
    """The largest number of extra whole steps of command delay the loop stays stable with.

    :func:`loop_matrix` with ``delay = 0, 1, .., max_steps`` (a shift register between the
    controller and the plant); the margin is the last ``d`` before the first unstable one
    (so every delay up to it is stable).

    Returns
    -------
    dict
        ``steps`` (None if the loop itself is unstable), ``seconds`` (``steps * dt``),
        ``first_unstable`` (None if none up to ``max_steps``), ``at_limit`` (stable up to
        ``max_steps``: the margin is at least that), ``max_steps``.
    """
    if not isinstance(blocks, LoopBlocks):
        raise TypeError(f"blocks must be LoopBlocks, got {type(blocks).__name__}")
    if isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) \
            or max_steps < 0:
        raise ValueError(f"max_steps must be a non-negative int, got {max_steps!r}")
    out = {"max_steps": int(max_steps), "dt": float(dt)}
    for d in range(int(max_steps) + 1):
        if not _stable(loop_matrix(blocks, delay=d), sym):
            steps = d - 1 if d > 0 else None
            return {**out, "steps": steps,
                    "seconds": None if steps is None else round(steps * dt, 9),
                    "first_unstable": d, "at_limit": False}
    return {**out, "steps": int(max_steps), "seconds": round(max_steps * dt, 9),
            "first_unstable": None,
            "at_limit": True}


def _comparison(closed: list[dict], held: list[dict], trim: list[dict]) -> list[dict]:
    """Mode by mode: per airship degree of freedom, the least damped closed-loop mode against
    the least damped open-loop one held at the equilibrium and at the trim (information)."""
    rows = []
    for dof in dict.fromkeys(AIRSHIP_DOFS):
        c, h, t = (_least_damped(r, dof) for r in (closed, held, trim))
        if c is None and h is None and t is None:
            continue
        rows.append({"dof": dof, "closed_loop": _mode_ref(c), "open_loop_held": _mode_ref(h),
                     "open_loop_trim": _mode_ref(t),
                     "better_damped_than_held": None if c is None or h is None
                     else bool(c["zeta"] > h["zeta"]),
                     "better_damped_than_trim": None if c is None or t is None
                     else bool(c["zeta"] > t["zeta"])})
    return rows


def _verdict(case: WindCase, cl: dict, ol: dict, station=(0.0, 0.0, 0.0),
             sym_tol: float = 1e-6, dt: float = 0.1) -> dict[str, Any]:
    s, mu, vecs = cl["s"], cl["mu"], cl["eigvecs"]
    symmetric = []
    unstable = []
    g = _rotation_generator(cl["z"], station)
    sym_vec = None
    if case.speed == 0.0:  # one pole, the one nearest 1 of those along the turn of the scene
        k = _symmetric_pole(mu, vecs, g, sym_tol)
        if k is not None:
            symmetric.append(k)
            v = vecs[:, k] / np.linalg.norm(vecs[:, k])
            sym_vec = np.real(v * np.exp(-1j * np.angle(np.vdot(g, v))))
    unstable = [k for k in range(len(mu)) if k not in symmetric and not (s[k].real < 0)]
    rows = cl["modes"]
    keep = [r for i, r in enumerate(rows) if i not in symmetric]
    max_real = max(r["s"][0] for r in keep)
    min_zeta = min(r["zeta"] for r in keep)
    osc = [r["zeta"] for r in keep if r["oscillatory"]]
    criteria = modal_criteria(keep)
    equilibrium = cl["equilibrium"]["residual"] <= NO_EQUILIBRIUM
    if equilibrium:
        gm = gain_margin(cl["blocks"], sym_vec)
        dm = delay_margin(cl["blocks"], sym_vec, dt=dt)
    else:
        gm = dm = None
    criteria.append({"name": "gain margin", "judged": False, "margin": gm,
                     "passed": None if gm is None else gm["covers_required"],
                     "reason": None if gm is None or gm["covers_required"] else
                     ("unstable at k = 1" if gm["low"] is None else
                      f"stable for k in ({gm['low']:.3f}, {gm['high']:.3f}): does not cover "
                      f"[{gm['required'][0]:g}, {gm['required'][1]:g}] (6 dB)")})
    criteria.append({"name": "delay margin", "judged": False, "margin": dm,
                     "passed": None, "reason": None})
    # the former rule, for comparison: stability, and pitch and roll better damped than the
    # open loop held at the equilibrium
    old = [{"name": "stability", "passed": not unstable, "max_real": float(max_real),
            "open_loop": None,
            "reason": f"{len(unstable)} pole(s) with Re s >= 0" if unstable else None}]
    old += [damping_criterion(dof, keep, cl["open_loop_held"]["modes"], ol["modes"])
            for dof in ("pitch", "roll")]
    judged = [c for c in criteria if c["judged"]]
    reasons = [c["reason"] for c in judged if not c["passed"]]
    status = "pass" if all(c["passed"] for c in judged) else "fail"
    old_status = "pass" if all(c["passed"] for c in old) else "fail"
    held = [n for n in cl["saturated"] if n not in cl["saturated_at_edge"]]
    if held:
        reasons.append("held on a bound with margin (locally constant, the linearization "
                       "holds): " + ", ".join(held))
    override = None
    if cl["saturated_at_edge"]:
        override = "saturated"
        reasons.append("actuator(s) at the edge of a bound at the equilibrium: "
                       + ", ".join(cl["saturated_at_edge"]) + " (the linearization says nothing)")
    if cl["memory_saturated"]:
        override = "saturated"
        reasons.append("controller memory on its clamp at the equilibrium (anti-windup "
                       "active): " + ", ".join(cl["memory_saturated"])
                       + " (the integral action there is lost)")
    if not equilibrium:
        override = "no equilibrium"
        eq = cl["equilibrium"]
        swing = np.asarray(eq["settle_action_amplitude"])
        k = int(np.argmax(swing))
        period = eq.get("settle_period")
        reasons.append(f"the loop does not settle: residual {eq['residual']:.1e}, still moving "
                       f"{eq['settle_amplitude']:.2f} m about its mean over the last 100 s, "
                       f"commands swinging by up to +/-{swing[k]:.3f} ({ACTION_NAMES[k]})"
                       + (f", period {period:.1f} s" if period is not None else ""))
    if override is not None:
        status = old_status = override
    if symmetric:
        reasons.append("heading symmetry of calm air: one pole at s = 0 (turning the scene "
                       "about the station)")
    n = len(ol["trim_state"])
    if ol["trim_error"] is not None:
        reasons.append(f"no open-loop station-keeping trim ({ol['trim_error']}); the loop "
                       "started from the station, level, nose into the wind")
    elif ol["controllable_rank"] < n:
        reasons.append(f"the open-loop trim has {n - ol['controllable_rank']} directions no "
                       f"input moves (controllable rank {ol['controllable_rank']} of {n}"
                       + (", trim on " + ", ".join(ol["saturated"]) if ol["saturated"] else "")
                       + "): no feedback smooth there can make this wind pass")
    out = {"status": status, "max_real": float(max_real), "min_zeta": float(min_zeta),
           "min_zeta_oscillatory": float(min(osc)) if osc else None,
           "symmetry_poles": len(symmetric), "criteria": criteria,
           "gain_margin": gm, "delay_margin": dm,
           "open_loop_comparison": _comparison(keep, cl["open_loop_held"]["modes"],
                                               ol["modes"]),
           "old_rule": {"status": old_status, "criteria": old,
                        "rule": "every pole Re s < 0, and the least damped pitch (roll) mode "
                                "better damped than the open loop's held at the equilibrium"},
           "reasons": reasons}
    out["meaning"] = meaning(out)
    return out


def meaning(v: dict[str, Any]) -> str:
    """One line in plain words of a verdict (the ``meaning`` of a report entry)."""
    st = v["status"]
    crit = {c["name"]: c for c in v["criteria"]}
    gm, dm = v.get("gain_margin"), v.get("delay_margin")
    if st == "no equilibrium":
        return ("the loop never comes to rest here: it keeps moving (see the amplitude and "
                "period), so no pole says anything")
    dec, dam = crit["decay"], crit["damping"]
    if dec["passed"] and dam["passed"]:
        head = ("stable and damped: every disturbance dies out within "
                f"{-1.0 / dec['value']:.0f} s (time constant)" if math.isfinite(dec["value"])
                else "stable and damped")
        if dam["value"] is not None:
            head += f", the least damped oscillation has damping ratio {dam['value']:.2f}"
    elif dec["value"] >= 0:
        head = (f"unstable: a {dec['mode']['dof']} mode grows (Re s = {dec['value']:+.3f} 1/s)")
    elif not dec["passed"]:
        head = (f"too slow: a {dec['mode']['dof']} mode decays with a time constant of "
                f"{-1.0 / dec['value']:.0f} s (more than 100 s)")
        if not dam["passed"]:
            head += f", and an oscillation is damped only {dam['value']:.3f}"
    else:
        head = (f"too lightly damped: the {dam['mode']['dof']} oscillation at "
                f"{abs(dam['mode']['s'][1]):.2f} rad/s has damping ratio {dam['value']:.3f} "
                f"(< {ZETA_MIN:g})")
    if gm is not None and gm["low"] is not None:
        hi = f">= {gm['high']:g}" if gm["high_at_scan_limit"] else f"{gm['high']:.2f}"
        tail = (f"; stays stable with its feedback scaled from {gm['low']:.2f} to {hi}"
                + (" (covers 6 dB)" if gm["covers_required"] else " (less than 6 dB)"))
        if dm is not None and dm["steps"] == 0:
            tail += f", but not with one extra step ({dm['dt']:g} s) of command delay"
        elif dm is not None and dm["steps"] is not None:
            tail += (f" and with {'at least ' if dm['at_limit'] else 'up to '}{dm['steps']} "
                     f"extra step{'' if dm['steps'] == 1 else 's'} ({dm['seconds']:.1f} s) of "
                     "command delay")
        head += tail
    if st == "saturated":
        head = "at a bound (see the notes), so this is indicative only: " + head
    return head


def _describe(model: AirshipModel) -> dict[str, Any]:
    p = model.params
    return {"params": p.name, "formulation": model.formulation,
            "aerodynamics": model.aerodynamics, "heaviness": float(p.heaviness),
            "a_z": float(p.a_z)}


@contextlib.contextmanager
def _one_torch_thread():
    """Torch on one thread while the loop evaluates one observation at a time: for a batch
    of one its thread pool costs more than it gives (0.5 s against 5.8 s for one wind of the
    shipped policy on a loaded two-core machine). The setting is restored afterwards."""
    torch = sys.modules.get("torch")
    if torch is None:
        yield
        return
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(n)


def check_policy(policy, cases: list[WindCase] | None = None, model: AirshipModel | None = None,
                 lqr=None, dt: float = 0.1, settle_seconds: float = SETTLE_SECONDS,
                 progress: bool = False, loop_class=None) -> dict[str, Any]:
    """Run the closed-loop pole check of ``policy`` (and of ``lqr``, if given) over ``cases``.

    Parameters
    ----------
    policy
        The controller (see :class:`ClosedLoop`; with or without memory).
    cases : list of WindCase, optional
        :func:`default_sweep` if omitted.
    model : AirshipModel, optional
        The airship the loop flies, its trims and open loops (the nominal AS800 if omitted; a
        policy trained on the nominal airship can be checked on another one).
    lqr : optional
        A second controller checked alike (e.g. :class:`agents.lqr.LQRPolicy`).
    dt, settle_seconds : float
        Control period; settling time before the polish.
    progress : bool
    loop_class : type, optional
        :class:`ClosedLoop` or a subclass with plant-side states. None: the loop of the
        policy's own training env (:func:`agents.env_loop.env_loop_class` of its
        ``env_kwargs``: its actuator lags, command delay and integrator), :class:`ClosedLoop`
        for a policy trained without them.

    Returns
    -------
    dict
        JSON-ready: the model, and per wind the open-loop poles at the trim; for the policy
        and the LQR the closed-loop poles and modes (``s``, natural frequency, damping,
        degree of freedom, participation), the open loop at their equilibrium with the command
        held, the equilibrium (state, action, memory, offset, residual), saturated actuators
        and memory states, clipped observations, the linearization error against the
        nonlinear loop, each criterion with the modes it compared (``criteria``: decay and
        damping, judged; gain margin and delay margin, reported), ``gain_margin``,
        ``delay_margin``, ``open_loop_comparison`` (mode by mode), ``old_rule`` (the former
        rule's verdict and criteria), the verdict with its reasons and a one-line
        ``meaning``; the report's ``criteria`` records the pass rule and its sources, its
        ``summary`` the counts (:func:`summarize`).
    """
    model = AirshipModel() if model is None else model
    if not isinstance(model, AirshipModel):
        raise ValueError(f"model must be an AirshipModel, got {type(model).__name__}")
    if loop_class is None:
        from .env_loop import env_loop_class
        from .policies import observation_kwargs

        # what the policy observes (a v1 policy without its config.yml still gets the
        # integrator's loop), then what it was trained with
        loop_class = env_loop_class({**observation_kwargs(policy),
                                     **(getattr(policy, "env_kwargs", None) or {})})
    cases = cases if cases is not None else default_sweep()
    for c in cases:
        if not isinstance(c, WindCase):
            raise ValueError(f"cases must hold WindCase entries, got {c!r}")
    it = cases
    if progress:
        from tqdm.auto import tqdm

        it = tqdm(cases, desc="closed-loop check", unit="wind")
    with _one_torch_thread():
        out = [_check_case(case, policy, lqr, model, dt, settle_seconds, loop_class)
               for case in it]
    return {"policy": getattr(policy, "name", "policy"), "dt": dt,
            "settle_seconds": float(settle_seconds), "model": _describe(model), "cases": out,
            "state_names": list(STATE_NAMES), "criteria": criteria_description(),
            "summary": summarize([e["policy"] for e in out])}


def criteria_description() -> dict[str, Any]:
    """The pass rule and the margins as the report records them."""
    return {"decay_rate_min": DECAY_RATE_MIN, "zeta_min": ZETA_MIN,
            "zeta_min_source": "MIL-F-8785C 3.2.1.2, phugoid, Level 1",
            "gain_margin_required": list(GAIN_MARGIN_REQUIRED), "gain_scan": list(GAIN_SCAN),
            "delay_max_steps": DELAY_MAX_STEPS, "handbook_minima": dict(HANDBOOK_MINIMA),
            "rule": f"pass: every mode but the calm-air heading symmetry has Re s <= "
                    f"-{DECAY_RATE_MIN:g} 1/s and every oscillatory mode has damping ratio >= "
                    f"{ZETA_MIN:g}; the gain margin (feedback scaled by k) and the delay "
                    "margin (extra whole steps of command delay) are reported beside it"}


def summarize(entries: list[dict]) -> dict[str, Any]:
    """Counts over report entries (one controller's, one per wind)."""
    statuses = [e["status"] for e in entries]
    old = [e.get("old_rule", {}).get("status") for e in entries]
    passed = [e for e in entries if e["status"] == "pass"]
    return {"passed": statuses.count("pass"), "failed": statuses.count("fail"),
            "saturated": statuses.count("saturated"),
            "no_equilibrium": statuses.count("no equilibrium"), "winds": len(entries),
            "passed_with_6db": sum(bool((e.get("gain_margin") or {}).get("covers_required"))
                                   for e in passed),
            "old_rule_passed": old.count("pass"),
            "all_pass": all(s in ("pass", "saturated") for s in statuses)
            and statuses.count("pass") > 0}


def _check_case(case, policy, lqr, model, dt, settle_seconds, loop_class) -> dict[str, Any]:
    """The report entry of one wind."""
    wind = np.array(case.wind_ned, dtype=float)
    ol = _open_loop(model, wind)
    entry = {"speed": case.speed, "direction": case.direction, "wind_ned": list(wind),
             "open_loop": {"poles": _cplx(ol["poles"]), "modes": ol["modes"],
                           "trim_saturated": ol["saturated"],
                           "controllable_rank": ol["controllable_rank"],
                           "trim_error": ol["trim_error"],
                           "trim_state": ol["trim_state"].tolist(),
                           "trim_action": ol["trim_action"].tolist()}}
    for name, pol in (("policy", policy), ("lqr", lqr)):
        if pol is None:
            continue
        loop = loop_class(pol, model, wind, dt=dt)
        z0 = loop.initial_state(ol["trim_state"], ol["trim_action"])
        cl = analyse_loop(loop, z0, settle_seconds)
        v = _verdict(case, cl, ol, station=loop.station, dt=dt)
        x, a, m = loop.split(cl["z"])
        held = cl["open_loop_held"]
        entry[name] = {"poles": _cplx(cl["s"]), "modes": cl["modes"],
                       "equilibrium_state": x.tolist(), "equilibrium_action": a.tolist(),
                       "equilibrium_memory": m.tolist(), "memory_size": loop.n_mem,
                       **cl["equilibrium"], "saturated": cl["saturated"],
                       "saturated_at_edge": cl["saturated_at_edge"],
                       "memory_saturated": cl["memory_saturated"],
                       "raw_action": cl["raw_action"],
                       "clipped_observations": cl["clipped_observations"],
                       "linearization_rms_error": cl["linearization_rms_error"],
                       "linearization_rms_error_tenth": cl["linearization_rms_error_tenth"],
                       "open_loop_held": {"poles": _cplx(held["poles"]),
                                          "modes": held["modes"],
                                          "controllable_rank": held["controllable_rank"]},
                       **v}
    return entry


def _cplx(v) -> list[list[float]]:
    v = np.asarray(v, dtype=complex)
    return [[float(c.real) if np.isfinite(c.real) else -1e9, float(c.imag)] for c in v]


def _old_cell(p: dict, dof: str) -> str:
    """The former rule's ``dof`` damping comparison: closed-loop mode against the open loop
    held at the equilibrium."""
    old = p.get("old_rule", {}).get("criteria", [])
    c = next((c for c in old if c["name"] == f"{dof} damping"), None)
    if c is None:
        return "-"
    cm, om = c["closed_loop_mode"], c["open_loop_mode"]
    if cm is None or om is None:
        return "not evaluable"
    s = cm["s"]
    return (f"{cm['zeta']:.3f} ({s[0]:.2f}{s[1]:+.2f}j) vs {om['zeta']:.3f}"
            f"{'' if c['passed'] else ' FAIL'}")


def _gain_cell(gm: dict | None) -> str:
    if gm is None:
        return "-"
    if gm["low"] is None:
        return "unstable at 1"
    lo = f"{gm['low']:.2f}" + ("" if not gm["low_at_scan_limit"] else " (scan end)")
    hi = (f">= {gm['high']:g}" if gm["high_at_scan_limit"] else f"{gm['high']:.2f}")
    return f"{lo} - {hi}"


def _delay_cell(dm: dict | None) -> str:
    if dm is None:
        return "-"
    if dm["steps"] is None:
        return "unstable at 0"
    return (">= " if dm["at_limit"] else "") + f"{dm['steps']} ({dm['seconds']:.1f} s)"


def _crit_value(p: dict, name: str) -> str:
    c = next((c for c in p.get("criteria", []) if c["name"] == name), None)
    if c is None:
        return "-"
    if c["value"] is None:
        return "no oscillation"
    m = c["mode"] or {}
    if name == "decay":
        cell = f"{c['value']:.3f} ({m.get('dof')})"
    else:
        cell = f"{c['value']:.3f} ({m.get('dof')}, {abs(m['s'][1]):.2f} rad/s)"
    return cell + ("" if c["passed"] else " FAIL")


#: The columns of :func:`summary_table`.
TABLE_COLUMNS = ("wind", "status", f"slowest mode Re s (1/s), <= -{DECAY_RATE_MIN:g}",
                 f"least damped oscillation zeta, >= {ZETA_MIN:g}", "gain margin k", "6 dB",
                 "delay margin, steps",
                 "old rule", "old: pitch CL vs OL held", "old: roll CL vs OL held",
                 "offset (m)", "residual", "lin. error (tenth)", "LQR status", "meaning",
                 "notes")
#: What the table says, in one line (printed under it).
TABLE_LEGEND = (
    f"Pass: every mode but the calm-air heading symmetry decays with Re s <= "
    f"-{DECAY_RATE_MIN:g} 1/s (time constant <= {1 / DECAY_RATE_MIN:.0f} s) and every "
    f"oscillatory mode has damping ratio >= {ZETA_MIN:g} (MIL-F-8785C phugoid, Level 1). "
    f"Gain margin: the range of k, the controller's feedback scaled by k about the "
    f"equilibrium, over which the loop stays stable (6 dB: it covers "
    f"[{GAIN_MARGIN_REQUIRED[0]:g}, {GAIN_MARGIN_REQUIRED[1]:g}]). Delay margin: the extra "
    f"whole steps of command delay it stays stable with (up to {DELAY_MAX_STEPS}). Old rule "
    "(information): every pole stable and pitch and roll better damped than the open loop "
    "held at the equilibrium.")


def summary_table(report: dict) -> str:
    """Markdown table: one row per wind, the columns :data:`TABLE_COLUMNS`: the status by the
    pass rule, the values of its two criteria, the gain and delay margins, the former rule's
    verdict and comparisons (information), the equilibrium's offset and residual, the
    linearization error, the LQR's status, a plain-words meaning and the reasons; then the
    counts and :data:`TABLE_LEGEND`."""
    lines = ["| " + " | ".join(TABLE_COLUMNS) + " |",
             "|---|---|---|---|---|---|---|---|---|---|---:|---:|---:|---|---|---|"]
    for e in report["cases"]:
        p = e["policy"]
        lq = e.get("lqr")
        gm = p.get("gain_margin")
        six = "-" if gm is None else ("yes" if gm["covers_required"] else "no")
        lines.append(
            f"| {e['direction']} {e['speed']:g} m/s | {p['status']} | "
            f"{_crit_value(p, 'decay')} | {_crit_value(p, 'damping')} | {_gain_cell(gm)} | "
            f"{six} | {_delay_cell(p.get('delay_margin'))} | "
            f"{p.get('old_rule', {}).get('status', '-')} | {_old_cell(p, 'pitch')} | "
            f"{_old_cell(p, 'roll')} | {p['offset']:.2f} | {p['residual']:.1e} | "
            f"{p['linearization_rms_error']:.1e} ({p['linearization_rms_error_tenth']:.1e}) | "
            f"{'-' if lq is None else lq['status']} | {p.get('meaning', '-')} | "
            f"{'; '.join(p['reasons']) or '-'} |")
    s = report["summary"]
    lines.append("")
    lines.append(f"{s['passed']} pass ({s.get('passed_with_6db', 0)} of them with 6 dB of gain "
                 f"margin), {s['failed']} fail, {s['saturated']} saturated, "
                 f"{s.get('no_equilibrium', 0)} without equilibrium, of {s['winds']} winds; "
                 f"the old rule passed {s.get('old_rule_passed', '-')}.")
    lines.append("")
    lines.append(TABLE_LEGEND)
    return "\n".join(lines) + "\n"


def plot_pole_maps(report: dict, path, window=(-2.0, 0.8, 3.2)) -> None:
    """Pole maps: one row per wind direction, columns open loop / policy / LQR, markers
    coloured by wind speed (calm air in every row). Upper half plane, zoomed to
    ``Re s in [window[0], window[1]]``, ``Im s <= window[2]``; poles outside are counted."""
    from airship_gym.util.plotting import atomic_savefig, pyplot

    plt = pyplot()
    dirs = []
    for e in report["cases"]:
        if e["direction"] not in dirs and e["direction"] != "calm":
            dirs.append(e["direction"])
    dirs = dirs or ["calm"]
    sets = [("open_loop", "open loop (trim)"), ("policy", report.get("policy", "policy")),
            ("lqr", "LQR")]
    sets = [s for s in sets if any(s[0] in e for e in report["cases"])]
    fig, axes = plt.subplots(len(dirs), len(sets), figsize=(4.3 * len(sets), 3.3 * len(dirs)),
                             squeeze=False, sharex=True, sharey=True)
    vmax = max([e["speed"] for e in report["cases"]] + [1e-9])
    cmap = plt.get_cmap("viridis")
    lo, hi, top = window
    for r, d in enumerate(dirs):
        for c, (key, title) in enumerate(sets):
            ax = axes[r, c]
            hidden = 0
            for e in report["cases"]:
                if e["direction"] not in (d, "calm") or key not in e:
                    continue
                P = np.array(e[key]["poles"]).reshape(-1, 2)
                inside = (P[:, 0] >= lo) & (P[:, 0] <= hi) & (P[:, 1] >= -1e-9) & (P[:, 1] <= top)
                hidden += int(np.sum((P[:, 1] >= -1e-9) & ~inside))
                ax.scatter(P[inside, 0], P[inside, 1], s=22, color=cmap(e["speed"] / vmax),
                           marker="x" if key == "open_loop" else "o", linewidths=1.2)
            ax.axvline(0, color="k", lw=0.7)
            ax.set_xlim(lo, hi)
            ax.set_ylim(-0.1, top)
            ax.grid(alpha=0.3)
            ax.set_title(f"{title}, {d}" + (f" [{hidden} off view]" if hidden else ""),
                         fontsize=9)
            if r == len(dirs) - 1:
                ax.set_xlabel("Re s (1/s)")
            if c == 0:
                ax.set_ylabel("Im s (rad/s)")
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0, vmax))
    fig.colorbar(sm, ax=axes.ravel().tolist(), label="wind speed (m/s)", shrink=0.8)
    atomic_savefig(fig, path)
    plt.close(fig)
