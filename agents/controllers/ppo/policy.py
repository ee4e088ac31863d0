"""The PPO policy: a trained SB3 model with its ``VecNormalize`` observation scaling, behind
the controller interface (:mod:`agents.controllers.base`), with the linearization the
closed-loop check uses (:meth:`PPOPolicy.jacobians`)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..base import Memoryless, check_memory, observation_kwargs
from . import run as run_folder

__all__ = ["AIRSHIP_DIM", "POLICY_OBS_DIMS", "PPOPolicy", "PRIVILEGED_DIM"]


#: Observation sizes of the station-keeping envs a PPO policy may be trained on: ``v0`` (21),
#: ``v1`` (24, the integrator appended), each with the actuator positions appended
#: (``observe_actuators``: 28 and 31), and each of those four with the disturbance estimate
#: appended (``observe_disturbance``: 27, 30, 34 and 37).
POLICY_OBS_DIMS = (21, 24, 27, 28, 30, 31, 34, 37)


#: ``(integrator, observe_actuators, observe_disturbance)`` of each size of
#: :data:`POLICY_OBS_DIMS`.
_LAYOUTS = {21: (False, False, False), 24: (True, False, False), 28: (False, True, False),
            31: (True, True, False), 27: (False, False, True), 30: (True, False, True),
            34: (False, True, True), 37: (True, True, True)}


#: Entries of the privileged block an asymmetric critic also sees (``privileged=True``).
PRIVILEGED_DIM = 21


#: Entries of the drawn airship an asymmetric critic may see after it
#: (``privileged_airship=True``).
AIRSHIP_DIM = 15


def _expected_spaces(obs_dim: int, privileged: bool = False, airship: bool = False):
    """The observation and action spaces of the station-keeping env with ``obs_dim``
    observations for the actor (and the privileged block after them, if ``privileged``, and
    the drawn airship after that, if ``airship``)."""
    from airship_gym.envs import StationKeepingEnv

    integrator, actuators, disturbance = _LAYOUTS[obs_dim]
    env = StationKeepingEnv(integrator=integrator, observe_actuators=actuators,
                            observe_disturbance=disturbance, privileged=privileged,
                            privileged_airship=airship)
    return env.observation_space, env.action_space


def _space_of(env):
    """The single-env observation and action spaces of ``env`` (an env, a vector env, an SB3
    VecEnv, or an ``(observation_space, action_space)`` pair)."""
    if isinstance(env, tuple) and len(env) == 2:
        return env
    obs = getattr(env, "single_observation_space", None) or getattr(env, "observation_space",
                                                                    None)
    act = getattr(env, "single_action_space", None) or getattr(env, "action_space", None)
    if obs is None or act is None:
        raise TypeError(f"env must be an environment (with observation_space and action_space) "
                        f"or an (observation_space, action_space) pair, got {env!r}")
    return obs, act


def _check_model(model, path: Path, frame_stack: int = 1) -> int:
    """The observation size of a loaded SB3 model (of one frame, when it sees
    ``frame_stack`` stacked), after checking its spaces against the station-keeping env's;
    raises ``ValueError`` naming ``path`` and the mismatch."""
    from gymnasium import spaces

    obs_space, act_space = model.observation_space, model.action_space
    actor = getattr(getattr(model, "policy", None), "actor_dim", None)
    privileged = actor is not None
    extra = None  # the critic's entries after the actor's: the privileged block [+ airship]
    if privileged and isinstance(obs_space, spaces.Box) and len(obs_space.shape) == 1:
        extra = int(obs_space.shape[0]) - int(actor)
    airship = extra == PRIVILEGED_DIM + AIRSHIP_DIM
    sizes = tuple(n + PRIVILEGED_DIM + AIRSHIP_DIM * airship for n in POLICY_OBS_DIMS) \
        if privileged else tuple(n * frame_stack for n in POLICY_OBS_DIMS)
    if not (isinstance(obs_space, spaces.Box) and len(obs_space.shape) == 1
            and obs_space.shape[0] in sizes
            and (not privileged or extra in (PRIVILEGED_DIM, PRIVILEGED_DIM + AIRSHIP_DIM))):
        raise ValueError(f"{path}: the model's observation space is {obs_space}"
                         + (f" (its actor sees {actor})" if privileged else "")
                         + (f" ({frame_stack} stacked frames)" if frame_stack > 1 else "")
                         + "; a station-keeping policy observes Box of shape (21,) (v0) or "
                         "(24,) (v1, the integrator), 7 more with the actuator positions, 6 "
                         "more with the disturbance estimate, an asymmetric critic 21 more "
                         "(and 15 more with the drawn airship), stacked frames that many "
                         "times more: this model was trained on another env")
    n = int(obs_space.shape[0]) // frame_stack
    want_obs, want_act = _expected_spaces(int(actor) if privileged else n, privileged, airship)
    if frame_stack > 1:  # VecFrameStack's space: each bound repeated, entry by entry
        want_obs = spaces.Box(np.repeat(want_obs.low, frame_stack),
                              np.repeat(want_obs.high, frame_stack), dtype=want_obs.dtype)
    if obs_space != want_obs:
        raise ValueError(f"{path}: the model's observation space {obs_space} differs from the "
                         f"station-keeping env's {want_obs} (bounds or dtype)")
    if act_space != want_act:
        raise ValueError(f"{path}: the model's action space is {act_space}; a station-keeping "
                         f"policy acts in {want_act}")
    if not hasattr(getattr(model, "policy", None), "get_distribution"):
        raise ValueError(f"{path}: not an SB3 actor-critic model (no policy.get_distribution)")
    return n


def _frames_of(model, vn) -> int:
    """How many stacked frames ``model`` sees: its observation's size over that of the
    normalizer ``vn`` (1 without statistics, or when they do not divide it: the checks that
    follow then name the mismatch)."""
    n = getattr(getattr(model, "observation_space", None), "shape", (0,))
    f = np.size(getattr(getattr(vn, "obs_rms", None), "mean", 0))
    if getattr(getattr(model, "policy", None), "actor_dim", None) is not None or not (
            getattr(vn, "norm_obs", False) and len(n) == 1 and f in POLICY_OBS_DIMS
            and n[0] % f == 0 and n[0] > f):
        return 1
    return int(n[0] // f)


def _check_normalizer(vn, path: Path, obs_dim: int) -> None:
    """Check that ``vn`` is a ``VecNormalize`` whose statistics fit an ``obs_dim`` policy."""
    from stable_baselines3.common.vec_env import VecNormalize

    if not isinstance(vn, VecNormalize):
        raise ValueError(f"{path}: holds a {type(vn).__name__}, not the VecNormalize of the "
                         "policy's training run")
    if not getattr(vn, "norm_obs", False):
        return
    rms = getattr(vn, "obs_rms", None)
    mean, var = (np.asarray(getattr(rms, a, None), dtype=np.float64) for a in ("mean", "var"))
    if mean.shape != (obs_dim,) or var.shape != (obs_dim,):
        raise ValueError(f"{path}: the normalizer's statistics have shape {mean.shape}; the "
                         f"model observes {obs_dim} entries (a normalizer of another run?)")
    if not (np.isfinite(mean).all() and np.isfinite(var).all() and (var >= 0).all()):
        raise ValueError(f"{path}: the normalizer's statistics are not finite (or a variance "
                         "is negative): a damaged file")
    for name in ("clip_obs", "epsilon"):
        v = getattr(vn, name, None)
        if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                and v > 0):
            raise ValueError(f"{path}: the normalizer's {name} must be a finite number > 0, got "
                             f"{v!r}")


class PPOPolicy(Memoryless):
    """A trained SB3 PPO policy with its ``VecNormalize`` observation scaling.

    ``act`` computes what ``model.predict(VecNormalize.normalize_obs(obs),
    deterministic=True)`` gives: the Gaussian mean of the normalized observation
    ``clip((obs - mean) / sqrt(var + eps), -clip_obs, clip_obs)``, clipped to [-1, 1].
    ``torch_mean(obs_norm)`` exposes the differentiable mean for the closed-loop Jacobian.
    Memoryless (``memory_size`` 0) unless it was trained on stacked observations.

    A policy trained with ``frame_stack`` k > 1 (SB3's ``VecFrameStack`` outside
    ``VecNormalize``, rl-zoo3's order) sees its last k normalized observations, the newest
    last, with zeros before the first of an episode. Its memory is the k - 1 older ones
    (``memory_size`` ``(k - 1) * obs_dim``, normalized and clipped, oldest first): ``reset()``
    zeroes it, ``act(obs)`` acts on ``[memory, normalize(obs)]`` and shifts ``obs`` in, and
    ``act_unclipped`` evaluates at the current memory without advancing it. On a batch of
    ``N`` observations the memory holds one row per observation, as the LQI's does.

    Parameters
    ----------
    model : stable_baselines3.PPO
    obs_mean, obs_var : ndarray (21,)
        Normaliser statistics (``VecNormalize.obs_rms``) of one observation; ``None`` for no
        normalisation.
    clip_obs, epsilon : float
        ``VecNormalize``'s clipping and epsilon.
    frame_stack : int
        Observations the network sees at once (its input is ``frame_stack`` times the
        observation's size).
    """

    def __init__(self, model, obs_mean=None, obs_var=None, clip_obs: float = 10.0,
                 epsilon: float = 1e-8, name: str = "ppo", frame_stack: int = 1) -> None:
        import torch

        if isinstance(frame_stack, bool) or not isinstance(frame_stack, (int, np.integer)) \
                or frame_stack < 1:
            raise ValueError(f"frame_stack must be a positive integer, got {frame_stack!r}")
        n_in = int(model.observation_space.shape[0])
        if n_in % int(frame_stack):
            raise ValueError(f"frame_stack {frame_stack} does not divide the model's "
                             f"{n_in} observation entries")
        self.model = model
        self.name = name
        #: Observations the network sees at once (1: the newest alone).
        self.frame_stack = int(frame_stack)
        self.memory_size = (self.frame_stack - 1) * self.obs_dim
        self._frames = np.zeros(self.memory_size)
        #: The ``env_kwargs`` the policy trained with (set by :meth:`load`).
        self.env_kwargs: dict = {}
        self.obs_mean = None if obs_mean is None else np.asarray(obs_mean, dtype=np.float64)
        self.obs_var = None if obs_var is None else np.asarray(obs_var, dtype=np.float64)
        self.clip_obs = float(clip_obs)
        self.epsilon = float(epsilon)
        self._torch = torch
        self.model.policy.set_training_mode(False)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_model(cls, model, vecnormalize=None, name: str = "ppo") -> PPOPolicy:
        """From a live model and its ``VecNormalize`` (statistics are copied)."""
        if vecnormalize is None or not getattr(vecnormalize, "norm_obs", False):
            return cls(model, name=name)
        rms = vecnormalize.obs_rms
        n = getattr(model.policy, "actor_dim", None)  # the actor's entries of an asymmetric one
        k = 1
        if n is None:  # stacked frames: the normalizer scales one of them
            k = max(1, int(model.observation_space.shape[0]) // int(np.size(rms.mean)))
        return cls(model, rms.mean[:n].copy(), rms.var[:n].copy(), vecnormalize.clip_obs,
                   vecnormalize.epsilon, name=name, frame_stack=k)

    @classmethod
    def load(cls, folder: str | Path, name: str | None = None,
             model_file: str = "model.zip", stats_file: str = "vecnormalize.pkl",
             env=None) -> PPOPolicy:
        """From a run folder (or ``agents/pretrained/<name>``) with ``model.zip`` and
        ``vecnormalize.pkl``; :attr:`env_kwargs` holds the ``env_kwargs`` of its
        ``config.yml`` (what it trained on; empty without one).

        An rl-zoo3 run folder (``<log>/ppo/<env name>_<id>``,
        :func:`agents.controllers.ppo.run.zoo_run`) loads too: its ``<env name>.zip`` (or
        ``model_file`` if that is in the folder, e.g. ``best_model.zip``) and ``<env
        name>/vecnormalize.pkl``, and :attr:`env_kwargs` the registered keyword arguments of its env
        id under the run's ``env_kwargs``.

        A policy loads whole or not at all: the model must be a complete SB3 PPO file whose
        observation space is the station-keeping env's (21 entries for ``v0``, 24 for ``v1``)
        and whose action space is ``Box(-1, 1, (7,))``; the normalizer must be the
        ``VecNormalize`` of the same run (statistics of the model's size, finite); the
        ``config.yml``, if any, must be readable. With ``env`` (an environment, a vector env
        or an ``(observation_space, action_space)`` pair) the policy must also fit it: a ``v0``
        policy flies in a ``v1`` env (the observation is cut), not the other way round.

        Raises
        ------
        FileNotFoundError
            If ``folder``, its model or its normalizer is missing.
        ValueError
            If a part is damaged or does not match; the message names the file and the
            mismatch.
        """
        folder = Path(folder)
        if not folder.is_dir():
            raise FileNotFoundError(f"no policy folder {str(folder)!r}")
        if not (folder / model_file).exists() or not (folder / stats_file).exists():
            run = run_folder.zoo_run(folder, model_file if (folder / model_file).exists() else None)
            if run is not None:
                stats = run.stats.relative_to(folder) if run.stats else stats_file
                policy = cls._load(folder, name, run.model.name, str(stats))
                policy.env_kwargs = run.env_kwargs
                if env is not None:
                    policy.check_env(env)
                return policy
        env_kwargs = run_folder.training_env_kwargs(folder)
        policy = cls._load(folder, name, model_file, stats_file)
        policy.env_kwargs = env_kwargs
        if env is not None:
            policy.check_env(env)
        return policy

    @classmethod
    def _load(cls, folder: Path, name, model_file: str, stats_file: str) -> PPOPolicy:
        import zipfile

        model_path, stats_path = folder / model_file, folder / stats_file
        for path, what in ((model_path, "the model"), (stats_path, "the normalizer "
                                                                   "(VecNormalize statistics)")):
            if not path.is_file():
                raise FileNotFoundError(
                    f"no {path.name} in {folder}: {what} of the policy is missing, and a "
                    "policy loads whole or not at all (without its normalizer the network "
                    "would see unscaled observations)")
        if not zipfile.is_zipfile(model_path):
            raise ValueError(f"{model_path}: not a zip file (truncated or not an SB3 model)")
        try:
            with zipfile.ZipFile(model_path) as zf:
                bad = zf.testzip()
                names = set(zf.namelist())
        except (zipfile.BadZipFile, OSError, EOFError) as exc:
            raise ValueError(f"{model_path}: a damaged zip file ({exc})") from None
        missing = {"data", "policy.pth"} - names
        if bad is not None or missing:
            raise ValueError(f"{model_path}: a damaged or incomplete SB3 model ("
                             + (f"corrupt member {bad}" if bad else f"no {sorted(missing)}")
                             + ")")
        try:
            model = run_folder.load_model(model_path, device="cpu")
        except Exception as exc:  # noqa: BLE001  (SB3 raises whatever its readers raise)
            raise ValueError(f"{model_path}: cannot be loaded as an SB3 PPO model "
                             f"({type(exc).__name__}: {exc})") from None
        try:
            vn = run_folder.load_normalizer(stats_path)
        except Exception as exc:  # noqa: BLE001  (unpickling raises many types)
            raise ValueError(f"{stats_path}: cannot be read ({type(exc).__name__}: {exc}); a "
                             "truncated or damaged file") from None
        obs_dim = _check_model(model, model_path, _frames_of(model, vn))
        _check_normalizer(vn, stats_path, obs_dim)
        return cls.from_model(model, vn, name=name or folder.name)

    def check_env(self, env) -> None:
        """Raise ``ValueError`` unless this policy can fly in ``env`` (an environment, a vector
        env or an ``(observation_space, action_space)`` pair): the same action space, and the
        env's observation the policy's or one extending it (``v1`` extends ``v0``)."""
        from gymnasium import spaces

        obs_space, act_space = _space_of(env)
        n = self.obs_dim
        if not (isinstance(obs_space, spaces.Box) and len(obs_space.shape) == 1):
            raise ValueError(f"env observes {obs_space}; this policy needs a Box of at least "
                             f"{n} entries")
        m = int(obs_space.shape[0])
        if m < n:
            kw = ", ".join(f"{k}={v!r}" for k, v in observation_kwargs(self).items())
            raise ValueError(f"this policy ({self.name}) was trained on {n} observations; the "
                             f"env observes {m}: build it with {kw}")
        mine = self.model.observation_space
        k = self.frame_stack  # VecFrameStack repeats each bound k times
        if not (np.array_equal(obs_space.low[:n], mine.low[::k][:n])
                and np.array_equal(obs_space.high[:n], mine.high[::k][:n])):
            raise ValueError(f"the env's first {n} observation bounds differ from this "
                             "policy's: another observation layout")
        if act_space != self.model.action_space:
            raise ValueError(f"the env acts in {act_space}; this policy in "
                             f"{self.model.action_space}")

    # ------------------------------------------------------------------ evaluation
    @property
    def obs_dim(self) -> int:
        """Observation entries the policy acts on (21 for v0, 24 with the integrator; an
        asymmetric critic's privileged block is not among them), of one observation when it
        sees several stacked."""
        actor = getattr(self.model.policy, "actor_dim", None)
        if actor is not None:
            return int(actor)
        return int(self.model.observation_space.shape[0]) // getattr(self, "frame_stack", 1)

    # ------------------------------------------------------------------ memory
    @property
    def memory_names(self) -> list[str]:
        """Names of the memory entries: ``<observation>[t-j]``, oldest first."""
        from airship_gym.envs.station_keeping import observation_layout

        kw = observation_kwargs(self)
        names = observation_layout(kw.get("integrator", False),
                                   kw.get("observe_actuators", False),
                                   kw.get("observe_disturbance", False))[0]
        return [f"{n}[t-{j}]" for j in range(self.frame_stack - 1, 0, -1) for n in names]

    def reset(self) -> None:
        """Start an episode: zero the older frames (as ``VecFrameStack`` does)."""
        self._frames = np.zeros(self.memory_size)

    def get_memory(self) -> np.ndarray:
        """The older normalized frames, oldest first, a float64 copy: ``(memory_size,)``, or
        ``(N, memory_size)`` after a batch."""
        return self._frames.copy()

    def set_memory(self, memory) -> None:
        """Set the older frames (``(memory_size,)`` or ``(N, memory_size)``, finite)."""
        self._frames = check_memory(memory, self.memory_size, batch=True)

    def _stacked(self, z: np.ndarray) -> np.ndarray:
        """``[memory, z]`` for normalized observations ``z`` (N, obs_dim), float32."""
        if self.frame_stack == 1:
            return z
        m = self._frames
        if m.ndim == 1:
            m = np.broadcast_to(m, (z.shape[0], m.size))
        elif m.shape[0] != z.shape[0]:
            raise ValueError(f"memory holds {m.shape[0]} rows, the observation {z.shape[0]}: "
                             "call reset() or set_memory() first")
        return np.concatenate([m.astype(np.float32), z], axis=1)

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """The observation as the network sees it (float32).

        A longer observation is cut to the first :attr:`obs_dim` entries: the ``v1``
        observation is ``v0``'s with the integrator appended, so a ``v0`` policy flies in an
        env that observes the integrator. A shorter one raises ``ValueError``.
        """
        obs = np.asarray(obs, dtype=np.float64)
        n = self.obs_dim
        if obs.shape[-1] != n:
            if obs.shape[-1] < n:
                raise ValueError(f"obs has {obs.shape[-1]} entries; this policy needs {n} "
                                 "(build the env with integrator=True, or StationKeeping-v1)")
            obs = obs[..., :n]
        if self.obs_mean is None:
            return obs.astype(np.float32)
        z = self.normalize_unclipped(obs)
        return np.clip(z, -self.clip_obs, self.clip_obs).astype(np.float32)

    def normalizer_scale(self) -> np.ndarray:
        """``1 / sqrt(var + epsilon)`` per entry (``VecNormalize.normalize_obs``'s factor; ones
        without a normaliser): the derivative of the normalized observation while unclipped."""
        if self.obs_mean is None:
            return np.ones(self.obs_dim)
        return 1.0 / np.sqrt(self.obs_var + self.epsilon)

    def normalize_unclipped(self, obs: np.ndarray) -> np.ndarray:
        """``(obs - mean) / sqrt(var + epsilon)`` in float64, before the clip to
        ``+/-clip_obs`` (the first :attr:`obs_dim` entries; the observation itself without a
        normaliser): an entry at or beyond ``clip_obs`` is one the network sees clipped."""
        obs = np.asarray(obs, dtype=np.float64)[..., :self.obs_dim]
        if self.obs_mean is None:
            return obs
        # divided, as VecNormalize.normalize_obs does (not times the reciprocal: the same bits)
        return (obs - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon)

    def torch_mean(self, obs_norm):
        """Differentiable Gaussian mean for a normalized observation tensor (N, 21)."""
        return self.model.policy.get_distribution(obs_norm).distribution.mean

    def clipped_inputs(self, obs: np.ndarray) -> np.ndarray:
        """The indices of the observation entries the normaliser clips (at or beyond
        ``clip_obs`` once normalized; none without a normaliser)."""
        if self.obs_mean is None:
            return np.zeros(0, dtype=np.int64)
        return np.flatnonzero(np.abs(self.normalize_unclipped(obs)) >= self.clip_obs)

    def jacobians(self, obs: np.ndarray, memory=None):
        """``(Pi_o, Pi_m, G_o, G_m)`` at one observation and memory, by autograd (the network
        is float32, where central differences of 1e-6 are below its resolution): the
        derivatives of the action (7 x obs, 7 x memory_size) and of the next memory, with the
        normaliser's scaling, its clip of the observation and the clip of the action (the rows
        of a clipped action are zero). The memory is the older normalized frames, oldest first
        (none without stacked frames): each frame takes the place of the one before it, the
        newest normalized observation the last. The closed-loop check's linearization
        interface (:class:`agents.controllers.base.Linearizable`)."""
        import torch

        o = np.asarray(obs, dtype=np.float64)
        # the policy reads the first n entries (a v0 policy in an env that observes more)
        n, k = self.obs_dim, self.frame_stack
        nm = (k - 1) * n
        on = o[:n]
        if self.obs_mean is not None:
            inside = (np.abs(self.normalize_unclipped(on)) < self.clip_obs).astype(np.float64)
        else:
            inside = np.ones(n)
        m = np.zeros(0) if nm == 0 else np.asarray(memory, dtype=np.float32).reshape(nm)
        x = np.concatenate([m.astype(np.float32), self.normalize(on)])
        xt = torch.as_tensor(x).reshape(1, -1)
        J = torch.autograd.functional.jacobian(lambda t: self.torch_mean(t)[0], xt)
        J = J.reshape(-1, k * n).double().numpy()
        with torch.no_grad():
            a_raw = self.torch_mean(xt)[0].double().numpy()
        d_new = self.normalizer_scale() * inside  # d normalize(o) / d o
        Pi_o = np.zeros((J.shape[0], o.size))
        Pi_o[:, :n] = J[:, nm:] * d_new[None, :]
        Pi_m = J[:, :nm].copy()
        clipped = np.abs(a_raw) >= 1.0  # clipped outputs do not move
        Pi_o[clipped, :] = 0.0
        Pi_m[clipped, :] = 0.0
        G_o = np.zeros((nm, o.size))
        if nm:
            G_o[nm - n + np.arange(n), np.arange(n)] = d_new
        G_m = np.eye(nm, k=n)
        return Pi_o, Pi_m, G_o, G_m

    def _mean(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        """Gaussian means (N, 7), normalized observations (N, obs_dim), single or batch."""
        obs = np.asarray(obs)
        single = obs.ndim == 1
        z = self.normalize(obs.reshape(1, -1) if single else obs)
        if single and self._frames.ndim == 2:
            raise ValueError(f"memory holds {self._frames.shape[0]} rows, the observation is "
                             "a single one: call reset() or set_memory() first")
        x = self._torch.as_tensor(self._stacked(z))
        with self._torch.no_grad():
            a = self.torch_mean(x).cpu().numpy().astype(np.float64)
        return a, z, single

    def act_unclipped(self, obs: np.ndarray) -> np.ndarray:
        """The Gaussian mean before clipping to [-1, 1] (at the current memory, not
        advancing it)."""
        a, _, single = self._mean(obs)
        return a[0] if single else a

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Normalized action(s) for ``obs``; with stacked frames it advances the memory."""
        a, z, single = self._mean(obs)
        if self.frame_stack > 1:
            m = self._stacked(z)[:, z.shape[1]:].astype(np.float64)
            self._frames = m[0] if single else m
        return np.clip(a[0] if single else a, -1.0, 1.0)
