"""PPO training of station-keeping agents: run folders, atomic checkpoints, resume, evaluation.

A run folder holds everything needed to rebuild and judge the agent::

    config.yml           hyperparameters as used (after overrides), seed, total timesteps
    command.txt          the command line
    git_revision.txt     the source revision (and whether the tree had local changes)
    model.zip            final policy (SB3 PPO)
    vecnormalize.pkl     final observation/reward normaliser statistics
    metrics.json         training figures: timesteps, wall time, timesteps/s, evaluations
    evaluations.jsonl    one line per evaluation during training (smoke suite)
    checkpoints/         ckpt_<steps>.zip, vecnormalize_<steps>.pkl, latest.json
    tb/                  TensorBoard logs

Every file is written through a temporary file and a rename. ``train(..., resume=True)`` picks up
from ``checkpoints/latest.json`` and trains to the same total timesteps; a killed run loses at
most one checkpoint interval.
"""

from __future__ import annotations

import copy
import json
import subprocess
import sys
import time
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from airship_gym.envs import ENV_ID

from .io import append_jsonl, atomic_write, atomic_write_json, atomic_write_text, atomic_write_yaml

__all__ = ["TrainResult", "load_hyperparams", "make_model", "make_training_env", "policy_class",
           "train", "ACTIVATIONS", "POLICIES"]

ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu")
#: Keys of a hyperparameter block that are not PPO constructor arguments.
_NON_PPO = {"n_envs", "n_timesteps", "policy", "normalize", "env_kwargs", "policy_kwargs"}


def load_hyperparams(path: str | Path | None = None, env_id: str = ENV_ID,
                     overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """The hyperparameter block of ``env_id`` from an rl-zoo3-style YAML file.

    ``path`` defaults to the packaged ``agents/hyperparams/ppo.yml``. ``overrides`` replace
    top-level keys (and merge into ``normalize``, ``policy_kwargs``, ``env_kwargs``).
    """
    if path is None:
        text = resources.files("agents").joinpath("hyperparams/ppo.yml").read_text()
    else:
        text = Path(path).read_text()
    data = yaml.safe_load(text)
    if not isinstance(data, dict) or env_id not in data:
        raise ValueError(f"no hyperparameters for {env_id!r} in {path or 'ppo.yml'}")
    hp = copy.deepcopy(data[env_id])
    for key, value in (overrides or {}).items():
        if key in ("normalize", "policy_kwargs", "env_kwargs") and isinstance(value, dict):
            hp[key] = {**hp.get(key, {}), **value}
        else:
            hp[key] = value
    for key, value in hp.items():  # YAML 1.1 reads "1e-4" and "2e7" as strings
        if isinstance(value, str):
            try:
                hp[key] = float(value)
            except ValueError:
                pass
    _validate(hp)
    return hp


def _validate(hp: dict[str, Any]) -> None:
    for key in ("n_envs", "n_timesteps", "n_steps", "batch_size"):
        v = hp.get(key)
        if not isinstance(v, (int, float)) or v <= 0 or int(v) != v:
            raise ValueError(f"hyperparameter {key} must be a positive integer, got {v!r}")
    if (int(hp["n_envs"]) * int(hp["n_steps"])) % int(hp["batch_size"]):
        raise ValueError("batch_size must divide n_envs * n_steps "
                         f"({hp['n_envs']} * {hp['n_steps']})")
    for key in ("learning_rate", "clip_range"):
        if key in hp:
            _schedule(hp[key])
    policy_class(hp.get("policy", "MlpPolicy"))
    act = hp.get("policy_kwargs", {}).get("activation_fn", "tanh")
    if act not in ACTIVATIONS:
        raise ValueError(f"policy_kwargs.activation_fn must be one of {ACTIVATIONS}, got {act!r}")


def _schedule(value):
    """rl-zoo3's ``lin_<x>``: linear decay from ``x`` to 0 over training; numbers pass."""
    if isinstance(value, str):
        if not value.startswith("lin_"):
            raise ValueError(f"schedule must be a number or 'lin_<number>', got {value!r}")
        try:
            start = float(value[4:])
        except ValueError:
            raise ValueError(f"schedule must be a number or 'lin_<number>', got {value!r}") \
                from None
        return lambda progress_remaining: progress_remaining * start
    return float(value)


#: Policies by name: SB3's own aliases pass through, ours are resolved here.
POLICIES = ("MlpPolicy", "MirrorMlpPolicy")


def policy_class(name: str):
    """The ``policy`` hyperparameter: ``"MlpPolicy"`` (SB3's) or ``"MirrorMlpPolicy"``
    (:class:`agents.symmetric.MirrorMlpPolicy`, mirror-symmetric)."""
    if name == "MirrorMlpPolicy":
        from .symmetric import MirrorMlpPolicy

        return MirrorMlpPolicy
    if name == "MlpPolicy":
        return name
    raise ValueError(f"policy must be one of {POLICIES}, got {name!r}")


def make_model(hp: dict[str, Any], venv, seed: int, **kwargs):
    """The algorithm of the hyperparameters on ``venv``: :class:`agents.smooth_ppo.SmoothPPO`
    (SB3's PPO when ``smoothness_coef`` is 0) with the named policy; ``kwargs`` go to it too
    (``tensorboard_log``, ``verbose``)."""
    from .smooth_ppo import SmoothPPO

    return SmoothPPO(policy_class(hp.get("policy", "MlpPolicy")), venv, seed=seed,
                     device="cpu", policy_kwargs=_policy_kwargs(hp), **_ppo_kwargs(hp),
                     **kwargs)


def _ppo_kwargs(hp: dict[str, Any]) -> dict[str, Any]:
    kwargs = {k: v for k, v in hp.items() if k not in _NON_PPO}
    for key in ("learning_rate", "clip_range"):
        if key in kwargs:
            kwargs[key] = _schedule(kwargs[key])
    return kwargs


def _policy_kwargs(hp: dict[str, Any]) -> dict[str, Any]:
    import torch.nn as nn

    pk = copy.deepcopy(hp.get("policy_kwargs", {}))
    act = pk.pop("activation_fn", "tanh")
    pk["activation_fn"] = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU,
                           "leaky_relu": nn.LeakyReLU}[act]
    return pk


def make_training_env(hp: dict[str, Any], seed: int, stats_path: str | Path | None = None):
    """The batched SB3 env of the hyperparameters, under ``VecMonitor`` and ``VecNormalize``.

    With ``stats_path`` the normaliser statistics are loaded from there (resume).
    """
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from airship_gym.vector import make_sb3_vec_env

    venv = make_sb3_vec_env(num_envs=int(hp["n_envs"]), seed=seed, **hp.get("env_kwargs", {}))
    venv = VecMonitor(venv)
    if stats_path is not None:
        return VecNormalize.load(str(stats_path), venv)
    norm = {"norm_obs": True, "norm_reward": True, "clip_obs": 10.0, **hp.get("normalize", {})}
    return VecNormalize(venv, gamma=float(hp.get("gamma", 0.99)), **norm)


def _git_revision() -> str:
    root = Path(__file__).resolve().parents[1]
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                             text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=root, capture_output=True, text=True, timeout=10).stdout
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return (rev or "unknown") + (" (with local changes)" if dirty.strip() else "")


@dataclass
class TrainResult:
    """Outcome of :func:`train`."""

    run_dir: Path
    timesteps: int
    wall_seconds: float
    timesteps_per_second: float
    resumed_from: int | None
    evaluations: list = field(default_factory=list)


def _periodic_callback(every: int, fire, doc: str):
    """An SB3 callback calling ``fire(callback)`` at the end of the first rollout past each
    multiple of ``every`` timesteps (counted from 0, so a resumed run keeps the schedule)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Periodic(BaseCallback):
        __doc__ = doc

        def _on_training_start(self) -> None:
            self._next = (self.num_timesteps // every + 1) * every

        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            if self.num_timesteps >= self._next:
                self._next = (self.num_timesteps // every + 1) * every
                fire(self)

    return Periodic()


def _checkpoint_callback(run_dir: Path, every: int):
    return _periodic_callback(
        every, lambda cb: save_checkpoint(cb.model, run_dir),
        "Model and normaliser statistics to ``checkpoints/``, then ``latest.json`` pointing at "
        "them (all atomic); the two previous checkpoints are kept.")


def save_checkpoint(model, run_dir: Path) -> dict:
    """Write ``ckpt_<steps>.zip`` and ``vecnormalize_<steps>.pkl``, then ``latest.json``."""
    ck = Path(run_dir) / "checkpoints"
    steps = int(model.num_timesteps)
    zip_path = ck / f"ckpt_{steps:010d}.zip"
    stats_path = ck / f"vecnormalize_{steps:010d}.pkl"
    atomic_write(zip_path, model.save)
    atomic_write(stats_path, model.get_vec_normalize_env().save)
    entry = {"timesteps": steps, "model": zip_path.name, "vecnormalize": stats_path.name,
             "time": time.time()}
    atomic_write_json(ck / "latest.json", entry)
    kept = sorted(ck.glob("ckpt_*.zip"))[:-3]
    for old in kept:
        old.unlink(missing_ok=True)
        (ck / old.name.replace("ckpt_", "vecnormalize_").replace(".zip", ".pkl")).unlink(
            missing_ok=True)
    return entry


def _eval_callback(run_dir: Path, every: int, suite: str, env_kwargs: dict, results: list):
    from .eval_lib import evaluate_policy_on_suite
    from .policies import PPOPolicy

    def fire(cb) -> None:
        policy = PPOPolicy.from_model(cb.model, cb.model.get_vec_normalize_env(), name="ppo")
        s = evaluate_policy_on_suite(policy, suite, env_kwargs=env_kwargs,
                                     progress=False)["summary"]
        row = {"timesteps": int(cb.num_timesteps), "suite": suite, **s}
        results.append(row)
        append_jsonl(run_dir / "evaluations.jsonl", row)
        for k in ("twr5_after30", "twr2_after30", "rms_horizontal", "termination_rate",
                  "mean_return"):
            cb.logger.record(f"eval/{k}", s[k])

    return _periodic_callback(every, fire, "Deterministic evaluation on a named suite.")


def train(run_dir: str | Path, hyperparams: dict[str, Any] | None = None, seed: int = 0,
          total_timesteps: int | None = None, resume: bool = False,
          checkpoint_every: int = 500_000, eval_every: int | None = 2_000_000,
          eval_suite: str = "smoke", progress_bar: bool = True, torch_threads: int = 1,
          command: str | None = None, verbose: int = 0) -> TrainResult:
    """Train (or resume) a PPO station-keeping agent into ``run_dir``.

    Parameters
    ----------
    run_dir : path
        The run folder (created).
    hyperparameters : dict, optional
        A block as returned by :func:`load_hyperparams` (the packaged defaults if omitted).
        On resume the folder's ``config.yml`` is used instead.
    seed : int
        Seed of PPO, torch and the training environments.
    total_timesteps : int, optional
        Overrides ``n_timesteps``.
    resume : bool
        Continue from ``checkpoints/latest.json`` if it exists (to the same total). Without
        it, a folder that already holds a run (a checkpoint or ``model.zip``) raises
        ``ValueError`` rather than mixing two runs.
    checkpoint_every, eval_every : int
        Timesteps between checkpoints and between smoke-suite evaluations (``None``: none).
    progress_bar : bool
        Show SB3's progress bar.
    torch_threads : int
        ``torch.set_num_threads`` during training.
    """
    import torch

    from .smooth_ppo import SmoothPPO

    run_dir = Path(run_dir)
    cfg_path = run_dir / "config.yml"
    latest = run_dir / "checkpoints" / "latest.json"
    if not resume and (latest.exists() or (run_dir / "model.zip").exists()):
        raise ValueError(f"{run_dir} already holds a training run: resume it (--resume) or "
                         "train into another folder")
    run_dir.mkdir(parents=True, exist_ok=True)
    if resume and cfg_path.exists():
        cfg = yaml.safe_load(cfg_path.read_text())
        hp, seed, total = cfg["hyperparams"], int(cfg["seed"]), int(cfg["total_timesteps"])
    else:
        hp = hyperparams if hyperparams is not None else load_hyperparams()
        _validate(hp)
        total = int(total_timesteps if total_timesteps is not None else hp["n_timesteps"])
        cfg = {"env_id": ENV_ID, "seed": int(seed), "total_timesteps": total,
               "hyperparams": hp}
        atomic_write_yaml(cfg_path, cfg)
    atomic_write_text(run_dir / "command.txt",
                      (command if command is not None else " ".join(sys.argv)) + "\n")
    atomic_write_text(run_dir / "git_revision.txt", _git_revision() + "\n")

    torch.set_num_threads(int(torch_threads))
    resumed_from = None
    if resume and latest.exists():
        entry = json.loads(latest.read_text())
        venv = make_training_env(hp, seed + int(entry["timesteps"]),
                                 stats_path=run_dir / "checkpoints" / entry["vecnormalize"])
        model = SmoothPPO.load(run_dir / "checkpoints" / entry["model"], env=venv,
                               device="cpu", tensorboard_log=str(run_dir / "tb"))
        resumed_from = int(model.num_timesteps)
    else:
        venv = make_training_env(hp, seed)
        model = make_model(hp, venv, seed, tensorboard_log=str(run_dir / "tb"), verbose=verbose)

    evaluations: list = []
    callbacks = [_checkpoint_callback(run_dir, int(checkpoint_every))]
    if eval_every:
        callbacks.append(_eval_callback(run_dir, int(eval_every), eval_suite,
                                        hp.get("env_kwargs", {}), evaluations))
    remaining = max(0, total - int(model.num_timesteps))
    t0 = time.perf_counter()
    start_steps = int(model.num_timesteps)
    if remaining > 0:
        model.learn(remaining, callback=callbacks, reset_num_timesteps=resumed_from is None,
                    progress_bar=progress_bar, tb_log_name="ppo")
    wall = time.perf_counter() - t0
    done = int(model.num_timesteps)
    atomic_write(run_dir / "model.zip", model.save)
    atomic_write(run_dir / "vecnormalize.pkl", model.get_vec_normalize_env().save)
    save_checkpoint(model, run_dir)
    previous = {}
    if resumed_from is not None and (run_dir / "metrics.json").exists():
        previous = json.loads((run_dir / "metrics.json").read_text())
    segments = previous.get("segments", []) + [
        {"from": start_steps, "to": done, "wall_seconds": wall}]
    fps = (done - start_steps) / wall if wall > 0 and done > start_steps else 0.0
    metrics = {"timesteps": done, "total_timesteps": total, "seed": seed,
               "wall_seconds": sum(s["wall_seconds"] for s in segments),
               "timesteps_per_second": fps, "segments": segments,
               "evaluations": previous.get("evaluations", []) + evaluations,
               "final_ep_reward_mean": (float(np.mean([e["r"] for e in model.ep_info_buffer]))
                                        if model.ep_info_buffer else None)}
    atomic_write_json(run_dir / "metrics.json", metrics)
    venv.close()
    return TrainResult(run_dir=run_dir, timesteps=done, wall_seconds=metrics["wall_seconds"],
                       timesteps_per_second=fps, resumed_from=resumed_from,
                       evaluations=metrics["evaluations"])
