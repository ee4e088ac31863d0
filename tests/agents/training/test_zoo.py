"""rl-zoo3 as a client of agents/training/ppo.yml: it trains from the file as it stands, with
the smoothness phase as its callback, replays, tunes and films the run, and the run loads in
``agents.controllers.registry.load_policy``; agents.training reads the same configuration from the
same file.

The rl-zoo3 runs are subprocesses of the real command lines, on tiny sizes given by rl-zoo3's
``--hyperparams`` overrides.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import pickle
import re
import subprocess
import sys
from collections import OrderedDict

import gymnasium as gym
import numpy as np
import pytest
import torch as th
import yaml

if importlib.util.find_spec("rl_zoo3") is None:
    pytest.skip("rl_zoo3 is not installed", allow_module_level=True)


@pytest.fixture(autouse=True, scope="module")
def _gymnasium_unpatched_afterwards():
    """rl_zoo3 replaces Gymnasium's TimeLimit when imported (its gym_patches add a
    'TimeLimit.truncated' info key); put the originals back after this module, so the other
    test modules see Gymnasium as users do."""
    import gymnasium.envs.registration as registration
    import gymnasium.wrappers as wrappers
    import gymnasium.wrappers.common as common

    mods = (wrappers, common, registration)
    saved = [(m, m.__dict__.get("TimeLimit")) for m in mods]
    yield
    for m, v in saved:
        if v is None:
            m.__dict__.pop("TimeLimit", None)
        else:
            m.TimeLimit = v

from agents.controllers.ppo.run import zoo_run  # noqa: E402
from agents.controllers.ppo.smooth import SmoothPPO  # noqa: E402
from agents.controllers.registry import load_policy  # noqa: E402
from agents.training.hyperparams import (  # noqa: E402
    from_zoo,
    load_hyperparams,
    policy_kwargs_of,
    ppo_kwargs,
    with_registered_env_kwargs,
)
from agents.training.train import make_model, make_training_env  # noqa: E402
from agents.training.zoo import SmoothnessCallback  # noqa: E402
from airship_gym.envs import ENV_ID, ROBUST_DEFAULTS, ROBUST_ENV_ID  # noqa: E402
from tests.helpers import ROOT  # noqa: E402

PPO_YML = ROOT / "agents" / "training" / "ppo.yml"
ENV_NAME = ENV_ID.replace("/", "-")  # rl-zoo3's folder and file name of the env
#: The run of the module's fixture: 3 updates of 4 airships x 256 steps.
TRAIN_OVERRIDES = ["n_envs:4", "n_steps:256", "batch_size:256"]
TRAIN_TIMESTEPS = 3072


def _zoo(*args: str, module: str = "rl_zoo3.train", timeout: float = 300):
    """``python -m module args`` from the repository root, one torch thread; its stdout."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, "-m", *module.split(), *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc.stdout


@pytest.fixture(scope="module")
def zoo_logs(tmp_path_factory):
    """A v0 run trained by rl-zoo3 from ppo.yml: (log folder, run folder, its stdout)."""
    logs = tmp_path_factory.mktemp("zoo") / "logs"
    out = _zoo("--algo", "ppo", "--env", ENV_ID, "--gym-packages", "airship_gym",
               "-conf", str(PPO_YML), "-n", str(TRAIN_TIMESTEPS), "-f", str(logs),
               "--seed", "0", "--device", "cpu", "--num-threads", "1",
               "--eval-freq", "2048", "--eval-episodes", "1",
               "--hyperparams", *TRAIN_OVERRIDES)
    return logs, logs / "ppo" / f"{ENV_NAME}_1", out


# ----------------------------------------------------------------------------- training
def test_rl_zoo3_trains_v0_from_ppo_yml_with_the_smoothness_phase(zoo_logs):
    from stable_baselines3 import PPO

    _, run, out = zoo_logs
    model = PPO.load(run / f"{ENV_NAME}.zip", device="cpu")
    assert model.num_timesteps == TRAIN_TIMESTEPS
    # 3 rollouts of 4 x 256, 5 epochs of 4 minibatches each
    assert model._n_updates == 3 * 5
    assert (model.n_steps, model.batch_size, model.n_epochs) == (256, 256, 5)
    assert (model.gamma, model.gae_lambda, model.max_grad_norm) == (0.99, 0.95, 0.5)
    assert model.policy.net_arch == {"pi": [128, 128], "vf": [128, 128]}
    assert model.policy.activation_fn is th.nn.Tanh
    # the linear decay from 3e-4: at the third update 1/3 of the progress remains
    assert model.lr_schedule(1 / 3) == pytest.approx(1e-4)
    # the callback's phase ran: its loss is logged with the updates after the first
    losses = [float(x) for x in re.findall(r"smoothness_loss\s*\|\s*([-0-9.e+]+)", out)]
    assert len(losses) == 2 and all(x > 0 for x in losses)
    vn = pickle.loads((run / ENV_NAME / "vecnormalize.pkl").read_bytes())
    assert (vn.norm_obs, vn.norm_reward, vn.clip_obs, vn.gamma) == (True, True, 10.0, 0.99)
    # statistics of every observation: the 4 of the first reset and one per timestep (SB3's
    # RunningMeanStd starts at a count of 1e-4)
    assert vn.obs_rms.count == pytest.approx(1e-4 + 4 + TRAIN_TIMESTEPS, rel=1e-12)


def test_rl_zoo3_and_train_lib_read_the_same_configuration(tmp_path):
    """What each builds from ppo.yml: the PPO arguments, the policy network (the same weights
    from the same seed), the schedules, VecNormalize, the smoothness phase and the env."""
    from rl_zoo3.exp_manager import ExperimentManager

    for env_id in (ENV_ID, ROBUST_ENV_ID):
        em = ExperimentManager(argparse.Namespace(), "ppo", env_id, str(tmp_path),
                               config=str(PPO_YML), verbose=0)
        zoo_kwargs, _, callbacks, _ = em._preprocess_hyperparams(em.read_hyperparameters()[0])
        hp = with_registered_env_kwargs(load_hyperparams(env_id=env_id), env_id)

        ours = dict(ppo_kwargs(hp), policy_kwargs=policy_kwargs_of(hp))
        smooth = {k: ours.pop(k) for k in list(ours) if k.startswith("smoothness_")}
        assert smooth == {"smoothness_coef": 1.0}
        theirs = {k: v for k, v in zoo_kwargs.items() if k != "policy"}
        assert set(theirs) == set(ours)
        for key in ("learning_rate", "clip_range"):  # schedules: compare their values
            a, b = theirs.pop(key), ours.pop(key)
            for progress in (1.0, 0.7, 0.25, 0.0):
                assert a(progress) == (b(progress) if callable(b) else b)
        assert theirs == ours  # policy_kwargs with activation_fn=nn.Tanh included
        assert zoo_kwargs["policy"] == hp["policy"] == "MlpPolicy"
        assert (em.n_envs, em.n_timesteps) == (32, 20_000_000) == (
            hp["n_envs"], int(hp["n_timesteps"]))
        # the smoothness phase: one callback, with SmoothPPO's arguments
        assert [type(c) for c in callbacks] == [SmoothnessCallback]
        cb = callbacks[0]
        assert (cb.smoothness_coef, cb.smoothness_sigma, cb.smoothness_epochs) == (1.0, 0.05, 1)
        # the environment: gym.make applies the registered kwargs under rl-zoo3's env_kwargs
        assert {**gym.spec(env_id).kwargs, **em.env_kwargs} == hp["env_kwargs"]
        # (v1 trains without the sensor noise: ppo.yml's v1 block)
        assert hp["env_kwargs"] == ({} if env_id == ENV_ID
                                    else {**ROBUST_DEFAULTS, "sensor_noise": None})

        # the models themselves, both from seed 0
        zoo_env = em.create_envs(em.n_envs, no_log=True)
        ours_env = make_training_env(hp, seed=0)
        for attr in ("norm_obs", "norm_reward", "clip_obs", "clip_reward", "gamma", "epsilon"):
            assert getattr(zoo_env, attr) == getattr(ours_env, attr), attr
        from stable_baselines3 import PPO

        zoo_model = PPO(env=zoo_env, seed=0, device="cpu", **zoo_kwargs)
        our_model = make_model(hp, ours_env, seed=0)
        assert type(our_model) is SmoothPPO and our_model.smoothness_coef == 1.0
        for attr in ("n_steps", "batch_size", "n_epochs", "gamma", "gae_lambda", "ent_coef",
                     "vf_coef", "max_grad_norm", "normalize_advantage", "target_kl", "use_sde"):
            assert getattr(zoo_model, attr) == getattr(our_model, attr), attr
        a, b = zoo_model.policy.state_dict(), our_model.policy.state_dict()
        assert list(a) == list(b) and all(th.equal(a[k], b[k]) for k in a)
        assert our_model.policy.log_std.detach().eq(-1.5).all()
        assert zoo_env.num_envs == ours_env.num_envs == 32
        zoo_env.close()
        ours_env.close()


def test_train_lib_reads_rl_zoo3_spelling_as_its_own():
    """The file before it was in rl-zoo3's syntax and the file now: the same block."""
    legacy = yaml.safe_load("""
    n_envs: 32
    n_timesteps: !!float 2.0e7
    policy: MlpPolicy
    n_steps: 256
    batch_size: 2048
    n_epochs: 5
    gamma: 0.99
    gae_lambda: 0.95
    learning_rate: lin_3.0e-4
    clip_range: 0.2
    ent_coef: 0.0
    vf_coef: 0.5
    max_grad_norm: 0.5
    smoothness_coef: 1.0
    normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
    policy_kwargs:
      net_arch: {pi: [128, 128], vf: [128, 128]}
      activation_fn: tanh
      log_std_init: -1.5
    env_kwargs: {}
    """)
    assert load_hyperparams(env_id=ENV_ID) == legacy
    # v1: the same, trained without the sensor noise
    assert load_hyperparams(env_id=ROBUST_ENV_ID) == {**legacy,
                                                      "env_kwargs": {"sensor_noise": None}}
    zoo = {"policy_kwargs": "dict(net_arch=[64, dict(vf=[32])], activation_fn=th.nn.ReLU, "
                            "ortho_init=False, log_std_init=-2)",
           "normalize": "{'norm_obs': True, 'norm_reward': False, 'gamma': 0.98}",
           "gamma": 0.98,
           "callback": [{"agents.training.zoo.SmoothnessCallback": {"smoothness_coef": 0.5,
                                                           "smoothness_epochs": 2}}]}
    assert from_zoo(zoo) == {
        "policy_kwargs": {"net_arch": [64, {"vf": [32]}], "activation_fn": "relu",
                          "ortho_init": False, "log_std_init": -2},
        "normalize": {"norm_obs": True, "norm_reward": False}, "gamma": 0.98,
        "smoothness_coef": 0.5, "smoothness_epochs": 2}
    assert from_zoo({"normalize": True}) == {"normalize": {}}
    assert from_zoo({"normalize": False}) == {"normalize": {"norm_obs": False,
                                                            "norm_reward": False}}
    assert from_zoo({"callback": "agents.training.zoo.SmoothnessCallback"}) == {}
    # an rl-zoo3 override (a callback with another coefficient) replaces the file's
    assert load_hyperparams(overrides={"callback": [{"agents.training.zoo.SmoothnessCallback": {
        "smoothness_coef": 0.0}}]})["smoothness_coef"] == 0.0
    assert load_hyperparams(overrides={"policy_kwargs": "dict(activation_fn=nn.ELU)"})[
        "policy_kwargs"] == {**legacy["policy_kwargs"], "activation_fn": "elu"}


@pytest.mark.parametrize("block, match", [
    ({"policy_kwargs": "dict(activation_fn=__import__('os').system('true'))"},
     "not a literal"),
    ({"policy_kwargs": "dict(optimizer_class=th.optim.Adam)"}, "th.optim.Adam"),
    ({"policy_kwargs": "[1, 2]"}, "not a mapping"),
    ({"normalize": "dict(norm_obs=True"}, "not a Python expression"),
    ({"normalize": {"gamma": 0.9}, "gamma": 0.99}, "normalize.gamma 0.9"),
    ({"callback": ["rl_zoo3.callbacks.ParallelTrainCallback"]}, "runs only"),
    ({"callback": [{"agents.training.zoo.SmoothnessCallback": {"coef": 1.0}}]}, "takes"),
    ({"smoothness_coef": 1.0,
      "callback": [{"agents.training.zoo.SmoothnessCallback": {"smoothness_coef": 2.0}}]},
     "give it once"),
])
def test_from_zoo_refuses_what_it_cannot_read(block, match):
    with pytest.raises(ValueError, match=match):
        from_zoo(block)


# ----------------------------------------------------------------------------- the callback
def _tiny_ppo(cls=None, seed=0, **kwargs):
    from stable_baselines3 import PPO

    cls = cls or PPO
    return cls("MlpPolicy", gym.make(ENV_ID), n_steps=128, batch_size=64, n_epochs=1,
               seed=seed, device="cpu", **kwargs)


def _same_parameters(a, b) -> bool:
    return all(th.equal(pa, pb) for pa, pb in
               zip(a.policy.parameters(), b.policy.parameters(), strict=True))


def test_smoothness_callback_with_coefficient_zero_is_plain_ppo():
    plain = _tiny_ppo()
    plain.learn(384)
    with_cb = _tiny_ppo()
    with_cb.learn(384, callback=SmoothnessCallback(smoothness_coef=0.0))
    assert _same_parameters(with_cb, plain)


def test_smoothness_callback_trains_exactly_as_smooth_ppo():
    """Three updates: the phase of the first two runs at the next rollout's start, the last
    one's at the end of training; rl-zoo3 calls on_training_end once more, which must not
    run it twice."""
    smooth = _tiny_ppo(SmoothPPO, smoothness_coef=20.0, smoothness_sigma=0.05,
                       learning_rate=1e-2)
    smooth.learn(384)
    cb = SmoothnessCallback(smoothness_coef=20.0, smoothness_sigma=0.05)
    with_cb = _tiny_ppo(learning_rate=1e-2)
    with_cb.learn(384, callback=[cb])
    cb.on_training_end()
    assert _same_parameters(with_cb, smooth)
    plain = _tiny_ppo(learning_rate=1e-2)
    plain.learn(384)
    assert not _same_parameters(with_cb, plain)


def test_smoothness_callback_refuses_bad_arguments_and_a_second_phase():
    with pytest.raises(ValueError, match="smoothness_sigma"):
        SmoothnessCallback(smoothness_sigma=-0.1)
    with pytest.raises(ValueError, match="smoothness_epochs"):
        SmoothnessCallback(smoothness_epochs=0)
    model = _tiny_ppo(SmoothPPO, smoothness_coef=1.0)
    with pytest.raises(ValueError, match="twice"):
        model.learn(128, callback=SmoothnessCallback(smoothness_coef=1.0))


# ----------------------------------------------------------------------------- the run
def _replay(policy, n_episodes: int, seed: int = 0):
    """(return, length) of ``n_episodes`` of v0 under ``policy``, the first from ``seed``, on
    one torch thread as the replay in the subprocess."""
    threads = th.get_num_threads()
    th.set_num_threads(1)
    try:
        env = gym.make(ENV_ID)
        obs, _ = env.reset(seed=seed)
        out, ret, length = [], 0.0, 0
        while len(out) < n_episodes:
            obs, r, terminated, truncated, _ = env.step(policy.act(obs))
            ret, length = ret + r, length + 1
            if terminated or truncated:
                out.append((ret, length))
                (obs, _), ret, length = env.reset(), 0.0, 0
    finally:
        th.set_num_threads(threads)
    return out


def test_enjoy_replays_the_run_as_load_policy_flies_it(zoo_logs):
    logs, run, _ = zoo_logs
    out = _zoo("--algo", "ppo", "--env", ENV_ID, "--gym-packages", "airship_gym", "-f",
               str(logs), "--exp-id", "1", "--no-render", "-n", "1300", "--deterministic",
               "--seed", "0", "--device", "cpu", "--num-threads", "1",
               module="rl_zoo3.enjoy")
    rewards = [float(x) for x in re.findall(r"Episode Reward: ([-0-9.]+)", out)]
    lengths = [int(x) for x in re.findall(r"Episode Length (\d+)", out)]
    assert rewards and len(rewards) == len(lengths) and sum(lengths) <= 1300
    ours = _replay(load_policy(str(run)), len(rewards))
    assert lengths == [n for _, n in ours]
    assert rewards == pytest.approx([r for r, _ in ours], abs=0.006)  # printed to 0.01


def test_load_policy_loads_the_rl_zoo3_run_and_acts_as_sb3_predicts(zoo_logs):
    from stable_baselines3 import PPO

    _, run, _ = zoo_logs
    policy = load_policy(str(run))
    assert policy.name == run.name and policy.env_kwargs == {} and policy.obs_dim == 21
    model = PPO.load(run / f"{ENV_NAME}.zip", device="cpu")
    vn = pickle.loads((run / ENV_NAME / "vecnormalize.pkl").read_bytes())
    obs = np.random.default_rng(0).normal(0.0, 2.0, size=(64, 21)).astype(np.float32)
    expected, _ = model.predict(vn.normalize_obs(obs), deterministic=True)
    np.testing.assert_array_equal(policy.act(obs), expected)
    np.testing.assert_array_equal(policy.obs_mean, vn.obs_rms.mean)
    # the model file of the run's evaluation (taken at 2048 timesteps, before the last update)
    best = load_policy(str(run / "best_model.zip"))
    ref = PPO.load(run / "best_model.zip", device="cpu")
    for pa, pb in zip(best.model.policy.parameters(), ref.policy.parameters(), strict=True):
        assert th.equal(pa, pb)
    assert not np.array_equal(best.act(obs), policy.act(obs))


def test_zoo_run_gives_the_registered_env_kwargs_under_the_runs(tmp_path):
    params = tmp_path / f"{ROBUST_ENV_ID.replace('/', '-')}"
    params.mkdir()
    (tmp_path / f"{params.name}.zip").write_bytes(b"")
    # as rl-zoo3 writes them: yaml.dump of OrderedDicts
    (params / "args.yml").write_text(yaml.dump(OrderedDict(
        [("env", ROBUST_ENV_ID), ("env_kwargs", {"wind_max": 3.0})])))
    (params / "config.yml").write_text(yaml.dump(OrderedDict(
        [("env_kwargs", {"turbulence": 0.5, "wind_max": 4.0})])))
    run = zoo_run(tmp_path)
    assert run.env_id == ROBUST_ENV_ID and run.stats is None
    assert run.model == tmp_path / f"{params.name}.zip"
    assert run.env_kwargs == {**ROBUST_DEFAULTS, "turbulence": 0.5, "wind_max": 3.0}
    assert zoo_run(params) is None
    with pytest.raises(FileNotFoundError, match="best_model.zip"):
        zoo_run(tmp_path, "best_model.zip")


def test_optimize_runs_a_two_trial_study_on_the_env(tmp_path):
    import pandas as pd
    from stable_baselines3 import PPO

    logs, trials = tmp_path / "logs", tmp_path / "trials"
    _zoo("--algo", "ppo", "--env", ENV_ID, "--gym-packages", "airship_gym",
         "-conf", str(PPO_YML), "-n", "2048", "-f", str(logs), "--seed", "0",
         "--device", "cpu", "--num-threads", "1", "--hyperparams", "n_envs:2",
         "-optimize", "--n-trials", "2", "--n-startup-trials", "2", "--n-evaluations", "1",
         "--eval-episodes", "1", "--sampler", "random", "--pruner", "none",
         "--no-optim-plots", "--optimization-log-path", str(trials))
    (report,) = (logs / "ppo").glob(f"report_{ENV_NAME}_2-trials-2048-random-none_*.csv")
    study = pd.read_csv(report)
    assert list(study["state"]) == ["COMPLETE", "COMPLETE"]
    for _, trial in study.iterrows():
        # the trial trained on the env with the parameters it sampled
        model = PPO.load(trials / f"trial_{trial['number']}" / "best_model.zip", device="cpu")
        assert model.observation_space.shape == (21,)
        assert model.n_steps == 2 ** trial["params_n_steps_pow"]
        assert model.batch_size == 2 ** trial["params_batch_size_pow"]
        assert model.n_epochs == trial["params_n_epochs"]
        assert model.gamma == pytest.approx(1 - trial["params_one_minus_gamma"])
        evals = np.load(trials / f"trial_{trial['number']}" / "evaluations.npz")
        assert trial["value"] == pytest.approx(float(evals["results"][-1].mean()))


def test_record_video_films_the_run(zoo_logs, tmp_path):
    """``rl_zoo3.record_video`` (run with the ids registered): the frame of the reset and one
    per step, at the env's 10 frames per second."""
    from moviepy import VideoFileClip

    logs, _, _ = zoo_logs
    _zoo("record_video", "--algo", "ppo", "--env", ENV_ID, "-f", str(logs), "--exp-id", "1",
         "-n", "30", "--deterministic", "--seed", "0", "-o", str(tmp_path),
         module="agents.training.zoo")
    (video,) = tmp_path.glob("final-model-ppo-*-step-0-to-step-30.mp4")
    env = gym.make(ENV_ID, render_mode="rgb_array")
    env.reset(seed=0)
    height, width, _ = env.render().shape
    clip = VideoFileClip(str(video))
    try:
        assert clip.fps == 10 and clip.reader.n_frames == 31
        assert tuple(clip.size) == (width, height)
    finally:
        clip.close()
