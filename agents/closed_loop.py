"""The closed-loop pole check: linearize "airship + policy" at its equilibrium in a constant wind.

The loop the environment runs is sampled: with ``z_k = (x_k, a_{k-1})`` (state and the previous
normalized action, which the observation contains),

    o_k = observe(x_k, a_{k-1}),   a_k = pi(o_k),   x_{k+1} = Phi(x_k, u(a_k))

with ``Phi`` the model's RK4 step over ``dt`` (the same compiled function the environments
call), ``u`` the env's map to physical commands and ``pi`` the policy (for PPO: the Gaussian
mean of the ``VecNormalize``-scaled observation, clipped to [-1, 1]). The check

1. finds the closed-loop equilibrium ``z* = (x*, a*)`` (``f(x*, u(a*)) = 0`` and
   ``a* = pi(observe(x*, a*))``): simulate the loop until it settles, then polish with a
   least-squares root finder; reports the residual and the offset from the station;
2. linearizes it: ``dz_{k+1} = M dz_k`` with ``Phi_x, Phi_u`` and ``do/dx, do/da`` by central
   differences of the compiled functions and ``dpi/do`` by torch autograd (by central
   differences for policies without a torch graph, e.g. LQR); the poles are
   ``s = log(mu) / dt`` for the eigenvalues ``mu`` of ``M`` (19 of them: 12 for the airship, 7
   for the one-step action memory);
3. compares them with the open-loop poles at the station-keeping trim for the same wind
   (:func:`airship_gym.analysis.trim_station_keeping`), and with the LQR closed loop;
4. verifies the linearization against small perturbations simulated on the nonlinear loop (1 deg
   of pitch with 0.1 m/s of sway, and a tenth of that: a right Jacobian makes the error shrink).

Pass: every closed-loop pole has ``Re s < 0``, except the heading symmetry of calm air (an
eigenvalue ``mu = 1`` along the rotation of the whole scene about the station, heading and
position offset together; reported as a symmetry); the closed-loop pitch and roll
modes are better damped than the open-loop pendulums; the open-loop neutral modes (position,
heading) are then stable too. Where an actuator sits on a bound at ``z*`` (a clipped action,
engines off) the loop is not differentiable and the linearization says nothing: such winds
are reported as saturated, not passed or failed. Observation entries clipped by
``VecNormalize`` at ``z*`` are reported too, and so is the controllable rank of the
open-loop trim's linearization: below 12 (calm air at neutral buoyancy, where the trim thrust
is zero and no input moves heave and surge) no feedback that is smooth at the equilibrium can
make the wind pass, and the reasons say so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from airship_gym import AirshipModel
from airship_gym.analysis.linearize import controllable_rank, linearize
from airship_gym.analysis.trim import trim_station_keeping
from airship_gym.dynamics import ACTION_NAMES, STATE_NAMES, core
from airship_gym.envs.actions import action_to_physical, physical_to_action
from airship_gym.envs.observation import OBS_DIM, OBS_NAMES, observe64
from airship_gym.simulator import substeps_for

__all__ = ["ClosedLoop", "WindCase", "default_sweep", "check_policy", "discrete_poles_to_s"]

#: A saturated command whose unclipped value lies less than this beyond the bound (normalized
#: units) is "at the edge": the loop is not differentiable there.
EDGE = 0.01
#: Residual norm above which the loop is taken to have no equilibrium (it keeps moving).
NO_EQUILIBRIUM = 1e-5
#: Directions of the sweep: the wind blows *from* this bearing relative to the initial
#: heading (north). The observation is yaw-symmetric, so all directions should agree.
DIRECTIONS = {"headwind": 0.0, "quartering": 45.0, "crosswind": 90.0}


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
    """Continuous-equivalent poles ``log(mu) / dt`` (``mu = 0`` maps to ``-inf``)."""
    mu = np.asarray(mu, dtype=complex)
    out = np.full(mu.shape, -np.inf + 0j)
    nz = np.abs(mu) > 0
    out[nz] = np.log(mu[nz]) / dt
    return out


def _damping(s: np.ndarray) -> np.ndarray:
    wn = np.abs(s)
    return np.where(wn > 1e-12, -s.real / np.maximum(wn, 1e-300), 1.0)


class ClosedLoop:
    """The sampled loop of the environment with a given policy, in a constant wind.

    Parameters
    ----------
    policy
        Has ``act(obs)``; PPO policies also ``normalize`` and ``torch_mean`` (autograd).
    model : AirshipModel
        The env's model (formulation, parameters).
    wind_ned : array_like (3,)
    dt : float
        Control period (the env's, 0.1 s).
    station : array_like (3,)
    """

    def __init__(self, policy, model: AirshipModel, wind_ned, dt: float = 0.1,
                 station=(0.0, 0.0, 0.0)) -> None:
        self.policy = policy
        self.model = model
        self.wind = np.ascontiguousarray(wind_ned, dtype=np.float64)
        self.dt = float(dt)
        self.nsub = substeps_for(self.dt)
        self.station = np.asarray(station, dtype=np.float64)
        self._work = np.empty((5, 12))
        self.low, self.high = model.action_low, model.action_high

    # ------------------------------------------------------------------ pieces
    def obs(self, x, a_prev) -> np.ndarray:
        return observe64(x, self.station, self.wind, a_prev)

    def pi(self, o) -> np.ndarray:
        """Policy action on a float64 observation (clipped to [-1, 1])."""
        return np.clip(np.asarray(self.policy.act(o.astype(np.float32)), dtype=np.float64),
                       -1, 1)

    def phi(self, x, a) -> np.ndarray:
        """One env step of the airship under normalized action ``a``."""
        y = np.array(x, dtype=np.float64)
        u = action_to_physical(a, self.low, self.high)
        core.rk4(y, u, self.wind, self.model.P, self.model._form, self.model.aero, self.dt,
                 self.nsub, self._work)
        return y

    def step(self, z) -> np.ndarray:
        """``z_{k+1}`` from ``z_k = (x_k, a_{k-1})``."""
        x, a_prev = z[:12], z[12:]
        a = self.pi(self.obs(x, a_prev))
        return np.concatenate([self.phi(x, a), a])

    def simulate(self, z0, steps: int) -> np.ndarray:
        """Trajectory of ``z`` (steps + 1, 19)."""
        zs = [np.asarray(z0, dtype=np.float64)]
        for _ in range(steps):
            zs.append(self.step(zs[-1]))
        return np.array(zs)

    # ------------------------------------------------------------------ equilibrium
    def residual(self, z) -> np.ndarray:
        """``[f(x, u(a)) (12), a - pi(o(x, a)) (7)]``."""
        x, a = z[:12], z[12:]
        u = action_to_physical(a, self.low, self.high)
        f = self.model.derivatives(x, u, self.wind)
        return np.concatenate([f, a - self.pi(self.obs(x, a))])

    def equilibrium(self, z0, settle_seconds: float = 300.0) -> dict[str, Any]:
        """Settle from ``z0``, then polish; returns ``z``, residual norms and the offset."""
        steps = int(round(settle_seconds / self.dt))
        traj = self.simulate(z0, steps)
        z_settled = traj[-1]
        drift = float(np.max(np.abs(traj[-11, :12] - z_settled[:12])))
        tail = traj[-min(len(traj), int(round(100.0 / self.dt))):]
        amplitude = float(np.max(np.linalg.norm(tail[:, :3] - tail[:, :3].mean(axis=0),
                                                axis=1)))
        # half the peak-to-peak swing of each command over the same 100 s
        action_amplitude = 0.5 * (tail[:, 12:].max(axis=0) - tail[:, 12:].min(axis=0))
        sol = least_squares(self.residual, z_settled, method="lm", xtol=1e-14, ftol=1e-14,
                            gtol=1e-14, max_nfev=4000)
        z = sol.x
        res_polished = float(np.linalg.norm(self.residual(z)))
        res_settled = float(np.linalg.norm(self.residual(z_settled)))
        if res_polished > res_settled:  # keep the better point
            z, res_polished = z_settled, res_settled
        offset = float(np.linalg.norm(z[:3] - self.station))
        return {"z": z, "residual": res_polished, "residual_settled": res_settled,
                "drift_last_second": drift, "settle_amplitude": amplitude,
                "settle_action_amplitude": action_amplitude.tolist(), "offset": offset,
                "diverged": not np.all(np.isfinite(traj))}

    # ------------------------------------------------------------------ linearization
    def policy_jacobian(self, o) -> np.ndarray:
        """``dpi/do`` (7 x 21) at a float64 observation, including clipping."""
        a_raw = None
        if hasattr(self.policy, "torch_mean") and hasattr(self.policy, "normalize"):
            import torch

            p = self.policy
            if p.obs_mean is not None:
                scale = 1.0 / np.sqrt(p.obs_var + p.epsilon)
                zn = (o - p.obs_mean) * scale
                inside = (np.abs(zn) < p.clip_obs).astype(np.float64)
            else:
                scale = np.ones(OBS_DIM)
                inside = np.ones(OBS_DIM)
            zt = torch.as_tensor(p.normalize(o)).reshape(1, -1)
            Jm = torch.autograd.functional.jacobian(lambda t: p.torch_mean(t)[0], zt)
            Jm = Jm.reshape(7, OBS_DIM).double().numpy()
            with torch.no_grad():
                a_raw = p.torch_mean(zt)[0].double().numpy()
            J = Jm * (scale * inside)[None, :]
        else:
            J = np.empty((7, OBS_DIM))
            for j in range(OBS_DIM):
                h = 1e-6 * max(1.0, abs(o[j]))
                op, om = o.copy(), o.copy()
                op[j] += h
                om[j] -= h
                J[:, j] = (self._pi_raw(op) - self._pi_raw(om)) / (2 * h)
            a_raw = self._pi_raw(o)
        J[np.abs(a_raw) >= 1.0, :] = 0.0  # clipped outputs do not move
        return J

    def raw_action(self, o) -> np.ndarray | None:
        """The policy's command before clipping to [-1, 1] (None if it cannot tell)."""
        p = self.policy
        if hasattr(p, "act_unclipped"):
            return np.asarray(p.act_unclipped(o.astype(np.float32)), dtype=np.float64)
        return None

    def _pi_raw(self, o):
        p = self.policy
        a = p.act_unclipped(o) if hasattr(p, "act_unclipped") else p.act(o)
        return np.asarray(a, dtype=np.float64)

    def jacobian(self, z) -> np.ndarray:
        """``M = dz_{k+1} / dz_k`` (19 x 19) at ``z``."""
        x, a_prev = z[:12], z[12:]
        o = self.obs(x, a_prev)
        a = self.pi(o)

        def cdiff(fun, v, h):
            cols = []
            for j in range(v.size):
                e = np.zeros_like(v)
                e[j] = h * max(1.0, abs(v[j]))
                cols.append((fun(v + e) - fun(v - e)) / (2 * e[j]))
            return np.array(cols).T

        O_x = cdiff(lambda xx: self.obs(xx, a_prev), x, 1e-6)
        O_a = cdiff(lambda aa: self.obs(x, aa), a_prev, 1e-6)
        P_x = cdiff(lambda xx: self.phi(xx, a), x, 1e-6)
        P_u = cdiff(lambda aa: self.phi(x, aa), a, 1e-6)
        J = self.policy_jacobian(o)
        A_x = J @ O_x
        A_a = J @ O_a
        M = np.zeros((19, 19))
        M[:12, :12] = P_x + P_u @ A_x
        M[:12, 12:] = P_u @ A_a
        M[12:, :12] = A_x
        M[12:, 12:] = A_a
        return M


# ----------------------------------------------------------------------------- mode naming
_GROUPS = {"pitch": (4, 10), "roll": (3, 9), "heading": (5, 11), "surge": (0, 6),
           "sway": (1, 7), "heave": (2, 8)}
_WEIGHTS = np.array([0.1, 0.1, 0.1, 1, 1, 1, 0.2, 0.2, 0.2, 1, 1, 1])


def _group_of(vec: np.ndarray) -> str:
    """Dominant degree of freedom of the airship part of an eigenvector."""
    w = np.abs(vec[:12]) * _WEIGHTS
    scores = {k: w[list(v)].sum() for k, v in _GROUPS.items()}
    if np.abs(vec[:12]).sum() < 1e-9 * max(1.0, np.abs(vec).sum()):
        return "actuator memory"
    return max(scores, key=scores.get)


def _mode_rows(s: np.ndarray, vecs: np.ndarray) -> list[dict]:
    rows = []
    for k in range(len(s)):
        sk = s[k]
        wn = float(abs(sk)) if np.isfinite(sk.real) else float("inf")
        rows.append({"s": [float(sk.real), float(sk.imag)], "wn": wn,
                     "zeta": float(_damping(np.array([sk]))[0]) if np.isfinite(wn) else 1.0,
                     "dof": _group_of(vecs[:, k]), "oscillatory": bool(abs(sk.imag) > 1e-6)})
    return rows


def _open_loop(model: AirshipModel, wind) -> dict[str, Any]:
    tr = trim_station_keeping(model, wind)
    A, B = linearize(model, tr.state, tr.action, wind)
    ev, vec = np.linalg.eig(A)
    rows = _mode_rows(ev, vec)
    return {"trim_state": tr.state, "trim_action": tr.action, "saturated": list(tr.saturated),
            "poles": ev, "modes": rows, "controllable_rank": controllable_rank(A, B)}


def _pendulum_damping(rows: list[dict], dof: str) -> float | None:
    """Damping ratio of the least damped mode dominated by ``dof`` (None if none)."""
    z = [r["zeta"] for r in rows if r["dof"] == dof]
    return min(z) if z else None


def analyse_loop(loop: ClosedLoop, z0, settle_seconds: float = 300.0,
                 verify_seconds: float = 20.0) -> dict[str, Any]:
    """Equilibrium, poles and linearization check of one closed loop."""
    eq = loop.equilibrium(z0, settle_seconds)
    z = eq["z"]
    M = loop.jacobian(z)
    mu, vecs = np.linalg.eig(M)
    s = discrete_poles_to_s(mu, loop.dt)
    x, a = z[:12], z[12:]
    o = loop.obs(x, a)
    raw = loop.raw_action(o)
    saturated = [ACTION_NAMES[i] for i in range(7) if abs(a[i]) >= 1.0 - 1e-6]
    # On a bound with margin, the clip is locally constant and the loop smooth; at the edge
    # (raw command within EDGE of the bound, or unknown) it is not differentiable.
    edge = [ACTION_NAMES[i] for i in range(7) if abs(a[i]) >= 1.0 - 1e-6
            and (raw is None or abs(raw[i]) - 1.0 < EDGE)]
    clipped_obs = []
    p = loop.policy
    if getattr(p, "obs_mean", None) is not None:
        zn = (o - p.obs_mean) / np.sqrt(p.obs_var + p.epsilon)
        clipped_obs = [OBS_NAMES[i] for i in np.flatnonzero(np.abs(zn) >= p.clip_obs)]
    # linear prediction against the nonlinear loop: 1 deg pitch, 0.1 m/s sway, and a tenth of
    # that (where the Jacobian is right, the error of the linear prediction shrinks with it)
    n = int(round(verify_seconds / loop.dt))
    errs = []
    for scale in (1.0, 0.1):
        dz = np.zeros(19)
        dz[4] = math.radians(1.0) * scale
        dz[7] = 0.1 * scale
        nonlin = loop.simulate(z + dz, n) - z
        lin = [dz]
        for _ in range(n):
            lin.append(M @ lin[-1])
        lin = np.array(lin)
        errs.append(float(np.sqrt(np.mean((nonlin[:, :12] - lin[:, :12]) ** 2))
                          / max(1e-12, np.sqrt(np.mean(lin[:, :12] ** 2)))))
    err = errs[0]
    return {"z": z, "equilibrium": {k: v for k, v in eq.items() if k != "z"},
            "mu": mu, "s": s, "modes": _mode_rows(s, vecs), "saturated": saturated,
            "saturated_at_edge": edge,
            "raw_action": None if raw is None else raw.tolist(),
            "clipped_observations": clipped_obs, "linearization_rms_error": err,
            "linearization_rms_error_tenth": errs[1],
            "eigvecs": vecs}


def _rotation_generator(z: np.ndarray, station) -> np.ndarray:
    """Tangent of turning the whole scene about the vertical through the station: position
    ``(N, E) -> (-(E - E_s), N - N_s)``, heading ``+1``; body-axis quantities and the action
    memory do not change. In calm air this is an exact neutral direction of the loop."""
    g = np.zeros(19)
    g[0] = -(z[1] - station[1])
    g[1] = z[0] - station[0]
    g[5] = 1.0
    return g / np.linalg.norm(g)


def _verdict(case: WindCase, cl: dict, ol: dict, station=(0.0, 0.0, 0.0),
             sym_tol: float = 1e-6) -> dict[str, Any]:
    s, mu, vecs = cl["s"], cl["mu"], cl["eigvecs"]
    symmetric = []
    unstable = []
    g = _rotation_generator(cl["z"], station)
    for k in range(len(mu)):
        if abs(mu[k] - 1.0) < sym_tol and case.speed == 0.0:
            v = vecs[:, k] / np.linalg.norm(vecs[:, k])
            if abs(np.vdot(g, v)) >= 0.99:
                symmetric.append(k)
                continue
        if not (s[k].real < 0):
            unstable.append(k)
    rows = cl["modes"]
    keep = [r for i, r in enumerate(rows) if i not in symmetric]
    max_real = max(r["s"][0] for r in keep)
    min_zeta = min(r["zeta"] for r in keep)
    reasons = []
    ok = True
    if unstable:
        ok = False
        reasons.append(f"{len(unstable)} pole(s) with Re s >= 0")
    for dof in ("pitch", "roll"):
        z_ol = _pendulum_damping(ol["modes"], dof)
        z_cl = _pendulum_damping(keep, dof)
        if z_ol is not None and z_cl is not None and not z_cl > z_ol:
            ok = False
            reasons.append(f"{dof} damping {z_cl:.3f} not above open loop {z_ol:.3f}")
    status = "pass" if ok else "fail"
    held = [n for n in cl["saturated"] if n not in cl["saturated_at_edge"]]
    if held:
        reasons.append("held on a bound with margin (locally constant, the linearization "
                       "holds): " + ", ".join(held))
    if cl["saturated_at_edge"]:
        status = "saturated"
        reasons.append("actuator(s) at the edge of a bound at the equilibrium: "
                       + ", ".join(cl["saturated_at_edge"]) + " (the linearization says nothing)")
    if cl["equilibrium"]["residual"] > NO_EQUILIBRIUM:
        status = "no equilibrium"
        eq = cl["equilibrium"]
        swing = np.asarray(eq["settle_action_amplitude"])
        k = int(np.argmax(swing))
        reasons.append(f"the loop does not settle: residual {eq['residual']:.1e}, still moving "
                       f"{eq['settle_amplitude']:.2f} m about its mean over the last 100 s, "
                       f"commands swinging by up to +/-{swing[k]:.3f} ({ACTION_NAMES[k]})")
    if symmetric:
        reasons.append("heading symmetry of calm air: one pole at s = 0 (turning the scene "
                       "about the station)")
    n = len(ol["trim_state"])
    if ol["controllable_rank"] < n:
        reasons.append(f"the open-loop trim has {n - ol['controllable_rank']} directions no "
                       f"input moves (controllable rank {ol['controllable_rank']} of {n}"
                       + (", trim on " + ", ".join(ol["saturated"]) if ol["saturated"] else "")
                       + "): no feedback smooth there can make this wind pass")
    return {"status": status, "max_real": float(max_real), "min_zeta": float(min_zeta),
            "symmetry_poles": len(symmetric), "reasons": reasons}


def check_policy(policy, cases: list[WindCase] | None = None, model: AirshipModel | None = None,
                 lqr=None, dt: float = 0.1, settle_seconds: float = 300.0,
                 progress: bool = False) -> dict[str, Any]:
    """Run the closed-loop pole check of ``policy`` (and of ``lqr``, if given) over ``cases``.

    Returns a JSON-ready report: per wind the open-loop trim poles, the closed-loop poles of
    the policy and of the LQR (``s``, natural frequency, damping, dominant degree of freedom),
    the equilibrium offset and residual, saturated actuators, clipped observations, the
    linearization error against the nonlinear loop, and the verdict with its reasons.
    """
    model = model or AirshipModel()
    cases = cases if cases is not None else default_sweep()
    out = []
    it = cases
    if progress:
        from tqdm.auto import tqdm

        it = tqdm(cases, desc="closed-loop check", unit="wind")
    for case in it:
        wind = np.array(case.wind_ned, dtype=float)
        ol = _open_loop(model, wind)
        a0 = physical_to_action(ol["trim_action"], model.action_low, model.action_high)
        z0 = np.concatenate([ol["trim_state"], a0])
        entry = {"speed": case.speed, "direction": case.direction, "wind_ned": list(wind),
                 "open_loop": {"poles": _cplx(ol["poles"]), "modes": ol["modes"],
                               "trim_saturated": ol["saturated"],
                               "controllable_rank": ol["controllable_rank"],
                               "trim_action": ol["trim_action"].tolist()}}
        for name, pol in (("policy", policy), ("lqr", lqr)):
            if pol is None:
                continue
            loop = ClosedLoop(pol, model, wind, dt=dt)
            cl = analyse_loop(loop, z0, settle_seconds)
            v = _verdict(case, cl, ol)
            entry[name] = {"poles": _cplx(cl["s"]), "modes": cl["modes"],
                           "equilibrium_state": cl["z"][:12].tolist(),
                           "equilibrium_action": cl["z"][12:].tolist(),
                           **cl["equilibrium"], "saturated": cl["saturated"],
                           "saturated_at_edge": cl["saturated_at_edge"],
                           "raw_action": cl["raw_action"],
                           "clipped_observations": cl["clipped_observations"],
                           "linearization_rms_error": cl["linearization_rms_error"],
                           "linearization_rms_error_tenth": cl["linearization_rms_error_tenth"],
                           **v}
        out.append(entry)
    statuses = [e["policy"]["status"] for e in out]
    return {"policy": getattr(policy, "name", "policy"), "dt": dt, "cases": out,
            "state_names": list(STATE_NAMES), "summary": {
                "passed": statuses.count("pass"), "failed": statuses.count("fail"),
                "saturated": statuses.count("saturated"),
                "no_equilibrium": statuses.count("no equilibrium"), "winds": len(out),
                "all_pass": all(s in ("pass", "saturated") for s in statuses)
                and statuses.count("pass") > 0}}


def _cplx(v) -> list[list[float]]:
    v = np.asarray(v, dtype=complex)
    return [[float(c.real) if np.isfinite(c.real) else -1e9, float(c.imag)] for c in v]


def summary_table(report: dict) -> str:
    """Markdown table: one row per wind."""
    lines = ["| wind | status | max Re s (1/s) | min damping | offset (m) | residual | "
             "lin. error (tenth) | LQR max Re s | notes |",
             "|---|---|---:|---:|---:|---:|---:|---:|---|"]
    for e in report["cases"]:
        p = e["policy"]
        lq = e.get("lqr")
        lines.append(
            f"| {e['direction']} {e['speed']:g} m/s | {p['status']} | {p['max_real']:.3f} | "
            f"{p['min_zeta']:.3f} | {p['offset']:.2f} | {p['residual']:.1e} | "
            f"{p['linearization_rms_error']:.1e} ({p['linearization_rms_error_tenth']:.1e}) | "
            f"{'-' if lq is None else format(lq['max_real'], '.3f')} | "
            f"{'; '.join(p['reasons']) or '-'} |")
    s = report["summary"]
    lines.append("")
    lines.append(f"{s['passed']} pass, {s['failed']} fail, {s['saturated']} saturated, "
                 f"{s.get('no_equilibrium', 0)} without equilibrium, of {s['winds']} winds.")
    return "\n".join(lines) + "\n"


def plot_pole_maps(report: dict, path, window=(-2.0, 0.8, 3.2)) -> None:
    """Pole maps: one row per wind direction, columns open loop / policy / LQR, markers
    coloured by wind speed (calm air in every row). Upper half plane, zoomed to
    ``Re s in [window[0], window[1]]``, ``Im s <= window[2]``; poles outside are counted."""
    from airship_gym.plotting import atomic_savefig, pyplot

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
                P = np.array(e[key]["poles"])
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
