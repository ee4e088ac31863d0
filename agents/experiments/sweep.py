"""Sweeps and seeds on Ray Tune: each trial is one training of ``scripts/train.py``.

A sweep file (YAML) names the configurations and seeds to train; :func:`load_sweep` reads and
checks it whole before anything runs, :func:`run_sweep` runs it on a local Ray (started here)
or on a cluster (``address``), and ``scripts/sweep.py report`` (:mod:`agents.experiments.aggregate`)
judges the trials across seeds. The file::

    env_id: airship_gym/StationKeeping-v0      # default
    base: {...}            # a hyperparameter block (default: env_id's block of ppo.yml)
    set: {n_envs: 16}      # overrides on the base, as scripts/train.py --set
    space:                 # hyperparameters, or env_kwargs.<k> / policy_kwargs.<k> /
      smoothness_coef: {grid: [1.0, 0.0]}      #   normalize.<k>
      learning_rate: {loguniform: [1.0e-4, 1.0e-3]}   # also {choice: [...]}, {uniform: [lo, hi]}
    seeds: [1, 2, 3, 4, 5]
    timesteps: 2.0e7       # per trial (default: the block's n_timesteps)
    resources: {cpu: 1}    # per trial
    scheduler: {name: asha, grace_period: 2.0e6, reduction_factor: 3}   # optional
    search: optuna         # optional, with num_samples, metric and mode
    num_samples: 1
    metric: twr5_after30   # a smoke-suite summary key, or final_<key> for the final suite
    checkpoint_every: 5.0e5
    eval_every: 2.0e6      # smoke-suite evaluations during training (reported to Tune)
    eval_suite: smoke
    evaluation: {suite: small, wind_max: 5.0, as_built: false}   # after training
    closed_loop: {wind_max: 5.0, step: 1.0, settle: 300.0}       # or false: no check
    max_failures: 3        # retries of a trial whose worker or node dies
    max_concurrent: null   # trials at once (default: as many as the CPUs allow)

Each trial trains with :func:`agents.training.train.train` into ``<trial dir>/run`` (the run folder
of ``scripts/train.py``: config, model, normaliser, metrics, checkpoints), reports every new
checkpoint set and smoke evaluation to Tune (``ray.tune.report`` with a ``ray.tune.Checkpoint``
of the newest complete set and the run's ``config.yml``), and when Tune retries it, resumes
from its own newest complete set, exactly (the run folder's, or Tune's copy where the run folder
does not hold it, as on another node). After training it evaluates the policy on the final suite
(``scripts/evaluate.py``'s settings), runs the closed-loop check (``scripts/closed_loop.py``'s,
without the LQR) and writes ``results.json`` last: the trial's record for the report.
"""

from __future__ import annotations

import copy
import inspect
import itertools
import json
import logging
import math
import os
import shutil
import tempfile
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import yaml

from agents.controllers.ppo.run import (
    CHECKPOINTS_DIR,
    CONFIG_FILE,
    EVALUATIONS_FILE,
    LATEST_FILE,
    METRICS_FILE,
    MODEL_FILE,
    STATS_FILE,
)
from agents.io import append_jsonl, atomic_write_json, atomic_write_text, atomic_write_yaml
from airship_gym.envs import ENV_ID

__all__ = ["ClusterTokenError", "SweepSpec", "load_sweep", "param_space", "trial_hyperparams",
           "run_trial", "run_sweep", "token_source", "windy_summary", "RESULTS_FORMAT",
           "SPACE_KINDS", "SWEEP_KEYS"]

log = logging.getLogger(__name__)

#: Keys a sweep file may hold.
SWEEP_KEYS = ("env_id", "base", "set", "space", "seeds", "timesteps", "resources", "scheduler",
              "search", "num_samples", "metric", "mode", "checkpoint_every", "eval_every",
              "eval_suite", "evaluation", "closed_loop", "max_failures", "max_concurrent",
              "name")
#: Kinds of a search-space entry.
SPACE_KINDS = ("grid", "choice", "uniform", "loguniform")
#: Format of a trial's ``results.json``.
RESULTS_FORMAT = 1
_RESOURCE_KEYS = ("cpu", "gpu", "memory")
_SCHEDULER_KEYS = ("name", "grace_period", "reduction_factor")
_EVALUATION_KEYS = ("suite", "wind_max", "as_built")
_CLOSED_LOOP_KEYS = ("wind_max", "step", "settle", "directions", "lqr")
#: Mappings of a block whose entries a space key can address as ``<mapping>.<entry>``.
_NESTED = ("env_kwargs", "policy_kwargs", "normalize")
#: Summary metrics reported to Tune; those where lower is better.
_LOWER_IS_BETTER = ("rms_horizontal", "rms_vertical", "p95_horizontal", "p95_vertical",
                    "rms_horizontal_after30", "thrust_Ns", "saturated", "action_rate",
                    "termination_rate")
#: Combinations of the space checked one by one at most; beyond, each key alone.
_MAX_CHECKED = 2048


@dataclass
class SweepSpec:
    """A checked sweep file (:func:`load_sweep`; the keys as in the module docstring)."""

    env_id: str
    base: dict[str, Any]
    space: dict[str, dict[str, list]]
    seeds: list[int]
    timesteps: int | None
    resources: dict[str, float]
    scheduler: dict[str, Any] | None = None
    search: str | None = None
    num_samples: int = 1
    metric: str = "twr5_after30"
    mode: str = "max"
    checkpoint_every: int = 500_000
    eval_every: int | None = 2_000_000
    eval_suite: str = "smoke"
    evaluation: dict[str, Any] = field(default_factory=lambda: {
        "suite": "small", "wind_max": 5.0, "as_built": False})
    closed_loop: dict[str, Any] | None = field(default_factory=lambda: {
        "wind_max": 5.0, "step": 1.0, "settle": 300.0, "directions": None, "lqr": False})
    max_failures: int = 3
    max_concurrent: int | None = None
    name: str = "sweep"

    def to_dict(self) -> dict[str, Any]:
        """The checked sweep as a plain mapping (what ``sweep.yml`` of a sweep folder holds)."""
        return copy.deepcopy(asdict(self))


def _bad(key: str, value, allowed: str) -> ValueError:
    return ValueError(f"sweep file: {key} is {value!r}; {allowed}")


def _from_text(value):
    """A string that spells a number (YAML 1.1 reads ``2e7`` as one) as that float; anything
    else unchanged."""
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            pass
    return value


def _count(key: str, value, allow_none: bool = False, allow_zero: bool = False) -> int | None:
    """A whole positive number (``2e7`` and ``"2e7"`` accepted), ``None`` where allowed."""
    if value is None and allow_none:
        return None
    value = _from_text(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or int(value) != value \
            or value < 0 or (value == 0 and not allow_zero):
        raise _bad(key, value, "allowed: a whole number " + (">= 0" if allow_zero else "> 0")
                   + (" or null" if allow_none else ""))
    return int(value)


def _number(key: str, value, positive: bool = False) -> float:
    value = _from_text(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or (positive and value <= 0):
        raise _bad(key, value, "allowed: a finite number" + (" > 0" if positive else ""))
    return float(value)


def _mapping(key: str, value, allowed: tuple[str, ...]) -> dict:
    if not isinstance(value, dict):
        raise _bad(key, value, "allowed: a mapping")
    unknown = sorted(set(value) - set(allowed))
    if unknown:
        raise ValueError(f"sweep file: unknown key {key}.{unknown[0]}"
                         + (f" (and {unknown[1:]})" if len(unknown) > 1 else "")
                         + f"; allowed: {list(allowed)}")
    return dict(value)


def load_sweep(source: str | Path | dict) -> SweepSpec:
    """Read and check a sweep file (a path, or its mapping) before any trial starts.

    Every key is checked, and the hyperparameter block of every combination of the space's
    values (or, for more than 2048 combinations, of every value of each key with the others at
    the base) with the hyperparameters' own checks (``validate``, ``check_keys`` of
    :mod:`agents.training.hyperparams`) and, where the space touches ``env_kwargs``, the
    environment's constructor.

    Raises
    ------
    ValueError
        Naming the key: an unknown key, an empty or malformed space, a space key that is no
        hyperparameter, resources that are not positive, seeds that are not distinct
        non-negative integers, a hyperparameter block the training refuses.
    """
    if isinstance(source, dict):
        data, where = copy.deepcopy(source), "sweep"
    else:
        path = Path(source)
        try:
            data = yaml.safe_load(path.read_text())
        except OSError as e:
            raise ValueError(f"sweep file {path}: cannot be read ({e.strerror})") from None
        except yaml.YAMLError as e:
            raise ValueError(f"sweep file {path}: not valid YAML ({e})") from None
        where = path.stem
    if not isinstance(data, dict):
        raise ValueError(f"sweep file: must be a mapping of {list(SWEEP_KEYS)}, got "
                         f"{type(data).__name__}")
    unknown = sorted(set(data) - set(SWEEP_KEYS))
    if unknown:
        raise ValueError(f"sweep file: unknown key {unknown[0]!r}"
                         + (f" (and {unknown[1:]})" if len(unknown) > 1 else "")
                         + f"; allowed: {list(SWEEP_KEYS)}")
    from agents.evaluation.episodes import METRICS
    from agents.evaluation.suites import SUITES
    from agents.training import hyperparams

    env_id = data.get("env_id", ENV_ID)
    if not isinstance(env_id, str):
        raise _bad("env_id", env_id, "allowed: a registered env id")
    try:  # a registered station-keeping id
        hyperparams.with_registered_env_kwargs({}, env_id)
    except ValueError as exc:
        raise _bad("env_id", env_id, f"allowed: a registered env id ({exc})") from None
    base = data.get("base")
    if base is None:
        base = hyperparams.load_hyperparams(env_id=env_id)
    elif not isinstance(base, dict):
        raise _bad("base", base, "allowed: a hyperparameter block (a mapping) or null")
    overrides = data.get("set") or {}
    if not isinstance(overrides, dict):
        raise _bad("set", overrides, "allowed: a mapping of hyperparameters")
    base = hyperparams.apply_overrides(base, overrides)
    _check_block("base", base, env_id)

    space = data.get("space")
    if not isinstance(space, dict) or not space:
        raise _bad("space", space, "allowed: a non-empty mapping of key: {grid|choice|uniform|"
                   "loguniform: values}")
    space = {str(k): _space_entry(str(k), v) for k, v in space.items()}
    for key in space:
        _check_space_key(key, base)

    seeds = data.get("seeds")
    if not isinstance(seeds, list) or not seeds:
        raise _bad("seeds", seeds, "allowed: a non-empty list of integers >= 0")
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, int) or s < 0:
            raise _bad("seeds", seeds, "allowed: a non-empty list of integers >= 0")
    if len(set(seeds)) != len(seeds):
        raise _bad("seeds", seeds, "allowed: distinct seeds")
    timesteps = _count("timesteps", data.get("timesteps"), allow_none=True)

    resources = _mapping("resources", data.get("resources", {"cpu": 1}), _RESOURCE_KEYS)
    resources = {k: _number(f"resources.{k}", v, positive=k == "cpu" or v != 0)
                 for k, v in resources.items()}
    if "cpu" not in resources:
        raise ValueError("sweep file: resources.cpu is missing; allowed: a number > 0 (CPUs "
                         "per trial)")
    for k, v in resources.items():
        if v < 0 or (k == "cpu" and v <= 0):
            raise _bad(f"resources.{k}", v, "allowed: a number > 0" if k == "cpu"
                       else "allowed: a number >= 0")

    search = data.get("search")
    if search not in (None, "optuna"):
        raise _bad("search", search, "allowed: optuna or null")
    num_samples = _count("num_samples", data.get("num_samples", 1))
    metric = data.get("metric", "twr5_after30")
    names = list(METRICS)
    if not isinstance(metric, str) or metric.removeprefix("final_") not in names:
        raise _bad("metric", metric, f"allowed: one of {names} (the smoke evaluations during "
                   "training) or final_<one of them> (the final suite)")
    default_mode = "min" if metric.removeprefix("final_") in _LOWER_IS_BETTER else "max"
    mode = data.get("mode", default_mode)
    if mode not in ("min", "max"):
        raise _bad("mode", mode, "allowed: min or max")

    eval_suite = data.get("eval_suite", "smoke")
    if not isinstance(eval_suite, str) or eval_suite not in SUITES:
        raise _bad("eval_suite", eval_suite, f"allowed: one of {sorted(SUITES)}")
    checkpoint_every = _count("checkpoint_every", data.get("checkpoint_every", 500_000))
    eval_every = _count("eval_every", data.get("eval_every", 2_000_000), allow_none=True,
                        allow_zero=True) or None

    scheduler = data.get("scheduler")
    if scheduler is not None:
        if scheduler == "asha":
            scheduler = {"name": "asha"}
        scheduler = _mapping("scheduler", scheduler, _SCHEDULER_KEYS)
        if scheduler.get("name") != "asha":
            raise _bad("scheduler.name", scheduler.get("name"), "allowed: asha")
        if metric.startswith("final_"):
            raise _bad("metric", metric, "with scheduler asha, a metric reported during "
                       "training (no final_ prefix)")
        if eval_every is None:
            raise _bad("eval_every", None, "with scheduler asha, evaluations during training")
        grace = _count("scheduler.grace_period", scheduler.get("grace_period", eval_every))
        factor = _number("scheduler.reduction_factor", scheduler.get("reduction_factor", 3))
        if factor <= 1:
            raise _bad("scheduler.reduction_factor", factor, "allowed: a number > 1")
        scheduler = {"name": "asha", "grace_period": grace, "reduction_factor": factor}
    if search == "optuna":
        grids = [k for k, v in space.items() if "grid" in v]
        if grids:
            raise _bad(f"space.{grids[0]}", space[grids[0]], "with search optuna, choice, "
                       "uniform or loguniform (Optuna draws its points; grid is Tune's)")
        if len(seeds) != 1:
            raise _bad("seeds", seeds, "with search optuna, one seed (Optuna searches over "
                       "configurations; train a candidate on more seeds with a grid sweep)")

    evaluation = _mapping("evaluation", data.get("evaluation", {}), _EVALUATION_KEYS)
    evaluation = {"suite": evaluation.get("suite", "small"),
                  "wind_max": _number("evaluation.wind_max", evaluation.get("wind_max", 5.0)),
                  "as_built": evaluation.get("as_built", False)}
    if not isinstance(evaluation["suite"], str) or evaluation["suite"] not in SUITES:
        raise _bad("evaluation.suite", evaluation["suite"], f"allowed: one of {sorted(SUITES)}")
    if not isinstance(evaluation["as_built"], bool):
        raise _bad("evaluation.as_built", evaluation["as_built"], "allowed: true or false")
    if evaluation["wind_max"] < 0:
        raise _bad("evaluation.wind_max", evaluation["wind_max"], "allowed: a number >= 0")

    closed = data.get("closed_loop", {})
    if closed is False or closed is None:
        closed = None
    else:
        closed = _check_closed_loop(_mapping("closed_loop", closed, _CLOSED_LOOP_KEYS))

    max_failures = _count("max_failures", data.get("max_failures", 3), allow_zero=True)
    max_concurrent = _count("max_concurrent", data.get("max_concurrent"), allow_none=True)
    name = data.get("name", where)
    if not isinstance(name, str) or not name or "/" in name:
        raise _bad("name", name, "allowed: a non-empty name without '/'")

    spec = SweepSpec(env_id=env_id, base=base, space=space, seeds=list(seeds),
                     timesteps=timesteps, resources=resources, scheduler=scheduler,
                     search=search, num_samples=num_samples, metric=metric, mode=mode,
                     checkpoint_every=checkpoint_every, eval_every=eval_every,
                     eval_suite=eval_suite, evaluation=evaluation, closed_loop=closed,
                     max_failures=max_failures, max_concurrent=max_concurrent, name=name)
    _check_points(spec)
    return spec


def _space_entry(key: str, entry) -> dict[str, list]:
    """One entry of ``space``: exactly one kind and its values."""
    if not isinstance(entry, dict) or len(entry) != 1:
        raise _bad(f"space.{key}", entry, f"allowed: one of {{{'|'.join(SPACE_KINDS)}: "
                   "values}")
    (kind, values), = entry.items()
    if kind not in SPACE_KINDS:
        raise _bad(f"space.{key}", entry, f"allowed kinds: {list(SPACE_KINDS)}")
    if not isinstance(values, list) or not values:
        raise _bad(f"space.{key}.{kind}", values, "allowed: a non-empty list")
    if kind in ("uniform", "loguniform"):
        if len(values) != 2:
            raise _bad(f"space.{key}.{kind}", values, "allowed: [low, high]")
        lo, hi = (_number(f"space.{key}.{kind}", v) for v in values)
        if not lo < hi or (kind == "loguniform" and lo <= 0):
            raise _bad(f"space.{key}.{kind}", values, "allowed: low < high"
                       + (", low > 0" if kind == "loguniform" else ""))
        values = [lo, hi]
    return {kind: values}


def _nested_known(group: str) -> set[str] | None:
    """Entries a ``<group>.<entry>`` space key may name (None: not checked here)."""
    if group == "env_kwargs":
        from airship_gym.envs.station_keeping import StationKeepingEnv

        params = inspect.signature(StationKeepingEnv.__init__).parameters
        return set(params) - {"self", "render_mode"}
    if group == "normalize":
        from stable_baselines3.common.vec_env import VecNormalize

        params = inspect.signature(VecNormalize.__init__).parameters
        return set(params) - {"self", "venv", "gamma"}
    if group == "policy_kwargs":
        from stable_baselines3.common.policies import ActorCriticPolicy

        params = inspect.signature(ActorCriticPolicy.__init__).parameters
        return set(params) - {"self", "observation_space", "action_space", "lr_schedule"}
    return None


def _check_space_key(key: str, base: dict) -> None:
    if "." in key:
        group, entry = key.split(".", 1)
        if group not in _NESTED:
            raise ValueError(f"sweep file: space key {key!r} is not a hyperparameter: a dotted "
                             f"key must start with one of {list(_NESTED)}")
        known = _nested_known(group)
        if not entry or "." in entry or entry not in known:
            raise ValueError(f"sweep file: space key {key!r}: {entry!r} is not an entry of "
                             f"{group}; known: {sorted(known)}")
        return
    from agents.training import hyperparams

    try:
        hyperparams.check_keys({key: None})
    except ValueError as e:
        raise ValueError(f"sweep file: space key {key!r} is not a hyperparameter ({e}; and "
                         f"{', '.join(g + '.<entry>' for g in _NESTED)})") from None


def _check_closed_loop(c: dict) -> dict[str, Any]:
    from agents.closed_loop.check import DIRECTIONS

    out = {"wind_max": _number("closed_loop.wind_max", c.get("wind_max", 5.0)),
           "step": _number("closed_loop.step", c.get("step", 1.0), positive=True),
           "settle": _number("closed_loop.settle", c.get("settle", 300.0), positive=True),
           "directions": c.get("directions"), "lqr": c.get("lqr", False)}
    if out["wind_max"] <= 0:
        raise _bad("closed_loop.wind_max", out["wind_max"], "allowed: a number > 0 (the check "
                   "judges the windy points)")
    if out["step"] > out["wind_max"]:
        raise _bad("closed_loop.step", out["step"], f"allowed: at most closed_loop.wind_max "
                   f"({out['wind_max']:g}): the check would fly calm air only")
    if out["settle"] < 0.1:
        raise _bad("closed_loop.settle", out["settle"], "allowed: at least one 0.1 s step")
    d = out["directions"]
    if d is not None and (not isinstance(d, list) or not d
                          or any(not isinstance(x, str) or x not in DIRECTIONS for x in d)):
        raise _bad("closed_loop.directions", d, f"allowed: a non-empty list of "
                   f"{list(DIRECTIONS)} or null (all)")
    if not isinstance(out["lqr"], bool):
        raise _bad("closed_loop.lqr", out["lqr"], "allowed: true or false")
    return out


def trial_hyperparams(spec: SweepSpec, point: dict[str, Any]) -> dict[str, Any]:
    """The hyperparameter block of a trial: the base with the space's ``point`` applied
    (``<mapping>.<entry>`` keys merged into that mapping) and the env id's registered
    ``env_kwargs`` under its own."""
    from agents.training import hyperparams

    return hyperparams.with_registered_env_kwargs(_with_point(spec.base, point), spec.env_id)


def _check_block(where: str, hp: dict, env_id: str, env_cache: dict | None = None) -> None:
    """The hyperparameters' checks of a block, and the env's of its ``env_kwargs``; errors name
    ``where``."""
    from agents.training import hyperparams

    try:
        hp = hyperparams.with_registered_env_kwargs(hp, env_id)
        hyperparams.validate(hp)
        hyperparams.check_keys(hp)
        kw = hp.get("env_kwargs") or {}
        key = repr(sorted(kw.items()))
        if env_cache is None or key not in env_cache:
            from airship_gym.envs.station_keeping import StationKeepingEnv

            StationKeepingEnv(**kw).close()
            if env_cache is not None:
                env_cache[key] = True
    except (TypeError, ValueError) as e:
        raise ValueError(f"sweep file: {where}: {e}") from None


def _check_points(spec: SweepSpec) -> None:
    """Every combination of the space (uniform ranges at both ends) passes the hyperparameters'
    checks."""
    axes = {}
    for key, entry in spec.space.items():
        (kind, values), = entry.items()
        axes[key] = list(values)  # grid, choice: each value; ranges: both ends
    total = math.prod(len(v) for v in axes.values())
    cache: dict = {}
    if total <= _MAX_CHECKED:
        combos = (dict(zip(axes, c, strict=True)) for c in itertools.product(*axes.values()))
    else:
        combos = ({k: v} for k, vals in axes.items() for v in vals)
    for point in combos:
        hp = _with_point(spec.base, point)
        desc = ", ".join(f"{k}={v!r}" for k, v in point.items())
        _check_block(f"space point {desc}", hp, spec.env_id, cache)


def _with_point(base: dict[str, Any], point: dict[str, Any]) -> dict[str, Any]:
    """``base`` with the space's ``point`` applied as the training applies overrides."""
    from agents.training import hyperparams

    overrides: dict[str, Any] = {}
    for key, value in point.items():
        if "." in key:
            group, entry = key.split(".", 1)
            overrides.setdefault(group, {})[entry] = value
        else:
            overrides[key] = value
    return hyperparams.apply_overrides(base, overrides)


# ----------------------------------------------------------------------------- Tune
def param_space(spec: SweepSpec) -> dict[str, Any]:
    """Tune's ``param_space``: ``seed`` (a grid over the seeds) and each space key."""
    from ray import tune

    out: dict[str, Any] = {"seed": spec.seeds[0] if len(spec.seeds) == 1
                           else tune.grid_search(list(spec.seeds))}
    for key, entry in spec.space.items():
        (kind, values), = entry.items()
        if kind == "grid":
            out[key] = tune.grid_search(list(values))
        elif kind == "choice":
            out[key] = tune.choice(list(values))
        elif kind == "uniform":
            out[key] = tune.uniform(*values)
        else:
            out[key] = tune.loguniform(*values)
    return out


def _point(config: dict[str, Any], spec: SweepSpec) -> dict[str, Any]:
    return {k: config[k] for k in spec.space}


def _staging_copy(src_files: list[Path], dest: Path) -> None:
    dest.mkdir(parents=True, exist_ok=True)
    for f in src_files:
        try:
            os.link(f, dest / f.name)
        except OSError:
            shutil.copy2(f, dest / f.name)


def _set_paths(run_dir: Path, manifest: dict) -> list[Path]:
    from agents.controllers.ppo.run import manifest_name, set_files

    steps = int(manifest["timesteps"])
    ck = run_dir / CHECKPOINTS_DIR
    return [ck / n for n in set_files(steps).values()] + [ck / manifest_name(steps)]


def _restore_from_tune(run_dir: Path, checkpoint) -> int | None:
    """Put Tune's checkpoint (a set and ``config.yml``) in ``run_dir`` where the run folder
    has no complete set as new; the timesteps it holds (None: nothing restored)."""
    from agents.controllers.ppo.run import find_checkpoint

    if checkpoint is None:
        return None
    local, _ = find_checkpoint(run_dir)
    with checkpoint.as_directory() as d:
        d = Path(d)
        manifests = sorted(d.glob("manifest_*.json"))
        if not manifests or not (d / CONFIG_FILE).is_file():
            return None
        steps = json.loads(manifests[-1].read_text())["timesteps"]
        if local is not None and int(local["timesteps"]) >= int(steps):
            return None
        ck = run_dir / CHECKPOINTS_DIR
        ck.mkdir(parents=True, exist_ok=True)
        for f in d.iterdir():
            if f.name == CONFIG_FILE:
                if not (run_dir / CONFIG_FILE).exists():
                    shutil.copy2(f, run_dir / CONFIG_FILE)
            elif f.name.startswith(("ckpt_", "vecnormalize_", "state_")):
                shutil.copy2(f, ck / f.name)
        for f in manifests:  # manifests last: a set counts once its files are there
            shutil.copy2(f, ck / f.name)
    return int(steps)


def _restore_attempts(path: Path, checkpoint) -> None:
    """The attempts of Tune's checkpoint where the trial folder holds fewer (a new node, or
    a driver restored into a new session, starts from an empty trial folder)."""
    if checkpoint is None:
        return
    with checkpoint.as_directory() as d:
        src = Path(d) / "attempts.jsonl"
        if not src.is_file():
            return
        saved = src.read_text()
    have = path.read_text() if path.is_file() else ""
    if len(saved.splitlines()) > len(have.splitlines()):
        atomic_write_text(path, saved)


class _Reporter:
    """Reports a run folder's new complete checkpoint sets and evaluations to Tune."""

    def __init__(self, run_dir: Path, trial_dir: Path, metric_keys: list[str]) -> None:
        self.run_dir, self.trial_dir = run_dir, trial_dir
        self.metric_keys = metric_keys
        self.last_ckpt = -1
        self.n_evals = 0
        self.last_eval: dict[str, Any] = {}

    def _evaluations(self) -> list[dict]:
        path = self.run_dir / EVALUATIONS_FILE
        try:
            lines = path.read_text().splitlines()
        except OSError:
            return []
        out = []
        for line in lines:
            try:
                out.append(json.loads(line))
            except ValueError:  # a line being written
                break
        return out

    def metrics(self, timesteps: int) -> dict[str, Any]:
        m = {"timesteps": int(timesteps),
             "evaluated_at": int(self.last_eval.get("timesteps", 0))}
        for k in self.metric_keys:  # 0 before the first evaluation
            m[k] = float(self.last_eval.get(k, 0.0))
        return m

    def poll(self, extra: dict | None = None, force: bool = False,
             files: list[Path] | None = None) -> None:
        """Report what is new (with ``force``, report in any case); ``files`` join the
        checkpoint (the final one carries the run's results, so that they reach the storage
        of a cluster whatever syncs the trial folders)."""
        from ray import tune

        from agents.controllers.ppo.run import find_checkpoint

        evals = self._evaluations()
        new_eval = len(evals) > self.n_evals
        if new_eval:
            self.n_evals, self.last_eval = len(evals), evals[-1]
        latest = self.run_dir / CHECKPOINTS_DIR / LATEST_FILE
        steps = -1
        try:
            steps = int(json.loads(latest.read_text())["timesteps"])
        except (OSError, ValueError, KeyError, TypeError):
            pass
        manifest = None
        if steps > self.last_ckpt or files:
            manifest, _ = find_checkpoint(self.run_dir)
            if manifest is not None and int(manifest["timesteps"]) <= self.last_ckpt \
                    and not files:
                manifest = None
        if manifest is None and not new_eval and not force:
            return
        timesteps = max(int(self.last_eval.get("timesteps", 0)), self.last_ckpt,
                        -1 if manifest is None else int(manifest["timesteps"]))
        metrics = {**self.metrics(timesteps), **(extra or {})}
        if manifest is None:
            tune.report(metrics)
            return
        t = int(manifest["timesteps"])
        # staged outside the trial dir, which Tune syncs to the storage in the background
        stage = Path(tempfile.mkdtemp(prefix=f"sweep_ckpt_{t:010d}_"))
        _staging_copy(_set_paths(self.run_dir, manifest) + [self.run_dir / CONFIG_FILE,
                                                             self.trial_dir / "attempts.jsonl"]
                      + list(files or []), stage)
        try:
            tune.report({**metrics, "timesteps": max(timesteps, t), "checkpoint_timesteps": t},
                        checkpoint=tune.Checkpoint.from_directory(str(stage)))
        finally:
            shutil.rmtree(stage, ignore_errors=True)
        self.last_ckpt = t


def _final_evaluation(run_dir: Path, spec: SweepSpec) -> dict[str, Any]:
    """The final suite with ``scripts/evaluate.py``'s settings (env kwargs of the evaluation,
    the integrator for a policy that observes it); written to ``eval_<suite>.json``."""
    from agents.controllers.registry import load_policy
    from agents.evaluation.episodes import evaluate_policy_on_suite
    from airship_gym.envs.observation import OBS_DIM

    ev = spec.evaluation
    policy = load_policy(str(run_dir), wind_max=ev["wind_max"])
    kw: dict[str, Any] = {"formulation": "kirchhoff", "wind_max": ev["wind_max"]}
    if ev["as_built"]:
        kw.update(actuators=True, sensor_noise=True)
    space = getattr(getattr(policy, "model", None), "observation_space", None)
    if space is not None and int(space.shape[0]) > OBS_DIM:
        kw["integrator"] = True
    report = evaluate_policy_on_suite(policy, ev["suite"], env_kwargs=kw, progress=False)
    atomic_write_json(run_dir / f"eval_{ev['suite']}.json", report)
    return report


def _closed_loop_check(run_dir: Path, spec: SweepSpec) -> dict[str, Any]:
    """``scripts/closed_loop.py``'s check of the run's policy on the nominal airship (the
    policy's own loop settings); written to ``closed_loop.json`` and ``closed_loop.md``."""
    from agents.closed_loop.check import DIRECTIONS, check_policy, default_sweep
    from agents.closed_loop.loop import env_loop_class
    from agents.closed_loop.report import summary_table
    from agents.controllers.registry import load_policy
    from airship_gym.envs.plant import EnvPlant

    c = spec.closed_loop
    policy = load_policy(str(run_dir), wind_max=c["wind_max"])
    lqr = load_policy("lqr", wind_max=c["wind_max"]) if c["lqr"] else None
    env_kwargs = EnvPlant.plant_kwargs(getattr(policy, "env_kwargs", {}))
    dirs = DIRECTIONS if c["directions"] is None else {d: DIRECTIONS[d] for d in c["directions"]}
    report = check_policy(policy, default_sweep(c["wind_max"], c["step"], directions=dirs),
                          lqr=lqr, settle_seconds=c["settle"],
                          loop_class=env_loop_class(env_kwargs))
    report["loop"] = {k: repr(v) if not isinstance(v, (bool, int, float, type(None))) else v
                      for k, v in env_kwargs.items()}
    atomic_write_json(run_dir / "closed_loop.json", report)
    atomic_write_text(run_dir / "closed_loop.md", summary_table(report))
    return report


def windy_summary(report: dict[str, Any]) -> dict[str, Any]:
    """The closed-loop check at the windy points (speed > 0): how many, how many pass, and
    whether all do (calm air has no equilibrium for any smooth policy: docs/agents.md)."""
    windy = [c for c in report["cases"] if c["speed"] > 0]
    passed = sum(c["policy"]["status"] == "pass" for c in windy)
    return {"windy_points": len(windy), "windy_passed": passed,
            "windy_all_pass": bool(windy) and passed == len(windy),
            "statuses": {f"{c['direction']} {c['speed']:g}": c["policy"]["status"]
                         for c in report["cases"]}}


def _normal_priority() -> int | None:
    """The process's niceness back to 0 where a cluster started its workers nicer (Ray's
    default is 15) and the process may lower it (else it stays, with a warning); the
    niceness the trial runs at (None where the platform has none)."""
    try:
        nice = os.getpriority(os.PRIO_PROCESS, 0)
    except (AttributeError, OSError):
        return None
    if nice > 0:
        try:
            os.setpriority(os.PRIO_PROCESS, 0, 0)
            nice = 0
        except OSError:
            log.warning("the trial runs at niceness %s: start the Ray nodes with "
                        "RAY_worker_niceness=0 for full speed beside other work", nice)
    return nice


def run_trial(config: dict[str, Any], spec: SweepSpec | dict) -> None:
    """Tune's function trainable: one training of the sweep (module docstring).

    Parameters
    ----------
    config : dict
        Tune's trial configuration: ``seed`` and a value for every key of the space.
    spec : SweepSpec or dict
        The sweep (a dict is read by :func:`load_sweep`).
    """
    import ray
    import torch
    from ray import tune

    from agents.evaluation.episodes import METRICS
    from agents.training.train import TrainResult, train

    if isinstance(spec, dict):
        spec = SweepSpec(**spec)  # checked by the driver
    torch.set_num_threads(1)
    nice = _normal_priority()
    trial_dir = Path(tune.get_context().get_trial_dir())
    trial_dir.mkdir(parents=True, exist_ok=True)
    run_dir = trial_dir / "run"
    seed = int(config["seed"])
    point = _point(config, spec)
    checkpoint = tune.get_checkpoint()
    restored = _restore_from_tune(run_dir, checkpoint)
    _restore_attempts(trial_dir / "attempts.jsonl", checkpoint)
    ctx = ray.get_runtime_context()
    append_jsonl(trial_dir / "attempts.jsonl", {
        "pid": os.getpid(), "node_id": ctx.get_node_id(),
        "node_ip": ray.util.get_node_ip_address(), "time": time.time(), "niceness": nice,
        "restored_from_tune": restored})
    hp = trial_hyperparams(spec, point)
    done: dict[str, Any] = {}

    def work() -> None:
        try:
            done["result"] = train(
                run_dir, hp, seed=seed, total_timesteps=spec.timesteps, resume=True,
                checkpoint_every=spec.checkpoint_every, eval_every=spec.eval_every,
                eval_suite=spec.eval_suite, progress_bar=False, torch_threads=1,
                env_id=spec.env_id,
                command=f"sweep {spec.name}: seed={seed} "
                        + " ".join(f"{k}={v!r}" for k, v in point.items()))
        except BaseException as e:  # noqa: BLE001 - raised again in the trial's thread
            done["error"] = e

    metric_keys = [k for k in METRICS if k in ("twr5_after30", "twr2_after30", "twr5",
                                                "rms_horizontal", "termination_rate",
                                                "mean_return", "action_rate")]
    if spec.metric in METRICS and spec.metric not in metric_keys:
        metric_keys.append(spec.metric)
    reporter = _Reporter(run_dir, trial_dir, metric_keys)
    worker = threading.Thread(target=work, name="train", daemon=True)
    worker.start()
    while worker.is_alive():
        worker.join(timeout=0.5)
        reporter.poll()
    if "error" in done:
        raise done["error"]
    result: TrainResult = done["result"]
    metrics_file = json.loads((run_dir / METRICS_FILE).read_text())
    final = _final_evaluation(run_dir, spec)
    out: dict[str, Any] = {
        "format": RESULTS_FORMAT, "sweep": spec.name, "env_id": spec.env_id,
        "trial_id": tune.get_context().get_trial_id(), "seed": seed, "point": point,
        "timesteps": result.timesteps, "total_timesteps": metrics_file["total_timesteps"],
        "n_updates": result.n_updates, "wall_seconds": metrics_file["wall_seconds"],
        "timesteps_per_second": metrics_file["timesteps_per_second"],
        "segments": metrics_file["segments"], "evaluations": metrics_file["evaluations"],
        "attempts": len((trial_dir / "attempts.jsonl").read_text().splitlines()),
        "final": {"suite": final["suite"], "wind_max": final["wind_max"],
                  "summary": final["summary"],
                  "by_wind_bin": [{k: b[k] for k in ("bin", "wind_low", "wind_high",
                                                     "twr5_after30", "twr2_after30",
                                                     "rms_horizontal", "termination_rate")}
                                  for b in final["by_wind_bin"]]},
        "closed_loop": None}
    if spec.closed_loop is not None:
        out["closed_loop"] = windy_summary(_closed_loop_check(run_dir, spec))
    atomic_write_json(run_dir / "results.json", out)
    extra = {f"final_{k}": float(v) for k, v in final["summary"].items()
             if k in METRICS}
    if out["closed_loop"] is not None:
        extra["closed_loop_windy_passed"] = out["closed_loop"]["windy_passed"]
        extra["closed_loop_windy_all_pass"] = float(out["closed_loop"]["windy_all_pass"])
    reporter.poll(extra=extra, force=True, files=[
        run_dir / n for n in ("results.json", METRICS_FILE, MODEL_FILE, STATS_FILE,
                              f"eval_{spec.evaluation['suite']}.json", "closed_loop.json")
        if (run_dir / n).is_file()])


def _scheduler_and_search(spec: SweepSpec):
    scheduler = search = None
    if spec.scheduler is not None:
        from ray.tune.schedulers import ASHAScheduler

        total = spec.timesteps or int(spec.base["n_timesteps"])
        # max_t one past the total: ASHA stops a trial that reaches max_t, and a trial that
        # trained to the end must still be evaluated and checked
        scheduler = ASHAScheduler(time_attr="timesteps", max_t=total + 1,
                                  grace_period=spec.scheduler["grace_period"],
                                  reduction_factor=spec.scheduler["reduction_factor"])
    if spec.search == "optuna":
        from ray.tune.search.optuna import OptunaSearch

        search = OptunaSearch(seed=spec.seeds[0])
    return scheduler, search


def _trainable(spec: SweepSpec):
    from ray import tune

    res = {"cpu": spec.resources["cpu"]}
    if spec.resources.get("gpu"):
        res["gpu"] = spec.resources["gpu"]
    if spec.resources.get("memory"):
        res["memory"] = spec.resources["memory"]
    return tune.with_resources(tune.with_parameters(run_trial, spec=spec.to_dict()), res)


def _check_fits(spec: SweepSpec) -> None:
    """A trial's resources fit on one node of the running Ray (else it would wait forever)."""
    import ray

    nodes = [n for n in ray.nodes() if n.get("Alive")]
    best = max((n.get("Resources", {}).get("CPU", 0.0) for n in nodes), default=0.0)
    if spec.resources["cpu"] > best:
        raise ValueError(f"resources.cpu {spec.resources['cpu']:g} per trial exceeds the "
                         f"largest node of the Ray cluster ({best:g} CPUs): no trial could "
                         "start")
    for key, name in (("gpu", "GPU"), ("memory", "memory")):
        want = spec.resources.get(key, 0.0)
        have = max((n.get("Resources", {}).get(name, 0.0) for n in nodes), default=0.0)
        if want > have:
            raise ValueError(f"resources.{key} {want:g} per trial exceeds every node of the "
                             f"Ray cluster ({have:g}): no trial could start")


class ClusterTokenError(ConnectionError):
    """A Ray cluster refused this machine's authentication token, or found none; the message
    says in one line what to do (docs/sweeps.md, "A cluster with token authentication")."""


def token_source() -> str | None:
    """Where Ray reads this machine's authentication token from (the token itself is never
    read): ``RAY_AUTH_TOKEN`` (the token in the variable), the file ``RAY_AUTH_TOKEN_PATH``
    names, or ``~/.ray/auth_token``; None where there is none."""
    if os.environ.get("RAY_AUTH_TOKEN"):
        return "the variable RAY_AUTH_TOKEN"
    path = os.environ.get("RAY_AUTH_TOKEN_PATH")
    if path:
        return f"RAY_AUTH_TOKEN_PATH={path}" if Path(path).is_file() else None
    default = Path.home() / ".ray" / "auth_token"
    return str(default) if default.is_file() else None


def _token_advice(address: str, message: str) -> str:
    """One line: what the refusal of ``address`` (Ray's ``message``) means and what to do."""
    copy = ("copy the head's token (`ray get-auth-token` on the head) to ~/.ray/auth_token on "
            "this machine, or set RAY_AUTH_TOKEN_PATH to a file holding it")
    source = token_source()
    if "InvalidAuthToken" in message or "incorrect" in message or "invalid" in message:
        return (f"the Ray cluster at {address} refused this machine's token ({source or 'unset'}"
                f"; it is not the head's): {copy}")
    if source is None:
        return (f"the Ray cluster at {address} needs an authentication token and this machine "
                f"has none: {copy}")
    return (f"the Ray cluster at {address} refused the token of {source}: it was started with "
            "RAY_AUTH_MODE=disabled; set RAY_AUTH_MODE=disabled here too, or restart the head "
            "with a token")


def _join(address: str) -> None:
    """``ray.init(address=address)``; a refused or missing token raises
    :class:`ClusterTokenError` with one line of advice (Ray's own message is several)."""
    import ray
    import ray.exceptions

    auth_error = getattr(ray.exceptions, "AuthenticationError", None)  # Ray >= 2.5x
    try:
        ray.init(address=address)
    except Exception as exc:
        if auth_error is not None and isinstance(exc, auth_error):
            raise ClusterTokenError(_token_advice(address, str(exc))) from None
        raise


def run_sweep(spec: SweepSpec | str | Path | dict, out: str | Path, address: str | None = None,
              resume: bool = False, num_cpus: int | None = None, verbose: int = 1):
    """Run a sweep with Ray Tune into ``out``; returns Tune's ``ResultGrid``.

    Parameters
    ----------
    spec : SweepSpec, path or dict
        The sweep (checked by :func:`load_sweep` before Ray starts).
    out : path
        The sweep folder: ``sweep.yml`` (the checked sweep), ``tune/`` (Tune's experiment; one
        folder per trial, each with its run folder ``run/``).
    address : str, optional
        A Ray cluster to join (``RAY_ADDRESS`` if omitted and set); otherwise a local Ray is
        started with ``num_cpus`` CPUs (the machine's by default) and no dashboard.
    resume : bool
        Restore the experiment of ``out`` (its driver stopped or killed): unfinished and errored
        trials continue from their checkpoints. The sweep must be the one stored in ``out``.
    num_cpus : int, optional
        CPUs of the local Ray.
    verbose : int
        Tune's verbosity.

    Raises
    ------
    ValueError
        A bad sweep; ``out`` holding another sweep, or no sweep with ``resume``; resources no
        node of the cluster has.
    ClusterTokenError
        The cluster at ``address`` refused this machine's authentication token (or it has
        none): the message says where the token goes.
    """
    if not isinstance(spec, SweepSpec):
        spec = load_sweep(spec)  # a bad sweep is refused before Ray is imported
    out = Path(out).resolve()
    stored = out / "sweep.yml"
    exp = out / "tune"
    if resume:
        if not stored.is_file() or not exp.is_dir():
            raise ValueError(f"--resume: {out} holds no sweep to restore (sweep.yml, tune/)")
        if yaml.safe_load(stored.read_text()) != yaml.safe_load(yaml.safe_dump(spec.to_dict())):
            raise ValueError(f"--resume: the sweep differs from the one stored in {stored}")
    elif stored.exists() or exp.exists():
        raise ValueError(f"{out} already holds a sweep: resume it (--resume) or use another "
                         "folder")
    import ray
    from ray import tune

    address = address or os.environ.get("RAY_ADDRESS") or None
    started = False
    if not ray.is_initialized():
        if address:
            _join(address)
        else:
            # Ray starts its workers at nice 15 (to keep its own daemons responsive): beside
            # other work, a trial then trained at 0.72x scripts/train.py's rate. "local": a
            # Ray of its own, not one another program runs on this machine.
            ray.init(address="local", num_cpus=num_cpus or os.cpu_count(),
                     include_dashboard=False, _system_config={"worker_niceness": 0})
        started = True
    try:
        _check_fits(spec)
        out.mkdir(parents=True, exist_ok=True)
        if not resume:
            atomic_write_yaml(stored, spec.to_dict())
        trainable = _trainable(spec)
        if resume:
            tuner = tune.Tuner.restore(str(exp), trainable=trainable, resume_unfinished=True,
                                       resume_errored=True)
        else:
            scheduler, search = _scheduler_and_search(spec)
            tuner = tune.Tuner(
                trainable, param_space=param_space(spec),
                tune_config=tune.TuneConfig(
                    metric=spec.metric, mode=spec.mode, scheduler=scheduler, search_alg=search,
                    num_samples=spec.num_samples, max_concurrent_trials=spec.max_concurrent,
                    trial_dirname_creator=_trial_dirname),
                run_config=tune.RunConfig(
                    name="tune", storage_path=str(out), verbose=verbose,
                    failure_config=tune.FailureConfig(max_failures=spec.max_failures),
                    checkpoint_config=tune.CheckpointConfig(num_to_keep=2)))
        return tuner.fit()
    finally:
        if started:
            ray.shutdown()


def _trial_dirname(trial) -> str:
    return f"{trial.trial_id}_seed{trial.config.get('seed')}"
