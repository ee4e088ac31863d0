"""Warm start (``init_from``): a new run begins from a trained policy's weights."""

from __future__ import annotations

import pickle
import shutil

import numpy as np
import pytest
import torch
import yaml

from agents.controllers.registry import load_policy
from agents.training.hyperparams import load_hyperparams, with_registered_env_kwargs
from agents.training.train import make_model, make_training_env, train
from agents.training.warm_start import resolve_source, warm_start
from airship_gym.envs import ROBUST_ENV_ID
from tests.helpers import ROOT, TINY_PPO

NOMINAL = ROOT / "agents" / "pretrained" / "ppo_station_keeping"
TINY_HP = dict(TINY_PPO)


def _robust_model(**hp_overrides):
    hp = with_registered_env_kwargs(load_hyperparams(env_id=ROBUST_ENV_ID,
                                                     overrides={**TINY_HP, **hp_overrides}),
                                    ROBUST_ENV_ID)
    venv = make_training_env(hp, seed=0)
    return make_model(hp, venv, seed=0), venv


def test_the_warm_started_network_computes_what_its_source_computes():
    """The v1 network after the warm start acts (and values) exactly as the v0 source on any
    observation, whatever the three new integrator entries hold: their input columns are
    zero, every other weight is the source's."""
    from stable_baselines3 import PPO

    model, venv = _robust_model()
    info = warm_start(model, "nominal")
    assert info["obs_dim"] == (21, 24) and info["new_entries"] == 3
    src = load_policy("nominal")
    src_model = PPO.load(NOMINAL / "model.zip", device="cpu")
    rng = np.random.default_rng(0)
    raw = rng.normal(0.0, 1.0, (64, 24)) * np.r_[np.ones(21), 3.0 * np.ones(3)]
    norm = venv.normalize_obs(raw.astype(np.float32))
    new_action, _ = model.predict(norm, deterministic=True)
    np.testing.assert_allclose(new_action, src.act(raw[:, :21]), rtol=0, atol=1e-6)
    # the value heads agree too: the source's value of its own normalised input
    src_norm = np.clip((raw[:, :21] - src.obs_mean) / np.sqrt(src.obs_var + src.epsilon),
                       -src.clip_obs, src.clip_obs)
    with torch.no_grad():
        v_new = model.policy.predict_values(torch.as_tensor(norm, dtype=torch.float32))
        v_src = src_model.policy.predict_values(torch.as_tensor(src_norm, dtype=torch.float32))
    np.testing.assert_allclose(v_new.numpy(), v_src.numpy(), rtol=0, atol=1e-5)
    # and the new columns are exactly zero, the log std the source's
    for name, p in model.policy.named_parameters():
        if name.endswith("mlp_extractor.policy_net.0.weight") or \
                name.endswith("mlp_extractor.value_net.0.weight"):
            assert torch.count_nonzero(p[:, 21:]) == 0
    np.testing.assert_array_equal(model.policy.log_std.detach().numpy(),
                                  src_model.policy.log_std.detach().numpy())
    venv.close()


def test_the_normaliser_statistics_are_carried_over_and_new_entries_start_at_unit_scale():
    model, venv = _robust_model()
    warm_start(model, NOMINAL)
    with open(NOMINAL / "vecnormalize.pkl", "rb") as fh:
        src = pickle.load(fh)
    rms = venv.obs_rms
    np.testing.assert_array_equal(rms.mean[:21], src.obs_rms.mean)
    np.testing.assert_array_equal(rms.var[:21], src.obs_rms.var)
    np.testing.assert_array_equal(rms.mean[21:], 0.0)
    np.testing.assert_array_equal(rms.var[21:], 1.0)
    assert rms.count == src.obs_rms.count
    assert venv.ret_rms.var == pytest.approx(float(src.ret_rms.var), rel=0, abs=0)
    venv.close()


def test_a_source_that_does_not_fit_is_refused_naming_the_part(tmp_path):
    with pytest.raises(FileNotFoundError, match="init_from"):
        resolve_source(tmp_path / "nothing")
    half = tmp_path / "half"
    half.mkdir()
    shutil.copy(NOMINAL / "model.zip", half / "model.zip")
    with pytest.raises(FileNotFoundError, match="vecnormalize.pkl"):
        resolve_source(half)
    with pytest.raises(TypeError, match="init_from"):
        resolve_source(3)
    model, venv = _robust_model(policy_kwargs={"net_arch": {"pi": [64, 64], "vf": [64, 64]}})
    with pytest.raises(ValueError, match="net_arch"):
        warm_start(model, "nominal")
    venv.close()


def test_a_run_with_init_from_starts_from_the_source_and_records_it(tmp_path):
    """train() with init_from: the config names the source; after a single tiny update the
    policy is still close to the source (it was not re-initialised), unlike a cold start."""
    run = tmp_path / "warm"
    train(run, seed=0, total_timesteps=256, checkpoint_every=256, eval_every=None,
          progress_bar=False, command="test", env_id=ROBUST_ENV_ID,
          overrides={**TINY_HP, "init_from": "nominal", "learning_rate": 1e-5})
    cfg = yaml.safe_load((run / "config.yml").read_text())
    assert cfg["hyperparams"]["init_from"] == "nominal"
    cold = tmp_path / "cold"
    train(cold, seed=0, total_timesteps=256, checkpoint_every=256, eval_every=None,
          progress_bar=False, command="test", env_id=ROBUST_ENV_ID,
          overrides={**TINY_HP, "learning_rate": 1e-5})
    src = load_policy("nominal")
    rng = np.random.default_rng(1)
    obs = rng.normal(0.0, 1.0, (32, 24))
    obs[:, :21] = obs[:, :21] * np.sqrt(src.obs_var) + src.obs_mean
    obs[:, 21:] = 0.0
    ref = src.act(obs[:, :21])
    warm_err = np.abs(load_policy(str(run)).act(obs) - ref).max()
    cold_err = np.abs(load_policy(str(cold)).act(obs) - ref).max()
    assert warm_err < 0.05 < cold_err
    with pytest.raises(ValueError, match="init_from"):
        train(tmp_path / "bad", seed=0, total_timesteps=256, progress_bar=False,
              env_id=ROBUST_ENV_ID, overrides={**TINY_HP, "init_from": ""})


def test_frozen_normalisation_keeps_the_source_statistics_through_training(tmp_path):
    """freeze_normalization: after training, the run's observation statistics are still the
    source's (a warm start without it lets them drift); it needs init_from and a bool."""
    with open(NOMINAL / "vecnormalize.pkl", "rb") as fh:
        src = pickle.load(fh)
    runs = {}
    for frozen in (True, False):
        run = tmp_path / f"frozen_{frozen}"
        train(run, seed=0, total_timesteps=512, checkpoint_every=512, eval_every=None,
              progress_bar=False, command="test", env_id=ROBUST_ENV_ID,
              overrides={**TINY_HP, "init_from": "nominal",
                         "freeze_normalization": frozen})
        with open(run / "vecnormalize.pkl", "rb") as fh:
            runs[frozen] = pickle.load(fh)
    np.testing.assert_array_equal(runs[True].obs_rms.mean[:21], src.obs_rms.mean)
    np.testing.assert_array_equal(runs[True].obs_rms.var[:21], src.obs_rms.var)
    assert runs[True].obs_rms.count == src.obs_rms.count
    assert runs[False].obs_rms.count == src.obs_rms.count + 512 + TINY_HP["n_envs"]
    assert not np.array_equal(runs[False].obs_rms.mean[:21], src.obs_rms.mean)
    for bad, match in (("yes", "true or false"), (True, "needs init_from")):
        over = {**TINY_HP, "freeze_normalization": bad}
        if bad == "yes":
            over["init_from"] = "nominal"
        with pytest.raises(ValueError, match=match):
            train(tmp_path / f"bad_{bad}", seed=0, total_timesteps=256, progress_bar=False,
                  env_id=ROBUST_ENV_ID, overrides=over)
