"""The run-folder format of a PPO policy, read in one place.

A run folder (:func:`agents.training.train.train` writes it; ``agents/pretrained/*`` are
two)::

    config.yml           hyperparameters as used, seed, total timesteps (``env_kwargs``: what
                         the policy observes and flew in)
    model.zip            the policy (SB3 PPO)
    vecnormalize.pkl     the observation normaliser statistics (``VecNormalize``)
    metrics.json         training figures
    checkpoints/         checkpoint sets ``ckpt_<T>.zip``, ``vecnormalize_<T>.pkl``,
                         ``state_<T>.pkl`` and ``manifest_<T>.json`` (written last), ``T``
                         the timesteps done in ten digits; ``latest.json`` names the newest

An rl-zoo3 run folder (``<log>/ppo/<env name>_<id>``) is read here too (:func:`zoo_run`).

**Saved runs from before a class moved** still load: SB3 pickles the class paths of the
policy and of its keyword arguments into ``model.zip``; :func:`load_model` reads them with
:data:`MOVED_CLASSES` (old module -> new module), so a model saved with
``agents.symmetric.MirrorMlpPolicy`` loads with
:class:`agents.controllers.ppo.symmetric.MirrorMlpPolicy`.
"""

from __future__ import annotations

import base64
import copy
import hashlib
import io
import json
import pickle
import re
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["CHECKPOINTS_DIR", "CHECKPOINT_FORMAT", "CONFIG_FILE", "EVALUATIONS_FILE",
           "LATEST_FILE", "METRICS_FILE", "MODEL_FILE", "MOVED_CLASSES", "STATS_FILE", "ZooRun",
           "check_manifest", "file_entry", "find_checkpoint", "load_model", "load_normalizer",
           "load_pickle", "manifest_name", "set_files", "training_env_kwargs", "zoo_run"]

#: The files of a run folder.
MODEL_FILE, STATS_FILE, CONFIG_FILE, METRICS_FILE = ("model.zip", "vecnormalize.pkl",
                                                      "config.yml", "metrics.json")
EVALUATIONS_FILE, CHECKPOINTS_DIR, LATEST_FILE = ("evaluations.jsonl", "checkpoints",
                                                  "latest.json")
#: Modules whose classes moved: the old module -> the new one. Pickles of a saved run (SB3's
#: ``policy_class``, ``policy_kwargs``, schedules) that name an old module load from the new.
MOVED_CLASSES = {
    "agents.smooth_ppo": "agents.controllers.ppo.smooth",
    "agents.symmetric": "agents.controllers.ppo.symmetric",
    "agents.asymmetric": "agents.controllers.ppo.asymmetric",
    "agents.policies": "agents.controllers.ppo.policy",
    "agents.lqr": "agents.controllers.lqr.policies",
    "agents.train_lib": "agents.training.train",
    "agents.zoo": "agents.training.zoo",
    "agents.curriculum": "agents.training.curriculum",
    "agents.warm_start": "agents.training.warm_start",
    "agents.eval_lib": "agents.evaluation.episodes",
    "agents.suites": "agents.evaluation.suites",
    "agents.rollout_lib": "agents.evaluation.rollouts",
}
#: Names that moved to another module than the rest of theirs: (old module, name) -> new module.
MOVED_NAMES = {
    ("agents.policies", "ConstantPolicy"): "agents.controllers.base",
    ("agents.policies", "Memoryless"): "agents.controllers.base",
}


def moved(module: str, name: str) -> str:
    """The module that holds ``module.name`` now (``module`` itself if it did not move)."""
    return MOVED_NAMES.get((module, name)) or MOVED_CLASSES.get(module, module)


class _Unpickler(pickle.Unpickler):
    """Unpickles with the moved classes at their new homes (:data:`MOVED_CLASSES`)."""

    def find_class(self, module: str, name: str):
        return super().find_class(moved(module, name), name)


def _remapped(serialized: str):
    """The object of one of SB3's base64 pickles if it names a moved class, else None."""
    raw = base64.b64decode(serialized.encode())
    if not any(old.encode() in raw for old in MOVED_CLASSES):
        return None
    return _Unpickler(io.BytesIO(raw)).load()


def moved_objects(model_path: str | Path) -> dict[str, Any]:
    """The entries of ``model.zip``'s ``data`` whose pickles name a moved class, unpickled at
    the new homes: SB3's ``custom_objects`` for :meth:`~stable_baselines3.PPO.load`."""
    with zipfile.ZipFile(model_path) as zf:
        data = json.loads(zf.read("data").decode())
    out = {}
    for key, value in data.items():
        if isinstance(value, dict) and isinstance(value.get(":serialized:"), str):
            obj = _remapped(value[":serialized:"])
            if obj is not None:
                out[key] = obj
    return out


def load_model(model_path: str | Path, algo=None, **kwargs):
    """``algo.load(model_path, **kwargs)`` (SB3's PPO by default) with the classes that moved
    since the model was saved found at their new homes (:data:`MOVED_CLASSES`)."""
    if algo is None:
        from stable_baselines3 import PPO as algo
    custom = {**moved_objects(model_path), **(kwargs.pop("custom_objects", None) or {})}
    return algo.load(model_path, custom_objects=custom or None, **kwargs)


def load_pickle(path: str | Path):
    """The object pickled in ``path`` (a run's ``vecnormalize.pkl``, a checkpoint's
    ``state_<T>.pkl``), the moved classes at their new homes."""
    with open(path, "rb") as fh:
        return _Unpickler(fh).load()


#: The ``VecNormalize`` of a run folder's ``vecnormalize.pkl``.
load_normalizer = load_pickle


def training_env_kwargs(folder: Path, cfg_file: str = CONFIG_FILE) -> dict:
    """The ``env_kwargs`` the run in ``folder`` trained with (its ``config.yml``; empty if
    there is none). A file that is not valid YAML, or whose ``env_kwargs`` is not a mapping,
    raises ``ValueError`` naming it."""
    import yaml

    cfg = folder / cfg_file
    if not cfg.exists():
        return {}
    try:
        data = yaml.safe_load(cfg.read_text()) or {}
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise ValueError(f"{cfg}: not a valid config.yml ({type(exc).__name__}); the policy "
                         "is not loaded") from None
    hp = data.get("hyperparams") if isinstance(data, dict) else data
    kwargs = hp.get("env_kwargs") if isinstance(hp, dict) else hp
    if not isinstance(kwargs or {}, dict):
        raise ValueError(f"{cfg}: hyperparams.env_kwargs must be a mapping, got {kwargs!r}; the "
                         "policy is not loaded")
    return dict(kwargs or {})


# ----------------------------------------------------------------------------- run folders
def _load_zoo_yaml(text: str):
    """``yaml.safe_load`` that also reads rl-zoo3's ``OrderedDict`` dumps (``config.yml``,
    ``args.yml``) as mappings."""
    import yaml

    class Loader(yaml.SafeLoader):
        pass

    def ordered(loader, node):
        pairs = loader.construct_sequence(node.value[0], deep=True) if node.value else []
        return {k: v for k, v in pairs}

    Loader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict",
                           ordered)
    return yaml.load(text, Loader=Loader)


@dataclass
class ZooRun:
    """The files of an rl-zoo3 run folder ``<log>/<algo>/<env name>_<id>``.

    ``model`` is the final model ``<env name>.zip`` (or the file asked for), ``stats`` the
    ``VecNormalize`` statistics ``<env name>/vecnormalize.pkl`` (``None`` without), ``env_id``
    the environment of ``args.yml`` and ``env_kwargs`` what it was made with: its registered
    keyword arguments, under ``config.yml``'s ``env_kwargs``, under ``args.yml``'s.
    """

    folder: Path
    model: Path
    stats: Path | None
    env_id: str
    env_kwargs: dict = field(default_factory=dict)


def zoo_run(folder: str | Path, model_file: str | None = None) -> ZooRun | None:
    """The rl-zoo3 run in ``folder``, or ``None`` if ``folder`` is not one.

    A run folder holds exactly one ``<env name>/args.yml`` (rl-zoo3's own test for a run);
    ``model_file`` (a name in ``folder``, e.g. ``best_model.zip``) defaults to
    ``<env name>.zip``.

    Raises
    ------
    FileNotFoundError
        If the run has no such model file.
    """
    folder = Path(folder)
    args_files = sorted(folder.glob("*/args.yml"))
    if len(args_files) != 1:
        return None
    params = args_files[0].parent
    args = _load_zoo_yaml(args_files[0].read_text()) or {}
    cfg_path = params / "config.yml"
    cfg = (_load_zoo_yaml(cfg_path.read_text()) or {}) if cfg_path.exists() else {}
    model = folder / (model_file or f"{params.name}.zip")
    if not model.exists():
        raise FileNotFoundError(f"no {model.name} in the rl-zoo3 run {folder}")
    stats = params / "vecnormalize.pkl"
    env_id = str(args.get("env", ""))
    import gymnasium as gym

    import airship_gym  # noqa: F401 (registers the ids)

    env_kwargs = {}
    try:
        env_kwargs.update(copy.deepcopy(dict(gym.spec(env_id).kwargs or {})))
    except gym.error.Error:  # an id not registered here: no registered kwargs
        pass
    env_kwargs.update(cfg.get("env_kwargs") or {})
    env_kwargs.update(args.get("env_kwargs") or {})
    return ZooRun(folder=folder, model=model, stats=stats if stats.exists() else None,
                  env_id=env_id, env_kwargs=env_kwargs)


# ----------------------------------------------------------------------------- checkpoints
CHECKPOINT_FORMAT = 1


SET_RE = re.compile(r"^(ckpt|vecnormalize|state|manifest)_(\d{10})\.(zip|pkl|json)$")


#: Temporary names of :func:`agents.io.atomic_write` for the files of a run folder.
TEMP_RE = re.compile(r"^\.(model|vecnormalize|metrics|config|command|git_revision|evaluations)"
                      r"\.[a-z0-9_]+\.(zip|pkl|json|yml|txt|jsonl)$")


def set_files(steps: int) -> dict[str, str]:
    return {"model": f"ckpt_{steps:010d}.zip", "vecnormalize": f"vecnormalize_{steps:010d}.pkl",
            "state": f"state_{steps:010d}.pkl"}


def manifest_name(steps: int) -> str:
    return f"manifest_{steps:010d}.json"


def file_entry(path: Path) -> dict[str, Any]:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return {"bytes": path.stat().st_size, "sha256": h.hexdigest()}


def check_manifest(ck: Path, steps: int) -> tuple[dict | None, str]:
    """The manifest of set ``steps`` if the set is complete, else None and why not."""
    name = manifest_name(steps)
    try:
        manifest = json.loads((ck / name).read_text())
    except (OSError, ValueError) as e:
        return None, f"{name} unreadable ({type(e).__name__})"
    if not isinstance(manifest, dict) or manifest.get("format") != CHECKPOINT_FORMAT \
            or manifest.get("timesteps") != steps:
        return None, f"{name} is not a format-{CHECKPOINT_FORMAT} manifest of {steps} timesteps"
    files = manifest.get("files", {})
    for fname in set_files(steps).values():
        path, want = ck / fname, files.get(fname)
        if want is None:
            return None, f"{name} does not list {fname}"
        if not path.is_file():
            return None, f"{fname} is missing"
        size = path.stat().st_size
        if size != want["bytes"]:
            return None, f"{fname} has {size} bytes, the manifest {want['bytes']}"
        if file_entry(path)["sha256"] != want["sha256"]:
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
    ck = Path(run_dir) / CHECKPOINTS_DIR
    steps = sorted((int(p.name[9:19]) for p in ck.glob("manifest_*.json")
                    if SET_RE.match(p.name)), reverse=True)
    skipped = []
    for s in steps:
        manifest, why = check_manifest(ck, s)
        if manifest is not None:
            return manifest, skipped
        skipped.append(f"{s} timesteps: {why}")
    return None, skipped
