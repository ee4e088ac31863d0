"""Results across seeds: the trials of a sweep judged per configuration with rliable.

A configuration is everything of a trial but its seed (its point of the sweep's space). Its
score matrix has one row per seed and one column per wind bin of the final suite (``small``:
5 bins of 20 episodes, 0-5 m/s), each entry the TWR5 after 30 s of that seed in that bin; the
bins are the tasks of rliable's stratified bootstrap (runs are resampled within each bin), and
the mean over the bins is the suite's mean. Per configuration the report holds

- the interquartile mean (IQM: the mean of the middle 50 % of all entries, ``scipy``'s
  ``trim_mean(., 0.25)``) and the mean, each with its 95 % stratified bootstrap confidence
  interval (rliable ``get_interval_estimates``, percentile method);
- the fraction of seeds whose policy passes the closed-loop check at every windy point;
- seeds, timesteps, wall time and timesteps/s of the training;

between configurations the probability of improvement ``P(X > Y)`` (rliable: the mean over
bins of ``P(x > y) + P(x = y) / 2`` for a run of each, with its interval), and the
performance profiles (the fraction of runs-and-bins scoring above ``tau``) as a PNG. Everything
is read from the trials' ``results.json`` files (:func:`agents.experiments.sweep.run_trial`), so
:func:`write_report` rebuilds the report from a sweep folder alone.
"""

from __future__ import annotations

import contextlib
import io
import json
import logging
import math
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agents.io import atomic_write_json, atomic_write_text

__all__ = ["load_trials", "config_label", "group_trials", "score_matrix", "iqm",
           "interval_estimates", "probability_of_improvement", "improvement_estimates",
           "plot_performance_profiles", "aggregate", "markdown", "write_report",
           "SUITE_TASKS", "suite_scores", "suite_report", "suite_markdown",
           "write_suite_report"]

#: The score of the report: TWR5 after 30 s on the final suite.
METRIC = "twr5_after30"
#: Pairs of configurations beyond which the probability of improvement is given only
#: against the configuration with the best IQM.
_MAX_ALL_PAIRS = 6


def load_trials(directory: str | Path) -> tuple[list[dict], list[str]]:
    """The ``results.json`` of every trial under ``directory`` (its run folder's, or else
    the copy in its final Tune checkpoint), and the trial folders (holding
    ``attempts.jsonl``) that have none (failed or unfinished), relative names.

    Raises
    ------
    ValueError
        For a ``results.json`` that is not JSON or not of this format.
    """
    from agents.experiments.sweep import RESULTS_FORMAT

    directory = Path(directory)
    found: dict[str, tuple[tuple, dict]] = {}
    done = set()
    for path in sorted(directory.rglob("results.json")):
        try:
            r = json.loads(path.read_text())
        except ValueError as e:
            raise ValueError(f"{path} is not JSON ({e})") from None
        if not isinstance(r, dict) or r.get("format") != RESULTS_FORMAT \
                or not {"seed", "point", "final"} <= set(r):
            raise ValueError(f"{path} is not a format-{RESULTS_FORMAT} trial results file")
        r["path"] = str(path.relative_to(directory))
        # the run folder's copy first, else the newest of Tune's checkpoints that hold it
        rank = (path.parent.name == "run", path.parent.name)
        key = str(r.get("trial_id") or path.parent.parent)
        if key not in found or rank > found[key][0]:
            found[key] = (rank, r)
        done.add(path.parent.parent)
    trials = [r for _, r in found.values()]
    missing = sorted(str(p.parent.relative_to(directory))
                     for p in directory.rglob("attempts.jsonl")
                     if p.parent not in done and not p.parent.name.startswith("checkpoint_"))
    return trials, missing


def config_label(point: Mapping[str, Any]) -> str:
    """A configuration's name: its space values, ``key=value`` in key order."""
    if not point:
        return "base"
    return ", ".join(f"{k}={_fmt_value(point[k])}" for k in sorted(point))


def _fmt_value(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return json.dumps(v) if isinstance(v, (dict, list)) else str(v)


def group_trials(trials: Sequence[dict]) -> dict[str, list[dict]]:
    """Trials by configuration (:func:`config_label`), each list in seed order."""
    groups: dict[str, list[dict]] = {}
    for t in trials:
        groups.setdefault(config_label(t["point"]), []).append(t)
    return {k: sorted(v, key=lambda t: t["seed"]) for k, v in sorted(groups.items())}


def score_matrix(trials: Sequence[dict], metric: str = METRIC) -> np.ndarray:
    """Scores of the trials, (seeds, wind bins) of the final suite.

    Raises
    ------
    ValueError
        When the trials were evaluated on different suites or bins.
    """
    if not trials:
        raise ValueError("score_matrix needs at least one trial")
    suites = {(t["final"]["suite"], len(t["final"]["by_wind_bin"])) for t in trials}
    if len(suites) != 1:
        raise ValueError(f"trials evaluated on different suites or bins: {sorted(suites)}")
    return np.array([[b[metric] for b in t["final"]["by_wind_bin"]] for t in trials],
                    dtype=float)


def iqm(scores: np.ndarray) -> float:
    """Interquartile mean of all entries (rliable's ``aggregate_iqm``)."""
    from rliable import metrics

    return float(metrics.aggregate_iqm(np.asarray(scores, dtype=float)))


@contextlib.contextmanager
def _seeded(seed: int):
    """NumPy's global generator seeded with ``seed`` inside, restored after. rliable's
    stratified bootstraps draw their resampling indices from it (``update_indices`` calls
    ``np.random.choice``), so the ``random_state`` they are given does not fix them."""
    state = np.random.get_state()  # noqa: NPY002
    np.random.seed(int(seed))  # noqa: NPY002
    try:
        yield
    finally:
        np.random.set_state(state)  # noqa: NPY002


@contextlib.contextmanager
def _quiet():
    """rliable logs a line per estimate (the root logger) and arch warns of its own
    random_state argument."""
    before = logging.root.manager.disable
    logging.disable(max(before, logging.INFO))
    try:
        with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
            warnings.simplefilter("ignore", FutureWarning)
            yield
    finally:
        logging.disable(before)


def interval_estimates(score_dict: Mapping[str, np.ndarray], reps: int = 10_000,
                       seed: int = 0) -> dict[str, dict[str, list[float]]]:
    """IQM and mean of each score matrix with their 95 % stratified bootstrap intervals.

    Returns
    -------
    dict
        ``{name: {"iqm": [point, low, high], "mean": [point, low, high]}}``.
    """
    from rliable import library as rly
    from rliable import metrics

    def func(x):
        return np.array([metrics.aggregate_iqm(x), metrics.aggregate_mean(x)])

    with _quiet(), _seeded(seed):
        point, ci = rly.get_interval_estimates(
            {k: np.asarray(v, dtype=float) for k, v in score_dict.items()}, func,
            reps=int(reps), random_state=np.random.RandomState(seed))
    return {k: {"iqm": [float(point[k][0]), float(ci[k][0, 0]), float(ci[k][1, 0])],
                "mean": [float(point[k][1]), float(ci[k][0, 1]), float(ci[k][1, 1])]}
            for k in score_dict}


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> float:
    """``P(X > Y)``: the mean over tasks (columns) of ``P(x > y) + P(x = y) / 2`` for a run
    ``x`` of X and ``y`` of Y (rliable's Mann-Whitney form; 1 when every run of X beats every
    run of Y in every task, 0.5 for identical sets).

    The same number as rliable's ``metrics.probability_of_improvement`` (its Mann-Whitney U
    over ``runs_x * runs_y`` per task), counted by broadcasting: rliable calls
    ``scipy.stats.mannwhitneyu`` once per task, about 1.5 ms a task, which a bootstrap of
    10,000 resamples over 32 tasks and every pair of configurations turns into hours.

    Raises
    ------
    ValueError
        For matrices that are not (runs, tasks) with the same tasks, or hold NaN or inf.
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if x.ndim != 2 or y.ndim != 2 or x.shape[1] != y.shape[1] or not x.size or not y.size:
        raise ValueError(f"x and y must be (runs, tasks) with the same tasks, got {x.shape} "
                         f"and {y.shape}")
    if not (np.isfinite(x).all() and np.isfinite(y).all()):
        raise ValueError("x and y must be finite scores (NaN or inf found)")
    a, b = x[:, None, :], y[None, :, :]
    per_task = (a > b).mean(axis=(0, 1)) + 0.5 * (a == b).mean(axis=(0, 1))
    return float(per_task.mean())


def improvement_estimates(score_dict: Mapping[str, np.ndarray], pairs: Sequence[tuple[str, str]],
                          reps: int = 10_000, seed: int = 0) -> list[dict[str, Any]]:
    """``P(X > Y)`` of each pair with its 95 % stratified bootstrap interval."""
    from rliable import library as rly

    if not pairs:
        return []
    data = {f"{a} > {b}": [np.asarray(score_dict[a], float), np.asarray(score_dict[b], float)]
            for a, b in pairs}
    with _quiet(), _seeded(seed):
        point, ci = rly.get_interval_estimates(
            data, lambda x, y: np.array([probability_of_improvement(x, y)]), reps=int(reps),
            random_state=np.random.RandomState(seed))
    return [{"x": a, "y": b, "probability": float(point[f"{a} > {b}"][0]),
             "ci": [float(ci[f"{a} > {b}"][0, 0]), float(ci[f"{a} > {b}"][1, 0])]}
            for a, b in pairs]


def plot_performance_profiles(score_dict: Mapping[str, np.ndarray], path: str | Path,
                              reps: int = 2000, seed: int = 0) -> Path:
    """The performance profiles (fraction of runs-and-bins with a score above ``tau``, with
    95 % intervals) of each configuration, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rliable import library as rly
    from rliable import plot_utils

    taus = np.linspace(0.0, 1.0, 101)
    with _quiet(), _seeded(seed):  # rliable's profile bootstrap draws from NumPy's global
        profiles, cis = rly.create_performance_profile(
            {k: np.asarray(v, float) for k, v in score_dict.items()}, taus, reps=int(reps))
    fig, ax = plt.subplots(figsize=(7, 4.2))
    colors = dict(zip(profiles, plt.rcParams["axes.prop_cycle"].by_key()["color"] * 10,
                      strict=False))
    plot_utils.plot_performance_profiles(profiles, taus, performance_profile_cis=cis, ax=ax,
                                         colors=colors, xlabel=r"TWR5 after 30 s ($\tau$)",
                                         ylabel=r"fraction of runs and bins $> \tau$")
    ax.legend([plt.Line2D([0], [0], color=colors[k]) for k in profiles], list(profiles),
              fontsize=8, loc="lower left")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _mean(values) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.mean(v)) if v else None


def aggregate(trials: Sequence[dict], reps: int = 10_000, seed: int = 0) -> dict[str, Any]:
    """The report of the trials (module docstring): per configuration and between them."""
    groups = group_trials(trials)
    if not groups:
        raise ValueError("no trial has a results.json: nothing to report")
    scores = {k: score_matrix(v) for k, v in groups.items()}
    shapes = {m.shape[1] for m in scores.values()}
    if len(shapes) != 1:
        raise ValueError("configurations evaluated on different wind bins")
    est = interval_estimates(scores, reps=reps, seed=seed)
    configs = []
    for name, ts in groups.items():
        checks = [t["closed_loop"] for t in ts if t.get("closed_loop") is not None]
        passed = sum(bool(c["windy_all_pass"]) for c in checks)
        m = scores[name]
        configs.append({
            "name": name, "point": ts[0]["point"], "seeds": [t["seed"] for t in ts],
            "runs": len(ts), "suite": ts[0]["final"]["suite"],
            "iqm": est[name]["iqm"], "mean": est[name]["mean"],
            "per_seed": [float(x) for x in m.mean(axis=1)],
            "per_bin": [float(x) for x in m.mean(axis=0)],
            "closed_loop_checked": len(checks), "closed_loop_passed": passed,
            "closed_loop_pass_fraction": passed / len(checks) if checks else None,
            "timesteps": _mean(t["timesteps"] for t in ts),
            "wall_seconds": _mean(t["wall_seconds"] for t in ts),
            "timesteps_per_second": _mean(t["timesteps_per_second"] for t in ts),
            "attempts": int(sum(t.get("attempts", 1) for t in ts))})
    names = list(groups)
    if len(names) <= _MAX_ALL_PAIRS:
        pairs = [(a, b) for i, a in enumerate(names) for b in names[i + 1:]]
    else:
        best = max(configs, key=lambda c: c["iqm"][0])["name"]
        pairs = [(best, b) for b in names if b != best]
    return {"metric": f"{METRIC} on the final suite, tasks = its wind bins",
            "reps": int(reps), "seed": int(seed), "configurations": configs,
            "improvement": improvement_estimates(scores, pairs, reps=reps, seed=seed)}


def _f(v, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:.{digits}f}"


def markdown(report: Mapping[str, Any]) -> str:
    """The report as markdown tables."""
    cs = report["configurations"]
    lines = [f"TWR5 after 30 s on `{cs[0]['suite']}` per configuration: IQM and mean over "
             "seeds and wind bins with 95 % stratified bootstrap intervals "
             f"({report['reps']} resamples); closed-loop check passed at every windy point.",
             "", "| configuration | seeds | IQM [95 % CI] | mean [95 % CI] | closed-loop pass "
             "| timesteps | train time (s) | timesteps/s |",
             "|---|---:|---|---|---:|---:|---:|---:|"]
    for c in cs:
        frac = c["closed_loop_pass_fraction"]
        check = "-" if frac is None else (f"{c['closed_loop_passed']}/"
                                          f"{c['closed_loop_checked']} ({frac:.2f})")
        lines.append(
            f"| {c['name']} | {c['runs']} | {_f(c['iqm'][0])} [{_f(c['iqm'][1])}, "
            f"{_f(c['iqm'][2])}] | {_f(c['mean'][0])} [{_f(c['mean'][1])}, "
            f"{_f(c['mean'][2])}] | {check} | {_f(c['timesteps'], 0)} | "
            f"{_f(c['wall_seconds'], 0)} | {_f(c['timesteps_per_second'], 0)} |")
    lines += ["", "Per seed (mean over bins):", ""]
    for c in cs:
        lines.append(f"- {c['name']}: " + ", ".join(
            f"seed {s} {_f(v)}" for s, v in zip(c["seeds"], c["per_seed"], strict=True)))
    if report["improvement"]:
        lines += ["", "Probability of improvement P(X > Y) [95 % CI]:", "",
                  "| X | Y | P(X > Y) |", "|---|---|---|"]
        for p in report["improvement"]:
            lines.append(f"| {p['x']} | {p['y']} | {_f(p['probability'])} "
                         f"[{_f(p['ci'][0])}, {_f(p['ci'][1])}] |")
    if report.get("missing"):
        lines += ["", "Trials without results (failed or unfinished): "
                  + ", ".join(report["missing"])]
    return "\n".join(lines) + "\n"


def write_report(directory: str | Path, reps: int = 10_000, seed: int = 0) -> dict[str, Any]:
    """Rebuild ``report.json``, ``report.md`` and ``performance_profile.png`` of a sweep
    folder from its trials' ``results.json``; returns the report (with its ``markdown``)."""
    directory = Path(directory)
    trials, missing = load_trials(directory)
    report = aggregate(trials, reps=reps, seed=seed)
    report["missing"] = missing
    scores = {k: score_matrix(v) for k, v in group_trials(trials).items()}
    plot_performance_profiles(scores, directory / "performance_profile.png",
                              reps=min(int(reps), 2000), seed=seed)
    text = markdown(report)
    atomic_write_json(directory / "report.json", report)
    atomic_write_text(directory / "report.md", text)
    return {**report, "markdown": text}


#: The tasks of each suite's score matrix in :func:`suite_report`: the report's key and the
#: label of a task.
SUITE_TASKS = {"small": ("by_wind_bin", "wind bins"), "mismatch": ("by_airship", "airships"),
               "turbulence": ("by_wind_bin", "wind bins")}


def _policy_report(path: Path) -> dict:
    """The first policy's report of an evaluation JSON of ``scripts/evaluate.py``."""
    data = json.loads(path.read_text())
    r = data[0] if isinstance(data, list) else data
    if not isinstance(r, dict) or "summary" not in r:
        raise ValueError(f"{path}: not an evaluation report of scripts/evaluate.py")
    return r


def suite_scores(directory: str | Path, suite: str, metric: str = METRIC
                 ) -> dict[str, tuple[list[int], np.ndarray, list[str]]]:
    """Score matrices of the evaluation reports under ``directory``:
    ``<directory>/<configuration>/seed<k>/<suite>_as_built.json`` (or ``<suite>.json``), one
    per trained seed, as ``scripts/evaluate.py`` writes them (the first policy of each file).

    Returns ``{configuration: (seeds, scores (seeds, tasks), task names)}``, the tasks those of
    :data:`SUITE_TASKS` (wind bins; the airships of ``mismatch``). Configurations without a
    report of ``suite`` are left out.

    Raises
    ------
    ValueError
        For an unknown suite, or seeds of one configuration evaluated on other tasks.
    """
    if suite not in SUITE_TASKS:
        raise ValueError(f"suite must be one of {sorted(SUITE_TASKS)}, got {suite!r}")
    key = SUITE_TASKS[suite][0]
    out = {}
    for cfg in sorted(p for p in Path(directory).iterdir() if p.is_dir()):
        seeds, rows, names = [], [], None
        for run in sorted(cfg.glob("seed*"), key=lambda p: p.name):
            files = [run / f"{suite}_as_built.json", run / f"{suite}.json"]
            path = next((f for f in files if f.is_file()), None)
            if path is None or not run.name[4:].isdigit():
                continue
            r = _policy_report(path)
            tasks = r[key]
            if isinstance(tasks, dict):
                these, row = list(tasks), [tasks[k][metric] for k in tasks]
            else:
                these = [f"{b['wind_low']:g}-{b['wind_high']:g} m/s" for b in tasks]
                row = [b[metric] for b in tasks]
            if names is not None and these != names:
                raise ValueError(f"{path}: other {SUITE_TASKS[suite][1]} than the seeds before")
            names = these
            seeds.append(int(run.name[4:]))
            rows.append(row)
        if rows:
            out[cfg.name] = (seeds, np.array(rows, dtype=float), names)
    return out


def suite_report(directory: str | Path, suites=("small", "mismatch", "turbulence"),
                 reps: int = 10_000, seed: int = 0) -> dict[str, Any]:
    """IQM and mean with 95 % stratified bootstrap intervals per configuration and suite, the
    tasks of :data:`SUITE_TASKS`, from the evaluation reports :func:`suite_scores` reads; and
    the probability of improvement between every two configurations of a suite."""
    out: dict[str, Any] = {"metric": METRIC, "reps": int(reps), "seed": int(seed),
                           "suites": {}}
    for suite in suites:
        data = suite_scores(directory, suite)
        if not data:
            continue
        scores = {k: v[1] for k, v in data.items()}
        if len({m.shape[1] for m in scores.values()}) != 1:
            raise ValueError(f"{suite}: configurations evaluated on other tasks")
        est = interval_estimates(scores, reps=reps, seed=seed)
        names = list(scores)
        pairs = [(a, b) for i, a in enumerate(names) for b in names[i + 1:]]
        out["suites"][suite] = {
            "tasks": SUITE_TASKS[suite][1],
            "configurations": [{
                "name": k, "seeds": data[k][0], "iqm": est[k]["iqm"], "mean": est[k]["mean"],
                "per_seed": [float(x) for x in scores[k].mean(axis=1)],
                "worst_task": [float(scores[k].mean(axis=0).min()),
                               data[k][2][int(np.argmin(scores[k].mean(axis=0)))]]}
                for k in names],
            "improvement": improvement_estimates(scores, pairs, reps=reps, seed=seed)}
    if not out["suites"]:
        raise ValueError(f"no evaluation reports under {directory} "
                         "(<configuration>/seed<k>/<suite>_as_built.json)")
    return out


def suite_markdown(report: Mapping[str, Any]) -> str:
    """:func:`suite_report` as markdown tables."""
    lines = [f"TWR5 after 30 s per configuration and suite: IQM and mean over seeds and tasks "
             f"with 95 % stratified bootstrap intervals ({report['reps']} resamples).", ""]
    for suite, r in report["suites"].items():
        lines += [f"`{suite}` (tasks: its {r['tasks']}):", "",
                  "| configuration | seeds | IQM [95 % CI] | mean [95 % CI] | per seed | "
                  "worst task (mean over seeds) |", "|---|---|---|---|---|---|"]
        for c in r["configurations"]:
            lines.append(
                f"| {c['name']} | {', '.join(map(str, c['seeds']))} | {_f(c['iqm'][0])} "
                f"[{_f(c['iqm'][1])}, {_f(c['iqm'][2])}] | {_f(c['mean'][0])} "
                f"[{_f(c['mean'][1])}, {_f(c['mean'][2])}] | "
                + " / ".join(_f(v) for v in c["per_seed"])
                + f" | {_f(c['worst_task'][0])} ({c['worst_task'][1]}) |")
        for p in r["improvement"]:
            lines.append("")
            lines.append(f"P({p['x']} > {p['y']}) = {_f(p['probability'])} "
                         f"[{_f(p['ci'][0])}, {_f(p['ci'][1])}]")
        lines.append("")
    return "\n".join(lines)


def write_suite_report(directory: str | Path, reps: int = 10_000, seed: int = 0
                       ) -> dict[str, Any]:
    """Rebuild ``report_suites.json`` and ``report_suites.md`` of a folder of evaluation
    reports (:func:`suite_scores`); returns the report (with its ``markdown``)."""
    directory = Path(directory)
    report = suite_report(directory, reps=reps, seed=seed)
    text = suite_markdown(report)
    atomic_write_json(directory / "report_suites.json", report)
    atomic_write_text(directory / "report_suites.md", text)
    return {**report, "markdown": text}
