"""Imitation of the oracle MPC: DAgger with a privileged teacher and a deployable student.

The teacher is the oracle model-predictive controller (``load_policy("mpc-oracle")``,
:class:`agents.controllers.mpc.MPCController`), told the true state, airship and mean wind of
every airship (:func:`agents.evaluation.episodes.oracle_truth`); the setting ``teacher:
mpc`` makes the deployable MPC the teacher instead, which sees what the student sees (the
observation, with its own wind and disturbance estimates). The student is the policy
network of an SB3 PPO model with the shipped robust policy's ``policy_kwargs``; it sees what a
deployed policy sees, the env's ``v1`` observation (sensor noise included), scaled by a
``VecNormalize`` whose statistics are the mean and variance of every observation labelled so
far. The result is a PPO run folder: ``load_policy(run_dir)`` flies it and
:func:`agents.training.warm_start.warm_start` (``init_from``) fine-tunes it with PPO, the
normalizer carried over.

**DAgger** (Ross, Gordon and Bagnell 2011), iteration ``k = 0, 1, ...``:

1. ``num_envs`` airships, drawn as in the robust task (the env's ``randomize=True``) from
   seeds of ``(seed, k, j)`` (:func:`env_seeds`), fly ``steps_per_iteration / num_envs``
   steps each; at every step each airship executes the teacher's action with probability
   ``beta ** k`` (iteration 0: the teacher alone), else the student's of iteration ``k - 1``;
   an episode that ends is reset in place (and the teacher forgets that airship's plan);
2. every visited state is labelled with the teacher's normalized action (the teacher runs at
   every step, whoever flies, so its warm-started plan follows the flown trajectory);
3. the labelled steps are appended to the aggregate (nothing is dropped);
4. the normalizer is refitted on the aggregate and the student is regressed on it: the MSE of
   the policy's action mean to the teacher's action, Adam, ``epochs`` passes from the
   previous iteration's weights (a fresh optimizer each iteration).

The airships are flown and labelled on ``workers`` processes (spawned; each owns a share of
the ``num_envs`` airships in one vector env and its own teacher); the data do not depend on
how the airships are shared out (the student acts on one airship at a time, so that its
float32 sums are those of any batch). No Ray cluster: the labelling runs on one machine.

**The run folder**::

    config.yml            the student's PPO configuration (env_id, seed, hyperparams with the
                          env_kwargs it observed) and the imitation's settings (``imitation``)
    model.zip             the newest student (SB3 PPO)
    vecnormalize.pkl      its normalizer
    metrics.json          figures of every iteration (rows, losses, wall times)
    imitation/data_<k>.npz     the steps labelled in iteration k (four digits)
    imitation/student_<k>.zip, imitation/vecnormalize_<k>.pkl   the student after iteration k
    imitation.json        the manifest: settings, and for every complete iteration its files
                          (size, SHA-256) and figures; written last

The arrays of a data file: ``obs`` (n, 24) float32 what the student sees, ``action`` (n, 7)
the teacher's label, ``executed`` (n, 7) the action flown, ``teacher`` (n,) whether the
teacher flew it, ``state`` (n, 12) and ``wind_ned`` (n, 3) the truth the teacher was told,
``env`` and ``step`` (n,) the airship and its step in the episode, ``iteration`` (n,); rows by
airship, then time. Every file is written to a temporary name and renamed; an iteration counts
once the manifest lists it. ``resume=True`` continues after the last complete iteration (the
aggregate, the student's weights and normalizer of that iteration): a run interrupted and
resumed gives the dataset and student of the uninterrupted run.
"""

from __future__ import annotations

import copy
import time
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from agents.io import atomic_write, atomic_write_json, atomic_write_yaml

__all__ = ["DATA_FIELDS", "MANIFEST_FILE", "TEACHERS", "check_settings", "env_seeds",
           "fit_normalizer",
           "imitate", "label_chunk", "load_dataset", "load_settings", "make_student",
           "student_loss", "train_student"]

#: The manifest of an imitation run folder (written last after every iteration).
MANIFEST_FILE = "imitation.json"
#: The folder of the per-iteration files.
ITER_DIR = "imitation"
FORMAT = 1
#: The arrays of a data file (module docstring).
DATA_FIELDS = ("obs", "action", "executed", "teacher", "state", "wind_ned", "env", "step",
               "iteration")
#: Settings that decide the data and the student; a resume keeps them.
_FIXED = ("steps_per_iteration", "num_envs", "beta", "max_episode_steps", "seed", "epochs",
          "batch_size", "learning_rate", "student", "teacher", "env_kwargs")
#: The controllers that can teach (names of :func:`agents.controllers.registry.load_policy`):
#: the oracle MPC (told the truth) and the deployable one (what the student sees).
TEACHERS = ("mpc-oracle", "mpc")
_KEYS = ("iterations", "workers", *_FIXED)


# ----------------------------------------------------------------------------- settings
def load_settings(path: str | Path | None = None, overrides: dict[str, Any] | None = None
                  ) -> dict[str, Any]:
    """The settings of ``path`` (the packaged ``agents/training/imitation.yml`` by default)
    with ``overrides`` (entries that are None are ignored), checked (:func:`check_settings`)."""
    if path is None:
        text = resources.files("agents").joinpath("training/imitation.yml").read_text()
    else:
        text = Path(path).read_text()
    data = yaml.safe_load(text) or {}
    if not isinstance(data, dict):
        raise ValueError(f"{path or 'imitation.yml'}: not a mapping of settings")
    data.update({k: v for k, v in (overrides or {}).items() if v is not None})
    return check_settings(data)


def check_settings(s: dict[str, Any]) -> dict[str, Any]:
    """A checked copy of the settings; ``ValueError`` naming the first bad one."""
    from airship_gym.util.validation import check_int, check_real

    unknown = sorted(set(s) - set(_KEYS))
    if unknown:
        raise ValueError(f"unknown imitation settings {unknown}; known: {sorted(_KEYS)}")
    missing = sorted(set(_KEYS) - set(s))
    if missing:
        raise ValueError(f"imitation settings missing: {missing}")
    out = copy.deepcopy(dict(s))
    for key in ("iterations", "steps_per_iteration", "num_envs", "workers", "epochs",
                "batch_size", "max_episode_steps"):
        out[key] = check_int(out[key], key, low=1)
    out["seed"] = check_int(out["seed"], "seed", low=0)
    out["beta"] = check_real(out["beta"], "beta", low=0.0, high=1.0)
    out["learning_rate"] = check_real(out["learning_rate"], "learning_rate", low=0.0,
                                      low_open=True)
    if out["steps_per_iteration"] % out["num_envs"]:
        raise ValueError(f"steps_per_iteration must be a multiple of num_envs "
                         f"({out['num_envs']}), got {out['steps_per_iteration']}")
    if out["workers"] > out["num_envs"]:
        raise ValueError(f"workers must be at most num_envs ({out['num_envs']}), got "
                         f"{out['workers']}")
    if not isinstance(out["env_kwargs"], dict):
        raise ValueError(f"env_kwargs must be a mapping, got {out['env_kwargs']!r}")
    if not out["env_kwargs"].get("integrator", False):
        raise ValueError("env_kwargs must observe the integrator (integrator: true): the "
                         "student is a v1 policy")
    if out["teacher"] not in TEACHERS:
        raise ValueError(f"teacher must be one of {TEACHERS}, got {out['teacher']!r}")
    if not isinstance(out["student"], str):
        raise ValueError(f"student must be a name of a shipped policy or a run folder, got "
                         f"{out['student']!r}")
    return out


def env_seeds(seed: int, iteration: int, num_envs: int, stream: int = 0) -> list[int]:
    """The reset seeds of the ``num_envs`` airships of ``iteration`` (``stream`` 1: the seeds
    of their teacher-or-student draws): independent of how the airships are shared out."""
    return [int(np.random.SeedSequence([seed, iteration, j, stream]).generate_state(
        1, dtype=np.uint32)[0]) for j in range(num_envs)]


def _student_hyperparams(student: str, env_kwargs: dict) -> dict[str, Any]:
    """The PPO hyperparameters of the shipped policy (or run folder) ``student`` with the
    imitation's ``env_kwargs``, without its warm start or frozen normalizer."""
    from agents.controllers.ppo.run import CONFIG_FILE
    from agents.training.warm_start import resolve_source

    cfg = yaml.safe_load((resolve_source(student) / CONFIG_FILE).read_text()) or {}
    hp = copy.deepcopy(cfg.get("hyperparams", cfg))
    for key in ("init_from", "freeze_normalization", "uncertainty_ramp"):
        hp.pop(key, None)
    hp["env_kwargs"] = copy.deepcopy(env_kwargs)
    return hp


def make_student(hp: dict[str, Any], seed: int):
    """A freshly built student: the PPO model of ``hp`` on its training env (under
    ``VecNormalize``, from :func:`agents.training.train.make_training_env`)."""
    from .train import make_model, make_training_env

    venv = make_training_env(hp, seed)
    return make_model(hp, venv, seed)


# ----------------------------------------------------------------------------- labelling
def label_chunk(env_kwargs: dict, seeds: list[int], mix_seeds: list[int], steps: int,
                beta: float, student_dir: str | None, max_episode_steps: int,
                first_env: int = 0, progress=None, teacher: str = "mpc-oracle"
                ) -> dict[str, Any]:
    """Fly ``len(seeds)`` airships for ``steps`` steps and label every visited state with the
    ``teacher``'s action (module docstring, steps 1-2; the oracle MPC by default, or the
    deployable ``"mpc"``, which sees what the student sees).

    ``student_dir`` (a folder with ``model.zip``/``vecnormalize.pkl`` or a ``(folder, model
    file, normalizer file)`` triple) flies with probability ``1 - beta`` per airship-step; None:
    the teacher flies. ``progress``: called with the airships done after every step. Returns
    the arrays of :data:`DATA_FIELDS` (``iteration`` excepted), rows by airship then time,
    and the seconds spent in the teacher, the student and the env.
    """
    from agents.controllers.registry import load_policy
    from agents.evaluation.episodes import oracle_truth
    from airship_gym.envs.vector import StationKeepingVectorEnv

    n = len(seeds)
    venv = StationKeepingVectorEnv(num_envs=n, max_episode_steps=max_episode_steps,
                                   autoreset_mode="SameStep", num_threads=1, **env_kwargs)
    teacher = load_policy(teacher)
    teacher.reset()
    privileged = bool(getattr(teacher, "privileged", False))
    student = None
    if student_dir is not None:
        from agents.controllers.ppo.policy import PPOPolicy

        if isinstance(student_dir, (tuple, list)):
            folder, model_file, stats_file = student_dir
            student = PPOPolicy.load(folder, model_file=model_file, stats_file=stats_file)
        else:
            student = PPOPolicy.load(student_dir)
    rngs = [np.random.default_rng(s) for s in mix_seeds]
    obs, _ = venv.reset(seed=[int(s) for s in seeds])
    T = int(steps)
    out = {"obs": np.zeros((T, n, obs.shape[1]), np.float32), "action": np.zeros((T, n, 7)),
           "executed": np.zeros((T, n, 7)), "teacher": np.zeros((T, n), bool),
           "state": np.zeros((T, n, 12)), "wind_ned": np.zeros((T, n, 3)),
           "step": np.zeros((T, n), np.int32)}
    ep_step = np.zeros(n, np.int32)
    seconds = {"teacher": 0.0, "student": 0.0, "env": 0.0}
    for t in range(T):
        truth = oracle_truth(venv)
        t0 = time.perf_counter()
        a = np.clip(np.asarray(teacher.act(obs, truth=truth) if privileged
                               else teacher.act(obs), dtype=np.float64), -1.0, 1.0)
        t1 = time.perf_counter()
        flies = np.array([r.random() < beta for r in rngs]) if student is not None \
            else np.ones(n, bool)
        executed = a
        if student is not None and not flies.all():
            # one airship at a time: the same float32 sums whatever the batch
            a_s = np.stack([student.act(obs[i:i + 1])[0] for i in range(n)])
            executed = np.where(flies[:, None], a, a_s)
        t2 = time.perf_counter()
        out["obs"][t], out["action"][t], out["executed"][t] = obs, a, executed
        out["teacher"][t], out["state"][t], out["wind_ned"][t] = flies, truth["state"], \
            truth["wind_ned"]
        out["step"][t] = ep_step
        obs, _, term, trunc, _ = venv.step(executed)
        done = term | trunc
        ep_step = np.where(done, 0, ep_step + 1).astype(np.int32)
        if done.any():  # reset in place: that airship's plan is forgotten
            teacher.reset_episodes(np.flatnonzero(done))
        t3 = time.perf_counter()
        seconds["teacher"] += t1 - t0
        seconds["student"] += t2 - t1
        seconds["env"] += t3 - t2
        if progress is not None:
            progress(n)
    venv.close()
    rows = {k: np.ascontiguousarray(np.swapaxes(v, 0, 1)).reshape(n * T, *v.shape[2:])
            for k, v in out.items()}
    rows["env"] = np.repeat(np.arange(first_env, first_env + n, dtype=np.int32), T)
    rows["seconds"] = seconds
    return rows


def _label(settings: dict, iteration: int, student, pool, bar) -> tuple[dict, dict]:
    """The steps of one iteration, labelled on the pool's processes (or in this one)."""
    n, w = settings["num_envs"], settings["workers"]
    steps = settings["steps_per_iteration"] // n
    seeds = env_seeds(settings["seed"], iteration, n)
    mix = env_seeds(settings["seed"], iteration, n, stream=1)
    beta = float(settings["beta"]) ** iteration
    shares = [c for c in np.array_split(np.arange(n), w) if c.size]
    args = [(settings["env_kwargs"], [seeds[j] for j in c], [mix[j] for j in c], steps, beta,
             student, settings["max_episode_steps"], int(c[0])) for c in shares]
    teacher = settings["teacher"]
    if pool is None:
        parts = [label_chunk(*a, progress=(bar.update if bar is not None else None),
                             teacher=teacher) for a in args]
    else:
        futures = [pool.submit(label_chunk, *a, teacher=teacher) for a in args]
        parts = []
        for f, c in zip(futures, shares, strict=True):
            parts.append(f.result())
            if bar is not None:
                bar.update(c.size * steps)
    seconds = {k: float(sum(p["seconds"][k] for p in parts)) for k in parts[0]["seconds"]}
    data = {k: np.concatenate([p[k] for p in parts]) for k in DATA_FIELDS if k != "iteration"}
    data["iteration"] = np.full(len(data["obs"]), iteration, np.int32)
    return data, seconds


# ----------------------------------------------------------------------------- the student
def fit_normalizer(vecnorm, obs: np.ndarray) -> None:
    """Set ``vecnorm``'s observation statistics to the mean and variance of ``obs`` (N, d)."""
    o = np.asarray(obs, dtype=np.float64)
    vecnorm.obs_rms.mean = o.mean(axis=0)
    vecnorm.obs_rms.var = o.var(axis=0)
    vecnorm.obs_rms.count = float(len(o))


def _actor_parameters(policy) -> list:
    """The parameters of the action mean (not the value net, not ``log_std``)."""
    params = list(policy.mlp_extractor.policy_net.parameters()) + \
        list(policy.action_net.parameters())
    fe = getattr(policy, "pi_features_extractor", policy.features_extractor)
    return params + list(fe.parameters())


def student_loss(model, obs_norm: np.ndarray, actions: np.ndarray,
                 batch: int = 65536) -> float:
    """The MSE of the policy's action mean at the normalized observations to ``actions``."""
    import torch

    total = 0.0
    with torch.no_grad():
        for i in range(0, len(obs_norm), batch):
            x = torch.as_tensor(obs_norm[i:i + batch], dtype=torch.float32)
            y = torch.as_tensor(actions[i:i + batch], dtype=torch.float32)
            mean = model.policy.get_distribution(x).distribution.mean
            total += float(((mean - y) ** 2).mean(dim=1).sum())
    return total / max(1, len(obs_norm))


def train_student(model, obs_norm: np.ndarray, actions: np.ndarray, epochs: int,
                  batch_size: int, learning_rate: float, seed: int, progress=None
                  ) -> dict[str, Any]:
    """Regress ``model``'s action mean onto ``actions`` (MSE, Adam, ``epochs`` shuffled passes
    of ``batch_size``, the order from ``seed``). Returns the loss before and after and the
    mean loss of every epoch."""
    import torch

    policy = model.policy
    policy.set_training_mode(True)
    opt = torch.optim.Adam(_actor_parameters(policy), lr=float(learning_rate))
    x_all = torch.as_tensor(np.asarray(obs_norm, dtype=np.float32))
    y_all = torch.as_tensor(np.asarray(actions, dtype=np.float32))
    rng = np.random.default_rng(seed)
    before = student_loss(model, obs_norm, actions)
    epoch_losses = []
    n = len(x_all)
    for _ in range(int(epochs)):
        order = torch.as_tensor(rng.permutation(n))
        total = 0.0
        for i in range(0, n, int(batch_size)):
            idx = order[i:i + int(batch_size)]
            mean = policy.get_distribution(x_all[idx]).distribution.mean
            loss = ((mean - y_all[idx]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        epoch_losses.append(total / n)
        if progress is not None:
            progress(epoch_losses[-1])
    policy.set_training_mode(False)
    return {"loss_before": before, "loss_after": student_loss(model, obs_norm, actions),
            "epoch_losses": epoch_losses}


# ----------------------------------------------------------------------------- files
def _names(k: int) -> dict[str, str]:
    return {"data": f"{ITER_DIR}/data_{k:04d}.npz", "model": f"{ITER_DIR}/student_{k:04d}.zip",
            "vecnormalize": f"{ITER_DIR}/vecnormalize_{k:04d}.pkl"}


def _save_npz(path: Path, data: dict) -> None:
    def _w(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            np.savez(fh, **{k: data[k] for k in DATA_FIELDS})

    atomic_write(path, _w)


def _read_manifest(run_dir: Path) -> dict | None:
    import json

    path = run_dir / MANIFEST_FILE
    if not path.exists():
        return None
    try:
        m = json.loads(path.read_text())
    except ValueError:
        raise ValueError(f"{path}: not a readable manifest") from None
    if not isinstance(m, dict) or m.get("format") != FORMAT:
        raise ValueError(f"{path}: not a format-{FORMAT} imitation manifest")
    return m


def _check_files(run_dir: Path, entry: dict, which=("data", "model", "vecnormalize")) -> None:
    from agents.controllers.ppo.run import file_entry

    for key in which:
        name = entry["files"][key]
        path = run_dir / name
        want = entry["sha256"][name]
        if not path.is_file() or file_entry(path)["sha256"] != want:
            raise ValueError(f"{path}: missing or does not match the manifest "
                             f"{MANIFEST_FILE} (a damaged run folder)")


def load_dataset(run_dir: str | Path) -> dict[str, np.ndarray]:
    """The aggregate of an imitation run folder: the data files of its complete iterations,
    in order, checked against the manifest."""
    run_dir = Path(run_dir)
    m = _read_manifest(run_dir)
    if m is None:
        raise FileNotFoundError(f"no {MANIFEST_FILE} in {run_dir}: not an imitation run")
    parts = []
    for entry in m["iterations"]:
        _check_files(run_dir, entry, ("data",))
        with np.load(run_dir / entry["files"]["data"]) as z:
            parts.append({k: z[k] for k in DATA_FIELDS})
    if not parts:
        return {}
    return {k: np.concatenate([p[k] for p in parts]) for k in DATA_FIELDS}


def _write_config(run_dir: Path, settings: dict, hp: dict) -> None:
    from airship_gym.envs import ROBUST_ENV_ID

    done_steps = settings["iterations"] * settings["steps_per_iteration"]
    atomic_write_yaml(run_dir / "config.yml", {
        "env_id": ROBUST_ENV_ID, "seed": settings["seed"], "total_timesteps": 0,
        "hyperparams": hp,
        "imitation": {**{k: settings[k] for k in _KEYS}, "labelled_steps": done_steps}})


# ----------------------------------------------------------------------------- the run
def imitate(run_dir: str | Path, iterations: int | None = None,
            steps_per_iteration: int | None = None, num_envs: int | None = None,
            workers: int | None = None, epochs: int | None = None, seed: int | None = None,
            resume: bool = False, settings: str | Path | None = None,
            overrides: dict[str, Any] | None = None, progress: bool = True,
            _after_label=None) -> dict[str, Any]:
    """Imitate the oracle MPC by DAgger into the run folder ``run_dir`` (module docstring).

    The settings are those of ``settings`` (a YAML file; the packaged
    ``agents/training/imitation.yml`` by default) with ``overrides`` and the arguments given
    (None: the file's). With ``resume`` the run continues after its last complete iteration
    up to ``iterations`` (which may grow), with the settings it started with (``workers`` may
    change; another value of a setting that decides the data raises ``ValueError`` naming it).

    Returns the manifest (settings, and every iteration's files and figures).

    Raises
    ------
    ValueError
        For a bad setting (named), or a resume whose settings differ from the run's.
    FileExistsError
        If ``run_dir`` holds an imitation run and ``resume`` is False.
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    import torch

    from agents.controllers.ppo.run import file_entry, load_model

    args = {"iterations": iterations, "steps_per_iteration": steps_per_iteration,
            "num_envs": num_envs, "workers": workers, "epochs": epochs, "seed": seed}
    s = load_settings(settings, {**(overrides or {}), **args})
    if not isinstance(resume, bool):
        raise ValueError(f"resume must be True or False, got {resume!r}")
    run_dir = Path(run_dir)
    manifest = _read_manifest(run_dir)
    if manifest is not None and not resume:
        raise FileExistsError(f"{run_dir} holds an imitation run ({MANIFEST_FILE}): give "
                              "resume=True to continue it, or another folder")
    if manifest is not None:
        # a run started before the teacher could be chosen was taught by the oracle
        manifest["settings"].setdefault("teacher", "mpc-oracle")
        given = {k: v for k, v in {**(overrides or {}), **args}.items() if v is not None}
        for key in _FIXED:
            if key in given and check_settings({**manifest["settings"], key: given[key]}
                                               )[key] != manifest["settings"][key]:
                raise ValueError(f"{key}: the run {run_dir} was started with "
                                 f"{manifest['settings'][key]!r}, not {given[key]!r} (a "
                                 "resume keeps the settings that decide the data)")
        s = check_settings({**manifest["settings"], "iterations": s["iterations"],
                            "workers": s["workers"]})
    else:
        manifest = {"format": FORMAT, "settings": s, "iterations": []}
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / ITER_DIR).mkdir(exist_ok=True)
    hp = _student_hyperparams(s["student"], s["env_kwargs"])
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # the same float32 sums on every machine, and no oversubscription
    model = make_student(hp, s["seed"])
    vecnorm = model.get_vec_normalize_env()
    done = manifest["iterations"]
    parts = []
    if done:  # resume: the aggregate and the student of the last complete iteration
        last = done[-1]
        _check_files(run_dir, last)
        for entry in done:
            _check_files(run_dir, entry, ("data",))
            with np.load(run_dir / entry["files"]["data"]) as z:
                parts.append({k: z[k] for k in DATA_FIELDS})
        saved = load_model(run_dir / last["files"]["model"], device="cpu")
        model.policy.load_state_dict(saved.policy.state_dict())
        fit_normalizer(vecnorm, np.concatenate([p["obs"] for p in parts]))
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=s["iterations"] * s["steps_per_iteration"],
                   initial=len(done) * s["steps_per_iteration"], unit="label",
                   desc=f"DAgger of {s['teacher']} ({s['num_envs']} airships, "
                        f"{s['workers']} process{'es' if s['workers'] > 1 else ''})")
    pool = None
    if s["workers"] > 1 and len(done) < s["iterations"]:
        pool = ProcessPoolExecutor(s["workers"],
                                   mp_context=multiprocessing.get_context("spawn"))
    try:
        for k in range(len(done), s["iterations"]):
            if bar is not None:
                bar.set_postfix(iteration=k, phase="label")
            student = None if k == 0 else (str(run_dir), done[-1]["files"]["model"],
                                           done[-1]["files"]["vecnormalize"])
            t0 = time.perf_counter()
            data, seconds = _label(s, k, student, pool, bar)
            label_wall = time.perf_counter() - t0
            names = _names(k)
            _save_npz(run_dir / names["data"], data)
            if _after_label is not None:  # tests: an interruption between the two halves
                _after_label(k)
            parts.append(data)
            t1 = time.perf_counter()
            obs = np.concatenate([p["obs"] for p in parts])
            act = np.concatenate([p["action"] for p in parts])
            fit_normalizer(vecnorm, obs)
            obs_norm = vecnorm.normalize_obs(obs.astype(np.float64)).astype(np.float32)
            new_norm = obs_norm[len(obs) - len(data["obs"]):]
            on_policy = student_loss(model, new_norm, data["action"])
            if bar is not None:
                bar.set_postfix(iteration=k, phase="train")

            def _epoch(loss, k=k):
                if bar is not None:
                    bar.set_postfix(iteration=k, phase="train", loss=f"{loss:.4f}")

            fit = train_student(model, obs_norm, act, s["epochs"], s["batch_size"],
                                s["learning_rate"], seed=int(np.random.SeedSequence(
                                    [s["seed"], k, 2]).generate_state(1)[0]),
                                progress=_epoch)
            train_wall = time.perf_counter() - t1
            atomic_write(run_dir / names["model"], model.save)
            atomic_write(run_dir / names["vecnormalize"], vecnorm.save)
            entry = {"iteration": k, "beta": float(s["beta"]) ** k,
                     "rows": int(len(data["obs"])), "aggregate_rows": int(len(obs)),
                     "teacher_fraction": float(np.mean(data["teacher"])),
                     "loss_new_before": on_policy, "loss_before": fit["loss_before"],
                     "loss_after": fit["loss_after"], "epoch_losses": fit["epoch_losses"],
                     "label_seconds": label_wall, "train_seconds": train_wall,
                     "worker_seconds": seconds, "files": names,
                     "sha256": {n: file_entry(run_dir / n)["sha256"] for n in names.values()}}
            done.append(entry)
            manifest["settings"] = {**s}
            # the run folder's own files (load_policy reads them), then the manifest, last
            atomic_write(run_dir / "model.zip", model.save)
            atomic_write(run_dir / "vecnormalize.pkl", vecnorm.save)
            _write_config(run_dir, {**s, "iterations": k + 1}, hp)
            totals = {"labelled_steps": int(len(obs)),
                      "label_seconds": float(sum(e["label_seconds"] for e in done)),
                      "train_seconds": float(sum(e["train_seconds"] for e in done))}
            manifest["totals"] = totals
            atomic_write_json(run_dir / "metrics.json", {
                "imitation": [{k2: v for k2, v in e.items() if k2 not in ("files", "sha256")}
                              for e in done], **totals})
            atomic_write_json(run_dir / MANIFEST_FILE, manifest)
            if bar is not None:
                bar.set_postfix(iteration=k, loss=f"{fit['loss_after']:.4f}")
    finally:
        if pool is not None:
            pool.shutdown()
        if bar is not None:
            bar.close()
        torch.set_num_threads(threads)
    return manifest
