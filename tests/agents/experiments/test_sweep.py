"""Sweeps on Ray Tune and the report across seeds (agents/experiments/sweep.py,
agents/experiments/aggregate.py).

The aggregates are checked against numbers derived by hand; the sweeps run tiny trainings
(4 airships, 256 timesteps per rollout, a few thousand timesteps) on a local Ray, with a
worker killed mid-run, and on a two-node Ray cluster started here that loses a node.
"""

from __future__ import annotations

import contextlib
import copy
import importlib.util
import json
import math
import os
import re
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from agents.experiments import aggregate as agg
from agents.experiments.sweep import RESULTS_FORMAT, load_sweep, run_sweep, trial_hyperparams
from tests.helpers import ROOT


def _has(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


#: Ray runs the sweeps; the reports across seeds need rliable; reading and checking a sweep
#: file needs neither: each test skips only for what it uses.
needs_ray = pytest.mark.skipif(not _has("ray"), reason="needs Ray (pip install 'ray[tune]')")
needs_rliable = pytest.mark.skipif(not _has("rliable"), reason="needs rliable")

#: A tiny sweep: 4 airships, rollouts of 256 timesteps, checkpoints every 2 rollouts.
TINY = {
    "set": {"n_envs": 4, "n_steps": 64, "batch_size": 128, "n_epochs": 1},
    "space": {"smoothness_coef": {"grid": [1.0]}},
    "seeds": [1],
    "timesteps": 2048,
    "checkpoint_every": 512,
    "eval_every": 1024,
    "evaluation": {"suite": "smoke"},
    "closed_loop": {"wind_max": 1.0, "step": 1.0, "settle": 20.0, "directions": ["headwind"]},
    "max_failures": 2,
    "name": "tiny",
}


def tiny(**changes) -> dict:
    out = copy.deepcopy(TINY)
    out.update(changes)
    return out


# ----------------------------------------------------------------------------- aggregates
@needs_rliable
def test_iqm_of_known_sets():
    # 8 runs of one task: the middle 50 % are 3, 4, 5, 6
    assert agg.iqm(np.arange(1.0, 9.0)[:, None]) == pytest.approx(4.5, abs=1e-12)
    # 4 seeds x 5 bins holding 0..19: trim 5 of 20 at each end, the mean of 5..14
    assert agg.iqm(np.arange(20.0).reshape(4, 5)) == pytest.approx(9.5, abs=1e-12)
    # an outlier moves the mean, not the IQM: 0, 1, 1, 1, 1, 1, 1, 100 -> middle four ones
    assert agg.iqm(np.array([[0.0], [1], [1], [1], [1], [1], [1], [100]])) == 1.0


def test_probability_of_improvement_by_hand():
    x = np.array([[0.9, 0.8], [0.95, 0.85]])
    y = x - 0.5
    assert agg.probability_of_improvement(x, y) == 1.0  # every run of x beats every run of y
    assert agg.probability_of_improvement(y, x) == 0.0
    assert agg.probability_of_improvement(x, x.copy()) == 0.5  # identical sets
    # one task: 3 > 2, 3 < 4, 5 > 2, 5 > 4 -> 3 of 4
    assert agg.probability_of_improvement(np.array([[3.0], [5.0]]),
                                          np.array([[2.0], [4.0]])) == 0.75
    # a tie counts a half: (1/2 + 1) / 2
    assert agg.probability_of_improvement(np.array([[2.0]]),
                                          np.array([[2.0], [1.0]])) == 0.75
    with pytest.raises(ValueError, match="same tasks"):
        agg.probability_of_improvement(np.ones((2, 2)), np.ones((2, 3)))


@needs_rliable
def test_probability_of_improvement_is_rliables_mann_whitney_form():
    """The broadcast count equals rliable's per-task Mann-Whitney U over runs_x * runs_y, on
    matrices with ties (scores rounded to 0.1), identical sets and one run."""
    from rliable import metrics

    rng = np.random.default_rng(7)
    for _ in range(60):
        n, m, tasks = rng.integers(1, 6), rng.integers(1, 6), rng.integers(1, 33)
        x = np.round(rng.uniform(0, 1, (n, tasks)), 1)
        y = x.copy() if rng.uniform() < 0.2 else np.round(rng.uniform(0, 1, (m, tasks)), 1)
        assert agg.probability_of_improvement(x, y) == pytest.approx(
            metrics.probability_of_improvement(x, y), abs=1e-12)
    with pytest.raises(ValueError, match="finite"):
        agg.probability_of_improvement(np.array([[np.nan]]), np.ones((2, 1)))
    with pytest.raises(ValueError, match="same tasks"):
        agg.probability_of_improvement(np.ones((0, 2)), np.ones((2, 2)))


@needs_rliable
def test_the_intervals_are_seeded_with_0_by_default():
    """The reports' default seed is 0: the defaults reproduce seed 0's intervals exactly and
    seed 1 gives others."""
    rng = np.random.default_rng(4)
    scores = {"a": rng.uniform(0.5, 1.0, (4, 5)), "b": rng.uniform(0.4, 0.9, (4, 5))}
    assert agg.interval_estimates(scores, reps=200) == \
        agg.interval_estimates(scores, reps=200, seed=0)
    assert agg.interval_estimates(scores, reps=200) != \
        agg.interval_estimates(scores, reps=200, seed=1)
    pairs = [("a", "b")]
    assert agg.improvement_estimates(scores, pairs, reps=200) == \
        agg.improvement_estimates(scores, pairs, reps=200, seed=0)
    assert agg.improvement_estimates(scores, pairs, reps=200) != \
        agg.improvement_estimates(scores, pairs, reps=200, seed=1)


@needs_rliable
def test_stratified_intervals():
    # every seed scores the same in each bin: a stratified bootstrap (runs resampled within
    # each bin) reproduces the matrix, so both intervals collapse onto the point
    flat = np.tile([0.2, 0.4, 0.6, 0.8, 1.0], (5, 1))
    # spread seeds: the interval holds the point and lies within the data's range
    rng = np.random.default_rng(0)
    spread = rng.uniform(0.5, 1.0, (6, 5))
    est = agg.interval_estimates({"flat": flat, "spread": spread}, reps=500)
    for key in ("iqm", "mean"):
        p, lo, hi = est["flat"][key]
        assert p == pytest.approx(0.6) and lo == pytest.approx(0.6) and hi == pytest.approx(0.6)
    p, lo, hi = est["spread"]["mean"]
    assert p == pytest.approx(spread.mean())
    assert 0.5 <= lo < p < hi <= 1.0
    p, lo, hi = est["spread"]["iqm"]
    assert p == pytest.approx(agg.iqm(spread)) and lo < p < hi
    poi = agg.improvement_estimates({"a": spread + 2.0, "b": spread}, [("a", "b")], reps=200)
    assert poi == [{"x": "a", "y": "b", "probability": 1.0, "ci": [1.0, 1.0]}]


@needs_rliable
def test_intervals_are_the_same_for_the_same_seed_and_leave_numpy_as_it_was():
    """rliable resamples from NumPy's global generator whatever ``random_state`` it is given:
    the estimates seed it for the call and restore it, so the same ``seed`` gives the same
    intervals, another seed others, and the caller's random stream is untouched."""
    spread = np.random.default_rng(1).uniform(0.5, 1.0, (5, 5))
    np.random.seed(123)  # noqa: NPY002
    before = np.random.get_state()[1].copy()  # noqa: NPY002
    a = agg.interval_estimates({"s": spread}, reps=300, seed=0)
    b = agg.interval_estimates({"s": spread}, reps=300, seed=0)
    c = agg.interval_estimates({"s": spread}, reps=300, seed=1)
    pa = agg.improvement_estimates({"x": spread, "y": spread[::-1] * 0.9}, [("x", "y")],
                                   reps=300, seed=0)
    pb = agg.improvement_estimates({"x": spread, "y": spread[::-1] * 0.9}, [("x", "y")],
                                   reps=300, seed=0)
    assert a == b and a != c and pa == pb
    # an interval that brackets its estimate: lower end below upper end, both in [0, 1]
    lo, hi = pa[0]["ci"]
    assert 0.0 <= lo < pa[0]["probability"] < hi <= 1.0
    np.testing.assert_array_equal(np.random.get_state()[1], before)  # noqa: NPY002


def _fake_trial(root: Path, name: str, seed: int, point: dict, bins: list[float],
                windy_pass: bool) -> None:
    run = root / "tune" / name / "run"
    run.mkdir(parents=True)
    (root / "tune" / name / "attempts.jsonl").write_text('{"pid": 1}\n')
    results = {"format": RESULTS_FORMAT, "seed": seed, "point": point, "timesteps": 1000,
               "wall_seconds": 10.0, "timesteps_per_second": 100.0, "attempts": 1,
               "final": {"suite": "small", "summary": {"twr5_after30": float(np.mean(bins))},
                         "by_wind_bin": [{"bin": b, "twr5_after30": v}
                                         for b, v in enumerate(bins)]},
               "closed_loop": {"windy_points": 15, "windy_passed": 15 if windy_pass else 14,
                               "windy_all_pass": windy_pass}}
    (run / "results.json").write_text(json.dumps(results))


def _eval_file(path: Path, policy: str, bins=None, airships=None) -> None:
    """An evaluation report in scripts/evaluate.py's layout (one policy)."""
    r = {"policy": policy, "suite": "x", "summary": {"twr5_after30": 0.0}}
    if bins is not None:
        r["by_wind_bin"] = [{"wind_low": float(i), "wind_high": float(i + 1),
                             "twr5_after30": v} for i, v in enumerate(bins)]
    if airships is not None:
        r["by_airship"] = {k: {"twr5_after30": v} for k, v in airships.items()}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps([r]))


@needs_rliable
def test_suite_report_across_seeds_by_hand(tmp_path):
    """Per configuration and suite: the IQM of the seeds-by-tasks matrix (the trimmed mean of
    the middle half), its mean, the per-seed means, the task worst on average, and P(X > Y)
    = 1 where every run of X beats every run of Y on every task."""
    a = {1: [0.2, 0.4, 0.6, 0.8], 2: [0.3, 0.5, 0.7, 0.9]}
    b = {1: [0.1, 0.1, 0.1, 0.1], 3: [0.0, 0.0, 0.0, 0.1]}
    for cfg, seeds in (("a", a), ("b", b)):
        for k, row in seeds.items():
            _eval_file(tmp_path / cfg / f"seed{k}" / "small_as_built.json", cfg, bins=row)
            _eval_file(tmp_path / cfg / f"seed{k}" / "mismatch_as_built.json", cfg,
                       airships={"heavy": row[0], "light": row[3]})
    (tmp_path / "a" / "notes").mkdir()  # not a seed folder: ignored
    rep = agg.write_suite_report(tmp_path, reps=500)
    small = {c["name"]: c for c in rep["suites"]["small"]["configurations"]}
    # a's 8 scores sorted: 0.2 0.3 0.4 0.5 0.6 0.7 0.8 0.9; the middle half 0.4-0.7
    assert small["a"]["iqm"][0] == pytest.approx(0.55)
    assert small["a"]["mean"][0] == pytest.approx(0.55)
    assert small["a"]["per_seed"] == pytest.approx([0.5, 0.6])
    assert small["a"]["seeds"] == [1, 2] and small["b"]["seeds"] == [1, 3]
    assert small["a"]["worst_task"] == [pytest.approx(0.25), "0-1 m/s"]
    assert small["a"]["iqm"][1] <= 0.55 <= small["a"]["iqm"][2]
    (imp,) = rep["suites"]["small"]["improvement"]
    assert (imp["x"], imp["y"], imp["probability"]) == ("a", "b", 1.0)
    mism = {c["name"]: c for c in rep["suites"]["mismatch"]["configurations"]}
    assert mism["b"]["worst_task"] == [pytest.approx(0.05), "heavy"]
    assert "turbulence" not in rep["suites"]
    assert (tmp_path / "report_suites.md").read_text().startswith("TWR5 after 30 s")
    assert json.loads((tmp_path / "report_suites.json").read_text())["reps"] == 500
    _eval_file(tmp_path / "b" / "seed4" / "small_as_built.json", "b", bins=[0.1, 0.2, 0.3])
    with pytest.raises(ValueError, match="other wind bins"):
        agg.suite_scores(tmp_path, "small")
    with pytest.raises(ValueError, match="suite must be one of"):
        agg.suite_scores(tmp_path, "full")


@needs_rliable
def test_report_from_files_alone(tmp_path):
    # configuration A: seeds 1-3, B: seeds 1-3 a constant 0.1 lower in every bin
    a = [[0.9, 1.0, 0.95, 0.8, 0.7], [0.85, 0.99, 0.9, 0.9, 0.6], [1.0, 1.0, 0.8, 0.75, 0.65]]
    for i, bins in enumerate(a):
        _fake_trial(tmp_path, f"a{i}", i + 1, {"smoothness_coef": 1.0}, bins, i != 2)
        _fake_trial(tmp_path, f"b{i}", i + 1, {"smoothness_coef": 0.0},
                    [v - 0.1 for v in bins], False)
    (tmp_path / "tune" / "c0").mkdir()  # a trial that never finished
    (tmp_path / "tune" / "c0" / "attempts.jsonl").write_text('{"pid": 2}\n')
    report = agg.write_report(tmp_path, reps=300)
    on_disk = json.loads((tmp_path / "report.json").read_text())
    assert on_disk["configurations"] == report["configurations"]
    assert (tmp_path / "performance_profile.png").stat().st_size > 10_000
    assert (tmp_path / "report.md").read_text() == report["markdown"]
    by = {c["name"]: c for c in report["configurations"]}
    ca, cb = by["smoothness_coef=1"], by["smoothness_coef=0"]
    m = np.array(a)
    assert ca["mean"][0] == pytest.approx(m.mean())
    # IQM of 15 entries: trim int(0.25 * 15) = 3 at each end, the mean of the middle 9
    assert ca["iqm"][0] == pytest.approx(np.sort(m.ravel())[3:12].mean())
    assert cb["iqm"][0] == pytest.approx(ca["iqm"][0] - 0.1)
    assert ca["per_seed"] == pytest.approx(m.mean(axis=1).tolist())
    assert ca["per_bin"] == pytest.approx(m.mean(axis=0).tolist())
    assert ca["seeds"] == [1, 2, 3] and ca["runs"] == 3
    assert (ca["closed_loop_passed"], ca["closed_loop_pass_fraction"]) == (2, pytest.approx(2 / 3))
    assert cb["closed_loop_pass_fraction"] == 0.0
    (poi,) = report["improvement"]  # configurations in name order: 0 before 1
    assert (poi["x"], poi["y"]) == ("smoothness_coef=0", "smoothness_coef=1")
    # per bin, B's run beats A's run only where B's value exceeds A's: computed by hand
    want = np.mean([np.mean([[(y > x) + 0.5 * (y == x) for x in m[:, j]]
                             for y in m[:, j] - 0.1]) for j in range(5)])
    assert poi["probability"] == pytest.approx(want)
    assert report["missing"] == ["tune/c0"]
    assert "| smoothness_coef=1 | 3 |" in report["markdown"] and "2/3 (0.67)" in report["markdown"]
    # the bootstrap is seeded: by default with 0, so a rebuilt report is the same report
    again = agg.write_report(tmp_path, reps=300, seed=0)
    other = agg.write_report(tmp_path, reps=300, seed=1)
    assert again["markdown"] == report["markdown"]
    intervals = [(c["iqm"], c["mean"]) for c in report["configurations"]]  # [point, lo, hi]
    assert [(c["iqm"], c["mean"]) for c in again["configurations"]] == intervals
    assert [(c["iqm"], c["mean"]) for c in other["configurations"]] != intervals


@needs_rliable
def test_the_pass_fraction_counts_the_checked_seeds_of_its_own_configuration(tmp_path):
    """A configuration of four seeds, three checked (two pass) and one without a check, beside
    another of two checked seeds that all pass: 2 of 3 (not of 4, nor of the six checked
    trials), and 2 of 2."""
    for i, ok in enumerate((True, True, False, None)):
        _fake_trial(tmp_path, f"a{i}", i + 1, {"gamma": 0.99}, [0.5] * 5, bool(ok))
        if ok is None:  # this seed's closed-loop check was off
            f = tmp_path / "tune" / f"a{i}" / "run" / "results.json"
            r = json.loads(f.read_text())
            r["closed_loop"] = None
            f.write_text(json.dumps(r))
    for i in range(2):
        _fake_trial(tmp_path, f"b{i}", i + 1, {"gamma": 0.9}, [0.4] * 5, True)
    by = {c["name"]: c for c in agg.write_report(tmp_path, reps=100)["configurations"]}
    a, b = by["gamma=0.99"], by["gamma=0.9"]
    assert (a["runs"], a["closed_loop_checked"], a["closed_loop_passed"]) == (4, 3, 2)
    assert a["closed_loop_pass_fraction"] == 2 / 3
    assert (b["closed_loop_checked"], b["closed_loop_passed"]) == (2, 2)
    assert b["closed_loop_pass_fraction"] == 1.0
    md = agg.markdown(agg.aggregate(agg.load_trials(tmp_path)[0], reps=100))
    assert "| gamma=0.99 | 4 |" in md and "| 2/3 (0.67) |" in md and "| 2/2 (1.00) |" in md


# ----------------------------------------------------------------------------- validation
@pytest.mark.parametrize("changes, match", [
    ({"epochs": 3}, "unknown key 'epochs'"),
    ({"space": {}}, "space is {}"),
    ({"space": {"smoothness_coef": {"grid": []}}}, "space.smoothness_coef.grid"),
    ({"space": {"smoothness_coef": {"between": [0, 1]}}}, "space.smoothness_coef"),
    ({"space": {"learning_rate": {"loguniform": [0.0, 1e-3]}}}, "loguniform"),
    ({"space": {"n_layers": {"grid": [2]}}}, "space key 'n_layers' is not a hyperparameter"),
    ({"space": {"env_kwargs.windmax": {"grid": [2]}}}, "'windmax' is not an entry of env_kwargs"),
    ({"space": {"env_kwargs.wind_max": {"grid": [5.0, 40.0]}}}, "env_kwargs.wind_max=40.0"),
    ({"space": {"n_envs": {"grid": [4, 3]}}}, "n_envs=3: batch_size must divide"),
    ({"set": {"gama": 0.9}}, "base: unknown hyperparameters \\['gama'\\]"),
    ({"resources": {"cpu": -1}}, "resources.cpu is -1"),
    ({"resources": {"cpu": 0}}, "resources.cpu is 0"),
    ({"resources": {"cpu": 1, "gpu": -1}}, "resources.gpu is -1"),
    ({"resources": {"cpus": 1}}, "unknown key resources.cpus"),
    ({"seeds": []}, "seeds is \\[\\]"),
    ({"seeds": [1, 1]}, "distinct seeds"),
    ({"timesteps": -5}, "timesteps is -5"),
    ({"metric": "score"}, "metric is 'score'"),
    ({"scheduler": {"name": "hyperband"}}, "scheduler.name is 'hyperband'"),
    ({"search": "optuna"}, "space.smoothness_coef.*with search optuna"),
    ({"closed_loop": {"wind_max": 1.0, "step": 2.0}}, "closed_loop.step is 2.0"),
    ({"evaluation": {"suite": "huge"}}, "evaluation.suite is 'huge'"),
])
def test_bad_sweep_files_refused_before_any_trial(tmp_path, changes, match):
    import sys

    with pytest.raises(ValueError, match=match):
        run_sweep(tiny(**changes), tmp_path / "out")
    assert not (tmp_path / "out").exists()  # nothing written, no Ray started
    assert "ray" not in sys.modules or not sys.modules["ray"].is_initialized()


@pytest.mark.parametrize("changes, key", [
    ({"timesteps": 0}, "timesteps"), ({"num_samples": 0}, "num_samples"),
    ({"checkpoint_every": 0}, "checkpoint_every"), ({"max_concurrent": 0}, "max_concurrent"),
    ({"scheduler": {"name": "asha", "grace_period": 0}}, "scheduler.grace_period"),
    ({"timesteps": "0"}, "timesteps"), ({"checkpoint_every": 0.0}, "checkpoint_every")])
def test_a_zero_count_is_refused_where_the_count_must_be_positive(changes, key):
    """A count of trials, timesteps or checkpoints must be > 0 (0 as a number, a float or a
    string); ``max_failures`` may be 0 (no retry) and ``eval_every`` 0 (no evaluation
    during training: read as null)."""
    with pytest.raises(ValueError, match=rf"{re.escape(key)} is .*allowed: a whole number > 0"):
        load_sweep(tiny(**changes))
    spec = load_sweep(tiny(max_failures=0, eval_every=0))
    assert (spec.max_failures, spec.eval_every) == (0, None)
    assert load_sweep(tiny(num_samples=1, max_concurrent=1)).max_concurrent == 1


def test_sweep_file_reads_as_the_block(tmp_path):
    path = tmp_path / "s.yml"
    path.write_text("space:\n  env_kwargs.wind_max: {choice: [3.0, 4.0]}\n"
                    "  learning_rate: {loguniform: [1.0e-4, 1.0e-3]}\nseeds: [3]\n"
                    "search: optuna\nnum_samples: 4\nmetric: final_rms_horizontal\n")
    spec = load_sweep(path)
    assert spec.name == "s" and spec.mode == "min" and spec.resources == {"cpu": 1.0}
    from agents.training.hyperparams import load_hyperparams

    hp = trial_hyperparams(spec, {"env_kwargs.wind_max": 3.0, "learning_rate": 2e-4})
    want = load_hyperparams(overrides={"learning_rate": 2e-4, "env_kwargs": {"wind_max": 3.0}})
    assert hp == want and hp["env_kwargs"] == {"wind_max": 3.0}
    assert load_sweep(tiny()).timesteps == 2048


@needs_rliable
def test_script_refuses_a_bad_file_and_rebuilds_a_report(tmp_path, capsys, script):
    import yaml

    script = script("sweep")
    bad = tmp_path / "bad.yml"
    bad.write_text(yaml.safe_dump(tiny(resources={"cpu": -2})))
    with pytest.raises(SystemExit) as e:
        script.main(["run", str(bad), "--out", str(tmp_path / "out")])
    assert e.value.code == 2 and "resources.cpu is -2" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
    for i, v in enumerate([0.5, 0.7]):
        _fake_trial(tmp_path / "rep", f"t{i}", i + 1, {"gamma": 0.99}, [v] * 5, True)
    assert script.main(["report", str(tmp_path / "rep"), "--reps", "200"]) == 0
    report = json.loads((tmp_path / "rep" / "report.json").read_text())
    (c,) = report["configurations"]
    assert c["mean"][0] == pytest.approx(0.6) and c["closed_loop_pass_fraction"] == 1.0
    assert "| gamma=0.99 | 2 | 0.600 [0.500, 0.700]" in capsys.readouterr().out


def test_shipped_sweep_files():
    root = ROOT / "agents" / "experiments" / "sweeps"
    smooth = load_sweep(root / "smoothness.yml")
    assert smooth.space == {"smoothness_coef": {"grid": [1.0, 0.0]}}
    assert smooth.seeds == [1, 2, 3, 4, 5] and smooth.timesteps is None
    assert smooth.base["n_timesteps"] == 2e7 and smooth.evaluation["suite"] == "small"
    fast = load_sweep(root / "fast.yml")
    assert (fast.search, fast.metric, fast.mode, fast.timesteps) == (
        "optuna", "final_twr5_after30", "max", 7_000_000)


def test_windy_summary_counts_the_windy_points_and_their_passes():
    """Calm air (speed 0) is left out of the count (no smooth policy has an equilibrium there)
    and kept in the statuses; all pass only when every windy point passes and there is one."""
    from agents.experiments.sweep import windy_summary

    def case(direction, speed, status):
        return {"direction": direction, "speed": speed, "policy": {"status": status}}

    rep = {"cases": [case("calm", 0.0, "fail"), case("headwind", 1.0, "pass"),
                     case("headwind", 2.5, "pass"), case("crosswind", 1.0, "no equilibrium")]}
    assert windy_summary(rep) == {
        "windy_points": 3, "windy_passed": 2, "windy_all_pass": False,
        "statuses": {"calm 0": "fail", "headwind 1": "pass", "headwind 2.5": "pass",
                     "crosswind 1": "no equilibrium"}}
    rep["cases"][3]["policy"]["status"] = "pass"
    s = windy_summary(rep)
    assert (s["windy_points"], s["windy_passed"], s["windy_all_pass"]) == (3, 3, True)
    calm = windy_summary({"cases": [case("calm", 0.0, "pass")]})
    assert (calm["windy_points"], calm["windy_all_pass"]) == (0, False)  # nothing windy checked


@needs_ray
def test_param_space_maps_each_kind_to_its_tune_domain():
    """The seeds become a grid (a single seed a constant), ``grid`` a grid search, ``choice``
    a categorical, ``uniform`` and ``loguniform`` their ranges with the file's bounds."""
    from ray.tune.search.sample import Categorical, Float

    from agents.experiments.sweep import param_space

    spec = load_sweep(tiny(seeds=[1, 2, 3], space={
        "smoothness_coef": {"grid": [1.0, 0.0]}, "gamma": {"choice": [0.98, 0.99]},
        "gae_lambda": {"uniform": [0.9, 0.95]}, "learning_rate": {"loguniform": [1e-4, 1e-3]}}))
    ps = param_space(spec)
    assert set(ps) == {"seed", "smoothness_coef", "gamma", "gae_lambda", "learning_rate"}
    assert ps["seed"] == {"grid_search": [1, 2, 3]}
    assert ps["smoothness_coef"] == {"grid_search": [1.0, 0.0]}
    assert isinstance(ps["gamma"], Categorical) and ps["gamma"].categories == [0.98, 0.99]
    u, lg = ps["gae_lambda"], ps["learning_rate"]
    assert isinstance(u, Float) and (u.lower, u.upper) == (0.9, 0.95)
    assert type(u.get_sampler()).__name__ == "_Uniform"
    assert isinstance(lg, Float) and (lg.lower, lg.upper) == (1e-4, 1e-3)
    assert type(lg.get_sampler()).__name__ == "_LogUniform"
    draws = np.array([lg.sample() for _ in range(400)])
    assert draws.min() >= 1e-4 and draws.max() <= 1e-3
    # log-uniform: half of the draws below the geometric mean sqrt(1e-4 1e-3)
    assert abs(np.mean(draws < math.sqrt(1e-7)) - 0.5) < 4.5 * math.sqrt(0.25 / 400)
    assert param_space(load_sweep(tiny()))["seed"] == 1  # one seed: a constant


# ----------------------------------------------------------------------------- Ray
@pytest.fixture(scope="class")
def local_ray():
    """One local Ray of 2 CPUs for the tests of a class."""
    import ray

    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def _trial_dirs(out: Path) -> list[Path]:
    return sorted(p.parent for p in (out / "tune").glob("*/attempts.jsonl"))


def _session() -> tuple[Path, set]:
    """The running Ray's session folder and the experiments' artifact folders in it now."""
    import ray

    session = Path(ray._private.worker._global_node.get_session_dir_path())
    return session, set(session.glob("artifacts/*"))


def _live_trial_dirs(out: Path, session: tuple[Path, set]) -> list[Path]:
    """The trial folders of the experiment started after ``session`` was taken as the trials
    write them: Ray's copies in its session (synced to ``out`` only from time to time)."""
    root, before = session
    return sorted(p.parent for p in root.glob("artifacts/*/tune/driver_artifacts/*/attempts.jsonl")
                  if p.parents[3] not in before)


def _attempts(trial: Path) -> list[dict]:
    return [json.loads(x) for x in (trial / "attempts.jsonl").read_text().splitlines()]


def _check_run_folder(trial: Path, timesteps: int, attempts: int) -> dict:
    run = trial / "run"
    for name in ("config.yml", "model.zip", "vecnormalize.pkl", "metrics.json",
                 "evaluations.jsonl", "checkpoints/latest.json", "eval_smoke.json",
                 "closed_loop.json"):
        assert (run / name).is_file(), name
    r = json.loads((run / "results.json").read_text())
    metrics = json.loads((run / "metrics.json").read_text())
    assert r["timesteps"] == r["total_timesteps"] == metrics["timesteps"] == timesteps
    assert r["attempts"] == attempts == len(_attempts(trial))
    # the final suite's bins hold equal episodes: their mean is the suite's
    final = json.loads((run / "eval_smoke.json").read_text())
    assert r["final"]["summary"] == final["summary"] and final["summary"]["episodes"] == 10
    assert np.mean([b["twr5_after30"] for b in r["final"]["by_wind_bin"]]) == pytest.approx(
        final["summary"]["twr5_after30"])
    assert r["closed_loop"]["windy_points"] == 1
    assert set(r["closed_loop"]["statuses"]) == {"calm 0", "headwind 1"}
    # the trial's own evaluations during training: at 1024 and 2048 timesteps
    assert [e["timesteps"] for e in r["evaluations"]][:2] == [1024, 2048]
    return r


@needs_ray
@needs_rliable
@pytest.mark.usefixtures("local_ray")
class TestLocalRay:
    def test_tiny_sweep_reports(self, tmp_path):
        _tiny_sweep_reports(tmp_path)

    @pytest.mark.slow  # polls the trial's files every 20 ms to kill its worker
    def test_killed_worker_is_retried_from_its_checkpoint(self, tmp_path):
        _killed_worker_is_retried(tmp_path)

    def test_a_trial_larger_than_every_node_is_refused(self, tmp_path):
        with pytest.raises(ValueError, match=r"resources.cpu 3 per trial exceeds the largest "
                                             r"node of the Ray cluster \(2 CPUs\)"):
            run_sweep(tiny(resources={"cpu": 3}), tmp_path / "out")
        assert not (tmp_path / "out").exists()


def _tiny_sweep_reports(tmp_path):
    from ray.tune import ExperimentAnalysis

    out = tmp_path / "sweep"
    run_sweep(tiny(space={"smoothness_coef": {"grid": [1.0, 0.0]}}), out, verbose=0)
    trials = _trial_dirs(out)
    assert len(trials) == 2
    coefs = set()
    for trial in trials:
        r = _check_run_folder(trial, 2048, attempts=1)
        import yaml

        cfg = yaml.safe_load((trial / "run" / "config.yml").read_text())
        assert cfg["hyperparams"]["smoothness_coef"] == r["point"]["smoothness_coef"]
        assert cfg["seed"] == 1 and cfg["hyperparams"]["n_envs"] == 4
        coefs.add(r["point"]["smoothness_coef"])
    assert coefs == {0.0, 1.0}
    # Tune saw each checkpoint set and evaluation as it came, then the final scores
    ea = ExperimentAnalysis(str(out / "tune"))
    for trial in ea.trials:
        df = ea.trial_dataframes[trial.trial_id]
        ts = df["timesteps"].tolist()
        assert ts == sorted(ts) and ts[-1] == 2048
        ck = [int(x) for x in df["checkpoint_timesteps"].dropna()]
        assert ck[0] == 512 and ck[-1] == 2048 and all(c % 512 == 0 for c in ck)
        r = json.loads((Path(trial.path) / "run" / "results.json").read_text())
        assert df["final_twr5_after30"].dropna().iloc[-1] == r["final"]["summary"][
            "twr5_after30"]
        assert trial.checkpoint is not None  # the final set and results, copied by Tune
        names = {p.name for p in Path(trial.checkpoint.path).iterdir()}
        assert names == {"config.yml", "ckpt_0000002048.zip", "vecnormalize_0000002048.pkl",
                         "state_0000002048.pkl", "manifest_0000002048.json", "results.json",
                         "metrics.json", "model.zip", "vecnormalize.pkl", "eval_smoke.json",
                         "closed_loop.json", "attempts.jsonl"}
    # a retry on a node without the run folder starts from Tune's copy: the same set
    from agents.controllers.ppo.run import find_checkpoint
    from agents.experiments.sweep import _restore_from_tune

    elsewhere = tmp_path / "elsewhere"
    assert _restore_from_tune(elsewhere, trial.checkpoint) == 2048
    restored, skipped = find_checkpoint(elsewhere)
    original, _ = find_checkpoint(Path(trial.path) / "run")
    assert skipped == [] and restored == original
    assert (elsewhere / "config.yml").read_text() == (
        Path(trial.path) / "run" / "config.yml").read_text()
    assert _restore_from_tune(elsewhere, trial.checkpoint) is None  # already there
    report = agg.write_report(out, reps=200)
    assert [c["name"] for c in report["configurations"]] == ["smoothness_coef=0",
                                                              "smoothness_coef=1"]
    assert len(report["improvement"]) == 1 and report["missing"] == []
    assert (out / "report.md").is_file() and (out / "performance_profile.png").is_file()


def _kill_after_first_checkpoint(out: Path, session, killed: list,
                                 stop: threading.Event) -> None:
    """SIGKILL the worker of the first trial once its run folder holds a checkpoint set."""
    while not stop.is_set():
        for trial in _live_trial_dirs(out, session):
            if list((trial / "run" / "checkpoints").glob("manifest_*.json")):
                pid = _attempts(trial)[0]["pid"]
                os.kill(pid, signal.SIGKILL)
                killed.append((out / "tune" / trial.name, pid))
                return
        time.sleep(0.02)


def _killed_worker_is_retried(tmp_path):
    from agents.training.train import train

    out = tmp_path / "sweep"
    spec = tiny(timesteps=6144, eval_every=None, checkpoint_every=512, closed_loop=False)
    killed, stop = [], threading.Event()
    watcher = threading.Thread(target=_kill_after_first_checkpoint,
                               args=(out, _session(), killed, stop))
    watcher.start()
    try:
        run_sweep(spec, out, verbose=0)
    finally:
        stop.set()
        watcher.join()
    assert len(killed) == 1
    trial, pid = killed[0]
    r = json.loads((trial / "run" / "results.json").read_text())
    assert r["timesteps"] == 6144 and r["attempts"] == 2
    first, second = _attempts(trial)
    assert first["pid"] == pid and second["pid"] != pid
    segments = r["segments"]  # the second attempt continued from a checkpoint, not from 0
    assert len(segments) == 2 and segments[0]["from"] == 0
    assert 0 < segments[1]["from"] == segments[0]["to"] < 6144 and segments[1]["to"] == 6144
    assert segments[1]["from"] % 512 == 0
    # and ends where the uninterrupted training of the same block and seed ends
    ref = train(tmp_path / "ref", trial_hyperparams(load_sweep(spec), r["point"]), seed=1,
                total_timesteps=6144, checkpoint_every=10**9, eval_every=None,
                progress_bar=False, env_id=load_sweep(spec).env_id)
    assert r["n_updates"] == ref.n_updates
    from stable_baselines3 import PPO

    a = PPO.load(trial / "run" / "model.zip", device="cpu").policy.state_dict()
    b = PPO.load(tmp_path / "ref" / "model.zip", device="cpu").policy.state_dict()
    for k in a:
        assert np.array_equal(a[k].numpy(), b[k].numpy()), k


@needs_ray
@needs_rliable
@pytest.mark.slow  # a two-node cluster; polls every 50 ms to remove a node mid-trial
def test_two_node_cluster_loses_a_node(tmp_path):
    import ray
    from ray.cluster_utils import Cluster

    fast = {"health_check_initial_delay_ms": 0, "health_check_period_ms": 500,
            "health_check_failure_threshold": 2}
    cluster = Cluster(initialize_head=True, head_node_args={
        "num_cpus": 1, "include_dashboard": False, "_system_config": fast})
    worker = cluster.add_node(num_cpus=1)
    cluster.wait_for_nodes()
    out = tmp_path / "sweep"
    removed, stop = [], threading.Event()

    def remove_worker_node() -> None:
        # once the trial on the second node has a checkpoint, that node goes (the trial on
        # the head may be done by then on a loaded machine: it need not be training still)
        while not stop.is_set():
            on_worker = [t for t in _live_trial_dirs(out, session)
                         if _attempts(t) and _attempts(t)[0]["node_id"] == worker.node_id]
            if any(list((t / "run" / "checkpoints").glob("manifest_*.json"))
                   for t in on_worker):
                cluster.remove_node(worker, allow_graceful=False)
                removed.append(worker.node_id)
                return
            time.sleep(0.05)

    head_id = cluster.head_node.node_id
    root = Path(cluster.head_node.get_session_dir_path())
    session = (root, set(root.glob("artifacts/*")))
    watcher = threading.Thread(target=remove_worker_node)
    watcher.start()
    try:
        run_sweep(tiny(seeds=[1, 2], timesteps=6144, checkpoint_every=512, eval_every=None,
                       closed_loop=False), out, address=cluster.address, verbose=0)
        assert not ray.is_initialized()  # run_sweep joined the cluster and left it
    finally:
        stop.set()
        watcher.join()
        cluster.shutdown()
    assert removed == [worker.node_id]
    report = agg.write_report(out, reps=200)  # from the storage folder alone
    (config,) = report["configurations"]
    assert config["seeds"] == [1, 2] and config["timesteps"] == 6144
    trials = _trial_dirs(out)
    firsts = {_attempts(t)[0]["node_id"] for t in trials}
    assert firsts == {worker.node_id, head_id}  # one trial on each node
    for t in trials:
        att = _attempts(t)
        r = json.loads((t / "run" / "results.json").read_text())
        assert r["timesteps"] == 6144
        if att[0]["node_id"] == worker.node_id:  # retried on the node that is left
            assert len(att) == 2 and att[1]["node_id"] == head_id
            assert r["segments"][1]["from"] > 0
        else:
            assert len(att) == 1


@needs_rliable
@pytest.mark.parametrize("n_configs, n_pairs", [(6, 15), (7, 6)])
def test_up_to_six_configurations_compare_every_pair_beyond_against_the_best(tmp_path, n_configs,
                                                                             n_pairs):
    """Six configurations: all 15 pairs; seven: the best (highest IQM) against the 6 others."""
    for c in range(n_configs):
        for s in (1, 2):
            bins = [0.5 + 0.05 * c + 0.01 * s + 0.001 * b for b in range(5)]
            _fake_trial(tmp_path, f"c{c}s{s}", s, {"smoothness_coef": float(c)}, bins, False)
    trials, _ = agg.load_trials(tmp_path)
    report = agg.aggregate(trials, reps=100)
    pairs = [(p["x"], p["y"]) for p in report["improvement"]]
    assert len(pairs) == n_pairs
    if n_configs == 7:
        best = f"smoothness_coef={n_configs - 1}"
        assert all(best in pair for pair in pairs)


# ----------------------------------------------------------------------------- token clusters
def test_token_advice_names_where_the_token_goes(tmp_path, monkeypatch):
    """The one line of a refused or missing token: where this machine's token comes from
    (never the token itself) and where the head's goes."""
    from agents.experiments.sweep import _token_advice, token_source

    for var in ("RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    assert token_source() is None
    line = _token_advice("127.0.0.1:6379", "Token authentication is enabled on this client, "
                         "but it has no token or the cluster has token authentication disabled.")
    assert line == ("the Ray cluster at 127.0.0.1:6379 needs an authentication token and this "
                    "machine has none: copy the head's token (`ray get-auth-token` on the head) "
                    "to ~/.ray/auth_token on this machine, or set RAY_AUTH_TOKEN_PATH to a "
                    "file holding it")
    (tmp_path / ".ray").mkdir()
    (tmp_path / ".ray" / "auth_token").write_text("x" * 64)
    assert token_source() == str(tmp_path / ".ray" / "auth_token")
    line = _token_advice("h:1", "RPC error: InvalidAuthToken: Authentication token is missing "
                         "or incorrect.")
    assert line.startswith(f"the Ray cluster at h:1 refused this machine's token "
                           f"({tmp_path / '.ray' / 'auth_token'}; it is not the head's): copy")
    assert "x" * 64 not in line
    line = _token_advice("h:1", "has no token or the cluster has token authentication disabled")
    assert "RAY_AUTH_MODE=disabled" in line
    monkeypatch.setenv("RAY_AUTH_TOKEN_PATH", str(tmp_path / "missing"))
    assert token_source() is None  # a path to no file is no token
    monkeypatch.setenv("RAY_AUTH_TOKEN", "y" * 64)
    assert token_source() == "the variable RAY_AUTH_TOKEN"
    assert "\n" not in line


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _processes_under(folder: str) -> list[int]:
    """The pids whose command line names ``folder`` (the head's processes: Linux's /proc)."""
    pids = []
    for proc in Path("/proc").glob("[0-9]*"):
        try:
            if folder.encode() in (proc / "cmdline").read_bytes():
                pids.append(int(proc.name))
        except OSError:
            continue
    return [p for p in pids if p != os.getpid()]


def _stop_processes_under(folder: str) -> None:
    """End the processes of the head started in ``folder``, one by one by pid: SIGTERM, then
    SIGKILL for those left after 15 s."""
    for sig, wait in ((signal.SIGTERM, 15.0), (signal.SIGKILL, 5.0)):
        pids = _processes_under(folder)
        for pid in pids:
            with contextlib.suppress(OSError):
                os.kill(pid, sig)
        deadline = time.monotonic() + wait
        while _processes_under(folder) and time.monotonic() < deadline:
            time.sleep(0.2)
    assert _processes_under(folder) == []


@needs_ray
@needs_rliable
@pytest.mark.slow  # a Ray head of its own (about 25 s to start) and a two-trial sweep
def test_a_sweep_runs_on_a_token_authenticated_head_through_address(tmp_path):
    """``ray start --head`` with token authentication on 127.0.0.1 only, in a temporary folder
    (its own HOME: the machine's ~/.ray is not touched): the CLI without a token and with a
    wrong one stops in one line naming where the token goes (exit 2, nothing trained); with a
    copy of the head's token it runs a two-trial sweep and writes its report."""
    import shutil
    import subprocess
    import sys
    import tempfile

    import yaml

    root = tempfile.mkdtemp(prefix="rayauth")  # short: Ray's socket paths must fit
    home, client = Path(root) / "home", Path(root) / "client"
    home.mkdir()
    client.mkdir()
    base = {k: v for k, v in os.environ.items()
            if not k.startswith("RAY_") or k == "RAY_USAGE_STATS_ENABLED"}
    # Ray replaces 127.0.0.1 by the machine's reachable address unless told it runs alone
    base.update(RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER="0", RAY_USAGE_STATS_ENABLED="0")
    head_env = {**base, "HOME": str(home)}
    ray_cli = [sys.executable, "-m", "ray.scripts.scripts"]
    subprocess.run([*ray_cli, "get-auth-token", "--generate"], env=head_env, check=True,
                   capture_output=True, timeout=120)
    token = home / ".ray" / "auth_token"
    assert token.is_file() and len(token.read_text().strip()) >= 32
    port = _free_port()
    head = subprocess.Popen(
        [*ray_cli, "start", "--head", "--block", "--node-ip-address=127.0.0.1", f"--port={port}",
         "--num-cpus=2", "--include-dashboard=false", f"--temp-dir={root}/ray",
         "--disable-usage-stats"], env={**head_env, "RAY_AUTH_TOKEN_PATH": str(token)},
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    sweep = tmp_path / "two.yml"
    sweep.write_text(yaml.safe_dump(tiny(space={"smoothness_coef": {"grid": [1.0, 0.0]}},
                                         closed_loop=False, eval_every=None)))
    address = f"127.0.0.1:{port}"

    def cli(out: str, **env) -> subprocess.CompletedProcess:
        return subprocess.run(
            [sys.executable, str(ROOT / "scripts" / "sweep.py"),
             "run", str(sweep), "--out", str(tmp_path / out), "--address", address,
             "--reps", "200"], env={**base, "HOME": str(client), **env}, capture_output=True,
            text=True, timeout=900, cwd=ROOT)

    try:
        started = time.monotonic()
        lines = []
        while time.monotonic() - started < 180:
            line = head.stdout.readline()
            lines.append(line)
            if "Ray runtime started" in line or head.poll() is not None:
                break
        assert head.poll() is None, "".join(lines)
        none = cli("none")
        assert none.returncode == 2, none.stderr[-2000:]
        (said,) = [x for x in none.stderr.splitlines() if "--address:" in x]
        assert said == (f"sweep.py: --address: the Ray cluster at {address} needs an "
                        "authentication token and this machine has none: copy the head's token "
                        "(`ray get-auth-token` on the head) to ~/.ray/auth_token on this "
                        "machine, or set RAY_AUTH_TOKEN_PATH to a file holding it")
        wrong = cli("wrong", RAY_AUTH_TOKEN="0" * 64)
        assert wrong.returncode == 2, wrong.stderr[-2000:]
        assert (f"sweep.py: --address: the Ray cluster at {address} refused this machine's "
                "token (the variable RAY_AUTH_TOKEN; it is not the head's)") in wrong.stderr
        assert not (tmp_path / "none" / "tune").exists()
        assert not (tmp_path / "wrong" / "tune").exists()
        copy = client / "head_token"  # the token carried to the client machine
        shutil.copy(token, copy)
        ok = cli("ok", RAY_AUTH_TOKEN_PATH=str(copy))
        assert ok.returncode == 0, ok.stderr[-3000:]
        assert "(2 trials, 0 failed)" in ok.stdout
        report = json.loads((tmp_path / "ok" / "report.json").read_text())
        assert sorted(c["name"] for c in report["configurations"]) == [
            "smoothness_coef=0", "smoothness_coef=1"]
        assert all(c["timesteps"] == 2048 for c in report["configurations"])
    finally:
        head.terminate()
        with contextlib.suppress(subprocess.TimeoutExpired):
            head.wait(timeout=30)
        _stop_processes_under(root)
        shutil.rmtree(root, ignore_errors=True)
