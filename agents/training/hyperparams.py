"""The hyperparameters of a training run: the YAML file (``agents/training/ppo.yml``, read
by rl-zoo3 as it stands), their checks and the SB3 arguments they make."""

from __future__ import annotations

import ast
import copy
import math
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from airship_gym.envs import ENV_ID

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

    ``path`` defaults to the packaged ``agents/training/ppo.yml``. ``overrides`` replace
    top-level keys (and merge into ``normalize``, ``policy_kwargs``, ``env_kwargs``). rl-zoo3's
    spellings, in the block and in the overrides, are read into this module's
    (:func:`from_zoo`).
    """
    if path is None:
        text = resources.files("agents").joinpath("training/ppo.yml").read_text()
    else:
        text = Path(path).read_text()
    data = yaml.safe_load(text)
    if not isinstance(data, dict) or env_id not in data:
        raise ValueError(f"no hyperparameters for {env_id!r} in {path or 'ppo.yml'}")
    hp = apply_overrides(data[env_id], overrides)
    validate(hp)
    return hp


def apply_overrides(hp: dict[str, Any], overrides: dict[str, Any] | None) -> dict[str, Any]:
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
ZOO_SMOOTHNESS_CALLBACK = "agents.training.zoo.SmoothnessCallback"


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
      algorithm's there) must be ``gamma`` and is dropped (the training passes ``gamma``).
    * ``callback``: the entry ``agents.training.zoo.SmoothnessCallback`` (with its keyword arguments
      ``smoothness_coef``, ``smoothness_sigma``, ``smoothness_epochs``) becomes those top-level
      keys, which :class:`agents.controllers.ppo.smooth.SmoothPPO` takes; no other callback can be
      run.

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
        if norm["gamma"] != hp.get("gamma", 0.99):  # it gave VecNormalize: ours too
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


def validate(hp: dict[str, Any]) -> None:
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
            schedule(hp[key], key)
    if hp.get("clip_range_vf") is not None:
        schedule(hp["clip_range_vf"], "clip_range_vf")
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


def schedule(value, name: str = "schedule"):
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
    (:class:`agents.controllers.ppo.symmetric.MirrorMlpPolicy`, mirror-symmetric) or
    ``"AsymmetricMlpPolicy"`` (:class:`agents.controllers.ppo.asymmetric.AsymmetricMlpPolicy`: the
    critic also sees the noise-free observation, which the env then appends, ``privileged=True``,
    and with ``privileged_airship=True`` the drawn airship after it)."""
    if name == "MirrorMlpPolicy":
        from agents.controllers.ppo.symmetric import MirrorMlpPolicy

        return MirrorMlpPolicy
    if name == "AsymmetricMlpPolicy":
        from agents.controllers.ppo.asymmetric import AsymmetricMlpPolicy

        return AsymmetricMlpPolicy
    if name == "MlpPolicy":
        return name
    raise ValueError(f"policy must be one of {POLICIES}, got {name!r}")


def check_keys(hp: dict[str, Any]) -> None:
    """Every key of the block is one of the algorithm's arguments or of ``_NON_PPO``."""
    import inspect

    from stable_baselines3 import PPO

    from agents.controllers.ppo.smooth import SmoothPPO

    known = set()
    for cls in (SmoothPPO, PPO):
        known |= set(inspect.signature(cls.__init__).parameters)
    known -= {"self", "args", "kwargs", "policy", "env", "seed", "device", "tensorboard_log",
              "verbose", "_init_setup_model"}
    known |= _NON_PPO
    unknown = sorted(set(hp) - known)
    if unknown:
        raise ValueError(f"unknown hyperparameters {unknown}; known: {sorted(known)}")


def ppo_kwargs(hp: dict[str, Any]) -> dict[str, Any]:
    kwargs = {k: v for k, v in hp.items() if k not in _NON_PPO}
    for key in ("learning_rate", "clip_range"):
        if key in kwargs:
            kwargs[key] = schedule(kwargs[key], key)
    return kwargs


def policy_kwargs_of(hp: dict[str, Any]) -> dict[str, Any]:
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
