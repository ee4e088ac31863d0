"""The closed-loop pole check: the equilibrium of a loop (:mod:`agents.closed_loop.loop`), its
poles and modes, the pass rule and the margins, per wind of a sweep.

The method and the pass rule are described in :mod:`agents.closed_loop.loop` (and
``docs/closed-loop.md``); the constants of the rule are below.
"""

from __future__ import annotations

import contextlib
import math
import sys
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg

from agents.controllers.base import Linearizable, observation_kwargs
from airship_gym import AirshipModel
from airship_gym.analysis.linearize import controllable_rank, linearize
from airship_gym.analysis.trim import trim_station_keeping
from airship_gym.dynamics import ACTION_NAMES, STATE_NAMES
from airship_gym.envs.actions import action_to_physical
from airship_gym.envs.observation import OBS_NAMES

from .loop import (
    AIRSHIP_DOFS,
    N_ACT,
    SETTLE_SECONDS,
    ClosedLoop,
    LoopBlocks,
    env_loop_class,
    loop_matrix,
)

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


def _damping(s: np.ndarray) -> np.ndarray:
    wn = np.abs(s)
    return np.where(wn > 1e-12, -s.real / np.maximum(wn, 1e-300), 1.0)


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
    if isinstance(p, Linearizable):  # the entries the controller sees clipped
        names = getattr(loop, "obs_names", OBS_NAMES)
        clipped_obs = [names[i] for i in p.clipped_inputs(o)]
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
        A second controller checked alike (e.g. :class:`agents.controllers.lqr.policies.LQRPolicy`).
    dt, settle_seconds : float
        Control period; settling time before the polish.
    progress : bool
    loop_class : type, optional
        :class:`ClosedLoop` or a subclass with plant-side states. None: the loop of the
        policy's own training env (:func:`agents.closed_loop.loop.env_loop_class` of its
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
