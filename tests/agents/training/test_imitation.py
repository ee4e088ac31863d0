"""Imitation of the oracle MPC (DAgger, ``agents.training.imitation``): the student's
regression, the aggregation, the teacher's labels, resume, the run folder, bad arguments."""

from __future__ import annotations

import json

import numpy as np
import pytest

from agents.controllers.registry import load_policy
from agents.evaluation.episodes import oracle_truth
from agents.training import imitation as im
from airship_gym.envs.vector import StationKeepingVectorEnv
from tests.helpers import ROOT

#: Tiny runs: two airships, ten steps each per iteration, one epoch.
TINY = dict(steps_per_iteration=20, num_envs=2, workers=1, epochs=1, seed=3)


def _settings():
    return im.load_settings(overrides=TINY)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """An uninterrupted two-iteration run, its dataset after one iteration and after two."""
    d = tmp_path_factory.mktemp("imitation") / "run"
    im.imitate(d, iterations=1, progress=False, **TINY)
    first = im.load_dataset(d)
    manifest = im.imitate(d, iterations=2, resume=True, progress=False, **TINY)
    return d, first, im.load_dataset(d), manifest


def test_the_students_loss_falls_on_a_fixed_dataset():
    s = _settings()
    model = im.make_student(im._student_hyperparams(s["student"], s["env_kwargs"]), seed=0)
    rng = np.random.default_rng(0)
    obs = rng.standard_normal((256, 24)).astype(np.float32)
    target = np.tanh(obs[:, :7] - 0.5 * obs[:, 7:14])
    fit = im.train_student(model, obs, target, epochs=20, batch_size=32, learning_rate=1e-3,
                           seed=0)
    assert fit["loss_after"] < 0.5 * fit["loss_before"]
    assert fit["epoch_losses"][-1] < fit["epoch_losses"][0]
    assert fit["loss_after"] == pytest.approx(im.student_loss(model, obs, target))


def test_aggregation_keeps_every_labelled_state(run):
    d, first, data, manifest = run
    steps = TINY["steps_per_iteration"]
    assert len(first["obs"]) == steps
    assert len(data["obs"]) == 2 * steps == manifest["totals"]["labelled_steps"]
    assert [e["rows"] for e in manifest["iterations"]] == [steps, steps]
    for k in im.DATA_FIELDS:  # the first iteration's rows are kept as they were
        np.testing.assert_array_equal(data[k][:steps], first[k])
    np.testing.assert_array_equal(data["iteration"], np.repeat([0, 1], steps))
    assert data["teacher"][:steps].all()  # iteration 0: the teacher flies


def test_the_teachers_labels_are_the_mpcs_actions(run):
    """A fresh oracle fed the stored sequence (the same airship from its seed, the executed
    actions) sees the stored states and gives the stored labels."""
    d, _, data, _ = run
    n = TINY["num_envs"]
    s = _settings()
    for k in (0, 1):
        seeds = im.env_seeds(TINY["seed"], k, n)
        for j in range(n):
            rows = np.flatnonzero((data["iteration"] == k) & (data["env"] == j))
            venv = StationKeepingVectorEnv(num_envs=1, autoreset_mode="SameStep",
                                           **s["env_kwargs"])
            obs, _ = venv.reset(seed=[seeds[j]])
            teacher = load_policy("mpc-oracle")
            teacher.reset()
            for r in rows:
                truth = oracle_truth(venv)
                np.testing.assert_array_equal(truth["state"][0], data["state"][r])
                np.testing.assert_array_equal(obs[0], data["obs"][r])
                a = teacher.act(obs, truth=truth)
                np.testing.assert_allclose(a[0], data["action"][r], rtol=0, atol=1e-9)
                obs, *_ = venv.step(data["executed"][r][None])
    # iteration 1 mixes: where the student flew, the executed action is not the label
    late = data["iteration"] == 1
    assert not np.allclose(data["executed"][late], data["action"][late])


def test_resume_after_an_interrupted_iteration_gives_the_uninterrupted_run(run, tmp_path):
    d_full, _, full, _ = run
    d = tmp_path / "run"

    def stop(k):
        if k == 1:
            raise KeyboardInterrupt("killed while training iteration 1")

    with pytest.raises(KeyboardInterrupt):
        im.imitate(d, iterations=2, progress=False, _after_label=stop, **TINY)
    assert len(json.loads((d / im.MANIFEST_FILE).read_text())["iterations"]) == 1
    assert (d / "imitation" / "data_0001.npz").exists()  # written, not yet counted
    im.imitate(d, iterations=2, resume=True, progress=False, **TINY)
    again = im.load_dataset(d)
    for k in im.DATA_FIELDS:
        np.testing.assert_array_equal(again[k], full[k])
    a, b = load_policy(d), load_policy(d_full)
    np.testing.assert_array_equal(a.obs_mean, b.obs_mean)
    np.testing.assert_array_equal(a.act(full["obs"]), b.act(full["obs"]))


def test_the_run_folder_is_a_ppo_run_that_warm_starts(run):
    from agents.training.warm_start import warm_start

    d, _, data, _ = run
    student = load_policy(d)
    assert student.env_kwargs["integrator"] and student.env_kwargs["randomize"]
    assert student.obs_dim == 24
    obs = data["obs"].astype(np.float64)
    np.testing.assert_allclose(student.obs_mean, obs.mean(axis=0))
    s = _settings()
    model = im.make_student(im._student_hyperparams(s["student"], s["env_kwargs"]), seed=1)
    warm_start(model, d)
    from agents.controllers.ppo.policy import PPOPolicy

    fine = PPOPolicy.from_model(model, model.get_vec_normalize_env())
    np.testing.assert_allclose(fine.act(obs), student.act(obs), atol=1e-6)


def test_bad_arguments_raise_naming_them(tmp_path):
    d = tmp_path / "run"
    bad = [({"iterations": 0}, "iterations"), ({"epochs": -1}, "epochs"),
           ({"seed": -1}, "seed"), ({"num_envs": 0}, "num_envs"),
           ({"steps_per_iteration": 21}, "steps_per_iteration"),
           ({"workers": 3}, "workers"), ({"steps_per_iteration": 1.5}, "steps_per_iteration")]
    for kwargs, name in bad:
        with pytest.raises(ValueError, match=name):
            im.imitate(d, progress=False, **{**TINY, **kwargs})
    for overrides, name in [({"beta": 1.5}, "beta"), ({"learning_rate": 0.0}, "learning_rate"),
                            ({"batch_size": 0}, "batch_size"), ({"bogus": 1}, "bogus")]:
        with pytest.raises(ValueError, match=name):
            im.imitate(d, progress=False, overrides=overrides, **TINY)
    with pytest.raises(ValueError, match="teacher must be one of"):
        im.imitate(d, progress=False, overrides={"teacher": "lqr"}, **TINY)
    with pytest.raises(ValueError, match="resume"):
        im.imitate(d, progress=False, resume="yes", **TINY)
    assert not (d / im.MANIFEST_FILE).exists()


def test_an_existing_run_is_resumed_only_with_its_settings(run):
    d, *_ = run
    with pytest.raises(FileExistsError):
        im.imitate(d, iterations=2, progress=False, **TINY)
    with pytest.raises(ValueError, match="seed"):
        im.imitate(d, iterations=2, resume=True, progress=False, **{**TINY, "seed": 4})
    with pytest.raises(ValueError, match="teacher"):
        im.imitate(d, iterations=2, resume=True, progress=False,
                   overrides={"teacher": "mpc"}, **TINY)
    # nothing left to do: the manifest comes back unchanged
    m = im.imitate(d, iterations=2, resume=True, progress=False, **TINY)
    assert len(m["iterations"]) == 2
    assert m["settings"]["teacher"] == "mpc-oracle"


def test_the_deployable_teacher_labels_what_it_would_fly(tmp_path):
    """``teacher: mpc``: a fresh deployable MPC fed the stored observations (it is told
    nothing else) gives the stored labels, and where it flew the executed action is its
    label."""
    d = tmp_path / "run"
    im.imitate(d, iterations=1, progress=False, overrides={"teacher": "mpc"}, **TINY)
    data = im.load_dataset(d)
    assert json.loads((d / im.MANIFEST_FILE).read_text())["settings"]["teacher"] == "mpc"
    for j in range(TINY["num_envs"]):
        rows = np.flatnonzero(data["env"] == j)
        teacher = load_policy("mpc")
        teacher.reset()
        for r in rows:
            a = np.clip(teacher.act(data["obs"][r][None]), -1.0, 1.0)
            np.testing.assert_allclose(a[0], data["action"][r], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(data["executed"], data["action"])


def test_the_command_line_reports_bad_arguments(tmp_path, capsys):
    import importlib.util

    path = ROOT / "scripts" / "imitate.py"
    spec = importlib.util.spec_from_file_location("imitate_cli", path)
    cli = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cli)
    assert cli.main(["--out", str(tmp_path / "r"), "--num-envs", "0"]) == 2
    assert "num_envs" in capsys.readouterr().err


@pytest.mark.slow
def test_the_data_do_not_depend_on_the_workers(run, tmp_path):
    """Two processes (spawned, each a share of the airships and its own teacher) label what
    one does."""
    _, _, full, _ = run
    d = tmp_path / "run"
    im.imitate(d, iterations=2, progress=False, **{**TINY, "workers": 2})
    data = im.load_dataset(d)
    for k in im.DATA_FIELDS:
        np.testing.assert_array_equal(data[k], full[k])
