"""Stable-Baselines3 ``VecEnv`` face of the batched station-keeping engine.

Needs Stable-Baselines3 (the ``train`` extra); :mod:`airship_gym.envs.vector`, which it
adapts, does not import it.
"""

from __future__ import annotations

import copy
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from ..util.validation import InputTypeError, check_seed, describe
from .sampling import OPTION_KEYS
from .vector import PER_ENV_ATTRS, StationKeepingVectorEnv

__all__ = ["DEFAULT_INFO_KEYS", "StationKeepingSB3VecEnv", "make_sb3_vec_env"]

#: Keys of each sub-environment's info dict by default (plus ``TimeLimit.truncated`` always
#: and ``terminal_observation`` at the end of an episode, as SB3's DummyVecEnv gives).
DEFAULT_INFO_KEYS = ("is_success", "distance", "diverged")


class StationKeepingSB3VecEnv(VecEnv):
    """SB3 ``VecEnv`` running N station-keeping airships in one compiled step.

    Equivalent to ``DummyVecEnv([lambda: gym.make("airship_gym/StationKeeping-v0",
    **env_kwargs)] * N)`` seeded alike (same observations, rewards and dones), an order of
    magnitude faster. Works under ``VecMonitor`` and ``VecNormalize``.

    Parameters
    ----------
    num_envs : int
        Number of airships.
    max_episode_steps : int or None
        Time limit in steps (1200 = 120 s at dt = 0.1 s).
    info_keys : sequence of str
        Which per-step values go into each sub-environment's info dict: any of
        ``wind_ned, distance, is_success, diverged, reward_<term>`` (few keys keep the
        per-step cost low at large N).
    render_mode : {None, "rgb_array"}
        ``get_images()`` draws the first ``render_envs`` sub-environments.
    **env_kwargs
        Arguments of :class:`~airship_gym.envs.StationKeepingEnv`, and ``render_envs``.

    Notes
    -----
    ``get_attr`` serves the per-environment attributes of
    :data:`airship_gym.envs.vector.PER_ENV_ATTRS` and, for any other name, the attribute of the
    shared configuration (a never-stepped :class:`StationKeepingEnv`, e.g. ``render_mode``,
    ``metadata``, ``spec``, ``dt``, ``radius``, ``observation_space``). ``env_method``
    supports ``"render"`` and ``"get_wrapper_attr"``; ``set_attr`` is not supported (the
    configuration is fixed at construction).
    """

    def __init__(self, num_envs: int = 8, max_episode_steps: int | None = 1200,
                 info_keys: Sequence[str] = DEFAULT_INFO_KEYS, render_mode: str | None = None,
                 **env_kwargs) -> None:
        self.venv = StationKeepingVectorEnv(num_envs=num_envs,
                                            max_episode_steps=max_episode_steps,
                                            autoreset_mode=AutoresetMode.SAME_STEP,
                                            render_mode=render_mode, **env_kwargs)
        valid = {"wind_ned", "distance", "is_success", "diverged",
                 *(k for k in self._step_keys())}
        bad = [k for k in info_keys if k not in valid]
        if bad:
            raise ValueError(f"unknown info_keys {bad}; valid: {sorted(valid)}")
        self.info_keys = tuple(info_keys)
        self._actions: np.ndarray | None = None
        super().__init__(self.venv.num_envs, self.venv.single_observation_space,
                         self.venv.single_action_space)

    @staticmethod
    def _step_keys() -> Iterable[str]:
        from .rewards import REWARD_TERMS

        return (f"reward_{t}" for t in REWARD_TERMS)

    # ------------------------------------------------------------------ core API
    def reset(self) -> np.ndarray:
        """Reset every airship with the seeds of :meth:`seed` and options of
        :meth:`set_options` (both used once), as SB3 expects."""
        n = self.num_envs
        seeds = list(self._seeds)
        with_opts = [i for i in range(n) if self._options[i]]
        if len(with_opts) < n:
            mask = np.ones(n, dtype=bool)
            mask[with_opts] = False
            self.venv.reset(seed=seeds, options={"reset_mask": mask})
        for i in with_opts:
            mask = np.zeros(n, dtype=bool)
            mask[i] = True
            self.venv.reset(seed=seeds, options={"reset_mask": mask, **self._options[i]})
        self.reset_infos = self._reset_infos(range(n))
        self._reset_seeds()
        self._reset_options()
        return self.venv._obs.copy()

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seeds for the next :meth:`reset`: ``seed + i`` for airship ``i`` (a random base if
        None), as SB3's ``VecEnv.seed``.

        Raises
        ------
        TypeError, ValueError
            For a seed that is not None or an int >= 0 (checked before the seeds change).
        """
        if seed is not None:
            check_seed(seed)
        return super().seed(seed if seed is None else int(seed))

    def set_options(self, options: list[dict] | dict | None = None) -> None:
        """Options for the next :meth:`reset`: one mapping for every airship, or a list of
        ``num_envs`` mappings (or None), one per airship.

        Every row is validated here, before the reset that uses them.

        Raises
        ------
        TypeError
            ``options`` is not None, a mapping or a list/tuple, or a row is not a mapping.
        ValueError
            The list does not hold ``num_envs`` rows, or a row's options are refused by the
            single env's reset (the message names the row).
        """
        n = self.num_envs
        if options is None:
            rows = [{} for _ in range(n)]
        elif isinstance(options, dict):
            rows = [dict(options) for _ in range(n)]
        elif isinstance(options, (list, tuple)):
            if len(options) != n:
                raise ValueError(f"options as a list must hold one mapping per sub-environment "
                                 f"({n}), got {len(options)}: {describe(options)}; pass one "
                                 "mapping (not a list) to give every airship the same options")
            bad = [i for i, o in enumerate(options) if o is not None and not isinstance(o, dict)]
            if bad:
                raise InputTypeError(f"options[{bad[0]}] must be a mapping or None, got "
                                     f"{describe(options[bad[0]])}")
            rows = [dict(o or {}) for o in options]
        else:
            raise InputTypeError(f"options must be None, a mapping, or a list of {n} mappings "
                                 f"(one per sub-environment), got {describe(options)}")
        for i, row in enumerate(rows):
            if "reset_mask" in row:
                where = "options" if isinstance(options, dict) else f"options[{i}]"
                raise ValueError(f"{where}['reset_mask'] is not an option here: SB3 resets "
                                 "every airship at once; valid: "
                                 f"{list(OPTION_KEYS)} (the vector env's own reset takes a "
                                 "reset_mask)")
            if row:
                mask = np.zeros(n, dtype=bool)
                mask[i] = True
                self.venv._check_reset(None, {"reset_mask": mask, **row})
        self._options = copy.deepcopy(rows)

    def _reset_infos(self, indices) -> list[dict]:
        """The single env's reset info of each listed airship."""
        v = self.venv._reset_values()
        return [{"wind_ned": v["wind_ned"][i], "distance": float(v["distance"][i]),
                 "is_success": bool(v["is_success"][i]), "diverged": False} for i in indices]

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        obs, reward, terminated, truncated, values, _, final_obs = \
            self.venv.step_arrays(self._actions)
        dones = terminated | truncated
        cols = [list(values[k]) if values[k].ndim > 1 else values[k].tolist()
                for k in self.info_keys]
        keys = self.info_keys
        tl = (truncated & ~terminated).tolist()
        infos = [dict(zip(keys, row, strict=True)) for row in zip(*cols, strict=True)] \
            if keys else [{} for _ in range(self.num_envs)]
        for info, t in zip(infos, tl, strict=True):
            info["TimeLimit.truncated"] = t
        if final_obs is not None:
            ended = np.flatnonzero(dones).tolist()
            for i, info in zip(ended, self._reset_infos(ended), strict=True):
                infos[i]["terminal_observation"] = final_obs[i]
                self.reset_infos[i] = info
        return obs, reward.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.render_mode != "rgb_array":
            return [None] * self.num_envs
        return list(self.venv.render())

    # ------------------------------------------------------------------ attributes
    def _indices(self, indices: VecEnvIndices) -> list[int]:
        """None, an int or ints in ``[-N, N)`` (as SB3's ``DummyVecEnv`` indexes its list);
        others raise ``TypeError`` or ``ValueError`` naming ``indices``."""
        return self.venv.check_indices(indices)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        idx = self._indices(indices)
        if attr_name in PER_ENV_ATTRS:
            return self.venv.sub_env_values(attr_name, idx)
        value = getattr(self.venv.template, attr_name)
        return [value for _ in idx]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(f"cannot set {attr_name!r}: the batched airships share one "
                             "configuration, fixed at construction; build a new VecEnv")

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None,
                   **method_kwargs) -> list[Any]:
        idx = self._indices(indices)
        if method_name == "get_wrapper_attr":
            if len(method_args) != 1 or method_kwargs or not isinstance(method_args[0], str):
                raise InputTypeError("env_method('get_wrapper_attr', name) takes one argument, "
                                     "the attribute's name as a string, got args "
                                     f"{describe(method_args)} and kwargs "
                                     f"{describe(method_kwargs)}")
            return self.get_attr(method_args[0], idx)
        if method_name == "set_uncertainty_scale":  # shared configuration: all airships
            self.venv.set_uncertainty_scale(*method_args, **method_kwargs)
            return [None for _ in idx]
        if method_name == "render":
            frames = self.venv.render() or ()
            return [frames[i] if i < len(frames) else None for i in idx]
        raise AttributeError(f"env_method({method_name!r}) is not supported by the batched "
                             "station-keeping VecEnv (only 'render', 'get_wrapper_attr' and "
                             "'set_uncertainty_scale')")

    def env_is_wrapped(self, wrapper_class, indices: VecEnvIndices = None) -> list[bool]:
        """The airships are not gymnasium envs with wrappers: always False."""
        return [False] * len(self._indices(indices))


def make_sb3_vec_env(num_envs: int = 8, seed: int | None = None, **env_kwargs
                     ) -> StationKeepingSB3VecEnv:
    """An SB3 ``VecEnv`` of ``num_envs`` station-keeping airships, seeded ``seed + i`` at the
    first reset. ``env_kwargs`` go to :class:`StationKeepingSB3VecEnv` (``max_episode_steps``,
    ``info_keys``, ``render_mode`` and the single env's arguments)::

        from stable_baselines3 import PPO
        from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

        venv = VecNormalize(VecMonitor(make_sb3_vec_env(16, seed=0)))
        PPO("MlpPolicy", venv).learn(100_000)
    """
    env = StationKeepingSB3VecEnv(num_envs=num_envs, **env_kwargs)
    if seed is not None:
        env.seed(seed)
    return env
