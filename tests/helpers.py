"""Small numerical helpers and the mirror reflection shared by the test files (no dynamics
here)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
#: The tiny PPO set-up of the training tests: 4 airships, rollouts of 256 timesteps, batches of
#: 64, two epochs (seconds per update on two cores).
TINY_PPO = {"n_envs": 4, "n_steps": 64, "batch_size": 64, "n_epochs": 2}


def load_script(name: str):
    """``scripts/<name>.py`` as a module (its ``main`` and helpers callable in-process)."""
    spec = importlib.util.spec_from_file_location(f"{name}_script", ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def integrate_reference(model, x0, actions, wind, dt, rtol=1e-10, atol=1e-10):
    """DOP853 solution under zero-order-hold actions; states at each step boundary."""
    states = [np.asarray(x0, dtype=float)]
    x = states[0]
    wind = np.asarray(wind, dtype=float)
    for u in actions:
        sol = solve_ivp(lambda t, y, u=u: model.derivatives(y, u, wind), (0.0, dt), x,
                        method="DOP853", rtol=rtol, atol=atol)
        x = sol.y[:, -1]
        states.append(x)
    return np.array(states)


#: The reflection y -> -y about the airship's x-z plane, on the state
#: ``[N, E, D, phi, theta, psi, u, v, w, p, q, r]`` and on a NED wind.
MIRROR_STATE = np.array([1, -1, 1, -1, 1, -1, 1, -1, 1, -1, 1, -1.0])
MIRROR_WIND = np.array([1, -1, 1.0])


def mirror_action(u):
    """The reflection on an action (physical or normalized): the engines swap; rudder,
    aileron and tail motor change sign."""
    return np.array([u[1], u[0], u[2], u[3], -u[4], -u[5], -u[6]])


def closest(values, target):
    """Distance from ``target`` to the nearest entry of ``values``."""
    return np.min(np.abs(np.asarray(values) - target))


def assert_row_flies_as_the_single_env(single, vec, seed, n_steps):
    """Sub-env 1 of ``vec`` (seeded ``seed``, so ``seed + 1`` for row 1) and ``single``
    (seeded ``seed + 1``) under the same random actions: the same observations, rewards and
    step winds to the bit, until the single env's episode ends."""
    o1, _ = single.reset(seed=seed + 1)
    O, _ = vec.reset(seed=seed)
    np.testing.assert_array_equal(o1, O[1])
    rng = np.random.default_rng(0)
    for _ in range(n_steps):
        a = rng.uniform(-1, 1, 7).astype(np.float32)
        o1, r1, t1, _, info1 = single.step(a)
        O, R, _, _, info = vec.step(np.tile(a, (vec.num_envs, 1)))
        np.testing.assert_array_equal(o1, O[1])
        assert r1 == R[1]
        np.testing.assert_array_equal(info1["wind_ned"], info["wind_ned"][1])
        if t1:
            break


def warm_start_onto_new_entries(run, env_kwargs, n_obs, new_range, seed=0):
    """Warm start the shipped robust policy (24 entries) onto the env with ``env_kwargs``
    (``n_obs`` entries; a learning rate of 1e-12, so the update leaves the copy as it was).
    Asserts that the new run acts as its source whatever the new entries hold (drawn uniform
    in ``new_range``), and that it accepts an env with the entries and refuses one without.
    Returns the loaded policy and its source."""
    import pytest

    from agents.controllers.base import observation_kwargs
    from agents.controllers.registry import load_policy
    from agents.training.train import train
    from airship_gym.envs import ROBUST_ENV_ID, StationKeepingEnv

    train(run, seed=0, total_timesteps=256, checkpoint_every=256, eval_every=None,
          progress_bar=False, command="test", env_id=ROBUST_ENV_ID,
          overrides={**TINY_PPO,
                     "init_from": "robust", "freeze_normalization": True,
                     "learning_rate": 1e-12, "smoothness_coef": 0.0,
                     "env_kwargs": dict(env_kwargs)})
    pol, src = load_policy(str(run)), load_policy("robust")
    assert pol.obs_dim == n_obs
    rng = np.random.default_rng(seed)
    obs = rng.normal(0.0, 1.0, (32, n_obs))
    obs[:, :24] = obs[:, :24] * np.sqrt(src.obs_var) + src.obs_mean
    obs[:, 24:] = rng.uniform(*new_range, (32, n_obs - 24))
    np.testing.assert_allclose(pol.act(obs), src.act(obs[:, :24]), rtol=0, atol=1e-6)
    pol.check_env(StationKeepingEnv(**observation_kwargs(pol)))
    with pytest.raises(ValueError, match="observations"):
        pol.check_env(StationKeepingEnv(integrator=True))
    return pol, src


def assert_acts_and_values_as_source(model, venv, source: str, raw, n_src: int) -> None:
    """``model`` (warm started from the shipped policy ``source`` under the normalizer
    ``venv``) acts as its source on raw observations ``raw`` (N, n) to 1e-6, and its critic
    values them as the source's critic values their first ``n_src`` entries, to 1e-5."""
    import torch
    from stable_baselines3 import PPO

    from agents.controllers.registry import load_policy
    from agents.training.warm_start import resolve_source

    src = load_policy(source)
    src_model = PPO.load(resolve_source(source) / "model.zip", device="cpu")
    norm = venv.normalize_obs(raw.astype(np.float32))
    action, _ = model.predict(norm, deterministic=True)
    np.testing.assert_allclose(action, src.act(raw[:, :n_src]), rtol=0, atol=1e-6)
    src_norm = np.clip((raw[:, :n_src] - src.obs_mean) / np.sqrt(src.obs_var + src.epsilon),
                       -10, 10)
    with torch.no_grad():
        v = model.policy.predict_values(torch.as_tensor(norm, dtype=torch.float32))
        v_src = src_model.policy.predict_values(torch.as_tensor(src_norm, dtype=torch.float32))
    np.testing.assert_allclose(v.numpy(), v_src.numpy(), rtol=0, atol=1e-5)
