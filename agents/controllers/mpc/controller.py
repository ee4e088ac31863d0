"""Model-predictive station keeping by real-time iteration on the project's own model.

Each control step (the env's ``dt``) and for each airship of the batch:

1. **Shift** the last solution by ``dt`` (states and inputs interpolated onto the new stage
   times) and **roll it out** from the current state with the compiled RK4
   (:func:`.prediction.rollout`): a dynamically consistent guess.
2. **Linearize** every stage along it (:func:`.prediction.linearize_stages`, one compiled call
   for the whole batch).
3. **Solve one sparse QP** (:class:`.qp.StageQP`, OSQP, warm-started): stage costs on the
   distance to the station, the attitude, the velocities and rates, the inputs' distance to the
   trim and their rates; a terminal cost from the Riccati recursion of the trim's
   linearization; the thrust set, the surface and tail ranges and the surface rates as hard
   constraints, the attitude bound as a soft one.
4. Apply the first input (through :func:`.prediction.virtual_to_physical` and the env's
   action map).

Two variants (:data:`VARIANTS`):

- ``"oracle"``: given the true state, airship, mean wind and the wind at the airship of every
  episode by the evaluation loop (``privileged = True``); the benchmark's achievable bound for
  this controller class. It predicts with the wind at the airship low-passed over
  ``wind_tau`` (:attr:`MPCConfig.oracle_wind`; in steady wind, the mean wind), and its
  observer, the deployable's on the true state and airship, takes up the acceleration that
  this model does not explain (the turbulence's slow part, a gust, the actuators' lags).
- ``"deployable"``: sees what a policy sees (the env's observation) and flies the nominal
  airship: a heading integrated from the gyros fixes a frame (the task is symmetric about the
  vertical, so any frame will do), the mean wind is the low-passed air-data estimate, and a
  constant NED acceleration (a heavy or light airship, drag or thrust error) is estimated by an
  observer on the velocity prediction error and enters the prediction (offset-free MPC).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from airship_gym import AirshipModel, AirshipParams
from airship_gym.analysis.trim import trim_station_keeping
from airship_gym.envs.actions import physical_to_action

from . import prediction as pred
from .qp import StageQP, Weights

__all__ = ["MPCConfig", "MPCController", "VARIANTS", "riccati_terminal"]

VARIANTS = ("oracle", "deployable")
#: What the oracle's prediction takes for the wind (:attr:`MPCConfig.oracle_wind`).
ORACLE_WINDS = ("mean", "now")
#: Residual acceleration (m/s^2, rad/s^2) at which the deployable's target is an equilibrium.
TARGET_TOL = 1e-6


def _default_weights() -> Weights:
    # [N, E, D, phi, theta, psi, u, v, w, p, q, r]; inputs [Fx, Fz, dT, de, dr, da, Tt]
    # heading 0.2 rad and yaw rate 0.15 rad/s: an airship held sideways to a strong wind is
    # turned by it within seconds, so the plan must put the nose into the wind first;
    # proximal weights: how far one iteration may trust its linearization (5 m, 0.3 rad,
    # 1 m/s, 0.2 rad/s; 10 N, 0.2 rad, 2 N). Without them the plans of 4-5 m/s winds jumped
    # between turns of +/-180 deg from one step to the next and a third of those episodes
    # left the station.
    return Weights(state=np.array([2.0, 2.0, 1.0, 0.2, 0.2, 0.2, 1.0, 1.0, 0.5, 0.3, 0.3, 0.15]),
                   input=np.array([10.0, 10.0, 10.0, 0.4, 0.4, 0.4, 5.0]),
                   rate=np.array([20.0, 20.0, 20.0, 1.0, 1.0, 1.0, 10.0]),
                   prox_state=np.array([5.0, 5.0, 5.0, 0.3, 0.3, 0.3, 1.0, 1.0, 1.0,
                                        0.2, 0.2, 0.2]),
                   prox_input=np.array([10.0, 10.0, 10.0, 0.2, 0.2, 0.2, 2.0]))


@dataclass(frozen=True)
class MPCConfig:
    """Settings of :class:`MPCController`.

    ``first_stage`` (s, the env's control period) then the stages of ``stages`` (s): the
    default predicts 0.1 + 4 x 0.5 + 8 x 1.5 = 14.1 s, enough to plan an approach and a stop,
    fine where the next command is decided and coarse where only the plan's shape matters.
    Each stage is integrated with RK4 substeps of at most ``substep`` seconds.
    """

    stages: tuple = (0.5,) * 4 + (1.5,) * 8
    first_stage: float = 0.1
    substep: float = 0.25
    max_angle_deg: float = 25.0
    #: Surface rate limit used as a constraint (deg/s; the fin servos' rate in the data file).
    fin_rate_deg: float = 100.0
    terminal_steps: int = 60
    weights: Weights = field(default_factory=_default_weights)
    #: Below this horizontal wind (m/s) the heading is free (no heading cost).
    calm: float = 0.3
    #: In calm air, the heading change (deg) after which the terminal weight is turned anew.
    calm_turn: float = 10.0
    #: In calm air, the distance (m) beyond which the heading goal is the station's bearing.
    calm_approach: float = 3.0
    #: Deployable: time constants of the wind low-pass and the disturbance observer, s.
    wind_tau: float = 5.0
    disturbance_tau: float = 4.0
    #: Oracle: estimate, as the deployable does, the NED acceleration that the true airship in
    #: the true mean wind does not explain (the slow part of turbulence and gusts, the
    #: actuators' lags) and plan with it (offset-free); False: plan with the mean wind alone.
    oracle_observer: bool = True
    #: Oracle: the wind it predicts with: ``"mean"`` (the episode's mean wind) or ``"now"``
    #: (the wind at the airship, mean plus turbulence and gust, low-passed over ``wind_tau``
    #: as the deployable low-passes its air-data estimate).
    oracle_wind: str = "now"
    #: Deployable: a new trim when the wind estimate moved by this much (m/s).
    retrim: float = 0.25
    #: Deployable: the grid (m/s) its wind estimate is rounded to for a trim.
    trim_grid: float = 0.05
    #: Deployable: Newton steps of the offset-free target at most.
    target_iterations: int = 8
    #: SQP iterations per control step (real-time iteration: 1) and at an episode's first.
    iterations: int = 1
    iterations_first: int = 1
    solver: str = "piqp"
    solver_settings: dict = field(default_factory=lambda: {
        "eps_abs": 1e-5, "eps_rel": 1e-6, "max_iter": 60, "kkt_solver": "sparse_ldlt"})

    def stage_lengths(self) -> np.ndarray:
        return np.r_[self.first_stage, np.asarray(self.stages, dtype=float)]

    def substeps(self) -> np.ndarray:
        return np.maximum(1, np.ceil(self.stage_lengths() / self.substep - 1e-9)).astype(int)


def riccati_terminal(A, B, Q, R, steps: int) -> np.ndarray:
    """Cost-to-go of ``steps`` steps of discrete LQR from ``P = Q``: the terminal weight.

    A finite recursion instead of the algebraic Riccati equation, because in calm air two
    directions of the hover are not controllable and the algebraic equation has no
    stabilizing solution; the recursion always exists and prices what lies past the horizon.
    """
    P = Q.copy()
    for _ in range(int(steps)):
        BtP = B.T @ P
        K = np.linalg.solve(R + BtP @ B, BtP @ A)
        P = Q + A.T @ P @ (A - B @ K)
        P = 0.5 * (P + P.T)
    return P


def _limits(model: AirshipModel) -> np.ndarray:
    lo, hi = model.action_low, model.action_high
    return np.array([lo[0], hi[0], lo[2], hi[2], hi[3], hi[6]], dtype=float)


def _wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


class _Episode:
    """What the controller keeps for one airship of the batch."""

    def __init__(self) -> None:
        self.qp: StageQP | None = None
        self.X = self.V = self.z = None
        self.v_prev = np.zeros(7)
        self.mu = 0.0
        self.trim_wind = None
        self.x_ref = self.x_goal = self.v_ref = None
        self.calm = False
        # deployable
        self.psi = 0.0
        self.wind = None
        self.dist = np.zeros(3)
        self.x_last = None
        self.u_last = None
        self.steps = 0


class MPCController:
    """Real-time-iteration MPC for station keeping (see the module docstring).

    Parameters
    ----------
    variant : {"oracle", "deployable"}
    model : AirshipModel, optional
        The model the deployable variant plans with (the nominal AS800 by default); the
        oracle builds each episode's from its true parameters with this model's formulation
        and aerodynamics.
    config : MPCConfig, optional
    dt : float
        The env's control period, s.
    """

    #: Memory is per episode and not a fixed-size vector: the closed-loop check does not
    #: linearize this controller.
    memory_names: list[str] = []

    def __init__(self, variant: str = "oracle", model: AirshipModel | None = None,
                 config: MPCConfig | None = None, dt: float = 0.1) -> None:
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
        if config is not None and config.oracle_wind not in ORACLE_WINDS:
            raise ValueError(f"config.oracle_wind must be one of {ORACLE_WINDS}, got "
                             f"{config.oracle_wind!r}")
        self.variant = variant
        self.privileged = variant == "oracle"
        self.name = "mpc-oracle" if self.privileged else "mpc"
        self.model = model if model is not None else AirshipModel(AirshipParams.as800())
        self.config = config if config is not None else MPCConfig()
        self.dt = float(dt)
        if abs(self.config.first_stage - self.dt) > 1e-12:
            self.config = replace(self.config, first_stage=self.dt)
        self.H = self.config.stage_lengths()
        self.nsub = self.config.substeps()
        self.env_kwargs: dict = {}
        self.solve_times: list[float] = []
        self.iterations: list[int] = []
        self.failures = 0
        #: The physical commands of every step (n, 7) before the env's clip, if ``record``.
        self.commands: list[np.ndarray] = []
        self.record = False
        self._episodes: list[_Episode] = []
        self._models: dict = {}
        self._terminal_cache: dict = {}

    # ------------------------------------------------------------------ interface
    def reset(self) -> None:
        """Forget every episode (the next :meth:`act` starts them anew)."""
        self._episodes = []

    def reset_episodes(self, indices) -> None:
        """Forget the episodes of the airships ``indices`` of the batch alone (the next
        :meth:`act` starts them anew, the others keep their plans): for a vector env whose
        sub-environments reset one by one."""
        for i in np.atleast_1d(np.asarray(indices, dtype=int)):
            if 0 <= i < len(self._episodes):
                self._episodes[int(i)] = _Episode()

    def get_memory(self) -> np.ndarray:
        return np.zeros(0)

    def set_memory(self, memory) -> None:
        if np.size(memory):
            raise ValueError("MPCController has no memory vector")

    def act(self, obs, truth: dict | None = None) -> np.ndarray:
        """Normalized actions (n, 7) for a batch of observations (n, obs_dim).

        ``truth`` (the oracle only, given by the evaluation loop): ``state`` (n, 12),
        ``wind_ned`` (n, 3) mean winds, ``current_wind_ned`` (n, 3) the winds at the airships
        (without it the oracle predicts with the mean winds), ``params`` (n AirshipParams),
        ``station`` (3,), ``low``/``high`` the env's physical action bounds.
        """
        o = np.asarray(obs, dtype=np.float64)
        single = o.ndim == 1
        o = np.atleast_2d(o)
        n = o.shape[0]
        if self.privileged and truth is None:
            raise ValueError("the oracle MPC needs truth= (state, wind_ned, params, station)")
        if len(self._episodes) != n:
            self._episodes = [_Episode() for _ in range(n)]
        if self.privileged:
            X0 = np.asarray(truth["state"], dtype=float)
            trim_winds = np.asarray(truth["wind_ned"], dtype=float)  # the mean winds
            winds = trim_winds
            if self.config.oracle_wind == "now":  # without it in truth: the mean wind
                now = np.asarray(truth.get("current_wind_ned", trim_winds), dtype=float)
                winds = np.stack([self._lowpass_wind(ep, now[i])
                                  for i, ep in enumerate(self._episodes)])
            station = np.asarray(truth.get("station", np.zeros(3)), dtype=float)
            models = [self._model_of(p) for p in truth["params"]]
            dists = np.zeros((n, 3))
            if self.config.oracle_observer:
                for i, ep in enumerate(self._episodes):
                    dists[i] = self._observe(ep, X0[i], winds[i], models[i])
            low = np.asarray(truth.get("low", self.model.action_low))
            high = np.asarray(truth.get("high", self.model.action_high))
        else:
            X0, winds, dists = self._estimate(o)
            trim_winds = winds
            station = np.zeros(3)
            models = [self.model] * n
            low, high = self.model.action_low, self.model.action_high
        U = np.zeros((n, 7))
        # 1. references, trims and QPs (new episodes; the deployable's wind moved)
        for i, ep in enumerate(self._episodes):
            self._prepare(ep, models[i], X0[i], trim_winds[i], station)
        # offset-free target: the attitude and inputs at which the estimated disturbance is
        # balanced at the station (the steady state of the trim's linearization), every second
        if not self.privileged or self.config.oracle_observer:
            for i, ep in enumerate(self._episodes):
                ep.steps += 1
                if ep.steps % 10 == 1 and np.any(dists[i]):
                    self._retarget(ep, dists[i], winds[i], models[i])
        # what the QP tracks this step (see _govern)
        for i, ep in enumerate(self._episodes):
            self._govern(ep, X0[i])
        # 2-4. shift, roll out, linearize, solve; more than once (a few SQP iterations) at
        # an episode's first step, where the guess is the trim held from wherever it starts
        first = any(ep.X is None for ep in self._episodes)
        n_iter = self.config.iterations_first if first else self.config.iterations
        PP = np.stack([m.P for m in models])
        LIM = np.stack([_limits(m) for m in models])
        for it in range(max(1, int(n_iter))):
            Xb = np.zeros((n, len(self.H) + 1, 12))
            Vb = np.zeros((n, len(self.H), 7))
            for i, ep in enumerate(self._episodes):
                V = self._shifted(ep) if it == 0 else ep.V.copy()
                m = models[i]
                ok = pred.rollout(X0[i], V, self.H, self.nsub, winds[i], dists[i], m.P,
                                  m._form, m.aero, _limits(m), Xb[i])
                if not ok:
                    V = np.tile(ep.v_ref, (len(self.H), 1))
                    pred.rollout(X0[i], V, self.H, self.nsub, winds[i], dists[i], m.P,
                                 m._form, m.aero, _limits(m), Xb[i])
                Vb[i] = V
            A, B, C = pred.linearize_stages(Xb, Vb, self.H, self.nsub, winds, PP,
                                            self.model._form, self.model.aero, LIM, dists)
            for i, ep in enumerate(self._episodes):
                t0 = time.perf_counter()
                ep.qp.update(X0[i], A[i], B[i], C[i], Vb[i], ep.v_prev, Xb[i])
                z0 = ep.qp.stack(Xb[i], Vb[i])
                z, ok, nit = ep.qp.solve(z0)
                self.solve_times.append(time.perf_counter() - t0)
                self.iterations.append(nit)
                if ok:
                    ep.X, ep.V, _ = ep.qp.split(z)
                    ep.X, ep.V = ep.X.copy(), ep.V.copy()
                else:
                    self.failures += 1
                    ep.X, ep.V = Xb[i], Vb[i]
        for i, ep in enumerate(self._episodes):
            v0 = ep.V[0]
            u, ep.mu = pred.virtual_to_physical(v0, LIM[i], ep.mu)
            ep.v_prev = v0.copy()
            U[i] = u
            ep.u_last = u
            ep.x_last = X0[i].copy()
        if self.record:
            self.commands.append(U.copy())
        a = physical_to_action(np.clip(U, low, high), low, high)
        return a[0] if single else a

    __call__ = act

    # ------------------------------------------------------------------ pieces
    def _model_of(self, params) -> AirshipModel:
        key = id(params)
        m = self._models.get(key)
        if m is None or m.params is not params:
            m = AirshipModel(params, formulation=self.model.formulation,
                             aerodynamics=self.model.aerodynamics)
            self._models[key] = m
        return m

    def _prepare(self, ep: _Episode, model: AirshipModel, x0, wind, station) -> None:
        """Trim, references, terminal cost and the QP of an episode, when it needs them."""
        cfg = self.config
        wh = float(np.hypot(wind[0], wind[1]))
        if ep.qp is not None and (self.privileged or (
                ep.trim_wind is not None and np.linalg.norm(wind - ep.trim_wind) < cfg.retrim)):
            # the reference heading follows the current one in calm air (a new terminal
            # weight, turned to it, when it has moved by more than calm_turn)
            if wh < cfg.calm and abs(_wrap(float(x0[5]) - float(ep.x_ref[5]))) > math.radians(
                    cfg.calm_turn):
                self._set_reference(ep, model, x0, wind, station, new_qp=False)
            return
        self._set_reference(ep, model, x0, wind, station, new_qp=ep.qp is None)

    def _set_reference(self, ep, model, x0, wind, station, new_qp: bool) -> None:
        cfg = self.config
        wh = float(np.hypot(wind[0], wind[1]))
        calm = wh < cfg.calm
        heading = float(x0[5]) if calm else math.atan2(-wind[1], -wind[0])
        # in calm air the trim is solved in the vertical wind alone at heading 0 and turned to
        # the current heading (a breath of wind from behind has no trim at heading 0 for
        # engines that do not reverse); the deployable variant trims on a grid of its wind
        # estimate (cfg.trim_grid m/s), so that a noisy estimate does not solve a new trim at
        # every re-target: its disturbance observer takes up the rest
        wind_seen = np.array(wind, dtype=float)
        wind = wind_seen.copy()
        if calm:
            wind[:2] = 0.0
        if not self.privileged and cfg.trim_grid > 0.0:
            wind = np.round(wind / cfg.trim_grid) * cfg.trim_grid
        key = (id(model.params), round(float(wind[0]), 3), round(float(wind[1]), 3),
               round(float(wind[2]), 3), calm, tuple(np.round(station, 6)))
        cached = self._terminal_cache.get(key)
        if cached is None:
            try:
                trim = trim_station_keeping(model, wind_ned=wind, position=station,
                                            heading=0.0 if calm else heading)
                xt, ut = trim.state.copy(), trim.action.copy()
            except ValueError:  # no trim within the limits: hold attitude level, engines idle
                xt = np.zeros(12)
                xt[:3] = station
                xt[5] = 0.0 if calm else heading
                ut = np.zeros(7)
            vt = pred.physical_to_virtual(ut)
            w = cfg.weights
            h = float(cfg.stages[-1])
            H1 = np.array([h])
            A, B, _ = pred.linearize_stages(np.stack([xt, xt]), vt[None], H1,
                                            np.array([max(1, int(np.ceil(h / cfg.substep)))]),
                                            wind, model.P, model._form, model.aero,
                                            _limits(model))
            Q = np.diag(w.state ** -2.0) * h
            if calm:
                Q[5, 5] = 0.0
            R = np.diag(w.input ** -2.0) * h
            Pt = riccati_terminal(A[0], B[0], Q, R, cfg.terminal_steps)
            cached = (xt, vt, Pt)
            if len(self._terminal_cache) > 4096:
                self._terminal_cache.clear()
            self._terminal_cache[key] = cached
        xt, vt, Pt = cached
        ep.P_term = Pt
        if calm:  # turn the terminal weight's horizontal position block to the heading
            T = np.eye(12)
            c, s_ = math.cos(heading), math.sin(heading)
            T[:2, :2] = [[c, -s_], [s_, c]]
            Pt = T @ Pt @ T.T
        x_ref = xt.copy()
        x_ref[5] = float(x0[5]) + _wrap(heading - float(x0[5]))
        weights = cfg.weights
        ep.calm = calm
        if new_qp or ep.qp is None:
            ep.qp = StageQP(self.H, _limits(model), math.radians(cfg.fin_rate_deg),
                            math.radians(cfg.max_angle_deg), cfg.solver_settings, cfg.solver)
            ep.v_prev = vt.copy()
            ep.V = np.tile(vt, (len(self.H), 1))
            ep.mu = 0.0
        ep.qp.set_cost(x_ref, vt, weights, Pt)
        ep.v_ref = vt
        ep.x_ref = x_ref
        ep.x_goal = None
        ep.trim_wind = wind_seen

    def _retarget(self, ep: _Episode, dist, wind, model: AirshipModel) -> None:
        """References that balance ``dist`` at the station: Newton steps on the velocity and
        rate rows of the prediction model's own right-hand side (plus the disturbance) at the
        target, ``[A_c B_c] [dx; dv] = -f``, solved for roll, pitch and the inputs (weighted
        least norm, the trim's Jacobian). The target is then an equilibrium of the prediction
        to :data:`TARGET_TOL`, so that the plan's steady state has no offset."""
        w = self.config.weights
        m = model
        lim = _limits(m)
        f = np.zeros(12)
        u = np.zeros(7)
        wind = np.asarray(wind, dtype=float)

        def residual(x, v):
            pred._to_physical(v, lim, 0.0, 0.0, u)
            pred.core.rhs(x, u, wind, m.P, m._form, m.aero, f)
            r = f[6:12].copy()
            r[:3] += _dcm(*x[3:6]) @ dist
            return r

        x_ref, v_ref = ep.x_ref.copy(), ep.v_ref.copy()
        r = residual(x_ref, v_ref)
        for _ in range(self.config.target_iterations):
            if np.max(np.abs(r)) < TARGET_TOL:
                break
            Ac, Bc = _continuous_jacobians(m, x_ref, v_ref, wind)
            M = np.hstack([Ac[6:12, 3:5] * w.state[3:5], Bc[6:12] * w.input])
            sol = np.linalg.lstsq(M, -r, rcond=None)[0]
            for step in (1.0, 0.5, 0.25, 0.125, 0.0625):  # backtracking
                x_new = x_ref.copy()
                x_new[3:5] += step * sol[:2] * w.state[3:5]
                v_new = v_ref + step * sol[2:] * w.input
                r_new = residual(x_new, v_new)
                if np.linalg.norm(r_new) < np.linalg.norm(r):
                    break
            else:
                break  # no step shrinks it (a bound, a kink of the thrust map)
            x_ref, v_ref, r = x_new, v_new, r_new
        ep.x_goal = x_ref
        ep.qp.set_input_reference(v_ref)

    def _govern(self, ep: _Episode, x0) -> None:
        """The state reference of this step: the goal (the trim, or the deployable's
        offset-free target) with, in calm air, a heading towards the station while it is more
        than ``calm_approach`` away (engines that do not reverse must face where they go; the
        linearized plan alone does not find the turn-about), else where the airship points."""
        cfg = self.config
        goal = ep.x_goal if ep.x_goal is not None else ep.x_ref
        x_ref = goal.copy()
        if ep.calm:
            d = goal[:2] - x0[:2]
            if float(np.hypot(d[0], d[1])) > cfg.calm_approach:
                bearing = math.atan2(d[1], d[0])
                x_ref[5] = float(x0[5]) + _wrap(bearing - float(x0[5]))
            else:
                x_ref[5] = float(x0[5])
        ep.qp.set_state_reference(x_ref)

    def _shifted(self, ep: _Episode) -> np.ndarray:
        """The last inputs moved on by one control period (held past the horizon)."""
        t = np.r_[0.0, np.cumsum(self.H)]
        idx = np.searchsorted(t, t[:-1] + self.dt, side="right") - 1
        idx = np.clip(idx, 0, len(self.H) - 1)
        return ep.V[idx].copy()

    # ------------------------------------------------------------------ deployable
    def _lowpass_wind(self, ep: _Episode, w_now) -> np.ndarray:
        """``ep``'s wind moved ``dt / wind_tau`` of the way to ``w_now`` (at an episode's first
        step: ``w_now``); the deployable's air-data estimate and the oracle's wind at the
        airship are filtered alike."""
        ep.wind = np.array(w_now, dtype=float) if ep.wind is None else \
            ep.wind + (self.dt / self.config.wind_tau) * (w_now - ep.wind)
        return ep.wind

    def _observe(self, ep: _Episode, x, wind, model: AirshipModel) -> np.ndarray:
        """The disturbance observer, one step: ``ep.dist`` moved by the NED velocity of ``x``
        less the one ``model`` predicts from the last step's state and command in ``wind``
        with the current estimate, over ``disturbance_tau`` (nothing at an episode's first
        step). Returns the estimate (NED, m/s^2)."""
        if ep.x_last is None or ep.u_last is None:
            return ep.dist
        xp = np.zeros((2, 12))
        v = pred.physical_to_virtual(ep.u_last)
        pred.rollout(ep.x_last, v[None], self.H[:1], self.nsub[:1], wind, ep.dist, model.P,
                     model._form, model.aero, _limits(model), xp)
        S_now = _dcm(x[3], x[4], x[5])
        S_pred = _dcm(xp[1, 3], xp[1, 4], xp[1, 5])
        e = S_now.T @ x[6:9] - S_pred.T @ xp[1, 6:9]
        ep.dist = ep.dist + e / self.config.disturbance_tau
        return ep.dist

    def _estimate(self, o: np.ndarray):
        """State (n, 12) in each episode's own frame, mean wind and disturbance estimates."""
        from agents.controllers.lqr.policies import decode_observation

        d = decode_observation(o)
        n = o.shape[0]
        X = np.zeros((n, 12))
        winds = np.zeros((n, 3))
        dists = np.zeros((n, 3))
        for i, ep in enumerate(self._episodes):
            phi, theta = float(d["phi"][i]), float(d["theta"][i])
            p, q, r = d["rates"][i]
            if ep.x_last is not None:  # heading by the Euler kinematics of the gyros
                ep.psi += self.dt * (q * math.sin(phi) + r * math.cos(phi)) / math.cos(theta)
            c, s = math.cos(ep.psi), math.sin(ep.psi)
            Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            X[i, :3] = Rz @ d["pos_h"][i]
            X[i, 3], X[i, 4], X[i, 5] = phi, theta, ep.psi
            X[i, 6:9] = d["R_hb"][i].T @ d["vel_h"][i]
            X[i, 9:12] = (p, q, r)
            winds[i] = self._lowpass_wind(ep, Rz @ d["wind_h"][i])
            # observer: velocity predicted by the nominal model from the last estimate
            dists[i] = self._observe(ep, X[i], ep.wind, self.model)
        return X, winds, dists


def _continuous_jacobians(model: AirshipModel, x, v, wind):
    """``df/dx`` (12 x 12) and ``df/dv`` (12 x 7) of the prediction model at ``(x, v)``: its
    stage Jacobians over 1 ms, ``(A - I) / h`` and ``B / h``."""
    h = 1e-3
    A, B, _ = pred.linearize_stages(np.stack([x, x]), np.asarray(v, dtype=float)[None],
                                    np.array([h]), np.array([1]), wind, model.P, model._form,
                                    model.aero, _limits(model))
    return (A[0] - np.eye(12)) / h, B[0] / h


def _dcm(phi, theta, psi) -> np.ndarray:
    """NED-to-body rotation ``S`` (3 x 3)."""
    from airship_gym.dynamics import core

    return np.asarray(core.dcm_ned_to_body(phi, theta, psi)).reshape(3, 3)
