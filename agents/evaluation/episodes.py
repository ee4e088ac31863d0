"""Evaluation of station-keeping policies on named suites: metrics, JSON and markdown tables.

All episodes of a suite run side by side in one
:class:`~airship_gym.envs.vector.StationKeepingVectorEnv` (sub-environment ``i`` reset with the
suite's seed and wind of episode ``i``), the policy acting on the whole batch at once. Metrics
per episode (``dt`` the control period, ``d`` the distance of the CV to the station, ``e_h``
its horizontal and ``e_v`` its vertical part):

- ``twr2``, ``twr5``: time within 2 m / 5 m of the station as a fraction of the full episode
  length (time after a termination counts as outside); ``*_after30``: the same over t > 30 s;
- ``rms_horizontal``, ``rms_vertical``, ``p95_horizontal``, ``p95_vertical`` (m), over the
  steps flown (over t > 30 s for the ``*_after30`` variants);
- ``thrust_Ns``: the thrust impulse ``sum (T_s + T_p + |T_t|) dt`` (N s), a proxy of the energy
  spent; ``saturated``: fraction of steps with any actuator command at a bound, per actuator in
  ``saturated_by_actuator``; ``action_rate``: RMS change of the normalized command from one
  step to the next (over the seven actuators and the steps flown), which shows actuator oscillation
  that barely moves the airship; ``vectoring_travel``: the vectoring command's travel per second
  of flight (deg/s), what the servo is asked to turn;
- ``terminated``: whether the episode ended early; ``return``: the sum of rewards;
- ``feasibility``: the trim feasibility of the episode's airship in its mean wind
  (:attr:`agents.evaluation.suites.EpisodeSpec.feasibility`: ``"feasible"``, ``"reversible_only"``,
  ``"infeasible"``, or None when not computed).

:func:`evaluate_policy_on_suite` marks every episode with its feasibility and reports, beside
the means over all episodes (``summary``, ``by_wind_bin``: their meaning unchanged), the means
over the cases that have a trim with the env's actuator limits (``feasible``) and the means of
each class (``by_feasibility``), and lists the cases without a trim (``infeasible_cases``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from agents.controllers.base import observation_kwargs
from agents.evaluation.suites import EpisodeSpec, make_suite, wind_bins
from airship_gym.dynamics import ACTION_NAMES

__all__ = ["run_episodes", "evaluate_policy_on_suite", "summarize", "markdown_comparison",
           "oracle_truth", "METRICS"]

#: Summary metrics and their table headings.
METRICS = {
    "twr5_after30": "TWR5 after 30 s", "twr2_after30": "TWR2 after 30 s", "twr5": "TWR5",
    "twr2": "TWR2", "rms_horizontal": "RMS horizontal (m)", "rms_vertical": "RMS vertical (m)",
    "p95_horizontal": "p95 horizontal (m)", "p95_vertical": "p95 vertical (m)",
    "rms_horizontal_after30": "RMS horizontal after 30 s (m)",
    "thrust_Ns": "thrust impulse (N s)", "saturated": "saturated fraction",
    "action_rate": "command change per step (RMS)",
    "vectoring_travel": "vectoring command travel (deg/s)",
    "termination_rate": "termination rate", "mean_return": "mean return",
}


def oracle_truth(venv) -> dict[str, Any]:
    """What an oracle (a controller with ``privileged`` True) is told of every sub-environment
    of ``venv`` (a :class:`~airship_gym.envs.vector.StationKeepingVectorEnv`) before it acts:
    ``state`` (N, 12) the true states, ``wind_ned`` (N, 3) the mean winds, ``current_wind_ned``
    (N, 3) the winds at the airships (mean, turbulence and gust of the next step),
    ``station`` (3,), ``params`` the N airships (``AirshipParams``) and ``low``/``high`` the
    env's physical action bounds: the ``truth=`` of ``policy.act(obs, truth=...)``."""
    model = venv.template.model
    return {"state": venv.states, "wind_ned": venv.winds_ned,
            "current_wind_ned": venv.current_winds_ned,
            "station": np.asarray(venv.template.station, dtype=float),
            "params": [venv._params(i) for i in range(venv.num_envs)],
            "low": model.action_low, "high": model.action_high}


def run_episodes(policy, specs: Sequence[EpisodeSpec], env_kwargs: dict | None = None,
                 max_episode_steps: int | None = None, progress: bool = False,
                 record: bool = False) -> dict[str, Any]:
    """Run one episode per spec; return per-episode metrics (and trajectories if ``record``).

    ``max_episode_steps`` defaults to the registered episode length,
    :data:`airship_gym.envs.MAX_EPISODE_STEPS` (120 s at 10 Hz). The env gets what the policy
    observes (:func:`agents.controllers.base.observation_kwargs`: the integrator of a ``v1`` policy)
    unless ``env_kwargs`` sets it. Returns a dict with
    ``episodes`` (list of metric dicts in spec order) and, with ``record``, ``states``
    (N, T + 1, 12), ``actions`` (N, T, 7, normalized) and ``alive`` (N, T + 1).
    """
    from airship_gym.envs import MAX_EPISODE_STEPS
    from airship_gym.envs.actions import action_to_physical
    from airship_gym.envs.vector import StationKeepingVectorEnv

    if max_episode_steps is None:
        max_episode_steps = MAX_EPISODE_STEPS
    # what the policy observes (the integrator of a v1 policy) unless the caller says otherwise
    env_kwargs = {**observation_kwargs(policy), **dict(env_kwargs or {})}
    n = len(specs)
    venv = StationKeepingVectorEnv(num_envs=n, max_episode_steps=max_episode_steps,
                                   **env_kwargs)
    dt = float(venv.dt)
    model = venv.template.model
    low, high = model.action_low, model.action_high
    station = np.asarray(venv.template.station, dtype=float)
    winds = np.array([s.wind_ned for s in specs], dtype=float)
    options: dict[str, Any] = {"wind_ned": winds}
    if any(s.params is not None for s in specs):
        options["params"] = [s.params if s.params is not None else model.params
                             for s in specs]
    if any(s.turbulence is not None for s in specs):
        options["turbulence"] = [s.turbulence for s in specs]
    if any(s.gust is not None for s in specs):
        options["gusts"] = [s.gust for s in specs]
    obs, _ = venv.reset(seed=[s.seed for s in specs], options=options)
    reset = getattr(policy, "reset", None)
    if reset is not None:  # start of every episode: zero the policy's memory
        reset()
    T = int(max_episode_steps)
    alive = np.ones(n, dtype=bool)
    steps = np.zeros(n, dtype=int)
    in2 = np.zeros(n)
    in5 = np.zeros(n)
    in2_late = np.zeros(n)
    in5_late = np.zeros(n)
    EH = np.full((n, T), np.nan)
    EV = np.full((n, T), np.nan)
    thrust = np.zeros(n)
    sat_any = np.zeros(n)
    sat_each = np.zeros((n, 7))
    ret = np.zeros(n)
    da2 = np.zeros(n)
    n_da = np.zeros(n)
    a_last = None
    u_last = None
    mu_travel = np.zeros(n)
    terminated = np.zeros(n, dtype=bool)
    diverged = np.zeros(n, dtype=bool)
    rec_states = [venv.states] if record else None
    rec_actions = [] if record else None
    rec_alive = [alive.copy()] if record else None
    iterator = range(T)
    if progress:
        from tqdm.auto import tqdm

        iterator = tqdm(iterator, desc=f"{getattr(policy, 'name', 'policy')}: {n} episodes",
                        unit="step", leave=False)
    n_late_steps = max(1, T - int(round(30.0 / dt)))
    privileged = bool(getattr(policy, "privileged", False))
    for k in iterator:
        if privileged:  # an oracle (the MPC's bound) is told the truth of every episode
            a = policy.act(obs, truth=oracle_truth(venv))
        else:
            a = policy.act(obs)
        a = np.clip(np.asarray(a, dtype=np.float64), -1.0, 1.0)
        obs, rew, term, trunc, info = venv.step(a)
        x = venv.states
        live = alive.copy()
        u = action_to_physical(a, low, high)
        err = x[:, :3] - station
        eh = np.hypot(err[:, 0], err[:, 1])
        ev = np.abs(err[:, 2])
        d = np.sqrt(eh**2 + ev**2)
        is_late = (k + 1) * dt > 30.0 + 1e-9
        EH[:, k] = np.where(live, eh, np.nan)
        EV[:, k] = np.where(live, ev, np.nan)
        in2 += live & (d <= 2.0)
        in5 += live & (d <= 5.0)
        if is_late:
            in2_late += live & (d <= 2.0)
            in5_late += live & (d <= 5.0)
        thrust += live * (np.abs(u[:, 0]) + np.abs(u[:, 1]) + np.abs(u[:, 6])) * dt
        at_bound = np.abs(a) >= 1.0 - 1e-6
        sat_each += live[:, None] * at_bound
        sat_any += live & at_bound.any(axis=1)
        if a_last is not None:
            da2 += live * np.mean((a - a_last) ** 2, axis=1)
            n_da += live
            mu_travel += live * np.abs(u[:, 2] - u_last[:, 2])
        a_last = a
        u_last = u
        ret += live * rew
        steps += live
        ended = live & (term | trunc)
        terminated |= live & term
        if "diverged" in info:
            diverged |= live & np.asarray(info["diverged"], dtype=bool)
        alive &= ~ended
        if record:
            rec_states.append(x)
            rec_actions.append(a)
            rec_alive.append(alive.copy())
        if not alive.any():
            break
    venv.close()
    episodes = []
    k_late = int(round(30.0 / dt))
    for i, spec in enumerate(specs):
        eh_i, ev_i = EH[i, :steps[i]], EV[i, :steps[i]]
        late_i = EH[i, k_late:steps[i]] if steps[i] > k_late else np.array([np.nan])
        s = max(1, steps[i])
        episodes.append({
            "index": spec.index, "seed": spec.seed, "wind_speed": spec.wind_speed,
            "airship": spec.airship, "condition": spec.condition,
            "wind_bin": spec.wind_bin, "wind_ned": list(spec.wind_ned), "steps": int(steps[i]),
            "twr2": in2[i] / T, "twr5": in5[i] / T, "twr2_after30": in2_late[i] / n_late_steps,
            "twr5_after30": in5_late[i] / n_late_steps,
            "rms_horizontal": float(np.sqrt(np.mean(eh_i**2))),
            "rms_vertical": float(np.sqrt(np.mean(ev_i**2))),
            "p95_horizontal": float(np.percentile(eh_i, 95)),
            "p95_vertical": float(np.percentile(ev_i, 95)),
            "rms_horizontal_after30": float(np.sqrt(np.mean(late_i**2))),
            "thrust_Ns": float(thrust[i]), "saturated": float(sat_any[i] / s),
            "action_rate": float(np.sqrt(da2[i] / max(1.0, n_da[i]))),
            "vectoring_travel": float(np.degrees(mu_travel[i]) / (s * dt)),
            "saturated_by_actuator": dict(zip(ACTION_NAMES, (sat_each[i] / s).tolist(),
                                              strict=True)),
            "terminated": bool(terminated[i]), "diverged": bool(diverged[i]),
            "return": float(ret[i]), "feasibility": spec.feasibility,
        })
    out: dict[str, Any] = {"episodes": episodes, "dt": dt}
    if record:
        out["states"] = np.stack(rec_states, axis=1)
        out["actions"] = np.stack(rec_actions, axis=1)
        out["alive"] = np.stack(rec_alive, axis=1)
    return out


def summarize(episodes: Sequence[dict]) -> dict[str, float]:
    """Means over episodes of the metrics in :data:`METRICS`."""
    if not episodes:
        return {}
    out = {}
    for k in METRICS:
        if k == "termination_rate":
            out[k] = float(np.mean([e["terminated"] for e in episodes]))
        elif k == "mean_return":
            out[k] = float(np.mean([e["return"] for e in episodes]))
        else:
            vals = np.array([e.get(k, np.nan) for e in episodes], dtype=float)  # old files
            out[k] = float(np.nanmean(vals)) if np.isfinite(vals).any() else float("nan")
    out["episodes"] = len(episodes)
    return out


def evaluate_policy_on_suite(policy, suite: str = "small", env_kwargs: dict | None = None,
                             wind_max: float | None = None, progress: bool = True,
                             envelope: float | None = None, feasibility: bool = True,
                             workers: int = 1) -> dict[str, Any]:
    """Evaluate ``policy`` on a named suite; returns a JSON-ready report.

    ``workers`` > 1 spreads the episodes over that many processes (the policy is pickled to
    each; every episode is reset with its own seed, so the episodes are the same as in one
    process): for a controller whose step costs milliseconds, such as the MPC.

    The report holds ``summary`` (means over all episodes), ``by_wind_bin`` (summary per bin
    with its edges in m/s and as a fraction of the holdable envelope) and ``episodes``. With
    ``feasibility`` (default) each episode is marked with its trim feasibility
    (:func:`agents.evaluation.suites.with_feasibility`) and the report adds ``feasibility`` (the
    env's actuator limits and the count of each class), ``feasible`` (``summary`` and
    ``by_wind_bin`` over the cases with a trim under the env's actuator limits),
    ``by_feasibility`` (summary per class) and ``infeasible_cases`` (index, airship, wind and
    class of every case without such a trim).
    """
    env_kwargs = {**observation_kwargs(policy), **dict(env_kwargs or {})}
    wmax = float(wind_max if wind_max is not None else env_kwargs.get("wind_max", 5.0))
    wv = env_kwargs.get("wind_vertical_max")  # else the env's default, as make_suite's
    specs = (make_suite(suite, wind_max=wmax) if wv is None
             else make_suite(suite, wind_max=wmax, wind_vertical_max=float(wv)))
    limits = env_kwargs.get("actuator_limits")
    if feasibility:
        from agents.evaluation.suites import with_feasibility

        specs = with_feasibility(specs, env_kwargs.get("params"),
                                 randomize=bool(env_kwargs.get("randomize", False)),
                                 progress=progress)
    eps = _run_spread(policy, specs, env_kwargs, progress, workers)
    n_bins = max(s.wind_bin for s in specs) + 1
    edges = wind_bins(wmax, n_bins)
    if envelope is None:
        envelope = _envelope(env_kwargs)
    by_bin = []
    for b in range(n_bins):
        sel = [e for e in eps if e["wind_bin"] == b]
        by_bin.append({"bin": b, "wind_low": float(edges[b]), "wind_high": float(edges[b + 1]),
                       "fraction_of_envelope": [float(edges[b] / envelope),
                                                float(edges[b + 1] / envelope)],
                       **summarize(sel)})
    report = {"policy": getattr(policy, "name", "policy"), "suite": suite, "wind_max": wmax,
              "envelope": float(envelope), "env_kwargs": _jsonable(env_kwargs),
              "summary": summarize(eps), "by_wind_bin": by_bin, "episodes": eps}
    for key, field in (("by_airship", "airship"), ("by_condition", "condition")):
        names = list(dict.fromkeys(e[field] for e in eps))
        if len(names) > 1:
            report[key] = {n: summarize([e for e in eps if e[field] == n]) for n in names}
    if feasibility:
        report.update(_feasibility_report(eps, limits, edges))
    return report


def _run_chunk(policy, specs, env_kwargs) -> list[dict]:
    return run_episodes(policy, specs, env_kwargs=env_kwargs)["episodes"]


def _run_spread(policy, specs, env_kwargs, progress: bool, workers: int) -> list[dict]:
    """Per-episode metrics in spec order, over ``workers`` processes."""
    from airship_gym.util.validation import check_int

    workers = check_int(workers, "workers", low=1)
    if workers == 1 or len(specs) < 2:
        return run_episodes(policy, specs, env_kwargs=env_kwargs, progress=progress)["episodes"]
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    positions = [list(range(i, len(specs), workers)) for i in range(workers)]
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(workers, mp_context=ctx) as pool:
        futures = [pool.submit(_run_chunk, policy, [specs[k] for k in pos], env_kwargs)
                   for pos in positions if pos]
        if progress:
            from tqdm.auto import tqdm

            for f in tqdm(futures, desc=f"{getattr(policy, 'name', 'policy')}: "
                          f"{len(specs)} episodes on {workers} processes", unit="chunk"):
                f.result()
        results = [f.result() for f in futures]
    eps: list = [None] * len(specs)
    for pos, res in zip([p for p in positions if p], results, strict=True):
        for k, e in zip(pos, res, strict=True):
            eps[k] = e
    return eps


def _feasibility_report(eps: Sequence[dict], limits, edges) -> dict[str, Any]:
    """The feasibility keys of a report (see :func:`evaluate_policy_on_suite`)."""
    from agents.evaluation.suites import feasible_under
    from airship_gym.analysis.feasibility import CLASSES

    ok = [feasible_under(e.get("feasibility"), limits) for e in eps]
    feas = [e for e, f in zip(eps, ok, strict=True) if f]
    counts = {c: sum(e.get("feasibility") == c for e in eps) for c in CLASSES}
    counts["unknown"] = sum(e.get("feasibility") is None for e in eps)
    by_bin = []
    for b in range(len(edges) - 1):
        sel = [e for e in feas if e["wind_bin"] == b]
        by_bin.append({"bin": b, "wind_low": float(edges[b]), "wind_high": float(edges[b + 1]),
                       **summarize(sel)})
    out: dict[str, Any] = {
        "feasibility": {"actuator_limits": limits, "counts": counts,
                        "feasible_episodes": len(feas),
                        "infeasible_episodes": sum(f is False for f in ok)},
        "feasible": {"summary": summarize(feas), "by_wind_bin": by_bin},
        "by_feasibility": {c: summarize([e for e in eps if e.get("feasibility") == c])
                           for c in CLASSES if counts[c]},
        "infeasible_cases": [{"index": e["index"], "airship": e["airship"],
                              "condition": e["condition"], "wind_speed": e["wind_speed"],
                              "wind_bin": e["wind_bin"], "wind_ned": e["wind_ned"],
                              "feasibility": e["feasibility"]}
                             for e, f in zip(eps, ok, strict=True) if f is False],
    }
    return out


def _envelope(env_kwargs: dict) -> float:
    """Largest holdable headwind of the env's airship (station-keeping trim), m/s."""
    from airship_gym import AirshipModel
    from airship_gym.analysis import max_holdable_wind

    model = AirshipModel(env_kwargs.get("params"),
                         formulation=env_kwargs.get("formulation", "kirchhoff"))
    return float(max_holdable_wind(model))


def _jsonable(d: dict) -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, (int, float, str, bool, type(None), list, tuple)):
            out[k] = v
        else:
            out[k] = repr(v)
    return out


def _fmt(v) -> str:
    if isinstance(v, float):
        if not np.isfinite(v):
            return "-"
        return f"{v:.3f}" if abs(v) < 100 else f"{v:.0f}"
    return str(v)


def markdown_comparison(reports: Sequence[dict]) -> str:
    """Side-by-side markdown tables (summary, then TWR5 after 30 s and RMS horizontal error per
    wind bin) of several reports on the same suite."""
    if not reports:
        return ""
    names = [r["policy"] for r in reports]
    lines = [f"Suite `{reports[0]['suite']}` ({reports[0]['summary'].get('episodes', 0)} "
             f"episodes, wind 0-{reports[0]['wind_max']:g} m/s, holdable envelope "
             f"{reports[0]['envelope']:.1f} m/s)", "",
             "| metric | " + " | ".join(names) + " |",
             "|---|" + "---:|" * len(names)]
    for k, label in METRICS.items():
        lines.append(f"| {label} | " + " | ".join(_fmt(r["summary"].get(k)) for r in reports)
                     + " |")
    feas = reports[0].get("feasibility")
    if feas is not None:
        c = feas["counts"]
        limits = feas.get("actuator_limits") or "the airship's own"
        lines += ["", f"Trim feasibility (actuator limits: {limits}): {c.get('feasible', 0)} "
                  f"feasible, {c.get('reversible_only', 0)} feasible only with reversible "
                  f"actuators, {c.get('infeasible', 0)} infeasible"
                  + (f", {c['unknown']} unknown" if c.get("unknown") else "")
                  + f"; scored over the {feas['feasible_episodes']} cases with a trim:", "",
                  "| metric (cases with a trim) | " + " | ".join(names) + " |",
                  "|---|" + "---:|" * len(names)]
        for k, label in METRICS.items():
            lines.append(f"| {label} | " + " | ".join(
                _fmt(r.get("feasible", {}).get("summary", {}).get(k)) for r in reports) + " |")
        classes = list(reports[0].get("by_feasibility", {}))
        if len(classes) > 1:
            lines += ["", "Per feasibility class: TWR5 after 30 s / RMS horizontal error after "
                      "30 s (m) / termination rate (episodes)", "",
                      "| class | " + " | ".join(names) + " |", "|---|" + "---:|" * len(names)]
            for cl in classes:
                cells = []
                for r in reports:
                    s = r.get("by_feasibility", {}).get(cl, {})
                    cells.append(f"{_fmt(s.get('twr5_after30'))} / "
                                 f"{_fmt(s.get('rms_horizontal_after30'))} / "
                                 f"{_fmt(s.get('termination_rate'))} ({s.get('episodes', 0)})")
                lines.append(f"| {cl} | " + " | ".join(cells) + " |")
    with_feas = feas is not None
    lines += ["", "Per wind bin: TWR5 after 30 s / RMS horizontal error (m)"
              + (", all cases; then over the cases with a trim" if with_feas else ""), "",
              "| wind (m/s) | fraction of envelope | " + " | ".join(names) + " |",
              "|---|---|" + "---:|" * len(names)]
    for b, row in enumerate(reports[0]["by_wind_bin"]):
        cells = []
        for r in reports:
            s = r["by_wind_bin"][b]
            cell = f"{_fmt(s.get('twr5_after30'))} / {_fmt(s.get('rms_horizontal'))}"
            fb = r.get("feasible", {}).get("by_wind_bin")
            if with_feas and fb:
                f = fb[b]
                cell += (f"; {_fmt(f.get('twr5_after30'))} / {_fmt(f.get('rms_horizontal'))}"
                         f" ({f.get('episodes', 0)})")
            cells.append(cell)
        f0, f1 = row["fraction_of_envelope"]
        lines.append(f"| {row['wind_low']:.1f}-{row['wind_high']:.1f} | {f0:.2f}-{f1:.2f} | "
                     + " | ".join(cells) + " |")
    for key, title in (("by_airship", "airship"), ("by_condition", "condition")):
        if key not in reports[0]:
            continue
        lines += ["", f"Per {title}: TWR5 after 30 s / RMS horizontal error after 30 s (m) / "
                  "termination rate", "",
                  f"| {title} | " + " | ".join(names) + " |", "|---|" + "---:|" * len(names)]
        for n in reports[0][key]:
            cells = []
            for r in reports:
                s = r.get(key, {}).get(n, {})
                cells.append(f"{_fmt(s.get('twr5_after30'))} / "
                             f"{_fmt(s.get('rms_horizontal_after30'))} / "
                             f"{_fmt(s.get('termination_rate'))}")
            lines.append(f"| {n} | " + " | ".join(cells) + " |")
    bad = reports[0].get("infeasible_cases")
    if bad:
        lines += ["", f"Cases without a trim ({len(bad)}; not in the feasible scores):", "",
                  "| episode | airship | condition | wind (m/s) | class |",
                  "|---:|---|---|---:|---|"]
        for c in bad:
            lines.append(f"| {c['index']} | {c['airship']} | {c['condition']} | "
                         f"{c['wind_speed']:.2f} | {c['feasibility']} |")
    return "\n".join(lines) + "\n"
