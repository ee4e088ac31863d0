"""Fixtures shared by the test files. The tiny PPO set-up of the training tests
(``TINY_PPO``) and the loader of ``scripts/*.py`` (``load_script``) are in
:mod:`tests.helpers`, with the other shared helpers."""

from __future__ import annotations

import pytest

from tests.helpers import TINY_PPO, load_script


@pytest.fixture
def tiny_ppo() -> dict:
    """A copy of the tiny PPO block (:data:`tests.helpers.TINY_PPO`) to add keys to."""
    return dict(TINY_PPO)


@pytest.fixture(scope="session")
def script():
    """``script(name)``: ``scripts/<name>.py`` as a module, loaded once per session."""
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
