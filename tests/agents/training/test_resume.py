"""Training resume: checkpoints after the update, complete sets only, an exact continuation.

Every run here is the packaged configuration (smoothness phase, linear learning-rate decay)
shrunk to 4 airships x 64 steps, minibatches of 64 and 2 epochs: 256 timesteps and 2 updates
per iteration, 4000 timesteps rounded up to 4096.
"""

from __future__ import annotations

import json
import logging
import os
import random
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from agents.controllers.ppo.run import find_checkpoint
from agents.training.train import train
from tests.helpers import ROOT, TINY_PPO, load_script

TINY_HP = dict(TINY_PPO)
TINY = ["--set", "n_envs=4", "--set", "n_steps=64", "--set", "batch_size=64",
        "--set", "n_epochs=2", "--eval-every", "0", "--no-progress"]
ROLLOUT = 256
UPDATES_PER_ROLLOUT = 2
TOTAL = 4000
DONE = 4096  # TOTAL rounded up to whole rollouts


def _train(run, resume=False, **kwargs):
    kw = {"seed": 0, "total_timesteps": TOTAL, "checkpoint_every": 512, "eval_every": None,
          "progress_bar": False, "command": "test"}
    if not resume:
        kw["overrides"] = TINY_HP
    kw.update(kwargs)
    return train(run, resume=resume, **kw)


def _script():
    return load_script("train")


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted run, checkpointed every 512 timesteps, evaluated every 2048."""
    run = tmp_path_factory.mktemp("reference") / "run"
    res = _train(run, eval_every=2048)
    assert res.timesteps == DONE and res.resumed_from is None
    assert [e["timesteps"] for e in res.evaluations] == [2048, DONE]
    return run


def _copy(run, tmp_path) -> Path:
    out = tmp_path / "run"
    shutil.copytree(run, out)
    return out


def _assert_same_run(a: Path, b: Path, done: int = DONE) -> None:
    """Final weights and optimizer state tensor by tensor, the update count and the timesteps,
    and the normaliser statistics, all exactly."""
    import pickle

    import torch as th
    from stable_baselines3.common.save_util import load_from_zip_file

    data_a, params_a, _ = load_from_zip_file(a / "model.zip", device="cpu")
    data_b, params_b, _ = load_from_zip_file(b / "model.zip", device="cpu")
    assert data_a["_n_updates"] == data_b["_n_updates"] == UPDATES_PER_ROLLOUT * done // ROLLOUT
    assert data_a["num_timesteps"] == data_b["num_timesteps"] == done
    weights_a, weights_b = params_a["policy"], params_b["policy"]
    assert list(weights_a) == list(weights_b) and len(weights_a) > 10
    for key in weights_a:
        assert th.equal(weights_a[key], weights_b[key]), key
    opt_a, opt_b = params_a["policy.optimizer"]["state"], params_b["policy.optimizer"]["state"]
    assert opt_a.keys() == opt_b.keys()
    for i in opt_a:
        for key in opt_a[i]:
            assert th.equal(opt_a[i][key], opt_b[i][key]), (i, key)
    with open(a / "vecnormalize.pkl", "rb") as fa, open(b / "vecnormalize.pkl", "rb") as fb:
        va, vb = pickle.load(fa), pickle.load(fb)
    for rms in ("obs_rms", "ret_rms"):
        ra, rb = getattr(va, rms), getattr(vb, rms)
        np.testing.assert_array_equal(ra.mean, rb.mean)
        np.testing.assert_array_equal(ra.var, rb.var)
        assert ra.count == rb.count
    # every airship's observation of each step and of the first reset, once, and the 1e-4
    # SB3 starts the count from
    assert va.obs_rms.count == pytest.approx(done + 4 + 1e-4, rel=0, abs=1e-9)
    ma, mb = (json.loads((r / "metrics.json").read_text()) for r in (a, b))
    assert ma["n_updates"] == mb["n_updates"] == data_a["_n_updates"]


def _stale(run: Path) -> list[str]:
    """Temporary files and checkpoint files that belong to no manifest."""
    ck = run / "checkpoints"
    names = {p.name for p in ck.iterdir()}
    out = [n for n in names if n.startswith(".")]
    out += [p.name for p in run.iterdir() if p.name.startswith(".") and p.name != ".lock"]
    for n in names:
        if n[:5] in ("ckpt_", "vecno", "state"):
            steps = n.rsplit("_", 1)[1].split(".")[0]
            if f"manifest_{steps}.json" not in names:
                out.append(n)
    return sorted(out)


# ----------------------------------------------------------------------------- exactness
def test_checkpoints_are_taken_after_the_update(reference):
    ck = reference / "checkpoints"
    manifests = sorted(ck.glob("manifest_*.json"))
    assert [m.name for m in manifests] == [f"manifest_{s:010d}.json" for s in (3072, 3584, DONE)]
    for m in manifests:
        entry = json.loads(m.read_text())
        # the update of the rollout that reached T is in: 2 updates per 256 timesteps
        assert entry["n_updates"] == UPDATES_PER_ROLLOUT * entry["timesteps"] // ROLLOUT
        for name, f in entry["files"].items():
            assert (ck / name).stat().st_size == f["bytes"] > 0
    latest = json.loads((ck / "latest.json").read_text())
    assert latest["manifest"] == manifests[-1].name and latest["timesteps"] == DONE


def test_the_first_checkpoint_comes_after_the_first_interval(tmp_path):
    """Checkpoints every rollout over three rollouts: one after each, the first at 256 (the
    newest three are kept, so all three are on disk)."""
    run = tmp_path / "run"
    _train(run, total_timesteps=3 * ROLLOUT, checkpoint_every=ROLLOUT)
    steps = sorted(int(m.stem.split("_")[1]) for m in (run / "checkpoints").glob("manifest_*"))
    assert steps == [ROLLOUT, 2 * ROLLOUT, 3 * ROLLOUT]


def test_a_run_that_ended_on_its_total_exactly_resumes_to_nothing(tmp_path, caplog):
    """Two whole rollouts asked and done: the resume has 0 timesteps left and trains nothing
    (not a zero-length learn that would log a segment)."""
    run = tmp_path / "run"
    _train(run, total_timesteps=2 * ROLLOUT, checkpoint_every=ROLLOUT)
    before = json.loads((run / "metrics.json").read_text())
    with caplog.at_level(logging.INFO, logger="agents.training.train"):
        res = _train(run, resume=True, total_timesteps=2 * ROLLOUT, checkpoint_every=ROLLOUT)
    assert res.timesteps == 2 * ROLLOUT
    assert f"complete at {2 * ROLLOUT:,} timesteps: nothing to train" in caplog.text
    assert "training from" not in caplog.text
    assert json.loads((run / "metrics.json").read_text())["segments"] == before["segments"]


def test_interrupted_and_resumed_run_equals_the_uninterrupted_one(reference, tmp_path,
                                                                  monkeypatch):
    from agents.controllers.ppo.smooth import SmoothPPO

    run = tmp_path / "run"
    calls = []
    update = SmoothPPO.train

    def crashing_update(self):
        calls.append(1)
        if len(calls) == 8:  # in the update of the rollout that reached 2048 timesteps
            raise KeyboardInterrupt
        update(self)

    monkeypatch.setattr(SmoothPPO, "train", crashing_update)
    with pytest.raises(KeyboardInterrupt):
        _train(run, eval_every=2048)
    monkeypatch.setattr(SmoothPPO, "train", update)
    assert not (run / "model.zip").exists()
    # the evaluation at 2048 came before the crash, after the last checkpoint (1536)
    rows = (run / "evaluations.jsonl").read_text().splitlines()
    assert [json.loads(r)["timesteps"] for r in rows] == [2048]
    res = _train(run, resume=True, eval_every=2048)
    assert res.resumed_from == 1536 and res.checkpoint == "manifest_0000001536.json"
    assert res.timesteps == DONE and res.skipped == []
    _assert_same_run(reference, run)
    # the lost evaluation is made again, once, with the same figures
    ref_rows = (reference / "evaluations.jsonl").read_text().splitlines()
    rows = (run / "evaluations.jsonl").read_text().splitlines()
    assert [json.loads(r) for r in rows] == [json.loads(r) for r in ref_rows]
    assert [e["timesteps"] for e in res.evaluations] == [2048, DONE]

    # metrics.json spans both segments, wall time summed, timesteps/s over the whole run
    metrics = json.loads((run / "metrics.json").read_text())
    segs = metrics["segments"]
    assert [(s["from"], s["to"]) for s in segs] == [(0, 1536), (1536, DONE)]
    assert metrics["evaluations"] == json.loads((reference / "metrics.json").read_text())[
        "evaluations"]
    assert metrics["wall_seconds"] == pytest.approx(sum(s["wall_seconds"] for s in segs))
    assert metrics["timesteps_per_second"] == pytest.approx(DONE / metrics["wall_seconds"])
    assert res.wall_seconds == pytest.approx(metrics["wall_seconds"])
    assert all(s["wall_seconds"] > 0 for s in segs)

    # resuming the finished run trains nothing and leaves the figures as they were
    again = _train(run, resume=True)
    assert again.resumed_from == DONE and again.timesteps == DONE
    assert again.timesteps_per_second == pytest.approx(metrics["timesteps_per_second"])
    assert json.loads((run / "metrics.json").read_text()) == metrics
    _assert_same_run(reference, run)
    assert len((run / "command.txt").read_text().splitlines()) == 3


# ----------------------------------------------------------------------------- incomplete sets
@pytest.mark.parametrize("victim", ["ckpt_0000004096.zip", "vecnormalize_0000004096.pkl",
                                    "state_0000004096.pkl", "manifest_0000004096.json"])
def test_a_truncated_newest_checkpoint_falls_back_to_the_previous_one(reference, tmp_path,
                                                                     victim, caplog):
    run = _copy(reference, tmp_path)
    ck = run / "checkpoints"
    path = ck / victim
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    latest = ck / "latest.json"
    latest.write_text(latest.read_text()[:10])  # the pointer is not needed
    # what killed saves leave: temporary files, and files of a set without its manifest
    stale = [ck / ".ckpt_0000004352.k2j4h6g8.zip", ck / ".state_0000004352.0abcdefg.pkl",
             ck / "ckpt_0000004352.zip", run / ".model.x1y2z3w4.zip",
             run / ".metrics.abcd1234.json"]
    for p in stale:
        p.write_bytes(b"partial")
    (run / "model.zip").unlink()
    with caplog.at_level(logging.INFO, logger="agents.training.train"):
        res = _train(run, resume=True)
    assert res.resumed_from == 3584 and res.checkpoint == "manifest_0000003584.json"
    assert len(res.skipped) == 1 and res.skipped[0].startswith("4096 timesteps")
    assert victim in res.skipped[0]
    assert "manifest_0000003584.json" in caplog.text and "skipped" in caplog.text
    assert not any(p.exists() for p in stale)
    assert _stale(run) == []
    # the set at 4096 is written again, complete, and the run is the uninterrupted one
    manifest, skipped = find_checkpoint(run)
    assert manifest["timesteps"] == DONE and skipped == []
    _assert_same_run(reference, run)


def test_no_complete_checkpoint_stops_the_resume_and_says_why(reference, tmp_path):
    run = _copy(reference, tmp_path)
    for m in (run / "checkpoints").glob("manifest_*.json"):
        m.write_text("{")
    with pytest.raises(ValueError, match="no complete checkpoint.*3072 timesteps"):
        _train(run, resume=True)


# ----------------------------------------------------------------------------- overrides
def test_resume_refuses_settings_that_differ_from_the_stored_config(reference, tmp_path,
                                                                   capsys):
    run = _copy(reference, tmp_path)
    before = (run / "checkpoints" / "manifest_0000004096.json").read_text()
    script = _script()
    rc = script.main(["--run-dir", str(run), "--resume", "--seed", "3", "--set", "n_envs=8",
                      "--set", "n_epochs=2", "--set", "learning_rate=lin_3e-4", "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "seed 3 (the run's is 0)" in err and "n_envs=8 (the run's is 4)" in err
    assert "learning_rate" not in err and "n_epochs" not in err  # the same values pass
    with pytest.raises(ValueError, match=r"gamma=0.9 \(the run's is 0.99\)"):
        _train(run, resume=True, overrides={"gamma": 0.9})
    with pytest.raises(ValueError, match="total_timesteps 3000 is below the run's total 4000"):
        _train(run, resume=True, total_timesteps=3000)
    assert (run / "checkpoints" / "manifest_0000004096.json").read_text() == before
    # the same settings given again pass
    res = _train(run, resume=True, seed=0, overrides=dict(TINY_HP))
    assert res.resumed_from == DONE


def test_resume_extends_the_total_when_asked(reference, tmp_path, caplog):
    run = _copy(reference, tmp_path)
    with caplog.at_level(logging.INFO, logger="agents.training.train"):
        res = _train(run, resume=True, total_timesteps=4500)
    assert "extended from 4,000 to 4,500" in caplog.text
    assert res.timesteps == DONE + ROLLOUT * 2  # 4500 rounded up to whole rollouts
    assert yaml.safe_load((run / "config.yml").read_text())["total_timesteps"] == 4500
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["total_timesteps"] == 4500
    assert metrics["n_updates"] == UPDATES_PER_ROLLOUT * res.timesteps // ROLLOUT
    assert [(s["from"], s["to"]) for s in metrics["segments"]][-1] == (DONE, res.timesteps)


def test_a_config_with_only_the_keys_a_resume_needs_resumes(reference, tmp_path, caplog):
    """hyperparams, seed and total_timesteps are all a resume reads (the env id defaults to
    v0's): a config.yml holding exactly those three resumes, one lacking any is refused."""
    run = _copy(reference, tmp_path)
    cfg = yaml.safe_load((run / "config.yml").read_text())
    assert cfg.get("env_id", "airship_gym/StationKeeping-v0") == "airship_gym/StationKeeping-v0"
    minimal = {k: cfg[k] for k in ("hyperparams", "seed", "total_timesteps")}
    (run / "config.yml").write_text(yaml.safe_dump({k: v for k, v in minimal.items()
                                                    if k != "seed"}))
    with pytest.raises(ValueError, match="is not a run configuration"):
        _train(run, resume=True, total_timesteps=4500)
    (run / "config.yml").write_text(yaml.safe_dump(minimal))
    with caplog.at_level(logging.INFO, logger="agents.training.train"):
        res = _train(run, resume=True, total_timesteps=4500)
    assert "extended from 4,000 to 4,500" in caplog.text
    assert res.resumed_from == DONE and res.timesteps == DONE + ROLLOUT * 2


# ----------------------------------------------------------------------------- failed starts
def test_a_failed_start_leaves_nothing_a_resume_would_pick_up(tmp_path, monkeypatch, capsys):
    from agents.controllers.ppo.smooth import SmoothPPO

    run = tmp_path / "run"
    # refused before anything is written: an unknown key, a bad value
    script = _script()
    assert script.main(["--run-dir", str(run), "--set", "nonsense=1", *TINY]) == 2
    assert "unknown hyperparameters ['nonsense']" in capsys.readouterr().err
    with pytest.raises(ValueError, match="gamma must be a number in"):
        _train(run, overrides={**TINY_HP, "gamma": "abc"})
    # the environment refuses its arguments, after the folder was made
    with pytest.raises(ValueError, match="radius must be"):
        _train(run, overrides={**TINY_HP, "env_kwargs": {"radius": -1.0}})
    assert not run.exists()
    # a crash in the first update (no checkpoint yet), in a folder that existed
    run.mkdir()

    def crash(self):
        raise RuntimeError("first update")

    monkeypatch.setattr(SmoothPPO, "train", crash)
    with pytest.raises(RuntimeError, match="first update"):
        _train(run)
    assert {p.name for p in run.iterdir()} <= {".lock"}
    monkeypatch.undo()
    # so a resume starts the run of its own arguments
    res = _train(run, resume=True, overrides={**TINY_HP, "n_envs": 2}, total_timesteps=128)
    assert res.resumed_from is None and res.timesteps == 128
    assert yaml.safe_load((run / "config.yml").read_text())["hyperparams"]["n_envs"] == 2


@pytest.mark.parametrize("value", ["0", "-4096", "1.5"])
def test_timesteps_that_are_not_a_positive_count_are_refused(tmp_path, capsys, value):
    run = tmp_path / "run"
    with pytest.raises(SystemExit) as e:
        _script().main(["--run-dir", str(run), "--timesteps", value, *TINY])
    assert e.value.code == 2
    assert f"argument --timesteps: must be a positive whole number of timesteps, got " \
           f"'{value}'" in capsys.readouterr().err
    with pytest.raises(ValueError, match=f"total_timesteps must be a positive integer, got "
                                         f"{float(value)!r}"):
        _train(run, total_timesteps=float(value))
    assert not run.exists()


def test_the_update_runs_on_the_asked_threads_and_the_rollout_on_one(tmp_path, monkeypatch):
    """``torch_threads`` is the update's thread count; the rollout's forward passes (one
    observation per airship) run on one thread, and so does whatever follows the run."""
    import torch

    from agents.controllers.ppo.smooth import SmoothPPO

    seen = {"update": [], "rollout": []}
    update, collect = SmoothPPO.train, SmoothPPO.collect_rollouts

    def train_spy(self):
        seen["update"].append(torch.get_num_threads())
        update(self)

    def collect_spy(self, env, callback, rollout_buffer, n_rollout_steps):
        if not hasattr(callback, "_spied"):  # the same callback list every rollout
            def step_spy(*args, _step=callback.on_step):
                seen["rollout"].append(torch.get_num_threads())
                return _step(*args)
            callback.on_step, callback._spied = step_spy, True
        return collect(self, env, callback, rollout_buffer, n_rollout_steps)

    monkeypatch.setattr(SmoothPPO, "train", train_spy)
    monkeypatch.setattr(SmoothPPO, "collect_rollouts", collect_spy)
    before = torch.get_num_threads()
    try:
        res = _train(tmp_path / "run", total_timesteps=3 * ROLLOUT, torch_threads=2)
        assert res.n_updates == 3 * UPDATES_PER_ROLLOUT
        assert seen["update"] == [2, 2, 2]
        assert len(seen["rollout"]) == 3 * ROLLOUT // TINY_HP["n_envs"]
        assert set(seen["rollout"]) == {1}
        assert torch.get_num_threads() == 1
        for bad in (0, -1, 1.5, True, "2"):
            with pytest.raises(ValueError, match=f"torch_threads must be a positive integer, "
                                                 f"got {bad!r}"):
                _train(tmp_path / f"bad{bad}", torch_threads=bad)
            assert not (tmp_path / f"bad{bad}").exists()
    finally:
        torch.set_num_threads(before)



def test_training_is_quiet_by_default_and_speaks_at_verbose_one(tmp_path, capsys):
    """``train`` prints nothing of SB3's by default (the progress is logged and the figures are
    in the run folder); ``verbose=1`` gives SB3's device line and its rollout tables."""
    _train(tmp_path / "quiet", total_timesteps=ROLLOUT)
    assert capsys.readouterr().out == ""
    _train(tmp_path / "loud", total_timesteps=ROLLOUT, verbose=1)
    out = capsys.readouterr().out
    assert "Using cpu device" in out and "total_timesteps" in out

# ----------------------------------------------------------------------------- SIGKILL
def _launch(run: Path, resume: bool, total: int):
    cmd = [sys.executable, str(ROOT / "scripts" / "train.py"), "--run-dir", str(run),
           "--timesteps", str(total), "--checkpoint-every", str(ROLLOUT), *TINY]
    proc = subprocess.Popen(cmd + (["--resume"] if resume else []),
                            env={**os.environ, "PYTHONPATH": str(ROOT)},
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    started, lines = threading.Event(), []

    def read():  # keeps the pipe drained
        for line in proc.stderr:
            lines.append(line)
            if line.startswith("training from"):
                started.set()

    threading.Thread(target=read, daemon=True).start()
    return proc, started, lines


def _saving(ck: Path) -> bool:
    try:
        return any(n.startswith(".ckpt_") for n in os.listdir(ck))
    except FileNotFoundError:
        return False


def _kill_when(proc, started, lines, mid_save: bool, delay: float, run: Path,
               before: int) -> bool:
    """SIGKILL as soon as a model is being written to a checkpoint (``mid_save``), or ``delay``
    s after this process completed its first checkpoint (so that the kill lands in the
    training's cycle of rollout, update and save, not in the start-up); False if the process
    ended first."""
    if not started.wait(120):
        proc.kill()
        raise AssertionError("training did not start: " + "".join(lines)[-2000:])
    deadline = time.perf_counter() + 60
    while time.perf_counter() < deadline and proc.poll() is None:
        if mid_save and _saving(run / "checkpoints"):
            break
        if not mid_save and _latest(run) > before:
            time.sleep(delay)
            break
        time.sleep(0.0002 if mid_save else 0.002)
    if proc.poll() is not None:
        return False
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    return True


def _latest(run: Path) -> int:
    """The timesteps latest.json names (cheap to poll; 0 if unreadable)."""
    try:
        return json.loads((run / "checkpoints" / "latest.json").read_text())["timesteps"]
    except (OSError, ValueError, KeyError):
        return 0


def _newest(run: Path) -> int:
    manifest = find_checkpoint(run)[0] if (run / "checkpoints").is_dir() else None
    return 0 if manifest is None else manifest["timesteps"]


@pytest.mark.slow
def test_training_killed_at_random_moments_resumes_to_the_uninterrupted_run(reference,
                                                                           tmp_path):
    """SIGKILL at random moments and while a checkpoint is being written, then resume: the
    run ends as the uninterrupted one (checkpointed twice as often, which changes nothing).
    ``AIRSHIP_GYM_RESUME_KILLS=n`` makes n random kills (default 1) and n // 3 (at least 1)
    kills mid-save, in random order, on a run long enough for them."""
    n_random = int(os.environ.get("AIRSHIP_GYM_RESUME_KILLS", "1"))
    n_mid = max(1, n_random // 3)
    # a fixed seed (the kill moments are then the same in every run); another with the
    # variable, printed before any kill so that a failing schedule can be replayed
    seed = int(os.environ.get("AIRSHIP_GYM_RESUME_SEED", "2026"))
    print(f"kill schedule seed {seed} (AIRSHIP_GYM_RESUME_SEED={seed} replays it)", flush=True)
    rng = random.Random(seed)
    total, done = TOTAL, DONE
    if 1536 * (n_random + 1) > TOTAL:  # a longer run, and its own uninterrupted reference
        # a random kill comes at most 256 + 1024 timesteps after the checkpoint resumed from
        total = done = 1536 * (n_random + 1)
        reference = tmp_path / "reference"
        _train(reference, total_timesteps=total)
    per_1024 = 1024 / json.loads((reference / "metrics.json").read_text())[
        "timesteps_per_second"]
    run = tmp_path / "run"
    ck = run / "checkpoints"
    modes = ["random"] * n_random + ["mid-save"] * n_mid
    rng.shuffle(modes)
    report = []
    for k, mode in enumerate(modes):
        before = _newest(run)
        proc, started, lines = _launch(run, k > 0, total)
        delay = rng.uniform(0.0, per_1024)
        killed = _kill_when(proc, started, lines, mode == "mid-save", delay, run, before)
        assert killed, f"the run ended before the {mode} kill: " + "".join(lines)[-2000:]
        assert not (run / "model.zip").exists()
        stale = _stale(run) if ck.is_dir() else []
        if mode == "mid-save":
            assert stale, "the kill did not land in a save"
        report.append((mode, round(delay, 3) if mode == "random" else None, before,
                       _newest(run), len(stale)))
    print(f"seed {seed}: kills (mode, delay s, resumed from, newest complete checkpoint "
          "after, files an interrupted save left):", *report, sep="\n  ")
    saved = _newest(run)
    assert saved < done
    res = _train(run, resume=True, checkpoint_every=ROLLOUT, total_timesteps=total)
    assert res.resumed_from == (saved or None)
    _assert_same_run(reference, run, done)
    assert _stale(run) == []
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["timesteps"] == done  # TOTAL rounded up to whole rollouts of 256
    assert metrics["segments"][0]["from"] == 0
    assert metrics["segments"][-1]["from"] == saved
    assert all(a["to"] == b["from"] for a, b in zip(metrics["segments"],
                                                     metrics["segments"][1:]))
    assert (run / "model.zip").exists() and (run / "vecnormalize.pkl").exists()
    for name in ("config.yml", "command.txt", "git_revision.txt"):
        assert (run / name).read_text().strip()
    assert len((run / "command.txt").read_text().splitlines()) == len(modes) + 1


def test_training_on_the_robust_id_records_its_registered_kwargs(tmp_path):
    """--env-id v1 trains on the robust task: the config holds v1's registered keyword
    arguments under the block's env_kwargs (the run rebuilds its env from them), the policy
    sees the 24 observations, and a resume naming another id is refused."""
    from stable_baselines3 import PPO

    from airship_gym.envs import ROBUST_DEFAULTS, ROBUST_ENV_ID

    run = tmp_path / "robust"
    res = train(run, seed=0, total_timesteps=256, checkpoint_every=256,
                eval_every=None, progress_bar=False, command="test",
                overrides=dict(TINY_HP), env_id=ROBUST_ENV_ID)
    cfg = yaml.safe_load((run / "config.yml").read_text())
    assert cfg["env_id"] == ROBUST_ENV_ID
    # the registered kwargs under the v1 block's own (ppo.yml: no sensor noise in training)
    assert cfg["hyperparams"]["env_kwargs"] == {**ROBUST_DEFAULTS, "sensor_noise": None}
    assert PPO.load(run / "model.zip", device="cpu").observation_space.shape == (24,)
    assert res.timesteps == 256
    with pytest.raises(ValueError, match="env_id"):
        train(run, resume=True, env_id="airship_gym/StationKeeping-v0",
              progress_bar=False)


def test_a_checkpoint_loads_as_a_policy_with_its_own_normalizer(reference):
    """``load_policy("<run>/checkpoints/ckpt_<T>.zip")``: the last checkpoint acts as the final
    model does (it is the same network and statistics); an earlier one has its own statistics,
    those of ``vecnormalize_<T>.pkl``, not the final ones."""
    import pickle

    from agents.controllers.registry import load_policy

    final = load_policy(str(reference))
    last = load_policy(str(reference / "checkpoints" / f"ckpt_{DONE:010d}.zip"))
    early = load_policy(str(reference / "checkpoints" / "ckpt_0000003072.zip"))
    assert early.name == "run@3072" and last.name == f"run@{DONE}"
    assert last.env_kwargs == final.env_kwargs
    obs = np.random.default_rng(0).normal(size=(5, final.obs_dim)).astype(np.float32)
    np.testing.assert_array_equal(last.act(obs), final.act(obs))
    with open(reference / "checkpoints" / "vecnormalize_0000003072.pkl", "rb") as f:
        stats = pickle.load(f)
    np.testing.assert_array_equal(early.obs_mean, stats.obs_rms.mean)
    assert not np.array_equal(early.obs_mean, final.obs_mean)
