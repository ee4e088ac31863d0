"""Batched station keeping: N airships stepped in one compiled call.

:class:`StationKeepingVectorEnv` is a native :class:`gymnasium.vector.VectorEnv` and the
``vector_entry_point`` of ``airship_gym/StationKeeping-v0``::

    envs = gym.make_vec("airship_gym/StationKeeping-v0", num_envs=1024,
                        vectorization_mode="vector_entry_point")

Each step is one compiled call (:func:`airship_gym.envs.kernels.vec_step`, or one per thread
on a share of the rows) running, for every airship, the same compiled step as
:class:`~airship_gym.envs.StationKeepingEnv`: action mapping, RK4, termination, reward terms
and observation. Episodes are drawn by the same
:func:`~airship_gym.envs.sampling.sample_episode` with one random generator per sub-environment,
seeded ``seed + i`` by ``reset(seed=seed)`` as Gymnasium's vector environments do, so sub-env
``i`` reproduces a single env seeded ``seed + i`` exactly (observations, rewards, flags and
infos, through autoresets too).

Domain randomisation: the vector environment holds one parameter vector per airship, an
``(N, SIZE)`` array; with ``randomize=True`` a sub-environment's row is rewritten from its
drawn airship whenever it resets, packed directly from the draw
(:func:`~airship_gym.dynamics.draws.parameter_vector`; the
:class:`~airship_gym.parameters.airship.AirshipParams` itself is built only when read).

For Stable-Baselines3, :class:`airship_gym.envs.sb3.StationKeepingSB3VecEnv` (see
:func:`airship_gym.envs.sb3.make_sb3_vec_env`) adapts the same engine to SB3's ``VecEnv`` API;
it imports this module, never the other way round.
"""

from __future__ import annotations

import numbers
import os
from collections import deque
from collections.abc import Iterable, Mapping
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..util.validation import (
    InputTypeError,
    check_array,
    check_choice,
    check_int,
    check_mapping,
    check_seed,
    describe,
)
from . import kernels as K
from .rewards import REWARD_TERMS
from .sampling import OPTION_KEYS, check_options, episode_parameter_vector, sample_episode
from .station_keeping import StationKeepingEnv, airship_observation

__all__ = ["MAX_NUM_ENVS", "PER_ENV_ATTRS", "StationKeepingVectorEnv"]

_REWARD_KEYS = tuple(f"reward_{t}" for t in REWARD_TERMS)
_RESET_KEYS = ("wind_ned", "distance", "is_success", "diverged")
#: Reset options that take objects: one for all sub-environments, or a list of N.
_OBJECT_OPTIONS = ("params", "turbulence", "gusts")
#: Most airships in one vector env: each takes about 6 kB (``v0``; 13 kB with every option on)
#: once stepped, so a million is 6-13 GB; more is refused before any array is made.
MAX_NUM_ENVS = 1_000_000
#: Attributes that differ between sub-environments (see :meth:`sub_env_values`).
PER_ENV_ATTRS = ("state", "wind_ned", "prev_action", "params", "episode", "np_random",
                 "np_random_seed", "elapsed_steps")


class StationKeepingVectorEnv(VectorEnv):
    """N station-keeping airships in one compiled step (Gymnasium ``VectorEnv``).

    Parameters
    ----------
    num_envs : int
        Number of airships N, from 1 to :data:`MAX_NUM_ENVS` (a million: 6-13 GB).
    max_episode_steps : int or None
        Truncation after this many steps (1200 = 120 s at dt = 0.1 s); None for none.
        ``gym.make_vec`` passes the registered value.
    autoreset_mode : gymnasium.vector.AutoresetMode or str
        ``"NextStep"`` (default, Gymnasium's), ``"SameStep"`` (``final_obs`` and
        ``final_info`` in the info) or ``"Disabled"`` (reset with
        ``options={"reset_mask": mask}``).
    render_mode : {None, "rgb_array"}
        ``render()`` returns a tuple of frames of the first ``render_envs`` sub-environments.
    render_envs : int
        How many sub-environments ``render()`` draws (1 by default: each frame costs
        milliseconds).
    num_threads : int or None
        Threads that step the airships, each a contiguous share of the rows through the
        compiled kernel (which releases the GIL). None (default): one per CPU from N = 256 on,
        else 1 (the calling thread). Results are identical for any count. Worker threads
        block when idle (no spin-waiting), so a machine busy with other work costs at most
        the share of the CPUs it takes.
    **env_kwargs
        The keyword arguments of :class:`~airship_gym.envs.StationKeepingEnv` (formulation,
        params, wind range, dt, radius, reward weights, randomisation, ...).

    Notes
    -----
    ``step`` returns ``(obs (N, 21) float32, reward (N,) float64, terminated (N,) bool,
    truncated (N,) bool, info)``, ``info`` holding per-key arrays with their ``_key`` masks
    like Gymnasium's ``SyncVectorEnv``. Actions with NaN or inf raise ``ValueError``, actions
    that are not real numbers (complex, boolean) ``TypeError``, before any airship moves.
    Reset options: ``"wind_ned"`` (3,) or (N, 3), ``"initial_state"`` (12,) or (N, 12),
    ``"params"``, ``"turbulence"`` and ``"gusts"`` (one value for all or a list of N),
    ``"reset_mask"`` (N,) bool. ``reset`` validates the seeds and every row's options (as the
    single env does: types, shapes, the wind envelope, the start) before it resets any
    sub-environment; the message names the row.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10,
                "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, max_episode_steps: int | None = 1200,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
                 render_mode: str | None = None, render_envs: int = 1,
                 num_threads: int | None = None, **env_kwargs) -> None:
        num_envs = check_int(num_envs, "num_envs", low=1, high=MAX_NUM_ENVS)
        if max_episode_steps is not None:
            max_episode_steps = check_int(max_episode_steps, "max_episode_steps", low=1)
        try:
            self.autoreset_mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ValueError(f"autoreset_mode must be one of "
                             f"{[m.value for m in AutoresetMode]}, got {autoreset_mode!r}"
                             ) from None
        if render_mode is not None:
            check_choice(render_mode, "render_mode", self.metadata["render_modes"])
        render_envs = check_int(render_envs, "render_envs", low=0)
        if num_threads is not None:
            num_threads = check_int(num_threads, "num_threads", low=1)
        #: A single environment holding the shared configuration (validated constructor
        #: arguments, model, spaces, compiled-step constants); it is never stepped.
        self.template = StationKeepingEnv(render_mode=render_mode, **env_kwargs)
        t = self.template
        n = self.num_envs = int(num_envs)
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self.render_mode = render_mode
        self.render_envs = max(0, min(int(render_envs), n))
        self.metadata = {**self.metadata, "render_fps": t.metadata["render_fps"],
                         "autoreset_mode": self.autoreset_mode}
        self.single_observation_space = t.observation_space
        self.single_action_space = t.action_space
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self.dt, self.radius, self.station = t.dt, t.radius, t.station

        self._C = t._C
        self._E = np.zeros((n, K.E_SIZE))
        self._R = np.zeros((n, 1), dtype=np.uint64)
        self._P = np.tile(t.model.P, (n, 1))
        self._obs = np.zeros((n, t.obs_dim), dtype=np.float32)
        self._work = np.zeros(K.WORK_SHAPE)
        self._codes = np.zeros(n, dtype=np.int8)
        self._steps = np.zeros(n, dtype=np.int64)
        self._autoreset = np.zeros(n, dtype=bool)
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._seeds: list[int | None] = [None] * n
        self._episodes: list = [None] * n
        self._row_P = [t.model.P] * n  # the vector each row of _P holds
        self._trails = [deque(maxlen=200) for _ in range(self.render_envs)]
        self._renderer = None
        self._needs_reset = True
        if num_threads is None:
            num_threads = (os.cpu_count() or 1) if n >= 256 else 1
        self.num_threads = int(min(num_threads, n))
        bounds = np.linspace(0, n, self.num_threads + 1).astype(int)
        self._slices = [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:],
                                                              strict=True)]
        self._pool: ThreadPoolExecutor | None = None

    # ------------------------------------------------------------------ per-env views
    @property
    def np_random(self) -> tuple[np.random.Generator, ...]:
        """The random generators of the sub-environments."""
        return tuple(self._rng(i) for i in range(self.num_envs))

    @property
    def np_random_seed(self) -> tuple[int | None, ...]:
        """The seeds of the sub-environments' generators (-1 where drawn at random)."""
        return tuple(self._seeds)

    def _rng(self, i: int) -> np.random.Generator:
        if self._rngs[i] is None:
            self._rngs[i], self._seeds[i] = seeding.np_random()
        return self._rngs[i]

    def sub_env_values(self, name: str, indices=None) -> list:
        """Per-sub-environment values of ``name`` in :data:`PER_ENV_ATTRS`: ``state`` (12,),
        ``wind_ned`` (3,), ``prev_action`` (7,), ``params``, ``episode``, ``np_random``,
        ``np_random_seed``, ``elapsed_steps``."""
        idx = self.check_indices(indices)
        E = self._E
        get = {
            "state": lambda i: E[i, K.E_X:K.E_X + 12].copy(),
            "wind_ned": lambda i: E[i, K.E_MEAN:K.E_MEAN + 3].copy(),
            "prev_action": lambda i: E[i, K.E_PREV:K.E_PREV + 7].copy(),
            "params": self._params,
            "episode": lambda i: self._episodes[i],
            "np_random": self._rng,
            "np_random_seed": lambda i: self._seeds[i],
            "elapsed_steps": lambda i: int(self._steps[i]),
        }.get(name)
        if get is None:
            raise AttributeError(f"{name!r} is not a per-environment attribute; valid: "
                                 f"{list(PER_ENV_ATTRS)}")
        return [get(int(i)) for i in idx]

    def check_indices(self, indices, name: str = "indices") -> list[int]:
        """``indices`` (None: every sub-environment; an int; or an iterable of ints, each in
        ``[-N, N)``, negative ones counted from the end as for a list) as a list of ints in
        ``[0, N)``.

        Raises
        ------
        TypeError
            For a string, a bool, a float or another non-integer (or an iterable holding one).
        ValueError
            For an index outside ``[-N, N)``.
        """
        n = self.num_envs
        if indices is None:
            return list(range(n))
        if isinstance(indices, (str, bytes, Mapping)) or not isinstance(
                indices, (numbers.Integral, Iterable)):
            raise InputTypeError(f"{name} must be None, an int or a sequence of ints in "
                                 f"[-{n}, {n}), got {describe(indices)}")
        items = [indices] if isinstance(indices, numbers.Integral) else list(indices)
        out = []
        for i in items:
            if isinstance(i, (bool, np.bool_)) or not isinstance(i, numbers.Integral):
                raise InputTypeError(f"{name} must be None, an int or a sequence of ints in "
                                     f"[-{n}, {n}), got {describe(indices)}")
            if not -n <= int(i) < n:
                raise ValueError(f"{name} must be in [-{n}, {n}) (there are {n} "
                                 f"sub-environments), got {int(i)} in {describe(indices)}")
            out.append(int(i) % n)
        return out

    def _params(self, i: int):
        p = None if self._episodes[i] is None else self._episodes[i].params
        return self.template.model.params if p is None else p

    @property
    def states(self) -> np.ndarray:
        """All states (N, 12), a copy."""
        return self._E[:, K.E_X:K.E_X + 12].copy()

    @property
    def winds_ned(self) -> np.ndarray:
        """All mean winds (N, 3), NED, m/s, a copy."""
        return self._E[:, K.E_MEAN:K.E_MEAN + 3].copy()

    @property
    def current_winds_ned(self) -> np.ndarray:
        """All winds at the airships (N, 3), NED, m/s, a copy: the mean wind plus the
        turbulence and the gust that act in the next step (what the air data measure, without
        their noise)."""
        return self._E[:, K.E_WIND:K.E_WIND + 3].copy()

    def set_uncertainty_scale(self, scale: float) -> None:
        """:meth:`StationKeepingEnv.set_uncertainty_scale` for the episodes to come of every
        sub-environment (they share one configuration)."""
        self.template.set_uncertainty_scale(scale)

    # ------------------------------------------------------------------ reset
    def _check_reset(self, seed, options) -> tuple[list, np.ndarray, list]:
        """Validate ``reset``'s seed and options for every row before any is touched.

        Returns the seeds (N,), the mask (N,) and the checked options of each row
        (:class:`~airship_gym.envs.sampling.CheckedOptions`, None for rows not reset).
        """
        n = self.num_envs
        if seed is None:
            seeds = [None] * n
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_)):
            seeds = [int(check_seed(seed)) + i for i in range(n)]
        elif isinstance(seed, (list, tuple, np.ndarray)):
            if len(seed) != n:
                raise ValueError(f"seed as a list must hold one seed per sub-environment ({n}),"
                                 f" got {len(seed)}: {describe(seed)}")
            seeds = [check_seed(s, f"seed[{i}]") for i, s in enumerate(seed)]
        else:
            raise InputTypeError(f"seed must be None, an int >= 0 (sub-env i gets seed + i) or "
                                 f"a list of {n} ints/None, got {describe(seed)}")
        options = dict(check_mapping(options, "options") or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            mask = np.ones(n, dtype=bool)
        else:
            mask = np.asarray(mask)
            if mask.dtype != np.bool_ or mask.shape != (n,):
                raise ValueError(f"options['reset_mask'] must be a bool array of shape ({n},), "
                                 f"got {describe(mask)}")
            if not mask.any():
                raise ValueError("options['reset_mask'] must select at least one environment")
        unknown = sorted((k for k in options if k not in OPTION_KEYS), key=str)
        if unknown:
            raise ValueError(f"unknown reset options {unknown}; valid: "
                             f"{[*OPTION_KEYS, 'reset_mask']}")
        columns: dict[str, Any] = {}
        for key, value in options.items():
            if key in _OBJECT_OPTIONS:
                # one value for all, or a list/tuple of N values (one per sub-environment)
                if isinstance(value, (list, tuple)):
                    if len(value) != n:
                        raise ValueError(f"options[{key!r}] as a list must hold one value per "
                                         f"sub-environment ({n}), got {len(value)}")
                    columns[key] = list(value)
                else:
                    columns[key] = [value] * n
            elif value is not None:
                k = 3 if key == "wind_ned" else 12
                arr = check_array(value, f"options[{key!r}]", [(k,), (n, k)], finite=False)
                columns[key] = list(arr) if arr.ndim == 2 else [arr] * n
        t = self.template
        rows: list = [None] * n
        for i in np.flatnonzero(mask):
            i = int(i)
            row = {key: col[i] for key, col in columns.items()}
            rows[i] = check_options(row, t.config, t.envelope, t.station, t.model.params,
                                    row=i)
        return seeds, mask, rows

    def _reset_one(self, i: int, seed: int | None, options: dict | None) -> None:
        if seed is not None:
            self._rngs[i], self._seeds[i] = seeding.np_random(seed)
        t = self.template
        ep = sample_episode(self._rng(i), t.config, t.station, options, t.model.params,
                            t.envelope)
        self._episodes[i] = ep
        P = episode_parameter_vector(t.model, ep)
        if P is not self._row_P[i]:
            self._P[i] = P
            self._row_P[i] = P
        K.start_row(self._E[i], self._C, self._R[i], ep, t.station, self._obs[i], self._work)
        if t.airship_obs_at is not None:  # the drawn airship, for a critic (constant)
            airship_observation(self._P[i], t.model.P, t._airship_div,
                                self._obs[i, t.airship_obs_at:])
        self._steps[i] = 0
        if i < self.render_envs:
            self._trails[i].clear()
            self._trails[i].append(tuple(ep.initial_state[:3]))

    def _reset_values(self) -> dict[str, np.ndarray]:
        d = self._E[:, K.E_DIST].copy()
        return {"wind_ned": self._E[:, K.E_WSTEP:K.E_WSTEP + 3].copy(), "distance": d,
                "is_success": d <= self.radius, "diverged": np.zeros(self.num_envs, bool)}

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None):
        """Reset all sub-environments (or those of ``options["reset_mask"]``).

        ``seed``: None, an int >= 0 (sub-env ``i`` gets ``seed + i``) or a list of N ints/None.
        Seeds and options are validated for every row before any sub-environment is reset.
        Returns ``(obs (N, 21), info)``.
        """
        seeds, mask, rows = self._check_reset(seed, options)
        for i in np.flatnonzero(mask):
            self._reset_one(int(i), seeds[i], rows[i])
        self._autoreset[mask] = False
        self._needs_reset = False
        info = self._pack_info(self._reset_values(), mask, {})
        return self._obs.copy(), info

    # ------------------------------------------------------------------ step
    def _check_actions(self, actions) -> np.ndarray:
        A = actions
        if not (type(A) is np.ndarray and A.dtype in (np.float32, np.float64)):
            A = check_array(actions, "actions", (self.num_envs, 7), finite=False)
        if A.shape != (self.num_envs, 7):
            raise ValueError(f"actions must have shape ({self.num_envs}, 7), got {A.shape}")
        if not np.isfinite(A).all():
            bad = np.flatnonzero(~np.isfinite(A).all(axis=1))
            raise ValueError(f"actions contain NaN or inf (environments {bad[:10].tolist()})")
        return np.ascontiguousarray(A)

    def step_arrays(self, actions):
        """The engine of :meth:`step`, returning plain arrays (used by the SB3 adapter).

        Returns
        -------
        obs, reward, terminated, truncated : ndarray
            As from :meth:`step` (after any same-step resets, ``obs`` holds the new episodes).
        step_values : dict of ndarray
            ``wind_ned, distance, is_success, diverged, reward_<term>`` of this step, before
            resets.
        stepped : ndarray of bool
            Environments that stepped (not those reset at the start of this step in
            next-step mode).
        final_obs : ndarray or None
            Same-step mode: the last observation of the episodes that ended (rows of all N;
            only the ended ones are meaningful), else None.
        """
        if self._needs_reset:
            raise RuntimeError("call reset() before step()")
        A = self._check_actions(actions)
        n = self.num_envs
        mode = self.autoreset_mode
        if mode == AutoresetMode.NEXT_STEP:
            stepped = ~self._autoreset
        else:
            if mode == AutoresetMode.DISABLED and self._autoreset.any():
                raise RuntimeError(
                    "autoreset is disabled and environments "
                    f"{np.flatnonzero(self._autoreset)[:10].tolist()} have ended: reset them "
                    "with reset(options={'reset_mask': mask})")
            stepped = np.ones(n, dtype=bool)
        self._run_kernel(A, stepped)
        codes = self._codes
        E = self._E
        terminated = codes > 0
        self._steps += stepped
        if self.max_episode_steps is None:
            truncated = np.zeros(n, dtype=bool)
        else:
            truncated = stepped & (self._steps >= self.max_episode_steps)
        reward = E[:, K.E_REWARD].copy()
        d = E[:, K.E_DIST].copy()
        values = {"wind_ned": E[:, K.E_WSTEP:K.E_WSTEP + 3].copy(), "distance": d,
                  "is_success": d <= self.radius, "diverged": codes == K.DIVERGED}
        for k, key in enumerate(_REWARD_KEYS):
            values[key] = E[:, K.E_TERMS + k].copy()
        for i in range(self.render_envs):
            if stepped[i]:
                self._trails[i].append(tuple(E[i, :3].tolist()))
        final_obs = None
        if mode == AutoresetMode.NEXT_STEP:
            to_reset = ~stepped
            if to_reset.any():
                for i in np.flatnonzero(to_reset):
                    self._reset_one(int(i), None, None)
                reward[to_reset] = 0.0
            self._autoreset = terminated | truncated
        elif mode == AutoresetMode.SAME_STEP:
            done = terminated | truncated
            if done.any():
                final_obs = self._obs.copy()
                for i in np.flatnonzero(done):
                    self._reset_one(int(i), None, None)
        else:
            self._autoreset = terminated | truncated
        return self._obs.copy(), reward, terminated, truncated, values, stepped, final_obs

    def _run_kernel(self, A: np.ndarray, stepped: np.ndarray) -> None:
        E, C, P, R, obs, codes = self._E, self._C, self._P, self._R, self._obs, self._codes
        if self.num_threads == 1:
            K.vec_step(A, E, C, P, R, obs, stepped, codes)
            return
        if self._pool is None:
            self._pool = ThreadPoolExecutor(self.num_threads - 1,
                                            thread_name_prefix="airship_gym-vector")
        # the last share runs in this thread, which would otherwise only wait
        *others, own = self._slices
        futures = [self._pool.submit(K.vec_step, A[s], E[s], C, P[s], R[s], obs[s], stepped[s],
                                     codes[s]) for s in others]
        K.vec_step(A[own], E[own], C, P[own], R[own], obs[own], stepped[own], codes[own])
        for f in futures:
            f.result()

    def step(self, actions):
        """Step all airships; returns ``(obs, reward, terminated, truncated, info)``."""
        obs, reward, terminated, truncated, values, stepped, final_obs = \
            self.step_arrays(actions)
        n = self.num_envs
        if self.autoreset_mode == AutoresetMode.NEXT_STEP and not stepped.all():
            # sub-envs reset at the start of this step report their reset info only
            reset = ~stepped
            info = self._pack_info(self._merge_reset(values, reset), np.ones(n, bool), {},
                                   zero=reset)
        elif final_obs is not None:  # same-step mode, some episodes ended
            done = terminated | truncated
            fo = np.full(n, None, dtype=object)
            for i in np.flatnonzero(done):
                fo[i] = final_obs[i]
            info = {"final_obs": fo, "_final_obs": done.copy(),
                    "final_info": self._pack_info(values, done, {}), "_final_info": done.copy()}
            info = self._pack_info(self._merge_reset(values, done), np.ones(n, bool), info,
                                   zero=done)
        else:
            info = self._pack_info(values, np.ones(n, bool), {})
        return obs, reward, terminated, truncated, info

    def _merge_reset(self, values: dict, reset: np.ndarray) -> dict:
        """``values`` with the reset keys of the ``reset`` sub-envs taken from their new
        episodes."""
        out = {k: v.copy() for k, v in values.items()}
        rv = self._reset_values()
        for k in _RESET_KEYS:
            out[k][reset] = rv[k][reset]
        return out

    def _pack_info(self, values: dict, mask: np.ndarray, info: dict, zero=None) -> dict:
        """Gymnasium vector info: ``info[key]`` (N, ...) and ``info["_" + key]``; entries
        outside ``mask`` are zero, keys no sub-env reports are left out. ``zero`` marks
        environments that carry only the reset keys (reward terms zero and masked out)."""
        for key, v in values.items():
            m = mask
            if zero is not None and key in _REWARD_KEYS:
                m = mask & ~zero
            if not m.any():  # no sub-env reports this key (as in SyncVectorEnv)
                continue
            if not m.all():
                v = v.copy()
                v[~m] = 0
            info[key] = v
            info["_" + key] = m.copy()
        return info

    # ------------------------------------------------------------------ rendering
    def render(self):
        """Frames (H, W, 3) uint8 of the first ``render_envs`` sub-environments (a tuple)."""
        if self.render_mode is None:
            from gymnasium import logger

            logger.warn("render() called without render_mode='rgb_array'")
            return None
        from .actions import action_to_physical
        from .rendering import Snapshot, StationKeepingRenderer

        if self._renderer is None:
            self._renderer = StationKeepingRenderer("rgb_array", self.metadata["render_fps"])
        t = self.template
        frames = []
        for i in range(self.render_envs):
            E = self._E[i]
            u = action_to_physical(E[K.E_PREV:K.E_PREV + 7], t.model.action_low,
                                   t.model.action_high)
            snap = Snapshot(state=E[:12].copy(), station=np.array(t.station),
                            wind_ned=E[K.E_WSTEP:K.E_WSTEP + 3].copy(), action_physical=u,
                            radius=t.radius, params=self._params(i),
                            trail=np.array(self._trails[i]) if self._trails[i]
                            else np.empty((0, 3)),
                            time=float(self._steps[i]) * t.dt, distance=float(E[K.E_DIST]))
            frames.append(self._renderer.render(snap))
        return tuple(frames)

    def close_extras(self, **kwargs) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_renderer"] = None
        state["_pool"] = None
        return state
