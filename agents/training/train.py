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

import copy
import json
import logging
import math
import pickle
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from agents.controllers.ppo.run import (
    CHECKPOINT_FORMAT,
    CHECKPOINTS_DIR,
    CONFIG_FILE,
    EVALUATIONS_FILE,
    LATEST_FILE,
    METRICS_FILE,
    MODEL_FILE,
    SET_RE,
    STATS_FILE,
    TEMP_RE,
    check_manifest,
    file_entry,
    find_checkpoint,
    load_model,
    load_pickle,
    manifest_name,
    set_files,
)
from agents.io import atomic_write, atomic_write_json, atomic_write_text, atomic_write_yaml
from airship_gym.envs import ENV_ID

from .callbacks import (
    checkpoint_callback,
    eval_callback,
    rng_state,
    update_threads_callback,
)
from .hyperparams import (
    apply_overrides,
    check_keys,
    frame_stack,
    from_zoo,
    load_hyperparams,
    policy_class,
    policy_kwargs_of,
    ppo_kwargs,
    validate,
    with_registered_env_kwargs,
)

log = logging.getLogger(__name__)


def make_model(hp: dict[str, Any], venv, seed: int, **kwargs):
    """The algorithm of the hyperparameters on ``venv``:
    :class:`agents.controllers.ppo.smooth.SmoothPPO` (SB3's PPO when ``smoothness_coef`` is 0) with
    the named policy; ``kwargs`` go to it too (``tensorboard_log``, ``verbose``)."""
    from agents.controllers.ppo.smooth import SmoothPPO

    pk = policy_kwargs_of(hp)
    if hp.get("policy") == "AsymmetricMlpPolicy":
        from airship_gym.envs.kernels import N_PRIVILEGED
        from airship_gym.envs.station_keeping import N_AIRSHIP_OBS

        airship = bool(hp.get("env_kwargs", {}).get("privileged_airship", False))
        pk["actor_dim"] = (int(venv.observation_space.shape[0]) - N_PRIVILEGED
                           - N_AIRSHIP_OBS * airship)
    return SmoothPPO(policy_class(hp.get("policy", "MlpPolicy")), venv, seed=seed,
                     device="cpu", policy_kwargs=pk, **ppo_kwargs(hp), **kwargs)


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


_KEEP = 3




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
    model : agents.controllers.ppo.smooth.SmoothPPO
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
    ck = Path(run_dir) / CHECKPOINTS_DIR
    steps = int(model.num_timesteps)
    names = set_files(steps)
    base, monitor = _unwrap(model.get_env())
    state = {"format": CHECKPOINT_FORMAT, "env": base,
             "monitor": None if monitor is None else {
                 "episode_returns": monitor.episode_returns.copy(),
                 "episode_lengths": monitor.episode_lengths.copy(),
                 "episode_count": monitor.episode_count},
             "returns": vecnorm.returns.copy(), "rng": rng_state(),
             "frame_stack": _stacked(model.get_env())}

    def _pickle(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            pickle.dump(state, fh, protocol=pickle.HIGHEST_PROTOCOL)

    atomic_write(ck / names["model"], model.save)
    atomic_write(ck / names["vecnormalize"], vecnorm.save)
    atomic_write(ck / names["state"], _pickle)
    manifest = {"format": CHECKPOINT_FORMAT, "timesteps": steps,
                "n_updates": int(model._n_updates), "time": time.time(),
                "files": {name: file_entry(ck / name) for name in names.values()},
                **(progress or {})}
    atomic_write_json(ck / manifest_name(steps), manifest)
    atomic_write_json(ck / LATEST_FILE, {"manifest": manifest_name(steps), "timesteps": steps,
                                           "n_updates": manifest["n_updates"]})
    for old in sorted(ck.glob("manifest_*.json"))[:-keep]:
        _remove_set(ck, int(old.name[9:19]))
    return manifest


def _remove_set(ck: Path, steps: int) -> None:
    """Remove a checkpoint set, manifest first (a set without manifest never counts)."""
    (ck / manifest_name(steps)).unlink(missing_ok=True)
    for name in set_files(steps).values():
        (ck / name).unlink(missing_ok=True)


def _clean_run_dir(run_dir: Path, keep_steps: int | None) -> list[str]:
    """Remove temporary files of interrupted writes, checkpoint files that belong to no
    complete set and sets newer than ``keep_steps`` (the one resumed from); their names."""
    removed = []
    for p in run_dir.iterdir():
        if p.is_file() and TEMP_RE.match(p.name):
            p.unlink()
            removed.append(p.name)
    ck = run_dir / CHECKPOINTS_DIR
    if not ck.is_dir():
        return removed
    complete = set()
    for p in ck.glob("manifest_*.json"):
        s = int(p.name[9:19]) if SET_RE.match(p.name) else None
        if s is not None and (keep_steps is None or s <= keep_steps) \
                and check_manifest(ck, s)[0] is not None:
            complete.add(s)
    for p in sorted(ck.iterdir()):
        m = SET_RE.match(p.name)
        if p.is_file() and (p.name.startswith(".") or (m and int(m.group(2)) not in complete)):
            p.unlink()
            removed.append(f"checkpoints/{p.name}")
    return removed


def _load_checkpoint(run_dir: Path, manifest: dict, verbose: int):
    """The env stack and model of a checkpoint set, and the random states to restore."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from agents.controllers.ppo.smooth import SmoothPPO

    ck = run_dir / CHECKPOINTS_DIR
    names = set_files(int(manifest["timesteps"]))
    try:
        state = load_pickle(ck / names["state"])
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
    model = load_model(ck / names["model"], SmoothPPO, device="cpu",
                       tensorboard_log=str(run_dir / "tb"), verbose=verbose)
    model.set_env(venv, force_reset=False)
    return venv, model, state["rng"]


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
    ck = run_dir / CHECKPOINTS_DIR
    return ((run_dir / CONFIG_FILE).exists() or (run_dir / MODEL_FILE).exists()
            or (ck / LATEST_FILE).exists() or any(ck.glob("manifest_*.json")))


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
        given = apply_overrides(hyperparams, overrides)
        keys = sorted(set(given) | set(stored))
    else:
        given = apply_overrides(stored, overrides)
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
    cfg_path = run_dir / CONFIG_FILE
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
            validate(hp)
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
        hp = with_registered_env_kwargs(apply_overrides(base, overrides), env_id)
        validate(hp)
        check_keys(hp)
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
    (:func:`agents.training.warm_start.warm_start`); with ``freeze_normalization`` the statistics
    stay the source's for the whole run (``VecNormalize.training`` off: the network keeps seeing a
    raw observation as the source saw it, instead of through statistics that drift with the
    new task's wider states)."""
    if hp.get("init_from"):
        from agents.training.warm_start import warm_start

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

    ck = run_dir / CHECKPOINTS_DIR
    try:
        legacy = json.loads((ck / LATEST_FILE).read_text())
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
                 manifest_name(resumed_from), f"{resumed_from:,}", manifest["n_updates"])
    if new_total != total:
        log.info("total timesteps extended from %s to %s (the linear schedules now run to %s)",
                 f"{total:,}", f"{new_total:,}", f"{new_total:,}")
        atomic_write_yaml(run_dir / CONFIG_FILE, {**cfg, "total_timesteps": new_total})
    evals = run_dir / EVALUATIONS_FILE
    if progress.evaluations:
        atomic_write_text(evals, "".join(json.dumps(r) + "\n" for r in progress.evaluations))
    else:
        evals.unlink(missing_ok=True)
    _record_start(run_dir, command, first=False)
    return _run(run_dir, model, venv, progress, resumed_from, rng, seed, checkpoint_every,
                eval_every, eval_suite, hp, progress_bar, skipped,
                checkpoint=None if manifest is None else manifest_name(resumed_from),
                torch_threads=int(torch_threads))


def _run(run_dir, model, venv, progress, resumed_from, rng, seed, checkpoint_every,
         eval_every, eval_suite, hp, progress_bar, skipped, checkpoint=None,
         torch_threads: int = 1) -> TrainResult:
    """Train ``model`` to ``progress.total``, then write the final files."""
    callbacks = [checkpoint_callback(progress, checkpoint_every, rng)]
    if hp.get("uncertainty_ramp"):
        from agents.training.curriculum import UncertaintyCurriculum

        callbacks.append(UncertaintyCurriculum(progress.total, float(hp["uncertainty_ramp"])))
    if eval_every:
        callbacks.append(eval_callback(run_dir, eval_every, eval_suite,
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
    atomic_write(run_dir / MODEL_FILE, model.save)
    atomic_write(run_dir / STATS_FILE, model.get_vec_normalize_env().save)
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
    atomic_write_json(run_dir / METRICS_FILE, metrics)
    venv.close()
    return TrainResult(run_dir=run_dir, timesteps=done, wall_seconds=wall,
                       timesteps_per_second=fps, resumed_from=resumed_from,
                       evaluations=list(progress.evaluations), n_updates=metrics["n_updates"],
                       checkpoint=checkpoint, skipped=list(skipped))
