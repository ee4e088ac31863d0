"""Training throughput: SB3 PPO with its defaults on Pendulum-v1 (the baseline) against PPO with
the packaged station-keeping hyperparameters on the batched environment, in the same process."""

from __future__ import annotations

import time

__all__ = ["bench_ppo_pendulum_default", "bench_ppo_station_keeping"]


def bench_ppo_pendulum_default(timesteps: int = 16384, seed: int = 0,
                               torch_threads: int = 1) -> float:
    """Timesteps/s of ``PPO("MlpPolicy", "Pendulum-v1")`` with SB3's defaults (1 env)."""
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(torch_threads)
    model = PPO("MlpPolicy", "Pendulum-v1", seed=seed, device="cpu")
    t0 = time.perf_counter()
    model.learn(timesteps)
    return model.num_timesteps / (time.perf_counter() - t0)


def bench_ppo_station_keeping(timesteps: int = 262144, seed: int = 0, torch_threads: int = 1,
                              overrides: dict | None = None) -> dict[str, float]:
    """Timesteps/s of PPO with ``agents/training/ppo.yml`` on the batched env (as
    ``scripts/train.py`` runs it, smoothness phase included), and the share of wall time spent
    stepping the environment.

    ``torch_threads`` is the update's thread count, the rollout running on one (as
    ``scripts/train.py --torch-threads`` does); ``overrides`` replace keys of the
    hyperparameters (``n_envs``, ``n_steps``).
    """
    import torch

    from agents.training.callbacks import update_threads_callback
    from agents.training.hyperparams import load_hyperparams
    from agents.training.train import make_model, make_training_env

    torch.set_num_threads(1)
    hp = load_hyperparams(overrides=overrides)
    venv = make_training_env(hp, seed)
    inner = venv.venv.venv  # VecNormalize -> VecMonitor -> batched env
    spent = [0.0]
    step_wait = inner.step_wait

    def timed():
        t = time.perf_counter()
        out = step_wait()
        spent[0] += time.perf_counter() - t
        return out

    inner.step_wait = timed
    model = make_model(hp, venv, seed)
    callback = update_threads_callback(torch_threads) if torch_threads > 1 else None
    t0 = time.perf_counter()
    try:
        model.learn(timesteps, callback=callback)
    finally:
        torch.set_num_threads(1)
    wall = time.perf_counter() - t0
    venv.close()
    return {"fps": model.num_timesteps / wall, "env_share": spent[0] / wall}
