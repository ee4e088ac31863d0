"""PPO training of station-keeping agents: run folders, exact checkpoints, resume, evaluation.

A run folder holds everything needed to rebuild and judge the agent::

    config.yml           hyperparameters as used (after overrides), seed, total timesteps
    command.txt          the command line of the start and of every resume, one a line
    git_revision.txt     the source revision (and whether the tree had local changes)
    model.zip            final policy (SB3 PPO)
    vecnormalize.pkl     final observation/reward normaliser statistics
    metrics.json         training figures over all segments: timesteps, updates, wall time,
                         timesteps/s, evaluations
    evaluations.jsonl    one line per evaluation during training (smoke suite)
    checkpoints/         checkpoint sets (below); latest.json names the newest
    tb/                  TensorBoard logs

A checkpoint set is taken after the update of an iteration (SB3 calls ``on_rollout_start`` of
the next iteration right after ``train()``, with nothing drawn from any random generator in
between) and is named by the timesteps ``T`` done (ten digits)::

    ckpt_<T>.zip          policy, optimizer, update count, learning-rate schedule progress, the
                          rollout's last observation and episode starts (SB3 ``save``)
    vecnormalize_<T>.pkl  normaliser statistics (``VecNormalize.save``)
    state_<T>.pkl         the vector environment itself (per-airship generators, episodes in
                          flight), VecMonitor's episode counters, VecNormalize's running returns,
                          the torch, numpy and Python random states
    manifest_<T>.json     size and SHA-256 of the three files and the run's progress (segments,
                          evaluations); written last

Every file is written to a temporary name and renamed; a set counts only when its manifest is
there and every file matches it. ``train(..., resume=True)`` continues from the newest complete
set (saying which, and which newer ones it skipped), removes what interrupted saves left, and
continues exactly: a run interrupted and resumed with the same seed ends with the weights, the
normaliser statistics and the update count of the uninterrupted run, bit for bit.
"""

from __future__ import annotations

import ast
import copy
import hashlib
import json
import logging
import math
import pickle
import random
import re
import shutil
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

__all__ = ["TrainResult", "find_checkpoint", "from_zoo", "load_hyperparams", "make_model",
           "frame_stack", "make_training_env", "policy_class", "save_checkpoint", "train",
           "update_threads_callback", "ACTIVATIONS", "POLICIES"]

log = logging.getLogger(__name__)

ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu")
#: Keys of a hyperparameter block that are not PPO constructor arguments.
_NON_PPO = {"n_envs", "n_timesteps", "policy", "normalize", "env_kwargs", "policy_kwargs",
            "uncertainty_ramp", "init_from", "freeze_normalization", "frame_stack"}
#: The longest observation history ``frame_stack`` may ask for.
MAX_FRAME_STACK = 32
#: Keys whose mapping values are merged with the block's, not replaced, by overrides.
_MERGED = ("normalize", "policy_kwargs", "env_kwargs")


def load_hyperparams(path: str | Path | None = None, env_id: str = ENV_ID,
                     overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """The hyperparameter block of ``env_id`` from an rl-zoo3 YAML file.

    ``path`` defaults to the packaged ``agents/hyperparams/ppo.yml``. ``overrides`` replace
    top-level keys (and merge into ``normalize``, ``policy_kwargs``, ``env_kwargs``). rl-zoo3's
    spellings, in the block and in the overrides, are read into this module's
    (:func:`from_zoo`).
    """
    if path is None:
        text = resources.files("agents").joinpath("hyperparams/ppo.yml").read_text()
    else:
        text = Path(path).read_text()
    data = yaml.safe_load(text)
    if not isinstance(data, dict) or env_id not in data:
        raise ValueError(f"no hyperparameters for {env_id!r} in {path or 'ppo.yml'}")
    hp = _apply_overrides(data[env_id], overrides)
    _validate(hp)
    return hp


def _apply_overrides(hp: dict[str, Any], overrides: dict[str, Any] | None) -> dict[str, Any]:
    """A copy of ``hp`` with ``overrides`` applied as :func:`load_hyperparams` describes."""
    hp = from_zoo(hp)
    for key, value in from_zoo(overrides or {}).items():
        if key in _MERGED and isinstance(value, dict):
            hp[key] = {**hp.get(key, {}), **value}
        else:
            hp[key] = value
    for key, value in hp.items():  # YAML 1.1 reads "1e-4" and "2e7" as strings
        if isinstance(value, str):
            try:
                hp[key] = float(value)
            except ValueError:
                pass
    return hp


#: rl-zoo3's callback that runs the smoothness phase, and its keyword arguments.
ZOO_SMOOTHNESS_CALLBACK = "agents.zoo.SmoothnessCallback"
_SMOOTHNESS_KEYS = ("smoothness_coef", "smoothness_sigma", "smoothness_epochs")
_TORCH_ACTIVATIONS = {"Tanh": "tanh", "ReLU": "relu", "ELU": "elu", "LeakyReLU": "leaky_relu"}


def from_zoo(hp: dict[str, Any]) -> dict[str, Any]:
    """A copy of the hyperparameter block ``hp`` with rl-zoo3's spellings in this module's.

    * ``policy_kwargs`` as rl-zoo3's Python string (``"dict(net_arch=dict(pi=[64]),
      activation_fn=nn.Tanh)"``) becomes the mapping, read as a literal, never evaluated;
      ``activation_fn`` ``nn.Tanh`` (also ``th.nn.``, ``torch.nn.``) becomes ``"tanh"``, and
      likewise ``ReLU``, ``ELU``, ``LeakyReLU``.
    * ``normalize``: ``true`` is VecNormalize's defaults (``{}``), ``false`` no normalisation,
      a Python string the mapping it spells; a ``gamma`` in it (rl-zoo3 writes the
      algorithm's there) must be ``gamma`` and is dropped (train_lib passes ``gamma``).
    * ``callback``: the entry ``agents.zoo.SmoothnessCallback`` (with its keyword arguments
      ``smoothness_coef``, ``smoothness_sigma``, ``smoothness_epochs``) becomes those top-level
      keys, which :class:`agents.smooth_ppo.SmoothPPO` takes; no other callback can be run.

    The packaged ``ppo.yml`` is read by rl-zoo3 as it stands and by :func:`load_hyperparams`
    through this.

    Raises
    ------
    ValueError
        For a string that is not a literal of that form, another callback, or a smoothness
        argument given both at the top level and in the callback with different values.
    """
    hp = copy.deepcopy(hp)
    if isinstance(hp.get("policy_kwargs"), str):
        hp["policy_kwargs"] = _zoo_literal(hp["policy_kwargs"], "policy_kwargs")
    pk = hp.get("policy_kwargs")
    if isinstance(pk, dict) and isinstance(pk.get("activation_fn"), str):
        name = pk["activation_fn"]
        for prefix in ("torch.nn.", "th.nn.", "nn."):
            if name.startswith(prefix) and name[len(prefix):] in _TORCH_ACTIVATIONS:
                pk["activation_fn"] = _TORCH_ACTIVATIONS[name[len(prefix):]]
    norm = hp.get("normalize")
    if isinstance(norm, str):
        norm = _zoo_literal(norm, "normalize")
    if isinstance(norm, bool):
        norm = {} if norm else {"norm_obs": False, "norm_reward": False}
    if isinstance(norm, dict) and "gamma" in norm:  # rl-zoo3's config.yml holds the gamma
        if norm["gamma"] != hp.get("gamma", 0.99):  # it gave VecNormalize: train_lib's too
            raise ValueError(f"normalize.gamma {norm['gamma']!r} differs from gamma "
                             f"{hp.get('gamma', 0.99)!r}")
        norm = {k: v for k, v in norm.items() if k != "gamma"}
    if "normalize" in hp:
        hp["normalize"] = norm
    if "callback" in hp:
        for key, value in _smoothness_callback(hp.pop("callback")).items():
            if key in hp and hp[key] != value:
                raise ValueError(f"{key} is {hp[key]!r} at the top level and {value!r} in "
                                 f"{ZOO_SMOOTHNESS_CALLBACK}: give it once")
            hp[key] = value
    return hp


def _smoothness_callback(spec) -> dict[str, Any]:
    """The keyword arguments of the smoothness callback in rl-zoo3's ``callback`` value (a
    name, ``{name: kwargs}``, or a list of them)."""
    out: dict[str, Any] = {}
    for entry in (spec if isinstance(spec, list) else [] if spec is None else [spec]):
        if isinstance(entry, str):
            name, kwargs = entry, {}
        elif isinstance(entry, dict) and len(entry) == 1:
            (name, kwargs), = entry.items()
            kwargs = {} if kwargs is None else kwargs
        else:
            raise ValueError(f"callback entries must be a name or {{name: kwargs}}, got "
                             f"{entry!r}")
        if name != ZOO_SMOOTHNESS_CALLBACK:
            raise ValueError(f"callback {name!r}: scripts/train.py runs only "
                             f"{ZOO_SMOOTHNESS_CALLBACK} (it has its own checkpoints and "
                             "evaluations)")
        if not isinstance(kwargs, dict) or set(kwargs) - set(_SMOOTHNESS_KEYS):
            raise ValueError(f"{ZOO_SMOOTHNESS_CALLBACK} takes {list(_SMOOTHNESS_KEYS)}, "
                             f"got {kwargs!r}")
        out.update(kwargs)
    return out


def _zoo_literal(text: str, key: str):
    """The value of an rl-zoo3 Python string: ``dict(...)`` calls, ``{...}``, lists, tuples
    (as lists), numbers, booleans, strings, None and ``nn.<activation>`` (as its name)."""

    def bad(why: str):
        return ValueError(f"{key} {text!r} is not a literal rl-zoo3 string ({why}); allowed: "
                          "dict(...), {...}, lists, numbers, strings, True/False/None and "
                          f"nn.{'/'.join(_TORCH_ACTIVATIONS)}")

    def value(node):
        if isinstance(node, ast.Constant):
            return node.value
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)) \
                and isinstance(node.operand, ast.Constant) \
                and isinstance(node.operand.value, (int, float)) \
                and not isinstance(node.operand.value, bool):
            v = node.operand.value
            return -v if isinstance(node.op, ast.USub) else v
        if isinstance(node, (ast.List, ast.Tuple)):
            return [value(e) for e in node.elts]
        if isinstance(node, ast.Dict):
            if any(k is None for k in node.keys):
                raise bad("** in a mapping")
            return {value(k): value(v) for k, v in zip(node.keys, node.values, strict=True)}
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) \
                and node.func.id == "dict" and not node.args:
            if any(kw.arg is None for kw in node.keywords):
                raise bad("** in dict()")
            return {kw.arg: value(kw.value) for kw in node.keywords}
        name = ast.unparse(node)
        for prefix in ("torch.nn.", "th.nn.", "nn."):
            if name.startswith(prefix) and name[len(prefix):] in _TORCH_ACTIVATIONS:
                return _TORCH_ACTIVATIONS[name[len(prefix):]]
        raise bad(f"{name!r}")

    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError:
        raise bad("not a Python expression") from None
    out = value(tree.body)
    if not isinstance(out, dict):
        raise bad("not a mapping")
    return out


def _validate(hp: dict[str, Any]) -> None:
    for key in ("n_envs", "n_timesteps", "n_steps", "batch_size"):
        v = hp.get(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or v <= 0 or int(v) != v:
            raise ValueError(f"hyperparameter {key} must be a positive integer, got {v!r}")
    if (int(hp["n_envs"]) * int(hp["n_steps"])) % int(hp["batch_size"]):
        raise ValueError("batch_size must divide n_envs * n_steps "
                         f"({hp['n_envs']} * {hp['n_steps']})")
    for key in ("n_epochs", "smoothness_epochs"):
        v = hp.get(key, 1)
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"hyperparameter {key} must be a positive integer, got {v!r}")
    for key in ("gamma", "gae_lambda"):
        v = hp.get(key, 1.0)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v <= 1:
            raise ValueError(f"hyperparameter {key} must be a number in (0, 1], got {v!r}")
    k = hp.get("frame_stack", 1)
    if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= MAX_FRAME_STACK:
        raise ValueError(f"hyperparameter frame_stack must be an integer in [1, "
                         f"{MAX_FRAME_STACK}] (the observations the policy sees, the newest "
                         f"last; 1: the newest alone), got {k!r}")
    ramp = hp.get("uncertainty_ramp")
    if ramp is not None and (isinstance(ramp, bool) or not isinstance(ramp, (int, float))
                             or not 0 < ramp <= 1):
        raise ValueError(f"hyperparameter uncertainty_ramp must be a number in (0, 1] (the "
                         f"fraction of the run the curriculum widens over), got {ramp!r}")
    src = hp.get("init_from")
    if src is not None and not (isinstance(src, str) and src):
        raise ValueError("hyperparameter init_from must be a pretrained policy name or a run "
                         f"folder (a non-empty string), got {src!r}")
    freeze = hp.get("freeze_normalization", False)
    if not isinstance(freeze, bool):
        raise ValueError("hyperparameter freeze_normalization must be true or false, got "
                         f"{freeze!r}")
    if freeze and not hp.get("init_from"):
        raise ValueError("hyperparameter freeze_normalization needs init_from: a run from "
                         "random weights has no statistics to freeze")
    for key in ("ent_coef", "vf_coef", "max_grad_norm", "smoothness_coef", "smoothness_sigma"):
        v = hp.get(key, 0.0)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                math.isfinite(v) and v >= 0):
            raise ValueError(f"hyperparameter {key} must be a finite number >= 0, got {v!r}")
    for key in _MERGED:
        if not isinstance(hp.get(key, {}), dict):
            raise ValueError(f"hyperparameter {key} must be a mapping, got {hp[key]!r}")
    for key in ("learning_rate", "clip_range"):
        if key in hp:
            _schedule(hp[key], key)
    if hp.get("clip_range_vf") is not None:
        _schedule(hp["clip_range_vf"], "clip_range_vf")
    norm = hp.get("normalize", {})
    unknown = sorted(set(norm) - set(_NORMALIZE_KEYS), key=str)
    if unknown:
        raise ValueError(f"unknown keys {unknown} in hyperparameter normalize; known: "
                         f"{list(_NORMALIZE_KEYS)}")
    for key in ("norm_obs", "norm_reward"):
        if key in norm and not isinstance(norm[key], bool):
            raise ValueError(f"hyperparameter normalize.{key} must be true or false, got "
                             f"{norm[key]!r}")
    for key in ("clip_obs", "clip_reward", "epsilon"):
        v = norm.get(key, 1.0)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                math.isfinite(v) and v > 0):
            raise ValueError(f"hyperparameter normalize.{key} must be a finite number > 0, "
                             f"got {v!r}")
    policy_class(hp.get("policy", "MlpPolicy"))
    privileged = hp.get("env_kwargs", {}).get("privileged", None)
    if hp.get("policy") == "AsymmetricMlpPolicy":
        if privileged is not None and privileged is not True:
            raise ValueError(f"policy AsymmetricMlpPolicy needs env_kwargs.privileged true (its "
                             f"critic's noise-free observation), got {privileged!r}")
        if "actor_dim" in hp.get("policy_kwargs", {}):
            raise ValueError("policy_kwargs.actor_dim is set from the env (the entries before "
                             "the privileged block); do not give it")
        if hp.get("frame_stack", 1) != 1:
            raise ValueError("frame_stack must be 1 with policy AsymmetricMlpPolicy (its "
                             "critic's block is not stacked)")
    elif privileged:
        raise ValueError("env_kwargs.privileged true appends the noise-free observation, which "
                         "a policy must not see: it is for the critic of policy "
                         "AsymmetricMlpPolicy")
    elif hp.get("env_kwargs", {}).get("privileged_airship", False):
        raise ValueError("env_kwargs.privileged_airship true appends the drawn airship, which "
                         "a policy must not see: it is for the critic of policy "
                         "AsymmetricMlpPolicy")
    act = hp.get("policy_kwargs", {}).get("activation_fn", "tanh")
    if act not in ACTIVATIONS:
        raise ValueError(f"policy_kwargs.activation_fn must be one of {ACTIVATIONS}, got {act!r}")


#: VecNormalize's arguments a ``normalize`` mapping may set (``gamma`` is ``gamma``'s).
_NORMALIZE_KEYS = ("norm_obs", "norm_reward", "clip_obs", "clip_reward", "epsilon")


def _schedule(value, name: str = "schedule"):
    """rl-zoo3's ``lin_<x>``: linear decay from ``x`` to 0 over training; numbers pass.

    ``x`` (or the number) must be finite and > 0; ``name`` is the hyperparameter's, for the
    message.
    """
    allowed = f"hyperparameter {name} must be a finite number > 0 or 'lin_<number > 0>'"
    if isinstance(value, str):
        if not value.startswith("lin_"):
            raise ValueError(f"{allowed}, got {value!r}")
        try:
            start = float(value[4:])
        except ValueError:
            raise ValueError(f"{allowed}, got {value!r}") from None
        if not (math.isfinite(start) and start > 0):
            raise ValueError(f"{allowed}, got {value!r}")
        return lambda progress_remaining: progress_remaining * start
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
            math.isfinite(value) and value > 0):
        raise ValueError(f"{allowed}, got {value!r}")
    return float(value)


#: Policies by name: SB3's own aliases pass through, ours are resolved here.
POLICIES = ("MlpPolicy", "MirrorMlpPolicy", "AsymmetricMlpPolicy")


def policy_class(name: str):
    """The ``policy`` hyperparameter: ``"MlpPolicy"`` (SB3's), ``"MirrorMlpPolicy"``
    (:class:`agents.symmetric.MirrorMlpPolicy`, mirror-symmetric) or
    ``"AsymmetricMlpPolicy"`` (:class:`agents.asymmetric.AsymmetricMlpPolicy`: the critic also
    sees the noise-free observation, which the env then appends, ``privileged=True``, and with
    ``privileged_airship=True`` the drawn airship after it)."""
    if name == "MirrorMlpPolicy":
        from .symmetric import MirrorMlpPolicy

        return MirrorMlpPolicy
    if name == "AsymmetricMlpPolicy":
        from .asymmetric import AsymmetricMlpPolicy

        return AsymmetricMlpPolicy
    if name == "MlpPolicy":
        return name
    raise ValueError(f"policy must be one of {POLICIES}, got {name!r}")


def make_model(hp: dict[str, Any], venv, seed: int, **kwargs):
    """The algorithm of the hyperparameters on ``venv``: :class:`agents.smooth_ppo.SmoothPPO`
    (SB3's PPO when ``smoothness_coef`` is 0) with the named policy; ``kwargs`` go to it too
    (``tensorboard_log``, ``verbose``)."""
    from .smooth_ppo import SmoothPPO

    pk = _policy_kwargs(hp)
    if hp.get("policy") == "AsymmetricMlpPolicy":
        from airship_gym.envs.kernels import N_PRIVILEGED
        from airship_gym.envs.station_keeping import N_AIRSHIP_OBS

        airship = bool(hp.get("env_kwargs", {}).get("privileged_airship", False))
        pk["actor_dim"] = (int(venv.observation_space.shape[0]) - N_PRIVILEGED
                           - N_AIRSHIP_OBS * airship)
    return SmoothPPO(policy_class(hp.get("policy", "MlpPolicy")), venv, seed=seed,
                     device="cpu", policy_kwargs=pk, **_ppo_kwargs(hp), **kwargs)


def _check_keys(hp: dict[str, Any]) -> None:
    """Every key of the block is one of the algorithm's arguments or of ``_NON_PPO``."""
    import inspect

    from stable_baselines3 import PPO

    from .smooth_ppo import SmoothPPO

    known = set()
    for cls in (SmoothPPO, PPO):
        known |= set(inspect.signature(cls.__init__).parameters)
    known -= {"self", "args", "kwargs", "policy", "env", "seed", "device", "tensorboard_log",
              "verbose", "_init_setup_model"}
    known |= _NON_PPO
    unknown = sorted(set(hp) - known)
    if unknown:
        raise ValueError(f"unknown hyperparameters {unknown}; known: {sorted(known)}")


def _ppo_kwargs(hp: dict[str, Any]) -> dict[str, Any]:
    kwargs = {k: v for k, v in hp.items() if k not in _NON_PPO}
    for key in ("learning_rate", "clip_range"):
        if key in kwargs:
            kwargs[key] = _schedule(kwargs[key], key)
    return kwargs


def _policy_kwargs(hp: dict[str, Any]) -> dict[str, Any]:
    import torch.nn as nn

    pk = copy.deepcopy(hp.get("policy_kwargs", {}))
    act = pk.pop("activation_fn", "tanh")
    pk["activation_fn"] = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU,
                           "leaky_relu": nn.LeakyReLU}[act]
    return pk


def with_registered_env_kwargs(hp: dict[str, Any], env_id: str) -> dict[str, Any]:
    """``hp`` with the registered keyword arguments of ``env_id`` under its ``env_kwargs``
    (the block's own ``env_kwargs`` win)."""
    import gymnasium as gym

    try:
        spec = gym.spec(env_id)
    except gym.error.Error as e:
        raise ValueError(f"env_id {env_id!r} is not a registered environment: {e}") from None
    if spec.entry_point != "airship_gym.envs.station_keeping:StationKeepingEnv":
        raise ValueError(f"env_id {env_id!r} is not an airship_gym station-keeping env")
    out = copy.deepcopy(hp)
    out["env_kwargs"] = {**copy.deepcopy(dict(spec.kwargs or {})),
                         **dict(hp.get("env_kwargs") or {})}
    if out.get("policy") == "AsymmetricMlpPolicy":  # its critic's noise-free observation
        out["env_kwargs"].setdefault("privileged", True)
    return out


def frame_stack(hp: dict[str, Any]) -> int:
    """The ``frame_stack`` of a hyperparameter block (rl-zoo3's key; 1 if absent)."""
    return int(hp.get("frame_stack", 1) or 1)


def make_training_env(hp: dict[str, Any], seed: int, stats_path: str | Path | None = None):
    """The batched SB3 env of the hyperparameters, under ``VecMonitor`` and ``VecNormalize``,
    and ``VecFrameStack`` outside them when ``frame_stack`` > 1 (rl-zoo3's order: the frames
    are stacked normalized, zeros before the first of an episode).

    With ``stats_path`` the normaliser statistics are loaded from there.
    """
    from stable_baselines3.common.vec_env import VecFrameStack, VecMonitor, VecNormalize

    from airship_gym.envs.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env(num_envs=int(hp["n_envs"]), seed=seed, **hp.get("env_kwargs", {}))
    venv = VecMonitor(venv)
    if stats_path is not None:
        venv = VecNormalize.load(str(stats_path), venv)
    else:
        # SB3's defaults (observations and rewards normalized, observations clipped at 10)
        # unless the block's normalize sets them
        venv = VecNormalize(venv, gamma=float(hp.get("gamma", 0.99)), **hp.get("normalize", {}))
    k = frame_stack(hp)
    return VecFrameStack(venv, n_stack=k, channels_order="last") if k > 1 else venv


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
    """Outcome of :func:`train`.

    ``wall_seconds`` and ``timesteps_per_second`` cover every segment of the run (the start and
    each resume, each up to its last checkpoint); ``checkpoint`` is the manifest the run was
    resumed from, ``skipped`` the newer checkpoints that were incomplete and why.
    """

    run_dir: Path
    timesteps: int
    wall_seconds: float
    timesteps_per_second: float
    resumed_from: int | None
    evaluations: list = field(default_factory=list)
    n_updates: int = 0
    checkpoint: str | None = None
    skipped: list = field(default_factory=list)


# ----------------------------------------------------------------------------- checkpoints
CHECKPOINT_FORMAT = 1
_KEEP = 3
_SET_RE = re.compile(r"^(ckpt|vecnormalize|state|manifest)_(\d{10})\.(zip|pkl|json)$")
#: Temporary names of :func:`agents.io.atomic_write` for the files of a run folder.
_TEMP_RE = re.compile(r"^\.(model|vecnormalize|metrics|config|command|git_revision|evaluations)"
                      r"\.[a-z0-9_]+\.(zip|pkl|json|yml|txt|jsonl)$")


def _set_files(steps: int) -> dict[str, str]:
    return {"model": f"ckpt_{steps:010d}.zip", "vecnormalize": f"vecnormalize_{steps:010d}.pkl",
            "state": f"state_{steps:010d}.pkl"}


def _manifest_name(steps: int) -> str:
    return f"manifest_{steps:010d}.json"


def _file_entry(path: Path) -> dict[str, Any]:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return {"bytes": path.stat().st_size, "sha256": h.hexdigest()}


def _rng_state() -> dict[str, Any]:
    import torch

    # the legacy global generator is the one SB3 seeds and draws minibatches from
    return {"torch": torch.get_rng_state(), "numpy": np.random.get_state(),  # noqa: NPY002
            "python": random.getstate()}


def _set_rng_state(state: dict[str, Any]) -> None:
    import torch

    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])  # noqa: NPY002
    random.setstate(state["python"])


def _unwrap(venv):
    """The innermost VecEnv of a wrapper stack, and its ``VecMonitor`` (or None)."""
    from stable_baselines3.common.vec_env import VecEnvWrapper, VecMonitor

    monitor = None
    while isinstance(venv, VecEnvWrapper):
        if isinstance(venv, VecMonitor) and monitor is None:
            monitor = venv
        venv = venv.venv
    return venv, monitor


def _stacked(venv) -> dict[str, Any] | None:
    """The ``VecFrameStack`` of ``venv``'s stack: its length and the frames in flight."""
    from stable_baselines3.common.vec_env import VecEnvWrapper, VecFrameStack

    while isinstance(venv, VecEnvWrapper):
        if isinstance(venv, VecFrameStack):
            return {"n_stack": int(venv.stacked_obs.n_stack),
                    "frames": venv.stacked_obs.stacked_obs.copy()}
        venv = venv.venv
    return None


def save_checkpoint(model, run_dir: str | Path, progress: dict[str, Any] | None = None,
                    keep: int = _KEEP) -> dict[str, Any]:
    """Write the checkpoint set of ``model`` at its current timesteps (module docstring).

    Parameters
    ----------
    model : agents.smooth_ppo.SmoothPPO
        The algorithm, on an env under ``VecNormalize`` (and usually ``VecMonitor``).
    run_dir : path
        The run folder; the set goes to ``run_dir/checkpoints``.
    progress : dict, optional
        JSON-serialisable run progress stored in the manifest (``train`` stores
        ``total_timesteps``, ``segments`` and ``evaluations``).
    keep : int
        Complete sets kept (the newest); older ones are removed, manifest first.

    Returns
    -------
    dict
        The manifest.
    """
    vecnorm = model.get_vec_normalize_env()
    if vecnorm is None:
        raise ValueError("save_checkpoint needs a model whose env is under VecNormalize")
    ck = Path(run_dir) / "checkpoints"
    steps = int(model.num_timesteps)
    names = _set_files(steps)
    base, monitor = _unwrap(model.get_env())
    state = {"format": CHECKPOINT_FORMAT, "env": base,
             "monitor": None if monitor is None else {
                 "episode_returns": monitor.episode_returns.copy(),
                 "episode_lengths": monitor.episode_lengths.copy(),
                 "episode_count": monitor.episode_count},
             "returns": vecnorm.returns.copy(), "rng": _rng_state(),
             "frame_stack": _stacked(model.get_env())}

    def _pickle(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            pickle.dump(state, fh, protocol=pickle.HIGHEST_PROTOCOL)

    atomic_write(ck / names["model"], model.save)
    atomic_write(ck / names["vecnormalize"], vecnorm.save)
    atomic_write(ck / names["state"], _pickle)
    manifest = {"format": CHECKPOINT_FORMAT, "timesteps": steps,
                "n_updates": int(model._n_updates), "time": time.time(),
                "files": {name: _file_entry(ck / name) for name in names.values()},
                **(progress or {})}
    atomic_write_json(ck / _manifest_name(steps), manifest)
    atomic_write_json(ck / "latest.json", {"manifest": _manifest_name(steps), "timesteps": steps,
                                           "n_updates": manifest["n_updates"]})
    for old in sorted(ck.glob("manifest_*.json"))[:-keep]:
        _remove_set(ck, int(old.name[9:19]))
    return manifest


def _remove_set(ck: Path, steps: int) -> None:
    """Remove a checkpoint set, manifest first (a set without manifest never counts)."""
    (ck / _manifest_name(steps)).unlink(missing_ok=True)
    for name in _set_files(steps).values():
        (ck / name).unlink(missing_ok=True)


def _check_manifest(ck: Path, steps: int) -> tuple[dict | None, str]:
    """The manifest of set ``steps`` if the set is complete, else None and why not."""
    name = _manifest_name(steps)
    try:
        manifest = json.loads((ck / name).read_text())
    except (OSError, ValueError) as e:
        return None, f"{name} unreadable ({type(e).__name__})"
    if not isinstance(manifest, dict) or manifest.get("format") != CHECKPOINT_FORMAT \
            or manifest.get("timesteps") != steps:
        return None, f"{name} is not a format-{CHECKPOINT_FORMAT} manifest of {steps} timesteps"
    files = manifest.get("files", {})
    for fname in _set_files(steps).values():
        path, want = ck / fname, files.get(fname)
        if want is None:
            return None, f"{name} does not list {fname}"
        if not path.is_file():
            return None, f"{fname} is missing"
        size = path.stat().st_size
        if size != want["bytes"]:
            return None, f"{fname} has {size} bytes, the manifest {want['bytes']}"
        if _file_entry(path)["sha256"] != want["sha256"]:
            return None, f"{fname} does not match its SHA-256"
    return manifest, ""


def find_checkpoint(run_dir: str | Path) -> tuple[dict | None, list[str]]:
    """The manifest of the newest complete checkpoint set of a run folder.

    Returns
    -------
    manifest : dict or None
        None when no set is complete.
    skipped : list of str
        The newer sets that were not complete, each with the reason.
    """
    ck = Path(run_dir) / "checkpoints"
    steps = sorted((int(p.name[9:19]) for p in ck.glob("manifest_*.json")
                    if _SET_RE.match(p.name)), reverse=True)
    skipped = []
    for s in steps:
        manifest, why = _check_manifest(ck, s)
        if manifest is not None:
            return manifest, skipped
        skipped.append(f"{s} timesteps: {why}")
    return None, skipped


def _clean_run_dir(run_dir: Path, keep_steps: int | None) -> list[str]:
    """Remove temporary files of interrupted writes, checkpoint files that belong to no
    complete set and sets newer than ``keep_steps`` (the one resumed from); their names."""
    removed = []
    for p in run_dir.iterdir():
        if p.is_file() and _TEMP_RE.match(p.name):
            p.unlink()
            removed.append(p.name)
    ck = run_dir / "checkpoints"
    if not ck.is_dir():
        return removed
    complete = set()
    for p in ck.glob("manifest_*.json"):
        s = int(p.name[9:19]) if _SET_RE.match(p.name) else None
        if s is not None and (keep_steps is None or s <= keep_steps) \
                and _check_manifest(ck, s)[0] is not None:
            complete.add(s)
    for p in sorted(ck.iterdir()):
        m = _SET_RE.match(p.name)
        if p.is_file() and (p.name.startswith(".") or (m and int(m.group(2)) not in complete)):
            p.unlink()
            removed.append(f"checkpoints/{p.name}")
    return removed


def _load_checkpoint(run_dir: Path, manifest: dict, verbose: int):
    """The env stack and model of a checkpoint set, and the random states to restore."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from .smooth_ppo import SmoothPPO

    ck = run_dir / "checkpoints"
    names = _set_files(int(manifest["timesteps"]))
    try:
        with open(ck / names["state"], "rb") as fh:
            state = pickle.load(fh)
    except Exception as e:  # a class of the environment that changed since the save
        raise ValueError(f"cannot read {ck / names['state']}: {type(e).__name__}: {e} (the "
                         "environment's code may have changed since it was written)") from e
    venv = VecMonitor(state["env"])
    if state["monitor"] is not None:
        for key, value in state["monitor"].items():
            setattr(venv, key, copy.copy(value))
    venv = VecNormalize.load(str(ck / names["vecnormalize"]), venv)
    venv.returns = state["returns"].copy()
    stack = state.get("frame_stack")
    if stack is not None:
        from stable_baselines3.common.vec_env import VecFrameStack

        venv = VecFrameStack(venv, n_stack=int(stack["n_stack"]), channels_order="last")
        venv.stacked_obs.stacked_obs[...] = stack["frames"]
    # without env, load does not reseed the env; set_env keeps the rollout's last observation
    model = SmoothPPO.load(ck / names["model"], device="cpu",
                           tensorboard_log=str(run_dir / "tb"), verbose=verbose)
    model.set_env(venv, force_reset=False)
    return venv, model, state["rng"]


# ----------------------------------------------------------------------------- callbacks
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


class _Progress:
    """What a run has done across its segments, and the checkpoints of this segment."""

    def __init__(self, run_dir: Path, total: int, segments: list, evaluations: list) -> None:
        self.run_dir, self.total = run_dir, total
        self.segments, self.evaluations = list(segments), list(evaluations)
        self.committed = False  # a checkpoint of this process is complete
        self._from = self._t0 = None

    def begin(self, steps: int) -> None:
        self._from, self._t0 = int(steps), time.perf_counter()

    def all_segments(self, steps: int) -> list:
        """The finished segments and this one up to ``steps`` (if it trained)."""
        if self._t0 is None or steps <= self._from:
            return list(self.segments)
        return self.segments + [{"from": self._from, "to": int(steps),
                                 "wall_seconds": time.perf_counter() - self._t0}]

    def finish(self, steps: int) -> None:
        self.segments = self.all_segments(steps)
        self._t0 = None

    def checkpoint(self, model) -> dict:
        steps = int(model.num_timesteps)
        m = save_checkpoint(model, self.run_dir, {
            "total_timesteps": self.total, "segments": self.all_segments(steps),
            "evaluations": self.evaluations})
        self.committed = True
        return m


def _checkpoint_callback(progress: _Progress, every: int, rng: dict | None):
    """Checkpoints after the update (at the start of the next rollout), every ``every``
    timesteps; on a resumed run it first puts back the random states saved with the
    checkpoint, at the same point of the iteration where they were taken."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Checkpoints(BaseCallback):
        def _on_training_start(self) -> None:
            self._next = (self.num_timesteps // every + 1) * every
            self._rng = rng

        def _on_step(self) -> bool:
            return True

        def _on_rollout_start(self) -> None:
            if self._rng is not None:
                _set_rng_state(self._rng)
                self._rng = None
            if self.num_timesteps >= self._next:
                self._next = (self.num_timesteps // every + 1) * every
                progress.checkpoint(self.model)

    return Checkpoints()


def update_threads_callback(n: int):
    """Runs the update on ``n`` torch threads and the rollout on one: set at the rollout's end
    (after every other callback's end of rollout) and put back at the next rollout's start."""
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    class UpdateThreads(BaseCallback):
        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            torch.set_num_threads(n)

        def _on_rollout_start(self) -> None:
            torch.set_num_threads(1)

    return UpdateThreads()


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


# ----------------------------------------------------------------------------- train
class _RunLock:
    """An exclusive lock on a run folder (``.lock``) for as long as a process trains in it;
    the system releases it when the process dies, however it dies."""

    def __init__(self, run_dir: Path) -> None:
        self.run_dir, self._fh = run_dir, None

    def acquire(self) -> None:
        try:
            import fcntl
        except ImportError:  # no advisory locks on this platform
            return
        self._fh = open(self.run_dir / ".lock", "a")
        try:
            fcntl.flock(self._fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._fh.close()
            self._fh = None
            raise RuntimeError(f"{self.run_dir} is being trained by another process") from None

    def release(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


def _holds_run(run_dir: Path) -> bool:
    ck = run_dir / "checkpoints"
    return ((run_dir / "config.yml").exists() or (run_dir / "model.zip").exists()
            or (ck / "latest.json").exists() or any(ck.glob("manifest_*.json")))


def _int_arg(name: str, value, allow_none: bool = False) -> int | None:
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer)) \
            or not (value > 0 and math.isfinite(value) and int(value) == value):
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def _conflicts(cfg: dict, hyperparams: dict | None, overrides: dict | None,
               seed: int | None) -> list[str]:
    """The settings of a resume that differ from the run's stored configuration: the seed,
    every key of ``hyperparams`` (with ``overrides`` applied) or else the ``overrides``."""
    stored = cfg["hyperparams"]
    out = []
    if seed is not None and int(seed) != int(cfg["seed"]):
        out.append(f"seed {seed} (the run's is {cfg['seed']})")
    if hyperparams is not None:
        given = _apply_overrides(hyperparams, overrides)
        keys = sorted(set(given) | set(stored))
    else:
        given = _apply_overrides(stored, overrides)
        keys = list(from_zoo(overrides or {}))
    for key in keys:
        if not _same(given.get(key), stored.get(key)):
            out.append(f"{key}={given.get(key)!r} (the run's is {stored.get(key)!r})")
    return out


def _same(a, b) -> bool:
    """Equal hyperparameter values (``lin_3e-4`` and ``lin_3.0e-4`` are the same schedule)."""
    if isinstance(a, str) and isinstance(b, str) and a.startswith("lin_") \
            and b.startswith("lin_"):
        try:
            return float(a[4:]) == float(b[4:])
        except ValueError:
            pass
    return a == b


def _undo_start(run_dir: Path, created: bool, before: set[str]) -> None:
    """Remove what a start that failed before its first checkpoint wrote."""
    if created:
        shutil.rmtree(run_dir, ignore_errors=True)
        return
    for p in run_dir.iterdir():
        if p.name not in before and p.name != ".lock":
            if p.is_dir():
                shutil.rmtree(p, ignore_errors=True)
            else:
                p.unlink(missing_ok=True)


def train(run_dir: str | Path, hyperparams: dict[str, Any] | None = None,
          seed: int | None = None, total_timesteps: int | None = None, resume: bool = False,
          checkpoint_every: int = 500_000, eval_every: int | None = 2_000_000,
          eval_suite: str = "smoke", progress_bar: bool = True, torch_threads: int = 1,
          command: str | None = None, verbose: int = 0,
          overrides: dict[str, Any] | None = None, env_id: str | None = None) -> TrainResult:
    """Train (or resume) a PPO station-keeping agent into ``run_dir``.

    Parameters
    ----------
    run_dir : path
        The run folder (created).
    hyperparams : dict, optional
        A block as returned by :func:`load_hyperparams` (the packaged defaults if omitted).
    seed : int, optional
        Seed of PPO, torch and the training environments (0 if omitted).
    total_timesteps : int, optional
        Overrides ``n_timesteps`` (rounded up to whole rollouts).
    resume : bool
        Continue the run of ``run_dir`` from its newest complete checkpoint, with its
        ``config.yml``; a folder without a run starts one. Without it, a folder that already
        holds a run raises ``ValueError`` rather than mixing two runs.
    checkpoint_every, eval_every : int
        Timesteps between checkpoints and between smoke-suite evaluations (``None``: none).
    eval_suite : str
        The suite of the evaluations.
    progress_bar : bool
        Show SB3's progress bar.
    torch_threads : int
        Torch threads of the update (the gradient steps on minibatches of thousands of
        samples); the rollout's forward passes, on one observation per environment, run on
        one thread, which is faster for them on a small CPU (``scripts/benchmark.py``'s
        training rows measure both).
    command : str, optional
        The command line recorded in ``command.txt`` (default: ``sys.argv``).
    verbose : int
        SB3's verbosity.
    overrides : dict, optional
        Keys replacing those of ``hyperparams`` as :func:`load_hyperparams` applies them.
    env_id : str, optional
        The registered environment (``airship_gym/StationKeeping-v0`` if omitted): its block
        of the packaged file when ``hyperparams`` is omitted, and its registered keyword
        arguments (``v1``'s robust defaults) under the block's ``env_kwargs``. The stored
        ``config.yml`` holds the merged ``env_kwargs``, so a run rebuilds its env exactly.

    Returns
    -------
    TrainResult

    Raises
    ------
    ValueError
        Bad arguments; on resume, a ``seed``, ``hyperparams`` or ``overrides`` that differ from
        the stored configuration (all named), or ``total_timesteps`` below the stored total
        (a larger one extends the run: the linear schedules then run to the new total).

    Notes
    -----
    A start that fails before its first checkpoint removes what it wrote, so that no resume
    picks up its configuration. The continuation is exact when nothing in the iteration draws
    from a random generator before ``on_rollout_start`` (true of PPO without gSDE).
    """
    import torch

    run_dir = Path(run_dir)
    total_timesteps = _int_arg("total_timesteps", total_timesteps, allow_none=True)
    checkpoint_every = _int_arg("checkpoint_every", checkpoint_every)
    eval_every = _int_arg("eval_every", eval_every, allow_none=True)
    torch_threads = _int_arg("torch_threads", torch_threads)
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))):
        raise ValueError(f"seed must be an integer, got {seed!r}")
    cfg_path = run_dir / "config.yml"
    lock = _RunLock(run_dir)
    if run_dir.is_dir():
        lock.acquire()
    try:
        if resume and cfg_path.exists():
            cfg = yaml.safe_load(cfg_path.read_text())
            if not isinstance(cfg, dict) or not {"hyperparams", "seed",
                                                 "total_timesteps"} <= set(cfg):
                raise ValueError(f"{cfg_path} is not a run configuration (hyperparams, seed, "
                                 "total_timesteps)")
            bad = _conflicts(cfg, hyperparams, overrides, seed)
            if env_id is not None and env_id != cfg.get("env_id", ENV_ID):
                bad.append(f"env_id {env_id!r} (the run's is {cfg.get('env_id', ENV_ID)!r})")
            if bad:
                raise ValueError(f"cannot resume {run_dir} with settings that differ from its "
                                 f"config.yml: {'; '.join(bad)}. Resume without them, or start "
                                 "a new run folder to change them (--timesteps extends a run)")
            hp, seed, total = cfg["hyperparams"], int(cfg["seed"]), int(cfg["total_timesteps"])
            _validate(hp)
            if total_timesteps is not None and total_timesteps < total:
                raise ValueError(f"total_timesteps {total_timesteps} is below the run's total "
                                 f"{total}: a run can be extended, not shortened")
            new_total = total_timesteps if total_timesteps is not None else total
            return _resume(run_dir, cfg, hp, seed, total, new_total, checkpoint_every,
                           eval_every, eval_suite, progress_bar, torch_threads, command,
                           verbose)
        if _holds_run(run_dir):
            if resume:
                raise ValueError(f"{run_dir} holds checkpoints or a model but no config.yml: "
                                 "it cannot be resumed")
            raise ValueError(f"{run_dir} already holds a training run: resume it (--resume) or "
                             "train into another folder")
        env_id = ENV_ID if env_id is None else str(env_id)
        base = hyperparams if hyperparams is not None else load_hyperparams(env_id=env_id)
        hp = with_registered_env_kwargs(_apply_overrides(base, overrides), env_id)
        _validate(hp)
        _check_keys(hp)
        seed = 0 if seed is None else int(seed)
        total = total_timesteps if total_timesteps is not None else int(hp["n_timesteps"])
        if resume:
            log.info("%s holds no run: starting one", run_dir)
        created = not run_dir.exists()
        run_dir.mkdir(parents=True, exist_ok=True)
        if created:
            lock.acquire()
        before = {p.name for p in run_dir.iterdir()}
        cfg = {"env_id": env_id, "seed": seed, "total_timesteps": total, "hyperparams": hp}
        progress = _Progress(run_dir, total, [], [])
        try:
            torch.set_num_threads(1)
            venv = make_training_env(hp, seed)
            model = make_model(hp, venv, seed, tensorboard_log=str(run_dir / "tb"),
                               verbose=verbose)
            _warm_start(model, hp)
            atomic_write_yaml(cfg_path, cfg)
            _record_start(run_dir, command, first=True)
            return _run(run_dir, model, venv, progress, None, None, seed, checkpoint_every,
                        eval_every, eval_suite, hp, progress_bar, [],
                        torch_threads=int(torch_threads))
        except BaseException:
            if not progress.committed:
                _undo_start(run_dir, created, before)
            raise
    finally:
        lock.release()


def _warm_start(model, hp: dict[str, Any]) -> None:
    """The weights and normaliser statistics of ``hp["init_from"]``, if given, in ``model``
    (:func:`agents.warm_start.warm_start`); with ``freeze_normalization`` the statistics stay
    the source's for the whole run (``VecNormalize.training`` off: the network keeps seeing a
    raw observation as the source saw it, instead of through statistics that drift with the
    new task's wider states)."""
    if hp.get("init_from"):
        from .warm_start import warm_start

        info = warm_start(model, hp["init_from"])
        log.info("warm start from %s (%d observation entries, %d new)", info["source"],
                 info["obs_dim"][0], info["new_entries"])
        if hp.get("freeze_normalization", False):
            model.get_vec_normalize_env().training = False
            log.info("normaliser statistics frozen at the source's")


def _record_start(run_dir: Path, command: str | None, first: bool) -> None:
    """``command.txt`` and ``git_revision.txt`` of a start (written) or a resume (the command
    appended, and the revision if it changed)."""
    line = command if command is not None else " ".join(sys.argv)
    cmd, rev = run_dir / "command.txt", run_dir / "git_revision.txt"
    revision = _git_revision()
    if first or not cmd.exists():
        atomic_write_text(cmd, line + "\n")
        atomic_write_text(rev, revision + "\n")
        return
    atomic_write_text(cmd, cmd.read_text() + line + "\n")
    lines = rev.read_text().splitlines() if rev.exists() else []
    if not lines or lines[-1].split(" (resumed")[0] != revision:
        atomic_write_text(rev, "".join(f"{x}\n" for x in lines)
                          + (f"{revision} (resumed)\n" if lines else f"{revision}\n"))


def _resume(run_dir, cfg, hp, seed, total, new_total, checkpoint_every, eval_every,
            eval_suite, progress_bar, torch_threads, command, verbose) -> TrainResult:
    """Continue the run of ``run_dir`` (its ``config.yml`` read and checked) to ``new_total``."""
    import torch

    ck = run_dir / "checkpoints"
    try:
        legacy = json.loads((ck / "latest.json").read_text())
    except (OSError, ValueError):
        legacy = {}
    if isinstance(legacy, dict) and "model" in legacy and "manifest" not in legacy:
        raise ValueError(f"{run_dir}'s checkpoints predate checkpoints with the environment "
                         "state and cannot be resumed exactly; train into a new folder")
    manifest, skipped = find_checkpoint(run_dir)
    for why in skipped:
        log.warning("skipped the checkpoint at %s", why)
    if manifest is None and skipped:
        raise ValueError(f"no complete checkpoint in {ck}: " + "; ".join(skipped))
    removed = _clean_run_dir(run_dir, None if manifest is None else manifest["timesteps"])
    if removed:
        log.info("removed what interrupted writes left: %s", ", ".join(removed))
    torch.set_num_threads(1)
    rng = None
    if manifest is None:
        log.info("%s has no checkpoint: training from 0 timesteps with its config.yml", run_dir)
        venv = make_training_env(hp, seed)
        model = make_model(hp, venv, seed, tensorboard_log=str(run_dir / "tb"), verbose=verbose)
        _warm_start(model, hp)
        progress = _Progress(run_dir, new_total, [], [])
        resumed_from = None
    else:
        venv, model, rng = _load_checkpoint(run_dir, manifest, verbose)
        resumed_from = int(model.num_timesteps)
        progress = _Progress(run_dir, new_total, manifest.get("segments", []),
                             manifest.get("evaluations", []))
        progress.committed = True
        log.info("resuming %s from %s (%s timesteps, %s updates)", run_dir,
                 _manifest_name(resumed_from), f"{resumed_from:,}", manifest["n_updates"])
    if new_total != total:
        log.info("total timesteps extended from %s to %s (the linear schedules now run to %s)",
                 f"{total:,}", f"{new_total:,}", f"{new_total:,}")
        atomic_write_yaml(run_dir / "config.yml", {**cfg, "total_timesteps": new_total})
    evals = run_dir / "evaluations.jsonl"
    if progress.evaluations:
        atomic_write_text(evals, "".join(json.dumps(r) + "\n" for r in progress.evaluations))
    else:
        evals.unlink(missing_ok=True)
    _record_start(run_dir, command, first=False)
    return _run(run_dir, model, venv, progress, resumed_from, rng, seed, checkpoint_every,
                eval_every, eval_suite, hp, progress_bar, skipped,
                checkpoint=None if manifest is None else _manifest_name(resumed_from),
                torch_threads=int(torch_threads))


def _run(run_dir, model, venv, progress, resumed_from, rng, seed, checkpoint_every,
         eval_every, eval_suite, hp, progress_bar, skipped, checkpoint=None,
         torch_threads: int = 1) -> TrainResult:
    """Train ``model`` to ``progress.total``, then write the final files."""
    callbacks = [_checkpoint_callback(progress, checkpoint_every, rng)]
    if hp.get("uncertainty_ramp"):
        from .curriculum import UncertaintyCurriculum

        callbacks.append(UncertaintyCurriculum(progress.total, float(hp["uncertainty_ramp"])))
    if eval_every:
        callbacks.append(_eval_callback(run_dir, eval_every, eval_suite,
                                        hp.get("env_kwargs", {}), progress.evaluations))
    if torch_threads > 1:
        callbacks.append(update_threads_callback(int(torch_threads)))
    start = int(model.num_timesteps)
    remaining = progress.total - start
    if remaining > 0:
        log.info("training from %s to %s timesteps", f"{start:,}", f"{progress.total:,}")
        progress.begin(start)
        try:
            model.learn(remaining, callback=callbacks, reset_num_timesteps=resumed_from is None,
                        progress_bar=progress_bar, tb_log_name="ppo")
        finally:
            if torch_threads > 1:  # the last update leaves its thread count set
                import torch

                torch.set_num_threads(1)
        progress.finish(int(model.num_timesteps))
        progress.checkpoint(model)
    else:
        log.info("%s is complete at %s timesteps: nothing to train", run_dir, f"{start:,}")
    done = int(model.num_timesteps)
    atomic_write(run_dir / "model.zip", model.save)
    atomic_write(run_dir / "vecnormalize.pkl", model.get_vec_normalize_env().save)
    segments = progress.all_segments(done)
    wall = sum(s["wall_seconds"] for s in segments)
    trained = sum(s["to"] - s["from"] for s in segments)
    fps = trained / wall if wall > 0 else 0.0
    metrics = {"timesteps": done, "total_timesteps": progress.total, "seed": seed,
               "n_updates": int(model._n_updates), "wall_seconds": wall,
               "timesteps_per_second": fps, "segments": segments,
               "evaluations": progress.evaluations,
               "final_ep_reward_mean": (float(np.mean([e["r"] for e in model.ep_info_buffer]))
                                        if model.ep_info_buffer else None)}
    atomic_write_json(run_dir / "metrics.json", metrics)
    venv.close()
    return TrainResult(run_dir=run_dir, timesteps=done, wall_seconds=wall,
                       timesteps_per_second=fps, resumed_from=resumed_from,
                       evaluations=list(progress.evaluations), n_updates=metrics["n_updates"],
                       checkpoint=checkpoint, skipped=list(skipped))
