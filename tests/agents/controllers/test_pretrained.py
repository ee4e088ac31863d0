"""The shipped PPO policies: the default (``"pretrained"``) is the robust one; the nominal one
keeps station on the smoke suite and passes the closed-loop check; each, loaded and flown
afresh, scores what the committed results files (the reference table's, docs/results/) say.

A shipped folder holds only what loading needs (``model.zip``, ``vecnormalize.pkl``,
``config.yml``); the training run's provenance and its study reports are in
``docs/studies/data/pretrained/<folder>/``."""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from agents.closed_loop.check import check_policy, default_sweep
from agents.controllers.registry import load_policy
from agents.evaluation.episodes import evaluate_policy_on_suite
from tests.helpers import ROOT

#: The files a shipped policy folder holds: what :func:`load_policy` reads, nothing else.
SHIPPED = {"model.zip", "vecnormalize.pkl", "config.yml"}
#: The results files of the reference table and of the closed-loop check.
BENCHMARK = ROOT / "docs" / "results" / "benchmark"
CLOSED_LOOP = ROOT / "docs" / "results" / "closed_loop"
#: The study outputs and provenance of each shipped run.
STUDY_DATA = ROOT / "docs" / "studies" / "data" / "pretrained"


@pytest.fixture(scope="module")
def policy():
    return load_policy("nominal")


@pytest.mark.parametrize("folder", ["ppo_station_keeping", "ppo_robust"])
def test_a_shipped_folder_holds_what_loading_needs_and_its_provenance_is_kept(folder):
    """Three files ship per policy; the run's command, source revision and training figures
    stay findable in the studies data (the config names the place)."""
    shipped = Path(str(resources.files("agents").joinpath(f"pretrained/{folder}")))
    assert {f.name for f in shipped.iterdir()} == SHIPPED
    assert f"docs/studies/data/pretrained/{folder}/" in (shipped / "config.yml").read_text()
    data = STUDY_DATA / folder
    assert (data / "command.txt").read_text().startswith("scripts/train.py ")
    assert (data / "git_revision.txt").read_text().strip()
    metrics = json.loads((data / "metrics.json").read_text())
    assert metrics["timesteps"] >= metrics["total_timesteps"]


def test_shipped_policy_keeps_station_on_the_smoke_suite(policy):
    r = evaluate_policy_on_suite(policy, "smoke", progress=False, envelope=14.8)
    s = r["summary"]
    assert s["termination_rate"] == 0.0
    assert s["twr5_after30"] >= 0.95
    for b in r["by_wind_bin"]:
        assert b["twr5_after30"] >= 0.9, b


def test_shipped_policy_passes_the_closed_loop_check_in_wind(policy):
    """2.5 and 5 m/s from three directions pass; calm air is reported, not passed: the loop
    keeps wandering about the station (the engines cannot push backwards, and at the calm hover
    no feedback reaches heave and surge). The committed report of the full 1 m/s sweep passed
    the current rule at every windy point, 1 to 5 m/s, head and cross winds."""
    rep = check_policy(policy, default_sweep(5.0, 2.5), settle_seconds=200)
    for case in rep["cases"]:
        p = case["policy"]
        if case["speed"] == 0:
            assert p["status"] == "no equilibrium"
            assert 0.1 < p["settle_amplitude"] < 5.0  # a bounded limit cycle
            assert case["open_loop"]["controllable_rank"] == 10
            continue
        assert p["status"] == "pass", (case["direction"], case["speed"], p["reasons"])
        assert p["residual"] < 1e-5
        assert p["max_real"] < 0
        assert p["linearization_rms_error"] < 0.2  # 4.9 % at 2.5 m/s, 8.6 % at 5 m/s
        assert p["linearization_rms_error_tenth"] < 0.25 * p["linearization_rms_error"]
        assert p["saturated"] == []
        assert [c["name"] for c in p["criteria"]] == ["decay", "damping", "gain margin",
                                                      "delay margin"]
        assert p["max_real"] <= -0.01 and p["min_zeta_oscillatory"] >= 0.04
        # stable about its own gain, but not over 6 dB: at most 1.32 (docs/closed-loop.md),
        # and at least one extra step of command delay
        gm = p["gain_margin"]
        assert gm["low"] < 1.0 < gm["high"] < 2.0 and not gm["covers_required"]
        assert p["delay_margin"]["steps"] >= 1
        # the former rule (every criterion evaluated: a mode named pitch and one named roll
        # on both sides) passes too
        old = p["old_rule"]["criteria"]
        assert [c["name"] for c in old] == ["stability", "pitch damping", "roll damping"]
        assert all(c["passed"] for c in old), old
        if case["speed"] == 5.0:
            # the slow pitch-heave pair: stable at the symmetric trim, unstable at the
            # policy's own equilibrium with its command held (the one the former rule used)
            pitch = old[1]
            assert pitch["open_loop_trim_mode"]["s"][0] < 0 < pitch["open_loop_mode"]["s"][0]
    shipped = json.loads((CLOSED_LOOP / "nominal" / "nominal" / "closed_loop.json").read_text())
    assert shipped["policy"] == "ppo-nominal"
    by_speed = {(c["direction"], c["speed"]): c["policy"] for c in shipped["cases"]}
    assert by_speed[("calm", 0.0)]["status"] == "no equilibrium"
    for d in ("headwind", "crosswind"):
        for s in (1.0, 2.0, 3.0, 4.0, 5.0):
            assert by_speed[(d, s)]["status"] == "pass"
            crit = {c["name"]: c["passed"] for c in by_speed[(d, s)]["criteria"]}
            assert crit["decay"] and crit["damping"], (d, s)


def test_shipped_report_matches_a_fresh_evaluation(policy):
    """The reference table's `small` row of the nominal policy (actuators and sensors as
    built) is what the committed policy scores. (Bit-identical on the machine that wrote it;
    the tolerance allows for another CPU's float32 kernels.)"""
    shipped = json.loads((BENCHMARK / "small_as_built.json").read_text())
    ppo = next(r for r in shipped if r["policy"] == "ppo-nominal")
    r = evaluate_policy_on_suite(policy, "small", progress=False, envelope=ppo["envelope"],
                                 env_kwargs=ppo["env_kwargs"])
    np.testing.assert_allclose(r["summary"]["twr5_after30"], ppo["summary"]["twr5_after30"],
                               atol=0.01)
    np.testing.assert_allclose(r["summary"]["rms_horizontal"], ppo["summary"]["rms_horizontal"],
                               rtol=0.02)


CORNERS = ("heavy_az+", "heavy_az-", "light_az+", "light_az-")


@pytest.fixture(scope="module")
def robust():
    return load_policy("robust")


def test_the_default_policy_is_the_robust_one_and_the_nominal_keeps_a_name(robust, policy):
    from agents.controllers.registry import PRETRAINED

    assert PRETRAINED["pretrained"] == PRETRAINED["robust"] == ("ppo_robust", "ppo-robust")
    default = load_policy("pretrained")
    assert default.name == "ppo-robust" and default.obs_dim == 24
    obs = np.linspace(-1.0, 1.0, 24, dtype=np.float32)
    np.testing.assert_array_equal(default.act(obs), robust.act(obs))
    assert policy.name == "ppo-nominal" and policy.obs_dim == 21


def test_the_default_policy_evaluates_and_rolls_out_as_the_quick_tour_calls_it(robust):
    """No env keywords: the evaluation and the rollout give a v1 policy the integrator it
    observes (a 21-entry observation would be refused), and it holds the station."""
    from agents.evaluation.rollouts import rollout

    r = evaluate_policy_on_suite(robust, "smoke", progress=False)
    assert r["env_kwargs"]["integrator"] is True
    assert r["summary"]["termination_rate"] == 0.0 and r["summary"]["twr5_after30"] >= 0.9
    ro = rollout(robust, seed=3, wind_ned=(0.0, -4.0, 0.0))
    assert not ro["terminated"] and ro["distance"][-300:].max() < 5.0


def test_the_default_policy_s_check_flies_its_training_loop_by_default(robust):
    """``check_policy`` without a ``loop_class`` flies the policy's own training env: for the
    robust policy the actuator lags (7) and the integrator (3) join the airship (12) and the
    previous action (7), 29 poles. In a 4 m/s crosswind it passed the former rule, as its
    committed report says, and fails the modal minimum: a heave oscillation at 1.09 rad/s is
    damped 0.028 (< 0.04); its loop stays stable only for feedback gains up to 1.01 and with
    no extra step of command delay (docs/closed-loop.md)."""
    rep = check_policy(robust, default_sweep(4.0, 4.0)[-1:], settle_seconds=900.0)
    p = rep["cases"][0]["policy"]
    assert len(p["poles"]) == 29 and len(p["equilibrium_state"]) == 22
    assert p["old_rule"]["status"] == "pass", p["reasons"]
    assert p["status"] == "fail"
    damping = next(c for c in p["criteria"] if c["name"] == "damping")
    assert damping["mode"]["dof"] == "heave" and not damping["passed"]
    assert damping["value"] == pytest.approx(0.028, abs=0.002)
    assert abs(damping["mode"]["s"][1]) == pytest.approx(1.09, abs=0.02)
    assert p["gain_margin"]["high"] < 1.05 and p["delay_margin"]["steps"] == 0
    committed = json.loads((CLOSED_LOOP / "robust" / "nominal" / "closed_loop.json").read_text())
    case = next(c["policy"] for c in committed["cases"]
                if (c["direction"], c["speed"]) == ("crosswind", 4.0))
    assert case["status"] == "fail" and case["old_rule"]["status"] == "pass"


def test_shipped_robust_policy_acts_on_the_v1_observation(robust):
    from agents.controllers.base import observation_kwargs

    assert robust.obs_dim == 24 and robust.name == "ppo-robust"
    assert observation_kwargs(robust) == {"integrator": True}
    assert robust.env_kwargs["randomize"] is True and robust.env_kwargs["actuators"] is True


def _shipped(suite: str) -> dict:
    reports = json.loads((BENCHMARK / f"{suite}_as_built.json").read_text())
    return next(r for r in reports if r["policy"] == "ppo-robust")


def test_shipped_robust_report_matches_a_fresh_evaluation_as_built(robust):
    """The reference table's `small` row (actuators and sensors as built) is what the
    committed robust policy scores, bin by bin."""
    shipped = _shipped("small")
    r = evaluate_policy_on_suite(robust, "small", progress=False, envelope=shipped["envelope"],
                                 env_kwargs=shipped["env_kwargs"])
    np.testing.assert_allclose(r["summary"]["twr5_after30"],
                               shipped["summary"]["twr5_after30"], atol=0.01)
    for got, want in zip(r["by_wind_bin"], shipped["by_wind_bin"]):
        np.testing.assert_allclose(got["twr5_after30"], want["twr5_after30"], atol=0.02)


def test_shipped_robust_corners_match_the_committed_mismatch_report(robust):
    """The four 10 % heaviness / a_z corners of the reference table's `mismatch` file,
    re-run: the same scores (to 0.02) and the same terminations."""
    from agents.evaluation.episodes import run_episodes, summarize
    from agents.evaluation.suites import make_suite

    shipped = _shipped("mismatch")
    by_airship = shipped["by_airship"]
    by_airship = by_airship if isinstance(by_airship, dict) else {
        b["airship"]: b for b in by_airship}
    specs = [s for s in make_suite("mismatch") if s.airship in CORNERS]
    eps = run_episodes(robust, specs, env_kwargs=shipped["env_kwargs"])["episodes"]
    for name in CORNERS:
        s = summarize([e for e in eps if e["airship"] == name])
        np.testing.assert_allclose(s["twr5_after30"], by_airship[name]["twr5_after30"],
                                   atol=0.02, err_msg=name)
        assert s["termination_rate"] == by_airship[name]["termination_rate"], name
