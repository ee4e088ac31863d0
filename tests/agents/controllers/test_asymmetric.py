"""The asymmetric actor-critic: the env's privileged block, the policy that splits it, training,
loading and the warm start into it."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest
import torch

from agents.controllers.base import observation_kwargs
from agents.controllers.ppo.asymmetric import AsymmetricMlpPolicy
from agents.controllers.ppo.policy import PPOPolicy
from agents.controllers.registry import load_policy
from agents.training.hyperparams import load_hyperparams, with_registered_env_kwargs
from agents.training.train import make_model, make_training_env, train
from agents.training.warm_start import warm_start
from airship_gym.envs import ROBUST_ENV_ID, StationKeepingEnv
from airship_gym.envs.observation import OBS_DIM, OBS_HIGH, OBS_NAMES
from airship_gym.envs.vector import StationKeepingVectorEnv
from tests.helpers import ROOT, TINY_PPO, assert_acts_and_values_as_source

NOMINAL = ROOT / "agents" / "pretrained" / "ppo_station_keeping"
TINY_HP = {**TINY_PPO, "policy": "AsymmetricMlpPolicy"}


def _steps(env, actions):
    out = [env.reset(seed=11)[0]]
    for a in actions:
        out.append(env.step(a)[0])
    return np.array(out)


@pytest.mark.parametrize("integrator", [False, True])
def test_the_privileged_block_is_the_observation_without_sensor_noise(integrator):
    """With the sensors as built the first entries carry the noise and the block after them is
    what the same env observes without any (the noise draws do not touch the dynamics); with
    exact sensors the block repeats entries 0-20 to the bit. (In steady wind: turbulence
    draws from the generator the noise draws from, so with both on the two envs would fly
    other gusts.)"""
    n = OBS_DIM + (3 if integrator else 0)
    rng = np.random.default_rng(4)
    actions = rng.uniform(-1, 1, (60, 7)).astype(np.float32)
    common = dict(integrator=integrator, actuators=True, wind_max=3.0)
    noisy = StationKeepingEnv(sensor_noise=True, privileged=True, **common)
    assert noisy.obs_dim == n + OBS_DIM and noisy.actor_obs_dim == n
    assert noisy.observation_space.shape == (n + OBS_DIM,)
    np.testing.assert_array_equal(noisy.observation_space.high[n:], OBS_HIGH.astype(np.float32))
    assert noisy.obs_names[n:] == tuple("true_" + k for k in OBS_NAMES)
    clean = StationKeepingEnv(privileged=False, **common)
    a, b = _steps(noisy, actions), _steps(clean, actions)
    np.testing.assert_array_equal(a[:, n:], b[:, :OBS_DIM])
    assert np.abs(a[:, :3] - b[:, :3]).max() > 0.01  # the actor's entries are noisy
    exact = StationKeepingEnv(privileged=True, **common)
    c = _steps(exact, actions)
    np.testing.assert_array_equal(c[:, n:], c[:, :OBS_DIM])
    np.testing.assert_array_equal(c[:, :n], b)


def test_vector_env_equals_the_single_env_with_the_privileged_block():
    kw = dict(integrator=True, sensor_noise=True, actuators=True, randomize=True,
              turbulence=1.0, privileged=True)
    venv = StationKeepingVectorEnv(num_envs=3, **kw)
    obs_v, _ = venv.reset(seed=[5, 6, 7])
    envs = [StationKeepingEnv(**kw) for _ in range(3)]
    obs_s = np.array([e.reset(seed=s)[0] for e, s in zip(envs, (5, 6, 7))])
    np.testing.assert_array_equal(obs_v, obs_s)
    rng = np.random.default_rng(1)
    for _ in range(20):
        a = rng.uniform(-1, 1, (3, 7)).astype(np.float32)
        obs_v = venv.step(a)[0]
        obs_s = np.array([e.step(a[i])[0] for i, e in enumerate(envs)])
        np.testing.assert_array_equal(obs_v, obs_s)


def test_privileged_is_a_strict_boolean():
    with pytest.raises((TypeError, ValueError), match="privileged"):
        StationKeepingEnv(privileged="yes")


def test_the_actor_ignores_the_block_and_the_critic_reads_it(tmp_path):
    space = gym.spaces.Box(-10, 10, (45,), np.float32)
    act = gym.spaces.Box(-1, 1, (7,), np.float32)
    pol = AsymmetricMlpPolicy(space, act, lambda _: 3e-4, actor_dim=24,
                              net_arch=dict(pi=[16, 16], vf=[16, 16]))
    assert pol.mlp_extractor.policy_net[0].in_features == 24
    assert pol.mlp_extractor.value_net[0].in_features == 45
    o = torch.randn(8, 45)
    o2 = o.clone()
    o2[:, 24:] += 2.0
    with torch.no_grad():
        m1 = pol.get_distribution(o).distribution.mean
        m2 = pol.get_distribution(o2).distribution.mean
        m3 = pol.get_distribution(o[:, :24]).distribution.mean
        v1, v2 = pol.predict_values(o), pol.predict_values(o2)
        v3, _, _ = pol.evaluate_actions(o, m1)
    torch.testing.assert_close(m1, m2, rtol=0, atol=0)
    torch.testing.assert_close(m1, m3, rtol=0, atol=0)
    assert (v1 - v2).abs().max() > 1e-3
    torch.testing.assert_close(v3.reshape(-1), v1.reshape(-1), rtol=0, atol=0)
    for bad in (0, 45, 2.5, True):
        with pytest.raises(ValueError, match="actor_dim"):
            AsymmetricMlpPolicy(space, act, lambda _: 3e-4, actor_dim=bad)


def test_the_hyperparameters_pair_the_policy_with_the_block():
    hp = with_registered_env_kwargs(load_hyperparams(env_id=ROBUST_ENV_ID, overrides=TINY_HP),
                                    ROBUST_ENV_ID)
    assert hp["env_kwargs"]["privileged"] is True
    with pytest.raises(ValueError, match="AsymmetricMlpPolicy"):
        load_hyperparams(env_id=ROBUST_ENV_ID, overrides={"env_kwargs": {"privileged": True}})
    with pytest.raises(ValueError, match="privileged"):
        load_hyperparams(env_id=ROBUST_ENV_ID,
                         overrides={**TINY_HP, "env_kwargs": {"privileged": False}})
    with pytest.raises(ValueError, match="actor_dim"):
        load_hyperparams(env_id=ROBUST_ENV_ID,
                         overrides={**TINY_HP, "policy_kwargs": {"actor_dim": 24}})


def test_a_trained_asymmetric_policy_loads_and_flies_without_the_block(tmp_path):
    """Trained with the block, the policy acts on the first 24 entries: its action on a
    plain v1 observation is the network's on the privileged one, and the evaluation builds it
    a plain env (with the integrator zone it trained with)."""
    run = tmp_path / "run"
    train(run, env_id=ROBUST_ENV_ID, total_timesteps=512, overrides=TINY_HP,
          progress_bar=False, checkpoint_every=256,
          )
    p = load_policy(str(run))
    assert isinstance(p, PPOPolicy) and p.obs_dim == 24 and p.obs_mean.shape == (24,)
    assert observation_kwargs(p) == {"integrator": True}
    plain = gym.make(ROBUST_ENV_ID)
    p.check_env(plain)
    priv = gym.make(ROBUST_ENV_ID, privileged=True)
    o, _ = priv.reset(seed=3)
    o_plain, _ = plain.reset(seed=3)
    np.testing.assert_array_equal(o[:24], o_plain)
    np.testing.assert_array_equal(p.act(o), p.act(o_plain))
    with open(run / "vecnormalize.pkl", "rb") as fh:
        vn = pickle.load(fh)
    z = np.clip((o - vn.obs_rms.mean) / np.sqrt(vn.obs_rms.var + vn.epsilon), -10, 10)
    with torch.no_grad():
        want = p.model.policy.get_distribution(
            torch.as_tensor(z[None], dtype=torch.float32)).distribution.mean.numpy()[0]
    np.testing.assert_allclose(p.act_unclipped(o_plain), want, rtol=0, atol=1e-6)


def test_observation_kwargs_carry_the_integrator_zone_of_the_run():
    p = load_policy("nominal")
    assert observation_kwargs(p) == {}
    p.env_kwargs = {"integrator_zone": None}
    p.model.policy.actor_dim = 24  # a stand-in for a v1 policy
    try:
        assert observation_kwargs(p) == {"integrator": True, "integrator_zone": None}
    finally:
        del p.model.policy.actor_dim


def test_warm_start_into_the_asymmetric_policy_keeps_the_source_and_seeds_the_block():
    """From the v0 source: the actor acts as the source whatever the integrator and block
    entries hold, the critic values as the source (the block's columns are zero), and the
    block's normaliser statistics are the source's v0 statistics."""
    hp = with_registered_env_kwargs(load_hyperparams(env_id=ROBUST_ENV_ID, overrides=TINY_HP),
                                    ROBUST_ENV_ID)
    venv = make_training_env(hp, seed=0)
    model = make_model(hp, venv, seed=0)
    info = warm_start(model, "nominal")
    assert info["obs_dim"] == (21, 45)
    with open(NOMINAL / "vecnormalize.pkl", "rb") as fh:
        src_vn = pickle.load(fh)
    np.testing.assert_array_equal(venv.obs_rms.mean[24:], src_vn.obs_rms.mean)
    np.testing.assert_array_equal(venv.obs_rms.var[24:], src_vn.obs_rms.var)
    np.testing.assert_array_equal(venv.obs_rms.mean[21:24], 0.0)
    assert_acts_and_values_as_source(model, venv, "nominal",
                                     np.random.default_rng(2).normal(0.0, 1.0, (32, 45)), 21)
    venv.close()


def test_warm_start_from_a_v1_source_seeds_the_block_from_its_v0_entries():
    """From the robust (24-entry) source into an asymmetric v1 policy, whose actor sees
    exactly those 24: the block's statistics are the source's first 21, the actor's all 24."""
    hp = with_registered_env_kwargs(load_hyperparams(env_id=ROBUST_ENV_ID, overrides=TINY_HP),
                                    ROBUST_ENV_ID)
    venv = make_training_env(hp, seed=0)
    model = make_model(hp, venv, seed=0)
    info = warm_start(model, "robust")
    assert info["obs_dim"] == (24, 45)
    src = ROOT / "agents" / "pretrained" / "ppo_robust" / "vecnormalize.pkl"
    with open(src, "rb") as fh:
        src_vn = pickle.load(fh)
    np.testing.assert_array_equal(venv.obs_rms.mean[:24], src_vn.obs_rms.mean)
    np.testing.assert_array_equal(venv.obs_rms.mean[24:], src_vn.obs_rms.mean[:21])
    np.testing.assert_array_equal(venv.obs_rms.var[24:], src_vn.obs_rms.var[:21])
    venv.close()
