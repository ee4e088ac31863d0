"""Stacked observations (rl-zoo3's ``frame_stack``): training, the policy's memory, warm
start, resume and the closed-loop check of a policy that sees its last k observations."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import torch

from agents.closed_loop.check import participation
from agents.closed_loop.loop import ClosedLoop
from agents.controllers.ppo.policy import PPOPolicy
from agents.controllers.registry import load_policy
from agents.training.hyperparams import load_hyperparams, with_registered_env_kwargs
from agents.training.train import make_model, make_training_env, train
from agents.training.warm_start import warm_start
from airship_gym import AirshipModel
from airship_gym.analysis.trim import trim_station_keeping
from airship_gym.envs import ROBUST_ENV_ID
from tests.helpers import TINY_PPO

TINY_HP = dict(TINY_PPO)


def _stacked_model(k: int, env_id: str = ROBUST_ENV_ID, **hp_overrides):
    hp = with_registered_env_kwargs(load_hyperparams(env_id=env_id, overrides={
        **TINY_HP, "frame_stack": k, **hp_overrides}), env_id)
    venv = make_training_env(hp, seed=0)
    return make_model(hp, venv, seed=0), venv


@pytest.mark.parametrize("k", [0, -1, 1.5, True, "4", 33])
def test_a_frame_stack_that_is_not_a_count_is_refused(k):
    with pytest.raises(ValueError, match="frame_stack"):
        _stacked_model(k)


def test_frame_stack_with_the_asymmetric_critic_is_refused():
    with pytest.raises(ValueError, match="frame_stack must be 1 with policy Asymmetric"):
        _stacked_model(2, policy="AsymmetricMlpPolicy")


def test_the_policy_acts_as_the_model_on_vecframestack_across_episode_ends():
    """PPOPolicy of a 3-frame model, fed the raw observations one step at a time with
    ``reset()`` at each episode start, gives ``model.predict`` on SB3's stacked normalized
    observations, through two episode ends (zeros before an episode's first frame)."""
    model, venv = _stacked_model(3, env_kwargs={"max_episode_steps": 7, "sensor_noise": None})
    norm = model.get_vec_normalize_env()
    norm.training = False
    # statistics that are not the identity, so that the frames are really normalized
    rng = np.random.default_rng(1)
    norm.obs_rms.mean = rng.normal(0.0, 0.3, 24)
    norm.obs_rms.var = rng.uniform(0.5, 2.0, 24)
    with torch.no_grad():  # random weights reach every frame
        for p in model.policy.parameters():
            p.add_(0.3 * torch.randn_like(p))
    policy = PPOPolicy.from_model(model, norm)
    assert policy.frame_stack == 3 and policy.obs_dim == 24 and policy.memory_size == 48
    assert policy.memory_names[:2] == ["pos_forward[t-2]", "pos_right[t-2]"]
    assert policy.memory_names[-1] == "int_down[t-1]"
    obs = venv.reset()
    policy.reset()
    ends = 0
    for _ in range(16):
        expected, _ = model.predict(obs, deterministic=True)
        got = policy.act(norm.get_original_obs())
        np.testing.assert_allclose(got, np.clip(expected, -1, 1), rtol=0, atol=1e-6)
        obs, _, done, _ = venv.step(expected)
        if done.all():
            ends += 1
            policy.reset()
        else:
            assert not done.any()
    assert ends == 2
    venv.close()


def test_act_advances_the_memory_and_act_unclipped_does_not():
    model, venv = _stacked_model(3)
    policy = PPOPolicy.from_model(model, model.get_vec_normalize_env())
    policy.reset()
    o1, o2 = (np.random.default_rng(s).normal(0, 1, 24) for s in (1, 2))
    before = policy.get_memory()
    policy.act_unclipped(o1)
    np.testing.assert_array_equal(policy.get_memory(), before)
    policy.act(o1)
    policy.act(o2)
    m = policy.get_memory()
    np.testing.assert_allclose(m[:24], policy.normalize(o1), rtol=0, atol=0)
    np.testing.assert_allclose(m[24:], policy.normalize(o2), rtol=0, atol=0)
    with pytest.raises(ValueError, match="memory must have shape"):
        policy.set_memory(np.zeros(24))
    policy.act(np.stack([o1, o2, o1]))  # a batch: one memory row per observation
    assert policy.get_memory().shape == (3, 48)
    with pytest.raises(ValueError, match="memory holds 3 rows"):
        policy.act(o1)
    venv.close()


def test_warm_start_puts_the_source_on_the_newest_frame():
    """A 4-frame network started from the (memoryless) robust policy computes the source's
    action and value whatever the three older frames hold."""
    from stable_baselines3 import PPO

    model, venv = _stacked_model(4)
    info = warm_start(model, "robust")
    assert info["frame_stack"] == (1, 4) and info["obs_dim"] == (24, 24)
    src = load_policy("robust")
    src_model = PPO.load(_robust_folder(), device="cpu")
    rng = np.random.default_rng(0)
    frames = rng.normal(0.0, 1.5, (32, 4, 24)).astype(np.float32)
    with torch.no_grad():
        x = torch.as_tensor(frames.reshape(32, 96))
        a_new = model.policy.get_distribution(x).distribution.mean.numpy()
        a_src = src_model.policy.get_distribution(
            torch.as_tensor(frames[:, -1])).distribution.mean.numpy()
        v_new = model.policy.predict_values(x).numpy()
        v_src = src_model.policy.predict_values(torch.as_tensor(frames[:, -1])).numpy()
    np.testing.assert_allclose(a_new, a_src, rtol=0, atol=1e-6)
    np.testing.assert_allclose(v_new, v_src, rtol=0, atol=1e-5)
    for name, p in model.policy.named_parameters():
        if name.endswith(".0.weight") and "mlp_extractor" in name:
            assert torch.count_nonzero(p[:, :72]) == 0
    np.testing.assert_array_equal(venv.obs_rms.mean, src.obs_mean)
    venv.close()


def _robust_folder():
    from agents.training.warm_start import resolve_source

    return resolve_source("robust") / "model.zip"


def test_a_stacked_source_maps_its_frames_onto_the_newest_ones(tmp_path):
    """A 2-frame source into a 3-frame run: its two frames become the two newest."""
    src_model, src_venv = _stacked_model(2)
    with torch.no_grad():
        for p in src_model.policy.parameters():
            p.add_(0.2 * torch.randn_like(p))
    folder = tmp_path / "src"
    folder.mkdir()
    src_model.save(folder / "model.zip")
    src_venv.save(str(folder / "vecnormalize.pkl"))
    assert PPOPolicy.load(folder).frame_stack == 2
    model, venv = _stacked_model(3)
    assert warm_start(model, folder)["frame_stack"] == (2, 3)
    frames = np.random.default_rng(3).normal(0.0, 1.0, (16, 3, 24)).astype(np.float32)
    with torch.no_grad():
        a_new = model.policy.get_distribution(
            torch.as_tensor(frames.reshape(16, 72))).distribution.mean.numpy()
        a_src = src_model.policy.get_distribution(
            torch.as_tensor(frames[:, 1:].reshape(16, 48))).distribution.mean.numpy()
    np.testing.assert_allclose(a_new, a_src, rtol=0, atol=1e-6)
    # and not the other way round
    small, small_venv = _stacked_model(1)
    with pytest.raises(ValueError, match="can add frames, not drop them"):
        warm_start(small, folder)
    for v in (src_venv, venv, small_venv):
        v.close()


def test_a_stacked_run_saves_loads_and_resumes_exactly(tmp_path, monkeypatch):
    """Train 2 frames a little, interrupted in an update and resumed: the weights equal the
    uninterrupted run's bit for bit (the frames in flight are part of the checkpoint), and
    the folder loads as a 2-frame policy."""
    from agents.controllers.ppo.smooth import SmoothPPO

    kw = {"seed": 0, "total_timesteps": 1024, "checkpoint_every": 256, "eval_every": None,
          "progress_bar": False, "command": "test",
          "overrides": {**TINY_HP, "frame_stack": 2}}
    ref = tmp_path / "ref"
    train(ref, **kw)
    run = tmp_path / "run"
    calls = []
    update = SmoothPPO.train

    def crashing_update(self):
        calls.append(1)
        if len(calls) == 3:  # in the update of the rollout that reached 768
            raise KeyboardInterrupt
        update(self)

    monkeypatch.setattr(SmoothPPO, "train", crashing_update)
    with pytest.raises(KeyboardInterrupt):
        train(run, **kw)
    monkeypatch.setattr(SmoothPPO, "train", update)
    res = train(run, resume=True, **{k: v for k, v in kw.items() if k != "overrides"})
    assert res.resumed_from == 512
    a, b = (PPOPolicy.load(r) for r in (ref, run))
    assert a.frame_stack == b.frame_stack == 2 and a.obs_dim == 21
    for (name, pa), (_, pb) in zip(a.model.policy.state_dict().items(),
                                   b.model.policy.state_dict().items()):
        assert torch.equal(pa, pb), name
    with open(run / "vecnormalize.pkl", "rb") as fh:
        assert pickle.load(fh).obs_rms.mean.shape == (21,)


def test_a_stacked_model_with_a_normalizer_of_another_size_is_refused(tmp_path):
    model, venv = _stacked_model(2)
    other, other_venv = _stacked_model(1, env_id="airship_gym/StationKeeping-v0")
    model.save(tmp_path / "model.zip")
    other_venv.save(str(tmp_path / "vecnormalize.pkl"))  # 21 entries for a 48-entry model
    with pytest.raises(ValueError, match="observation space"):
        PPOPolicy.load(tmp_path)
    venv.close()
    other_venv.close()


def test_the_closed_loop_of_an_unused_history_has_the_source_poles_and_the_shift_at_zero():
    """A 3-frame policy that ignores its older frames (the warm start's zero columns): its
    loop matrix is block-triangular, so its eigenvalues are the memoryless source's, on the
    same airship and wind, and 2 x 24 more at mu = 0 (the shift register of the frames,
    nilpotent: the older frames feed nothing back)."""
    model, venv = _stacked_model(3, env_id="airship_gym/StationKeeping-v0")
    warm_start(model, "nominal")
    stacked = PPOPolicy.from_model(model, model.get_vec_normalize_env())
    source = load_policy("nominal")
    air = AirshipModel()
    wind = np.array([-3.0, 0.0, 0.0])
    tr = trim_station_keeping(air, wind)
    a, b = ClosedLoop(source, air, wind), ClosedLoop(stacked, air, wind)
    assert b.n == a.n + 42 and b.memory_names[0] == "pos_forward[t-2]"
    za = a.initial_state(tr.state, tr.action)
    zb = b.initial_state(tr.state, tr.action)
    # at a common point with the older frames at the newest one's value
    x, act, _ = a.split(za)
    frame = stacked.normalize(a.obs(x, act)).astype(np.float64)
    zb = np.concatenate([za, frame, frame])
    mu_a = np.linalg.eigvals(a.jacobian(za))
    M = b.jacobian(zb)
    np.testing.assert_allclose(M[:a.n, :a.n], a.jacobian(za), rtol=0, atol=1e-5)
    np.testing.assert_allclose(M[:a.n, a.n:], 0.0, rtol=0, atol=1e-6)  # nothing fed back
    # the shift: the older frame takes the newer one's place, the newer one the observation
    np.testing.assert_array_equal(M[a.n:a.n + 21, a.n + 21:], np.eye(21))
    mu_b, _, _ = participation(M)
    big = mu_b[np.abs(mu_b) > 1e-3]
    assert big.size == mu_a[np.abs(mu_a) > 1e-3].size
    for m in mu_a[np.abs(mu_a) > 1e-3]:
        assert np.min(np.abs(big - m)) < 1e-4
    assert np.sum(np.abs(mu_b) <= 1e-3) == np.sum(np.abs(mu_a) <= 1e-3) + 42
    venv.close()


def test_the_stacked_jacobian_predicts_one_step_of_the_loop_with_every_frame_used():
    """With weights on every frame, ``M dz`` is the loop's one-step response to a small
    ``dz`` in every direction, the memory included (a wrong shift, scale or block would show
    at first order)."""
    model, venv = _stacked_model(3, env_id="airship_gym/StationKeeping-v0")
    warm_start(model, "nominal")
    with torch.no_grad():
        for name, p in model.policy.named_parameters():
            if name.endswith(".0.weight") and "mlp_extractor" in name:
                p[:, :42] = 0.05 * torch.randn_like(p[:, :42])
    policy = PPOPolicy.from_model(model, model.get_vec_normalize_env())
    air = AirshipModel()
    wind = np.array([-2.0, 0.0, 0.0])
    tr = trim_station_keeping(air, wind)
    loop = ClosedLoop(policy, air, wind)
    z = loop.initial_state(tr.state, tr.action)
    x, act, _ = loop.split(z)
    frame = policy.normalize(loop.obs(x, act)).astype(np.float64)
    z = np.concatenate([z[:loop.n - 42], frame, 0.5 * frame])
    M = loop.jacobian(z)
    rng = np.random.default_rng(7)
    for _ in range(3):
        dz = 1e-3 * rng.normal(0.0, 1.0, loop.n)
        dz[loop.n - 42:] *= 10.0  # normalized frames are order one
        step = loop.step(z + dz) - loop.step(z)
        err = np.linalg.norm(step - M @ dz) / np.linalg.norm(M @ dz)
        assert err < 2e-2
    venv.close()
