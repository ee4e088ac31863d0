"""Agents: suites, the LQR baseline, evaluation, the closed-loop check, training.

Resume is tested in test_resume.py.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from agents.closed_loop.check import WindCase, check_policy
from agents.closed_loop.loop import ClosedLoop
from agents.controllers.base import ConstantPolicy
from agents.controllers.lqr.policies import (
    LQRPolicy,
    decode_observation,
    physical_to_virtual,
    virtual_to_physical,
)
from agents.evaluation.episodes import evaluate_policy_on_suite, markdown_comparison
from agents.evaluation.suites import SUITES, make_suite
from airship_gym import AirshipModel
from airship_gym.dynamics import core
from airship_gym.envs.observation import observe64
from tests.helpers import MIRROR_STATE, MIRROR_WIND, mirror_action


@pytest.fixture(scope="module")
def lqr():
    return LQRPolicy.design(wind_max=5.0)


# ----------------------------------------------------------------------------- suites
def test_suites_are_fixed_and_stratified_by_wind_speed():
    for name, (n, bins, _) in SUITES.items():
        specs = make_suite(name)
        assert len(specs) == n
        assert specs == make_suite(name)
        per_bin = np.bincount([s.wind_bin for s in specs])
        assert per_bin.tolist() == [n // bins] * bins
        for s in specs:
            lo, hi = s.wind_bin * 1.0, (s.wind_bin + 1) * 1.0
            assert lo <= s.wind_speed <= hi
            assert math.hypot(*s.wind_ned[:2]) == pytest.approx(s.wind_speed)
            assert abs(s.wind_ned[2]) <= 0.5
    with pytest.raises(ValueError, match="unknown suite"):
        make_suite("huge")


# ----------------------------------------------------------------------------- LQR
def test_wind_estimate_from_air_data_is_exact_in_heading_axes():
    rng = np.random.default_rng(0)
    for _ in range(5):
        x = np.zeros(12)
        x[:3] = rng.normal(size=3) * 5
        x[3:6] = rng.uniform(-0.5, 0.5, 3) * [1, 1, 6]
        x[6:] = rng.normal(size=6) * [2, 2, 2, 0.1, 0.1, 0.1]
        wind = rng.normal(size=3) * 3
        d = decode_observation(observe64(x, (0, 0, 0), wind))
        c, s = math.cos(x[5]), math.sin(x[5])
        expected = [c * wind[0] + s * wind[1], -s * wind[0] + c * wind[1], wind[2]]
        np.testing.assert_allclose(d["wind_h"][0], expected, atol=1e-9)
        S = np.array(core.dcm_ned_to_body(*x[3:6])).reshape(3, 3)
        np.testing.assert_allclose(d["airspeed"][0], x[6:9] - S @ wind, atol=1e-9)



@pytest.mark.parametrize("sine", [1.05, -1.05, 1.0, -1.0])
def test_noisy_attitude_sines_beyond_one_decode_as_ninety_degrees(sine):
    """Sensor noise can put an observed sine of roll or pitch past +/-1: each decodes as
    +/-90 deg (the sine clipped to [-1, 1]), never NaN, and the rotation stays a rotation."""
    obs = np.zeros(21)
    obs[6] = obs[7] = sine
    d = decode_observation(obs)
    assert d["phi"][0] == d["theta"][0] == math.copysign(math.pi / 2, sine)
    R = d["R_hb"][0]
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12) and np.all(np.isfinite(d["wind_h"]))

def test_virtual_inputs_round_trip_and_never_push_backwards():
    u = np.array([3.0, 3.0, 0.4, 0.1, -0.2, 0.05, 1.5])
    np.testing.assert_allclose(virtual_to_physical(physical_to_virtual(u)), u, atol=1e-12)
    back = virtual_to_physical(np.array([-5.0, -2.0, 0, 0, 0, 0]))
    assert back[2] == pytest.approx(math.pi / 2)  # only the upward part remains
    assert back[0] + back[1] == pytest.approx(2.0)


def test_lqr_closed_loop_is_stable_at_every_scheduled_headwind(lqr):
    sch = lqr.schedule
    for i, s in enumerate(sch.speeds):
        ev, vec = np.linalg.eig(sch.A[i] - sch.B[i] @ sch.K[i])
        if s == 0.0:
            # calm air, engines off at trim: the tail motor is the only lateral actuator (the
            # fins need airspeed) and it also yaws and rolls, so two lateral directions cannot
            # be moved; they get no feedback and keep their poles at 0. At the symmetric trim
            # the lateral states (E, roll, heading, v, p, r) decouple from the longitudinal
            # ones, so those modes have no longitudinal part.
            neutral = np.abs(ev) < 1e-6
            assert neutral.sum() == 2 and np.max(ev.real) < 1e-6
            np.testing.assert_allclose(vec[0::2][:, neutral], 0.0, atol=1e-6)
            assert np.all(ev.real[~neutral] < -0.05)
        else:
            assert np.max(ev.real) < -0.01, s


def test_lqr_holds_station_in_a_steady_headwind(lqr):
    """Nonlinear loop from the trim, 3 m/s: it stays at the station (offset << 1 m)."""
    model = AirshipModel()
    loop = ClosedLoop(lqr, model, (-3.0, 0.0, 0.0))
    sch = lqr.schedule
    i = int(np.argmin(np.abs(sch.speeds - 3.0)))
    a0 = lqr.act(observe64(sch.x_trim[i], (0, 0, 0), (-3.0, 0, 0)))
    traj = loop.simulate(np.concatenate([sch.x_trim[i] + [2, -1, 0.5, 0, 0, 0.2, 0, 0, 0, 0,
                                                              0, 0], a0]), 600)
    assert np.linalg.norm(traj[-1, :3]) < 0.2
    assert np.max(np.abs(np.degrees(traj[:, 3:5]))) < 20


# ----------------------------------------------------------------------------- evaluation
def test_evaluation_of_a_suite_is_deterministic(lqr):
    a = evaluate_policy_on_suite(lqr, "smoke", progress=False, envelope=14.8)
    b = evaluate_policy_on_suite(lqr, "smoke", progress=False, envelope=14.8)
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)
    table = markdown_comparison([a, b])
    assert "TWR5 after 30 s" in table and table.count("\n") > 15


def test_engines_off_drifts_away_and_scores_nothing():
    off = ConstantPolicy([-1, -1, 0, 0, 0, 0, 0], name="off")
    r = evaluate_policy_on_suite(off, "smoke", progress=False, envelope=14.8)
    s = r["summary"]
    assert s["thrust_Ns"] == 0.0
    assert s["saturated"] == 1.0  # engines on their lower bound all the time
    # in 1-5 m/s of wind the airship is carried out of the 100 m sphere within 120 s
    high = [e for e in r["episodes"] if e["wind_speed"] > 1.0]
    assert all(e["terminated"] for e in high)
    assert all(e["twr5_after30"] == 0.0 for e in high)


def test_metrics_match_a_hand_computed_episode():
    """Hovering at the station in calm air: within 2 m the whole time, no error."""
    from agents.evaluation.episodes import run_episodes
    from agents.evaluation.suites import EpisodeSpec

    off = ConstantPolicy([-1, -1, 0, 0, 0, 0, 0])
    spec = EpisodeSpec(index=0, seed=0, wind_ned=(0.0, 0.0, 0.0), wind_speed=0.0, wind_bin=0)
    ep = run_episodes(off, [spec], env_kwargs={"offset_horizontal": 0.0,
                                               "offset_vertical": 0.0,
                                               "drift_probability": 0.0},
                      max_episode_steps=400)["episodes"][0]
    assert ep["twr2"] == ep["twr5"] == ep["twr2_after30"] == 1.0
    assert ep["rms_horizontal"] == ep["rms_vertical"] == 0.0
    assert not ep["terminated"] and ep["steps"] == 400


# ----------------------------------------------------------------------------- training
def test_tiny_end_to_end_train_evaluate_and_check(tmp_path):
    from agents.controllers.ppo.policy import PPOPolicy
    from agents.training.hyperparams import load_hyperparams
    from agents.training.train import train

    hp = load_hyperparams(overrides={"n_envs": 4, "n_steps": 64, "batch_size": 128,
                                     "n_epochs": 2})
    res = train(tmp_path / "run", hp, seed=1, total_timesteps=2048, checkpoint_every=1024,
                eval_every=1024, progress_bar=False, command="test")
    assert res.timesteps == 2048
    assert len(res.evaluations) == 2  # smoke suite at 1024 and 2048 steps
    pol = PPOPolicy.load(tmp_path / "run")
    obs = np.zeros((3, 21), dtype=np.float32)
    # act() is SB3's deterministic prediction on the normalized observation
    expect, _ = pol.model.predict(pol.normalize(obs), deterministic=True)
    np.testing.assert_allclose(pol.act(obs), expect, atol=1e-6)
    rep = evaluate_policy_on_suite(pol, "smoke", progress=False, envelope=14.8)
    assert rep["summary"]["episodes"] == 10
    cl = check_policy(pol, [WindCase(3.0, "headwind", (-3.0, 0.0, 0.0))], settle_seconds=30)
    e = cl["cases"][0]["policy"]
    assert len(e["poles"]) == 19
    # the verdict agrees with the poles it reports
    assert e["max_real"] == pytest.approx(max(p[0] for p in e["poles"]))
    assert (e["status"] == "pass") <= (e["max_real"] < 0)
    assert (e["residual"] > 1e-5) == (e["status"] == "no equilibrium")
    # a second fresh run into the same folder is refused (nothing of the first is lost), and
    # the metrics of a run count its own wall time only
    with pytest.raises(ValueError, match="already holds a training run"):
        train(tmp_path / "run", hp, seed=2, total_timesteps=2048, progress_bar=False)
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert len(metrics["segments"]) == 1
    assert metrics["wall_seconds"] == pytest.approx(res.wall_seconds)


# ----------------------------------------------------------------------------- mirror policy
def test_observation_mirror_is_the_reflection_of_the_physics():
    from agents.controllers.ppo.symmetric import ACTION_MIRROR, OBS_MIRROR

    (oi, os_), (ai, as_) = OBS_MIRROR, ACTION_MIRROR
    rng = np.random.default_rng(2)
    for _ in range(20):
        x = rng.normal(size=12)
        x[:3] *= 10
        w = 3 * rng.normal(size=3)
        a = rng.uniform(-1, 1, 7)
        o = observe64(x, (0, 0, 0), w, a)
        np.testing.assert_array_equal(a[ai] * as_, mirror_action(a))
        o_m = observe64(MIRROR_STATE * x, (0, 0, 0), MIRROR_WIND * w, mirror_action(a))
        np.testing.assert_allclose(o_m, o[oi] * os_, atol=1e-12)


def test_mirror_policy_is_equivariant_and_survives_save_and_load(tmp_path):
    import gymnasium as gym
    import torch as th
    from stable_baselines3 import PPO

    from agents.controllers.ppo.symmetric import MirrorMlpPolicy

    env = gym.make("airship_gym/StationKeeping-v0")
    model = PPO(MirrorMlpPolicy, env, n_steps=64, batch_size=32, n_epochs=1, device="cpu",
                seed=0, policy_kwargs={"log_std_init": -1.5})
    model.learn(128)
    p = model.policy
    with th.no_grad():
        p.log_std += th.arange(7.0) / 10  # make the two engines' noise differ
    o = th.as_tensor(np.random.default_rng(0).normal(size=(8, 21)), dtype=th.float32)
    d, d_m = p.get_distribution(o).distribution, p.get_distribution(p.mirror_obs(o)).distribution
    th.testing.assert_close(d_m.mean, p.mirror_action(d.mean), rtol=0, atol=1e-6)
    th.testing.assert_close(d_m.stddev, p.mirror_action(d.stddev).abs(), rtol=0, atol=1e-6)
    th.testing.assert_close(p.predict_values(p.mirror_obs(o)), p.predict_values(o),
                            rtol=0, atol=1e-5)
    # a mirrored action is exactly as likely in the mirrored state
    a = d.sample()
    _, lp, _ = p.evaluate_actions(o, a)
    _, lp_m, _ = p.evaluate_actions(p.mirror_obs(o), p.mirror_action(a))
    th.testing.assert_close(lp_m, lp, rtol=0, atol=1e-4)
    model.save(tmp_path / "m.zip")
    loaded = PPO.load(tmp_path / "m.zip", device="cpu")
    assert type(loaded.policy).__name__ == "MirrorMlpPolicy"
    th.testing.assert_close(loaded.policy.get_distribution(o).distribution.mean, d.mean)


def test_unknown_policy_name_is_rejected():
    from agents.training.hyperparams import load_hyperparams

    with pytest.raises(ValueError, match="policy must be one of"):
        load_hyperparams(overrides={"policy": "CnnPolicy"})


def test_exponent_numbers_on_the_command_line_are_numbers(script):
    """YAML 1.1 reads ``1e-4`` and ``1.6e7`` as strings; ``--set`` must take them as numbers."""
    from agents.training.hyperparams import load_hyperparams, schedule

    train = script("train")
    sets = dict(train._override(t) for t in ("learning_rate=1e-4", "n_timesteps=1.6e7"))
    assert sets == {"learning_rate": "1e-4", "n_timesteps": "1.6e7"}  # what PyYAML gives
    hp = load_hyperparams(overrides=sets)
    assert hp["learning_rate"] == 1e-4 and schedule(hp["learning_rate"]) == 1e-4
    assert hp["n_timesteps"] == 16_000_000
    assert hp["policy"] == "MlpPolicy"  # other strings stay strings
    with pytest.raises(ValueError, match="n_timesteps must be a positive integer"):
        load_hyperparams(overrides={"n_timesteps": "1.5e-3"})


# ----------------------------------------------------------------------------- smooth PPO
def _tiny_smooth_ppo(coef, seed=0, **kwargs):
    import gymnasium as gym

    from agents.controllers.ppo.smooth import SmoothPPO

    env = gym.make("airship_gym/StationKeeping-v0")
    return SmoothPPO("MlpPolicy", env, n_steps=128, batch_size=64, n_epochs=1, seed=seed,
                     device="cpu", smoothness_coef=coef, smoothness_sigma=0.05, **kwargs)


def test_smooth_ppo_without_the_penalty_is_sb3_ppo_exactly():
    import gymnasium as gym
    import torch as th
    from stable_baselines3 import PPO

    # (one after the other: SB3 seeds the global generators when a model is built)
    a = _tiny_smooth_ppo(0.0)
    a.learn(256)
    b = PPO("MlpPolicy", gym.make("airship_gym/StationKeeping-v0"), n_steps=128,
            batch_size=64, n_epochs=1, seed=0, device="cpu")
    b.learn(256)
    for pa, pb in zip(a.policy.parameters(), b.policy.parameters(), strict=True):
        assert th.equal(pa, pb)


def test_smoothness_phase_flattens_the_policy():
    """The penalty is coef * sigma^2 * ||d mean / d o||_F^2 to first order; a strong one
    must leave the policy flatter than the same run without it."""
    import torch as th

    o = th.as_tensor(np.random.default_rng(0).normal(size=(256, 21)), dtype=th.float32)

    def steepness(model):
        x = o.clone().requires_grad_(True)
        mean = model.policy.get_distribution(x).distribution.mean
        J = th.stack([th.autograd.grad(mean[:, k].sum(), x, retain_graph=True)[0]
                      for k in range(7)], 1)
        return float((J ** 2).sum((1, 2)).mean())

    def steep_start(model):
        # SB3 starts the mean almost flat (action head gain 0.01); make it steep
        with th.no_grad():
            model.policy.action_net.weight.mul_(100.0)
        return model

    # a large learning rate so that eight smoothness steps show
    plain = steep_start(_tiny_smooth_ppo(0.0, learning_rate=1e-2))
    plain.learn(512)
    smooth = steep_start(_tiny_smooth_ppo(20.0, learning_rate=1e-2))
    smooth.learn(512)
    assert steepness(smooth) < 0.5 * steepness(plain)


@pytest.mark.parametrize("kwargs, match", [({"smoothness_coef": -1.0}, "smoothness_coef"),
                                           ({"smoothness_sigma": float("nan")}, "sigma"),
                                           ({"smoothness_epochs": 0}, "epochs")])
def test_smooth_ppo_rejects_bad_arguments(kwargs, match):
    import gymnasium as gym

    from agents.controllers.ppo.smooth import SmoothPPO

    with pytest.raises(ValueError, match=match):
        SmoothPPO("MlpPolicy", gym.make("airship_gym/StationKeeping-v0"), device="cpu",
                  **kwargs)


def test_action_rate_metric_is_zero_for_a_still_command_and_two_for_full_chatter():
    from agents.evaluation.episodes import run_episodes

    class Chatter:
        name = "chatter"

        def __init__(self):
            self.k = 0

        def act(self, obs):
            self.k += 1
            return np.full((len(obs), 7), 1.0 if self.k % 2 else -1.0)

    specs = make_suite("smoke")[:2]
    still = run_episodes(ConstantPolicy([-1, -1, 0, 0, 0, 0, 0]), specs, max_episode_steps=50)
    assert all(e["action_rate"] == 0.0 for e in still["episodes"])
    chat = run_episodes(Chatter(), specs, max_episode_steps=50)
    for e in chat["episodes"]:
        assert e["action_rate"] == pytest.approx(2.0, abs=1e-12)


def test_a_policy_checks_an_env_given_as_its_pair_of_spaces():
    """``check_env`` takes an ``(observation_space, action_space)`` pair as it takes an env:
    the nominal policy flies the v0 and v1 spaces, refuses another action space or a v1
    policy's 24 observations on v0, and anything that is neither an env nor a pair."""
    import gymnasium as gym

    from agents.controllers.registry import load_policy
    from airship_gym.envs.station_keeping import StationKeepingEnv

    nominal, robust = load_policy("nominal"), load_policy("robust")
    v0, v1 = StationKeepingEnv(), StationKeepingEnv(integrator=True)
    for env in (v0, v1):
        nominal.check_env((env.observation_space, env.action_space))
        nominal.check_env(env)
    robust.check_env((v1.observation_space, v1.action_space))
    with pytest.raises(ValueError, match="trained on 24 observations; the env observes 21"):
        robust.check_env((v0.observation_space, v0.action_space))
    with pytest.raises(ValueError, match="the env acts in"):
        nominal.check_env((v0.observation_space, gym.spaces.Box(-1.0, 1.0, (6,))))
    with pytest.raises(TypeError, match="or an \\(observation_space, action_space\\) pair"):
        nominal.check_env((v0.observation_space, v0.action_space, None))


def test_a_constant_policy_holds_its_action_clipped_to_the_bounds():
    from agents.controllers.base import ConstantPolicy

    pol = ConstantPolicy([-1.5, 1.5, -0.5, 0.0, 2.0, -2.0, 0.25])
    want = [-1.0, 1.0, -0.5, 0.0, 1.0, -1.0, 0.25]
    np.testing.assert_array_equal(pol.action, want)
    np.testing.assert_array_equal(pol.act(np.zeros(21)), want)
    np.testing.assert_array_equal(pol.act(np.zeros((3, 21))), np.tile(want, (3, 1)))


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_a_stacked_model_s_space_is_its_env_space_repeated_entry_by_entry(k):
    """``VecFrameStack`` repeats each bound ``k`` times entry by entry; a model with that space
    loads for every ``k`` from 1 (its frame's size returned), and one with the bounds tiled
    frame after frame (another env's layout) does not."""
    from types import SimpleNamespace

    from gymnasium import spaces

    from agents.controllers.ppo.policy import _check_model, _expected_spaces

    obs, act = _expected_spaces(24)
    policy = SimpleNamespace(get_distribution=lambda *a: None)
    stacked = spaces.Box(np.repeat(obs.low, k), np.repeat(obs.high, k), dtype=obs.dtype)
    model = SimpleNamespace(observation_space=stacked, action_space=act, policy=policy)
    assert _check_model(model, Path("m.zip"), frame_stack=k) == 24
    if k > 1:
        tiled = spaces.Box(np.tile(obs.low, k), np.tile(obs.high, k), dtype=obs.dtype)
        bad = SimpleNamespace(observation_space=tiled, action_space=act, policy=policy)
        with pytest.raises(ValueError, match="bounds or dtype"):
            _check_model(bad, Path("m.zip"), frame_stack=k)


def test_every_policy_observation_size_maps_to_its_env_layout():
    """21: ``v0``; 24: the integrator; 28: the actuator positions; 31: both; each with the
    six disturbance entries: 27, 30, 34, 37."""
    from agents.controllers.ppo.policy import POLICY_OBS_DIMS, _expected_spaces

    assert POLICY_OBS_DIMS == (21, 24, 27, 28, 30, 31, 34, 37)
    for n in POLICY_OBS_DIMS:
        obs, act = _expected_spaces(n)
        assert obs.shape == (n,) and act.shape == (7,)
    obs, _ = _expected_spaces(28)
    np.testing.assert_array_equal(obs.high[21:], 1.0)  # actuator positions, not integrals
    obs, _ = _expected_spaces(34)  # actuator positions, then the disturbance estimate
    np.testing.assert_array_equal(obs.high[21:28], 1.0)
    np.testing.assert_array_equal(obs.high[28:], 10.0)
