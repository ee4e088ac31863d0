"""Warm start: a new PPO run that begins from the weights of a trained policy.

The robust task (``StationKeeping-v1``) observes three more entries than the nominal one (the
integrated position error, appended to ``v0``'s 21), flies the actuators and sensors as built
and draws the airship and the wind from their uncertainty. Learning all of it from random
weights is slow: every part of the robust task delays the start of learning (docs/agents.md,
"How the robust configuration was chosen"). A policy that already holds station on the nominal
airship is a much better start. :func:`warm_start` copies such a policy into a freshly built
model:

* every weight and bias of the policy and value networks, and the action noise (``log_std``);
* the first layers' columns of the observation entries both have; the columns of the entries
  the source lacks are zero, so the new network computes at first exactly what the source
  computes and learns how to use the new entries. With stacked observations
  (``frame_stack``) the source's frames go to the newest ones and the older frames' columns
  are zero: a memoryless source starts a stacked run exactly;
* the normaliser statistics (observation mean, variance and count, return variance) of the
  shared entries; a new entry starts at mean 0 and variance 1 (the env already scales it to
  order one) with the source's count, so the statistics of the first rollouts do not blow a
  rarely non-zero entry up to the clip bound. The privileged block of an asymmetric critic
  (:mod:`agents.controllers.ppo.asymmetric`: the noise-free ``v0`` observation) starts at the
  statistics of the source's ``v0`` entries, the same quantities.

The optimizer starts afresh (Adam's moments of another task would mislead it), as do the
learning-rate schedule and the timestep count: it is a new run, whose ``config.yml`` names its
source under ``init_from``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from airship_gym.envs.observation import OBS_DIM

__all__ = ["resolve_source", "warm_start"]


def resolve_source(source: str | Path) -> Path:
    """The policy folder of ``source``: a name of :data:`agents.controllers.registry.PRETRAINED` or
    a run folder holding ``model.zip`` and ``vecnormalize.pkl``.

    Raises
    ------
    TypeError
        If ``source`` is not a string or a path.
    FileNotFoundError
        If the folder or one of its two files is missing.
    """
    from importlib import resources

    from agents.controllers.registry import PRETRAINED

    if not isinstance(source, (str, Path)):
        raise TypeError(f"init_from must be a pretrained policy name ({', '.join(PRETRAINED)}) "
                        f"or a run folder, got {source!r}")
    if isinstance(source, str) and source in PRETRAINED:
        folder = Path(str(resources.files("agents").joinpath(
            f"pretrained/{PRETRAINED[source][0]}")))
    else:
        folder = Path(source)
    if not folder.is_dir():
        raise FileNotFoundError(f"init_from {str(source)!r}: no such policy folder (a name of "
                                f"{', '.join(PRETRAINED)} or a run folder)")
    for f in ("model.zip", "vecnormalize.pkl"):
        if not (folder / f).is_file():
            raise FileNotFoundError(f"init_from {str(source)!r}: no {f} in {folder}")
    return folder


def _first_layers(policy) -> set[str]:
    """Names of the parameters that multiply the observation directly."""
    names = set()
    for name, p in policy.named_parameters():
        if name.endswith(".0.weight") and p.dim() == 2 and "mlp_extractor" in name:
            names.add(name)
    return names


def warm_start(model, source: str | Path) -> dict[str, Any]:
    """Copy the trained policy ``source`` into ``model`` (SB3 PPO or SmoothPPO) and its
    training env's ``VecNormalize``, as the module docstring describes.

    Parameters
    ----------
    model : stable_baselines3.PPO
        A freshly built model whose observation has at least the source's entries, the source's
        first, and the same action space and network sizes.
    source : str or path
        See :func:`resolve_source`.

    Returns
    -------
    dict
        ``{"source": folder, "obs_dim": (source, model), "new_entries": k}``.

    Raises
    ------
    ValueError
        If the networks or spaces do not fit (named), or the model has no ``VecNormalize``.
    """
    import torch
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.controllers.ppo import run as run_folder
    from agents.controllers.ppo.policy import PPOPolicy

    folder = resolve_source(source)
    src_policy = PPOPolicy.load(folder)  # loads whole or raises naming the damaged part
    src = run_folder.load_model(folder / run_folder.MODEL_FILE, device="cpu")
    norm = model.get_vec_normalize_env()
    if not isinstance(norm, VecNormalize):
        raise ValueError("warm_start needs a model trained under VecNormalize")
    # frames: the observation of one step; a stacked observation holds k of them, newest last
    k_src = src_policy.frame_stack
    f_src = int(src.observation_space.shape[0]) // k_src
    f_new = int(np.asarray(norm.obs_rms.mean).shape[0])
    n_new = int(model.observation_space.shape[0])
    k_new = n_new // f_new
    if k_new * f_new != n_new:
        raise ValueError(f"warm_start: the model observes {n_new} entries, not a whole number "
                         f"of its normalizer's {f_new}-entry frames")
    n_src = f_src
    if f_new < f_src:
        raise ValueError(f"init_from {str(source)!r}: its policy observes {f_src} entries, the "
                         f"new run's env {f_new}; a warm start can add entries, not drop them")
    if k_new < k_src:
        raise ValueError(f"init_from {str(source)!r}: its policy sees {k_src} stacked "
                         f"observations, the new run {k_new}; a warm start can add frames, "
                         "not drop them")
    if src.action_space.shape != model.action_space.shape:
        raise ValueError(f"init_from {str(source)!r}: action shape {src.action_space.shape}, "
                         f"the new run's {model.action_space.shape}")
    src_state = src.policy.state_dict()
    new_state = model.policy.state_dict()
    if set(src_state) != set(new_state):
        raise ValueError(f"init_from {str(source)!r}: its network has the parameters "
                         f"{sorted(set(src_state) ^ set(new_state))} that the new one has not "
                         "(or the other way round): give the same policy and net_arch")
    first = _first_layers(model.policy)
    out = {}
    for name, value in src_state.items():
        target = new_state[name]
        if name in first:
            if value.shape != (target.shape[0], k_src * f_src):
                raise ValueError(f"init_from {str(source)!r}: {name} is {tuple(value.shape)}, "
                                 f"the new one {tuple(target.shape)}: give the same net_arch")
            w = torch.zeros_like(target)
            for j in range(k_src):  # the source's frames onto the newest of the new ones
                at = (k_new - k_src + j) * f_new
                w[:, at:at + f_src] = value[:, j * f_src:(j + 1) * f_src]
            out[name] = w
        elif value.shape != target.shape:
            raise ValueError(f"init_from {str(source)!r}: {name} is {tuple(value.shape)}, the "
                             f"new one {tuple(target.shape)}: give the same net_arch")
        else:
            out[name] = value.clone()
    model.policy.load_state_dict(out)

    n_new = f_new
    src_norm = run_folder.load_normalizer(folder / run_folder.STATS_FILE)
    rms = norm.obs_rms
    mean = np.zeros(n_new)
    var = np.ones(n_new)
    mean[:n_src] = src_norm.obs_rms.mean
    var[:n_src] = src_norm.obs_rms.var
    actor = getattr(model.policy, "actor_dim", None)
    if actor is not None and n_src <= actor:  # the privileged block: the v0 entries, noise-free
        k = min(n_new - actor, OBS_DIM)
        mean[actor:actor + k] = src_norm.obs_rms.mean[:k]
        var[actor:actor + k] = src_norm.obs_rms.var[:k]
    rms.mean, rms.var, rms.count = mean, var, float(src_norm.obs_rms.count)
    norm.ret_rms.mean = np.array(src_norm.ret_rms.mean, dtype=np.float64)
    norm.ret_rms.var = np.array(src_norm.ret_rms.var, dtype=np.float64)
    norm.ret_rms.count = float(src_norm.ret_rms.count)
    return {"source": str(folder), "obs_dim": (n_src, n_new), "new_entries": n_new - n_src,
            "frame_stack": (k_src, k_new)}
