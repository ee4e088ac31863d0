"""Gymnasium environments of airship_gym; importing this module registers their ids.

``airship_gym/StationKeeping-v0``: :class:`StationKeepingEnv` (``max_episode_steps=1200``,
120 s at 10 Hz), with :class:`airship_gym.vector.StationKeepingVectorEnv` as its
``vector_entry_point``::

    import gymnasium as gym
    import airship_gym

    env = gym.make("airship_gym/StationKeeping-v0")
    envs = gym.make_vec("airship_gym/StationKeeping-v0", num_envs=64,
                        vectorization_mode="vector_entry_point")
"""

from __future__ import annotations

import gymnasium as gym

from .actions import action_to_physical, physical_to_action
from .observation import OBS_DIM, OBS_NAMES, observe, observe64
from .rewards import REWARD_TERMS, RewardWeights, reward_terms
from .sampling import Episode, EpisodeConfig, sample_episode
from .station_keeping import INFO_KEYS, StationKeepingEnv

__all__ = ["ENV_ID", "Episode", "EpisodeConfig", "INFO_KEYS", "OBS_DIM", "OBS_NAMES",
           "REWARD_TERMS", "RewardWeights", "StationKeepingEnv", "action_to_physical",
           "make_station_keeping", "observe", "observe64", "physical_to_action", "reward_terms",
           "sample_episode"]

ENV_ID = "airship_gym/StationKeeping-v0"
#: Default episode length: 120 s at the default dt = 0.1 s.
MAX_EPISODE_STEPS = 1200

if ENV_ID not in gym.registry:
    gym.register(
        id=ENV_ID,
        entry_point="airship_gym.envs.station_keeping:StationKeepingEnv",
        vector_entry_point="airship_gym.vector:StationKeepingVectorEnv",
        max_episode_steps=MAX_EPISODE_STEPS,
    )


def make_station_keeping(episode_seconds: float = 120.0, **kwargs) -> gym.Env:
    """``gym.make`` of the station-keeping env with the time limit given in seconds.

    ``max_episode_steps = round(episode_seconds / dt)`` with ``dt`` from ``kwargs`` (0.1 s by
    default); the other keyword arguments go to :class:`StationKeepingEnv`.
    """
    dt = float(kwargs.get("dt", 0.1))
    if not (episode_seconds > 0 and dt > 0):
        raise ValueError(f"episode_seconds and dt must be positive, got {episode_seconds!r}, "
                         f"{dt!r}")
    steps = max(1, round(episode_seconds / dt))
    return gym.make(ENV_ID, max_episode_steps=steps, **kwargs)
