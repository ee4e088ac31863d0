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
(7 x 21, 7 x n_m) and ``G_o, G_m`` (n_m x 21, n_m x n_m) of the policy: from the controller's
linearization interface where it has one (:class:`agents.controllers.base.Linearizable`; the
PPO policy's by torch autograd through the network and its ``VecNormalize`` scaling), for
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

**The loop of a configured environment** (:class:`EnvLoop`): the airship with its actuators,
delayed command and integrator, stepped by the environment's own compiled step.

:class:`EnvLoop` extends :class:`ClosedLoop` with the plant-side states
the environment keeps beside the airship's 12 (:class:`airship_gym.envs.plant.EnvPlant`,
the env's deterministic model): the actuator
positions (7, with ``actuators``), the delayed command (7, with ``command_delay``) and the
integrated position error (3, with ``integrator``, the ``v1`` observation) and the
disturbance observer's estimate (6, with ``observe_disturbance``; its model is the AS800 as
shipped, the airship the policies train on, whatever airship the loop flies). Its ``phi`` and
``obs`` are the plant's ``step`` and ``observe``: the env's compiled step and observation with
the sensor noise, the turbulence and the gusts off and the mean wind held, the very code the
environments run, so
the linearized loop holds every state the policy's loop has. The airship is the model's
(its thrust gains 1). An integrator on its clamp at the equilibrium (anti-windup active) is
reported like a memory state on its clamp: saturated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from agents.controllers.base import Linearizable
from airship_gym import AirshipModel
from airship_gym.dynamics import ACTION_NAMES, core
from airship_gym.envs.actions import action_to_physical, physical_to_action
from airship_gym.envs.observation import observe64
from airship_gym.envs.plant import EnvPlant
from airship_gym.simulation.simulator import substeps_for

#: Time the loop is simulated from the open-loop trim before its equilibrium is polished, s.
SETTLE_SECONDS = 300.0


#: Degree of freedom of each airship state (state order of STATE_NAMES).
AIRSHIP_DOFS = ("surge", "sway", "heave", "roll", "pitch", "heading") * 2


N_ACT = len(ACTION_NAMES)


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


class ClosedLoop:
    """The sampled loop of the environment with a given policy, in a constant wind.

    Parameters
    ----------
    policy
        Has ``act(obs)``; a controller with the linearization interface
        (:class:`agents.controllers.base.Linearizable`: ``jacobians`` and ``clipped_inputs``,
        the PPO policy's by autograd) gives its own derivatives. Policies with memory have
        ``memory_size``, ``get_memory``, ``set_memory`` (see the module notes) and optionally
        ``memory_bounds`` and ``memory_names``.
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
    def policy_jacobians(self, o, m=None):
        """``(Pi_o, Pi_m, G_o, G_m)`` at ``(o, m)``: the derivatives of the action (7 x 21,
        7 x n_m) and of the next memory (n_m x 21, n_m x n_m), clipping included. A
        controller with the linearization interface (:class:`agents.controllers.base.
        Linearizable`, e.g. the PPO policy by autograd) gives them itself; otherwise they are
        central differences of its command before the clip (``act_unclipped``) or of its
        action and memory update."""
        nm = self.n_mem
        m = np.empty(0) if m is None else np.asarray(m, dtype=np.float64)
        if isinstance(self.policy, Linearizable):  # the controller's own derivatives
            return self.policy.jacobians(np.asarray(o, dtype=np.float64), m)
        if nm == 0 and callable(getattr(self.policy, "act_unclipped", None)):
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


class EnvLoop(ClosedLoop):
    """:class:`~agents.closed_loop.loop.ClosedLoop` of a station-keeping env configuration.

    Parameters
    ----------
    policy, model, wind_ned, dt, station
        As for :class:`~agents.closed_loop.loop.ClosedLoop`.
    env_kwargs : dict, optional
        The env's ``actuators``, ``command_delay``, ``integrator``, ``observe_actuators``
        and ``observe_disturbance`` (others are ignored).

    Notes
    -----
    The plant is the env's deterministic model, :class:`airship_gym.envs.plant.EnvPlant`:
    its state is ``x = (airship 12, actuators 7?, delayed command 7?, integrator 3?,
    disturbance estimate 6?)``, the parts present in this order when their option is on.
    """

    def __init__(self, policy, model: AirshipModel, wind_ned, dt: float = 0.1,
                 station=(0.0, 0.0, 0.0), env_kwargs: dict | None = None) -> None:
        self.plant = EnvPlant(env_kwargs, params=model.params,
                              formulation=model.formulation, dt=dt, wind_ned=wind_ned,
                              station=station)
        super().__init__(policy, model, wind_ned, dt=dt, station=station,
                         n_plant=self.plant.n_state)
        if model.aero != self.plant.model.aero:
            raise ValueError("EnvLoop flies the env's full aerodynamics; the model has "
                             f"{model.aerodynamics!r}")
        self.obs_dim = self.plant.obs_dim
        self.obs_names = list(self.plant.obs_names)

    # ------------------------------------------------------------------ layout
    def state_groups(self) -> list[str]:
        groups = super().state_groups()
        groups[12:self.n_plant] = self.plant.state_groups()[12:]
        return groups

    # ------------------------------------------------------------------ plant side
    def phi(self, x, a) -> np.ndarray:
        """One step of the env's compiled step (noise, turbulence and gusts off)."""
        return self.plant.step(x, a)

    def obs(self, x, a_prev) -> np.ndarray:
        """The env's observation (float64, its size) of plant state ``x`` after ``a_prev``."""
        return self.plant.observe(x, a_prev)

    def plant_state(self, x_airship, u) -> np.ndarray:
        """At a trim: the actuators on the trim command, the delayed command too, the
        integrator empty."""
        return self.plant.trim_state(x_airship, u)

    def plant_saturated(self, x) -> list[str]:
        """Integrator axes on their clamp (anti-windup active) at plant state ``x``."""
        return self.plant.integrator_saturated(x)


def env_loop_class(env_kwargs: dict | None):
    """A ``loop_class`` for :func:`agents.closed_loop.check.check_policy` flying ``env_kwargs``'s
    actuators, command delay and integrator (:class:`ClosedLoop` itself when none is on)."""
    kw = EnvPlant.plant_kwargs(env_kwargs)
    if EnvPlant(kw).is_airship_only:
        return ClosedLoop

    def make(policy, model, wind_ned, dt=0.1, station=(0.0, 0.0, 0.0)):
        return EnvLoop(policy, model, wind_ned, dt=dt, station=station, env_kwargs=kw)

    return make
