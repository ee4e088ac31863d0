"""Fixtures shared by the test files: a tiny PPO policy and its run folder, the scripts as
modules, a small SB3 vector env."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def load_script(name: str):
    """``scripts/<name>.py`` as a module (its ``main`` callable in-process)."""
    spec = importlib.util.spec_from_file_location(f"{name}_script", ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def script():
    """``script(name)``: ``scripts/<name>.py`` as a module (one load per name and session)."""
    cache: dict[str, object] = {}

    def get(name: str):
        if name not in cache:
            cache[name] = load_script(name)
        return cache[name]

    return get


@pytest.fixture(scope="module")
def sb3_env():
    """The SB3 adapter over 3 ``v0`` airships (seeded 0 at the first reset)."""
    pytest.importorskip("stable_baselines3")
    from airship_gym.envs.sb3 import make_sb3_vec_env

    env = make_sb3_vec_env(3, seed=0, max_episode_steps=20)
    env.reset()
    yield env
    env.close()
