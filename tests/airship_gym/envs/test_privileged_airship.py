"""The drawn airship in the critic's block (``privileged_airship=True``): its entries by hand,
the vector env row by row across an autoreset, and training, loading and the warm start of an
asymmetric policy whose critic reads it."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest

from agents.controllers.ppo.policy import PPOPolicy
from agents.controllers.registry import load_policy
from agents.training.hyperparams import load_hyperparams, with_registered_env_kwargs
from agents.training.train import make_model, make_training_env, train
from agents.training.warm_start import warm_start
from airship_gym import AirshipParams
from airship_gym.envs import ROBUST_ENV_ID, StationKeepingEnv
from airship_gym.envs.sb3 import StationKeepingSB3VecEnv
from airship_gym.envs.station_keeping import AIRSHIP_OBS_NAMES, N_AIRSHIP_OBS
from tests.helpers import ROOT, TINY_PPO, assert_acts_and_values_as_source

ROBUST = ROOT / "agents" / "pretrained" / "ppo_robust"
TINY_HP = {**TINY_PPO, "policy": "AsymmetricMlpPolicy",
           "env_kwargs": {"sensor_noise": None, "privileged_airship": True}}


def test_the_airship_entries_by_hand():
    """5 % heavy, the CG 2 cm forward, 30 % more drag, Munk efficiency 0.1 lower, 5 % less
    thrust: (0.05 / 0.1, 0.02 / 0.05, 0.3 / 0.3, -0.1 / 0.2, -0.05 / 0.1) and zeros elsewhere;
    all zero on the nominal airship; the same after steps."""
    p = AirshipParams.as800()
    q = p.replace(mass=1.05 * p.mass, a_x=0.02, C_D0=1.3 * p.C_D0,
                  thrust_max=0.95 * p.thrust_max, eta_k=p.eta_k - 0.1)
    env = StationKeepingEnv(integrator=True, privileged=True, privileged_airship=True)
    assert env.actor_obs_dim == 24 and env.obs_dim == 24 + 21 + N_AIRSHIP_OBS
    assert env.airship_obs_at == 45 and env.obs_names[45:] == AIRSHIP_OBS_NAMES
    assert env.observation_space.shape == (60,)
    np.testing.assert_array_equal(env.observation_space.high[45:], 10.0)
    want = np.zeros(N_AIRSHIP_OBS)
    for name, v in (("mass", 0.5), ("a_x", 0.4), ("drag", 1.0), ("munk", -0.5),
                    ("thrust", -0.5)):
        want[AIRSHIP_OBS_NAMES.index("true_" + name)] = v
    o, _ = env.reset(seed=1, options={"params": q})
    np.testing.assert_allclose(o[45:], want, rtol=0, atol=1e-6)
    rng = np.random.default_rng(0)
    for _ in range(5):
        o = env.step(rng.uniform(-1, 1, 7).astype(np.float32))[0]
        np.testing.assert_allclose(o[45:], want, rtol=0, atol=1e-6)
    o, _ = env.reset(seed=1)
    np.testing.assert_array_equal(o[45:], 0.0)
    plain = StationKeepingEnv(integrator=True, privileged=True)
    np.testing.assert_array_equal(o[:45], plain.reset(seed=1)[0])


def test_the_block_needs_the_privileged_block_and_a_strict_boolean():
    with pytest.raises(ValueError, match="privileged=True"):
        StationKeepingEnv(privileged_airship=True)
    with pytest.raises(TypeError, match="privileged_airship"):
        StationKeepingEnv(privileged=True, privileged_airship="yes")


def test_the_adapter_keeps_each_episode_s_airship_across_an_autoreset():
    """Randomized airships in the SB3 adapter (same-step autoreset): the ended episodes'
    terminal observations carry the airship they flew, the new observations the one just
    drawn, each the single env's block of that episode's parameter vector, row by row."""
    kw = dict(randomize=True, integrator=True, privileged=True, privileged_airship=True)
    venv = StationKeepingSB3VecEnv(num_envs=3, max_episode_steps=5, **kw)
    venv.seed(7)
    obs = venv.reset()
    single = StationKeepingEnv(**kw)
    at = single.airship_obs_at

    def block(P):
        out = np.zeros(N_AIRSHIP_OBS)
        from airship_gym.envs.station_keeping import airship_observation

        airship_observation(P, single.model.P, single._airship_div, out)
        return out.astype(np.float32)

    before = venv.venv._P.copy()
    assert len({tuple(r) for r in obs[:, at:]}) == 3  # three different airships
    for i in range(3):
        np.testing.assert_array_equal(obs[i, at:], block(before[i]))
    for _ in range(5):
        obs, _, dones, infos = venv.step(np.zeros((3, 7), np.float32))
    assert dones.all()
    after = venv.venv._P
    for i in range(3):
        np.testing.assert_array_equal(infos[i]["terminal_observation"][at:], block(before[i]))
        np.testing.assert_array_equal(obs[i, at:], block(after[i]))
        assert not np.array_equal(obs[i, at:], infos[i]["terminal_observation"][at:])
    venv.close()


def test_the_hyperparameters_give_the_block_to_the_asymmetric_critic_only():
    hp = with_registered_env_kwargs(load_hyperparams(env_id=ROBUST_ENV_ID, overrides=TINY_HP),
                                    ROBUST_ENV_ID)
    assert hp["env_kwargs"]["privileged"] is True
    with pytest.raises(ValueError, match="AsymmetricMlpPolicy"):
        load_hyperparams(env_id=ROBUST_ENV_ID,
                         overrides={"env_kwargs": {"privileged_airship": True}})


def test_warm_start_from_the_robust_policy_acts_and_values_as_its_source():
    """From the shipped robust policy into an asymmetric critic with both blocks: the actor
    acts as the source, the critic values as the source whatever the blocks hold (their
    columns start at zero), the noise-free block gets the source's first 21 statistics and
    the airship block mean 0, variance 1."""
    hp = with_registered_env_kwargs(load_hyperparams(env_id=ROBUST_ENV_ID, overrides=TINY_HP),
                                    ROBUST_ENV_ID)
    venv = make_training_env(hp, seed=0)
    model = make_model(hp, venv, seed=0)
    assert model.policy.actor_dim == 24 and venv.observation_space.shape == (60,)
    info = warm_start(model, "robust")
    assert info["obs_dim"] == (24, 60)
    with open(ROBUST / "vecnormalize.pkl", "rb") as fh:
        src_vn = pickle.load(fh)
    np.testing.assert_array_equal(venv.obs_rms.mean[24:45], src_vn.obs_rms.mean[:21])
    np.testing.assert_array_equal(venv.obs_rms.mean[45:], 0.0)
    np.testing.assert_array_equal(venv.obs_rms.var[45:], 1.0)
    assert_acts_and_values_as_source(model, venv, "robust",
                                     np.random.default_rng(3).normal(0.0, 1.0, (32, 60)), 24)
    assert model.policy.mlp_extractor.value_net[0].in_features == 60
    venv.close()


def test_a_policy_trained_with_the_block_loads_and_flies_without_it(tmp_path):
    run = tmp_path / "run"
    train(run, env_id=ROBUST_ENV_ID, total_timesteps=512, overrides=TINY_HP,
          progress_bar=False, checkpoint_every=256)
    p = load_policy(str(run))
    assert isinstance(p, PPOPolicy) and p.obs_dim == 24
    plain = gym.make(ROBUST_ENV_ID)
    p.check_env(plain)
    full = gym.make(ROBUST_ENV_ID, privileged=True, privileged_airship=True)
    o, _ = full.reset(seed=4)
    o_plain, _ = plain.reset(seed=4)
    np.testing.assert_array_equal(o[:24], o_plain)
    np.testing.assert_array_equal(p.act(o), p.act(o_plain))
