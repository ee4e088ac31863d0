"""Controllers by name: string entry points (nothing is imported until it is made), and
:func:`load_policy`, the one function that turns a short spec or a run folder into a
controller."""


from __future__ import annotations

from importlib import import_module
from pathlib import Path
from typing import Any

from .base import Policy

__all__ = ["PRETRAINED", "REGISTRY", "load_policy", "make_controller", "register"]

#: name -> ("module:callable", keyword arguments).
REGISTRY: dict[str, tuple[str, dict[str, Any]]] = {
    "mpc": ("agents.controllers.mpc:MPCController", {"variant": "deployable"}),
    "mpc-oracle": ("agents.controllers.mpc:MPCController", {"variant": "oracle"}),
}


def register(name: str, entry_point: str, **kwargs: Any) -> None:
    """Register ``entry_point`` (``"module:callable"``) under ``name``."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"name must be a non-empty string, got {name!r}")
    if not isinstance(entry_point, str) or entry_point.count(":") != 1:
        raise ValueError(f"entry_point must be 'module:callable', got {entry_point!r}")
    REGISTRY[name] = (entry_point, dict(kwargs))


def make_controller(name: str, **kwargs: Any):
    """The controller registered as ``name``, built with its registered keyword arguments
    updated by ``kwargs``.

    Raises
    ------
    ValueError
        For a name that is not registered (the message lists the registered ones).
    """
    if name not in REGISTRY:
        raise ValueError(f"unknown controller {name!r}; registered: {sorted(REGISTRY)}")
    entry, defaults = REGISTRY[name]
    module, attr = entry.split(":")
    return getattr(import_module(module), attr)(**{**defaults, **kwargs})


#: Names :func:`load_policy` resolves to a shipped PPO policy: name -> (folder under
#: ``agents/pretrained``, the policy's name in reports). ``"pretrained"``, the default, is the
#: robust policy (``v1``: trained on drawn airships in turbulence and gusts with the actuators
#: as built, docs/agents.md), also named ``"robust"``; ``"nominal"`` is the first shipped one
#: (``v0``, trained on the bare model of the nominal airship in constant wind).
PRETRAINED = {"pretrained": ("ppo_robust", "ppo-robust"),
              "robust": ("ppo_robust", "ppo-robust"),
              "nominal": ("ppo_station_keeping", "ppo-nominal")}


def load_policy(spec: str, wind_max: float = 5.0, env=None) -> Policy:
    """A policy from a short spec: ``"lqr"``, ``"lqi"`` (the LQR with integral action),
    ``"trim-hold"``, ``"mpc"`` (the deployable model-predictive controller,
    :class:`agents.controllers.mpc.MPCController`) or ``"mpc-oracle"`` (the oracle MPC, told
    the true state, airship and wind by the evaluation loop), a name of :data:`PRETRAINED`
    (``"pretrained"`` or ``"robust"``: the shipped robust PPO policy, the default;
    ``"nominal"``: the shipped nominal one),
    a path to a run folder holding ``model.zip`` and ``vecnormalize.pkl`` or to an rl-zoo3
    run folder, or the path of a model ``.zip`` in one of them (an rl-zoo3 run's
    ``best_model.zip``), or of a training checkpoint (``<run>/checkpoints/ckpt_<T>.zip``, with
    its own ``vecnormalize_<T>.pkl`` and the run's ``env_kwargs``; named ``<run>@<T>``).

    ``wind_max`` (m/s, finite, >= 0, within the AS800's holdable envelope) is the top of the
    wind range the LQR-family schedules are designed for. ``env``: for PPO policies, the env
    they must fit (see :meth:`PPOPolicy.load`).

    Raises
    ------
    TypeError, ValueError, FileNotFoundError
        For a spec that is not a string or path, an unknown spec, a bad ``wind_max``, or a
        PPO folder that does not load whole (the message names the missing or mismatched
        part).
    """
    import os

    from airship_gym.util.validation import InputTypeError, check_real, describe

    if not isinstance(spec, (str, os.PathLike)):
        raise InputTypeError(f"policy spec must be a string or a path, got {describe(spec)}")
    if isinstance(spec, str) and spec in ("lqr", "lqi", "trim-hold", "trim_hold"):
        from airship_gym import AirshipParams
        from airship_gym.envs.sampling import Envelope

        top = Envelope.of(AirshipParams.as800()).wind_horizontal
        wind_max = check_real(wind_max, "wind_max", low=0.0, high=top)
    if isinstance(spec, str) and spec in ("mpc", "mpc-oracle"):
        return make_controller(spec)
    if spec == "lqr":
        from .lqr.policies import LQRPolicy

        return LQRPolicy.design(wind_max=wind_max)
    if spec == "lqi":
        from .lqr.policies import LQIPolicy

        return LQIPolicy.design(wind_max=wind_max)
    if spec in ("trim-hold", "trim_hold"):
        from .lqr.policies import TrimHoldPolicy

        return TrimHoldPolicy.design(wind_max=wind_max)
    from .ppo.policy import PPOPolicy
    from .ppo.run import training_env_kwargs

    if isinstance(spec, str) and spec in PRETRAINED:
        from importlib import resources

        folder, name = PRETRAINED[spec]
        return PPOPolicy.load(Path(str(resources.files("agents").joinpath(
            f"pretrained/{folder}"))), name=name, env=env)
    path = Path(spec)
    if path.is_dir():
        return PPOPolicy.load(path, name=path.name, env=env)
    if path.is_file() and path.suffix == ".zip":
        step = path.stem[len("ckpt_"):]
        if path.parent.name == "checkpoints" and path.stem.startswith("ckpt_") and step.isdigit():
            # a training checkpoint: its own normalizer, the run folder's env_kwargs
            run = path.parent.parent
            policy = PPOPolicy.load(path.parent, name=f"{run.name}@{int(step)}",
                                    model_file=path.name, stats_file=f"vecnormalize_{step}.pkl")
            policy.env_kwargs = training_env_kwargs(run)
            if env is not None:
                policy.check_env(env)
            return policy
        return PPOPolicy.load(path.parent, name=path.parent.name, model_file=path.name, env=env)
    raise ValueError(f"unknown policy {str(spec)!r}: use lqr, lqi, trim-hold, mpc, mpc-oracle, "
                     f"{', '.join(PRETRAINED)} or a run folder (no folder {str(path)!r})")
