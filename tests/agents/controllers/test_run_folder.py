"""The run-folder format (``agents.controllers.ppo.run``): the shipped runs load and act as
they did before the package was laid out by what it does, and a run saved with the old class
paths in its pickles loads at the new ones."""

from __future__ import annotations

import base64
import json
import pickle
import zipfile
from pathlib import Path

import numpy as np
import pytest

from agents.controllers.base import observation_kwargs
from agents.controllers.ppo import run as run_folder
from agents.controllers.ppo.policy import PPOPolicy
from agents.controllers.registry import load_policy
from airship_gym.envs import StationKeepingEnv
from tests.helpers import ROOT

#: Observations and actions of the shipped policies recorded with the code before the move.
RECORDED = json.loads((ROOT / "tests" / "data" / "pretrained_actions.json").read_text())


@pytest.mark.parametrize("spec", ["robust", "nominal"])
def test_the_shipped_runs_act_as_before_the_move(spec):
    rec = RECORDED[spec]
    policy = load_policy(spec)
    assert observation_kwargs(policy) == rec["env_kwargs"]
    env = StationKeepingEnv(**rec["env_kwargs"])
    obs, _ = env.reset(seed=rec["seed"])
    policy.reset()
    for o_rec, a_rec in zip(rec["observations"], rec["actions"], strict=True):
        np.testing.assert_allclose(obs, o_rec, rtol=0, atol=1e-6)
        a = policy.act(obs)
        np.testing.assert_allclose(a, a_rec, rtol=0, atol=1e-6)
        obs, *_ = env.step(a)


def _old_global(module: str, name: str) -> str:
    """SB3's base64 pickle of the class ``module.name`` as a pickle names it (protocol 2)."""
    return base64.b64encode(f"\x80\x02c{module}\n{name}\nq\x00.".encode("latin-1")).decode()


def _with_old_policy_class(src: Path, dst: Path, module: str, name: str) -> None:
    """``src`` (a ``model.zip``) with its ``policy_class`` pickled under ``module``."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            raw = zin.read(item.filename)
            if item.filename == "data":
                data = json.loads(raw)
                data["policy_class"][":serialized:"] = _old_global(module, name)
                raw = json.dumps(data).encode()
            zout.writestr(item, raw)


def test_a_run_saved_with_the_old_class_paths_loads_at_the_new_ones(tmp_path):
    """A ``model.zip`` naming ``agents.symmetric.MirrorMlpPolicy`` (the module before the move)
    loads as :class:`agents.controllers.ppo.symmetric.MirrorMlpPolicy`, with the same
    actions; the normaliser's pickle likewise."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from agents.controllers.ppo.symmetric import MirrorMlpPolicy

    venv = VecNormalize(DummyVecEnv([StationKeepingEnv]), norm_reward=False)
    model = PPO(MirrorMlpPolicy, venv, n_steps=32, batch_size=32, device="cpu", seed=0,
                policy_kwargs={"net_arch": [8]})
    new = tmp_path / "new"
    new.mkdir()
    model.save(new / "model.zip")
    venv.save(str(new / "vecnormalize.pkl"))
    old = tmp_path / "old"
    old.mkdir()
    _with_old_policy_class(new / "model.zip", old / "model.zip", "agents.symmetric",
                           "MirrorMlpPolicy")
    (old / "vecnormalize.pkl").write_bytes((new / "vecnormalize.pkl").read_bytes())
    assert b"agents.symmetric" in base64.b64decode(
        json.loads(zipfile.ZipFile(old / "model.zip").read("data"))["policy_class"][
            ":serialized:"])
    with pytest.raises(ModuleNotFoundError):  # what SB3 alone would meet
        pickle.loads(base64.b64decode(_old_global("agents.symmetric", "MirrorMlpPolicy")))
    assert run_folder.moved_objects(old / "model.zip") == {"policy_class": MirrorMlpPolicy}
    a, b = PPOPolicy.load(new), PPOPolicy.load(old)
    assert type(b.model.policy) is MirrorMlpPolicy
    obs = np.stack([StationKeepingEnv().reset(seed=s)[0] for s in range(4)])
    np.testing.assert_array_equal(a.act(obs), b.act(obs))


def test_the_moved_modules_all_point_at_modules_that_exist():
    import importlib

    for old, new in run_folder.MOVED_CLASSES.items():
        assert importlib.util.find_spec(new) is not None, (old, new)
    for (old, name), new in run_folder.MOVED_NAMES.items():
        assert hasattr(importlib.import_module(new), name), (old, name, new)
