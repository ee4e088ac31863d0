"""Gymnasium environments of airship_gym; importing this module registers their ids.

``airship_gym/StationKeeping-v0`` (the bare model, constant wind) and
``airship_gym/StationKeeping-v1`` (the robust task, :data:`ROBUST_DEFAULTS`):
:class:`StationKeepingEnv` (``max_episode_steps=1200``, 120 s at 10 Hz), with
:class:`airship_gym.envs.vector.StationKeepingVectorEnv` as its ``vector_entry_point``::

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

__all__ = ["ENV_ID", "ROBUST_DEFAULTS", "ROBUST_ENV_ID", "Episode", "EpisodeConfig", "INFO_KEYS",
           "OBS_DIM", "OBS_NAMES", "REWARD_TERMS", "RewardWeights", "StationKeepingEnv",
           "action_to_physical", "make_station_keeping", "observe", "observe64",
           "physical_to_action", "reward_terms", "sample_episode"]

ENV_ID = "airship_gym/StationKeeping-v0"
#: The robust task: integrator observed, airship drawn, turbulence, gusts, actuators and
#: sensors as built (see the env's Version History).
ROBUST_ENV_ID = "airship_gym/StationKeeping-v1"
#: Default episode length: 120 s at the default dt = 0.1 s.
MAX_EPISODE_STEPS = 1200
#: The defaults of ``v1`` (keyword arguments of :class:`StationKeepingEnv`).
ROBUST_DEFAULTS = {"integrator": True, "randomize": True, "turbulence": 1.0,
                   "gusts": {"random": {"probability": 0.5}}, "actuators": True,
                   "sensor_noise": True}

for _id, _kwargs in ((ENV_ID, {}), (ROBUST_ENV_ID, ROBUST_DEFAULTS)):
    if _id not in gym.registry:
        gym.register(
            id=_id,
            entry_point="airship_gym.envs.station_keeping:StationKeepingEnv",
            vector_entry_point="airship_gym.envs.vector:StationKeepingVectorEnv",
            max_episode_steps=MAX_EPISODE_STEPS,
            kwargs=dict(_kwargs),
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
