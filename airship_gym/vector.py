"""Moved to :mod:`airship_gym.envs.vector` (the vector env) and :mod:`airship_gym.envs.sb3`
(its Stable-Baselines3 adapter); this module re-exports both so that the imports of
``airship_gym.vector`` keep working (new code imports the two modules). The adapter's names
are imported when first asked for: Stable-Baselines3 is an optional dependency."""

from .envs import vector as _moved
from .envs.vector import *  # noqa: F403

_SB3 = ("DEFAULT_INFO_KEYS", "StationKeepingSB3VecEnv", "make_sb3_vec_env")
__all__ = [*_moved.__all__, "StationKeepingSB3VecEnv", "make_sb3_vec_env"]  # noqa: F405, F822


def __getattr__(name: str):
    if name in _SB3:
        from .envs import sb3

        return getattr(sb3, name)
    return getattr(_moved, name)
