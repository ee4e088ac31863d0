"""One policy interface for PPO, LQR, LQI and trim-hold: ``act(obs) -> action``.

Every policy maps the environment's observation (21,) or a batch (N, 21) to the normalized
action in [-1, 1] of the same leading shape. A policy may keep a memory ``m`` (the LQI's
integrators): then

    a_k = pi(o_k, m_k),   m_{k+1} = g(m_k, o_k)

``act(o_k)`` returns ``a_k`` and advances the memory to ``m_{k+1}``, and both are deterministic
functions of ``(o_k, m_k)`` alone: ``set_memory(m); a = act(o); m1 = get_memory()`` is how the
closed-loop check evaluates ``pi`` and ``g``. ``reset()`` is called at every episode start,
before the first ``act``; it zeroes the memory, and does nothing for a memoryless policy
(``memory_size == 0``). Evaluation and rollouts call ``reset`` when a policy has one, so
third-party policies with ``act`` alone keep working.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["Policy", "PPOPolicy", "ConstantPolicy", "Memoryless", "PRETRAINED", "check_memory",
           "load_policy", "observation_kwargs"]


@runtime_checkable
class Policy(Protocol):
    """What evaluation, rollouts and the closed-loop check need of a controller."""

    name: str
    #: Length of the memory vector (0 for a memoryless policy).
    memory_size: int

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Normalized action(s) in [-1, 1] for observation(s); advances the memory."""

    def reset(self) -> None:
        """Start an episode: zero the memory (a no-op for a memoryless policy)."""

    def get_memory(self) -> np.ndarray:
        """A float64 copy of the memory, shape ``(memory_size,)``."""

    def set_memory(self, memory) -> None:
        """Set the memory (shape ``(memory_size,)``, finite; ``ValueError`` otherwise)."""


def check_memory(memory, size: int, batch: bool = False) -> np.ndarray:
    """``memory`` as a float64 copy, validated.

    Parameters
    ----------
    memory : array_like
        Shape ``(size,)``, or with ``batch`` also ``(N, size)`` (one row per observation of a
        batch); every entry finite.
    size : int
        The policy's ``memory_size``.
    batch : bool
        Whether a ``(N, size)`` memory is allowed.

    Raises
    ------
    ValueError
        If ``memory`` is not numeric, has another shape, or holds NaN or inf.
    """
    try:
        m = np.array(memory, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"memory must be a numeric array of shape ({size},), got "
                         f"{memory!r}") from None
    ok = m.shape == (size,) or (batch and m.ndim == 2 and m.shape[1] == size
                                and m.shape[0] >= 1)
    if not ok:
        allowed = f"({size},)" + (f" or (N, {size})" if batch else "")
        raise ValueError(f"memory must have shape {allowed}, got {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ValueError(f"memory must be finite, got {m!r}")
    return m


class Memoryless:
    """The memory interface of a policy without memory: ``memory_size`` 0, ``reset`` a no-op,
    ``get_memory`` an empty array, ``set_memory`` accepts only an empty one."""

    memory_size: int = 0

    def reset(self) -> None:
        """Nothing to reset."""

    def get_memory(self) -> np.ndarray:
        """An empty float64 array, shape (0,)."""
        return np.zeros(0)

    def set_memory(self, memory) -> None:
        """Accept an empty memory (shape (0,)); raise ``ValueError`` for anything else."""
        check_memory(memory, 0)


#: Names :func:`load_policy` resolves to a shipped PPO policy: name -> (folder under
#: ``agents/pretrained``, the policy's name in reports). ``"pretrained"``, the default, is the
#: robust policy (``v1``: trained on drawn airships in turbulence and gusts with the actuators
#: as built, docs/agents.md), also named ``"robust"``; ``"nominal"`` is the first shipped one
#: (``v0``, trained on the bare model of the nominal airship in constant wind).
PRETRAINED = {"pretrained": ("ppo_robust", "ppo-robust"),
              "robust": ("ppo_robust", "ppo-robust"),
              "nominal": ("ppo_station_keeping", "ppo-nominal")}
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


def _training_env_kwargs(folder: Path, cfg_file: str = "config.yml") -> dict:
    """The ``env_kwargs`` the run in ``folder`` trained with (its ``config.yml``; empty if
    there is none). A file that is not valid YAML, or whose ``env_kwargs`` is not a mapping,
    raises ``ValueError`` naming it."""
    import yaml

    cfg = folder / cfg_file
    if not cfg.exists():
        return {}
    try:
        data = yaml.safe_load(cfg.read_text()) or {}
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise ValueError(f"{cfg}: not a valid config.yml ({type(exc).__name__}); the policy "
                         "is not loaded") from None
    hp = data.get("hyperparams") if isinstance(data, dict) else data
    kwargs = hp.get("env_kwargs") if isinstance(hp, dict) else hp
    if not isinstance(kwargs or {}, dict):
        raise ValueError(f"{cfg}: hyperparams.env_kwargs must be a mapping, got {kwargs!r}; the "
                         "policy is not loaded")
    return dict(kwargs or {})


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

        An rl-zoo3 run folder (``<log>/ppo/<env name>_<id>``, :func:`agents.zoo.zoo_run`)
        loads too: its ``<env name>.zip`` (or ``model_file`` if that is in the folder, e.g.
        ``best_model.zip``) and ``<env name>/vecnormalize.pkl``, and :attr:`env_kwargs` the
        registered keyword arguments of its env id under the run's ``env_kwargs``.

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
            from .zoo import zoo_run

            run = zoo_run(folder, model_file if (folder / model_file).exists() else None)
            if run is not None:
                stats = run.stats.relative_to(folder) if run.stats else stats_file
                policy = cls._load(folder, name, run.model.name, str(stats))
                policy.env_kwargs = run.env_kwargs
                if env is not None:
                    policy.check_env(env)
                return policy
        env_kwargs = _training_env_kwargs(folder)
        policy = cls._load(folder, name, model_file, stats_file)
        policy.env_kwargs = env_kwargs
        if env is not None:
            policy.check_env(env)
        return policy

    @classmethod
    def _load(cls, folder: Path, name, model_file: str, stats_file: str) -> PPOPolicy:
        import pickle
        import zipfile

        from stable_baselines3 import PPO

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
            model = PPO.load(model_path, device="cpu")
        except Exception as exc:  # noqa: BLE001  (SB3 raises whatever its readers raise)
            raise ValueError(f"{model_path}: cannot be loaded as an SB3 PPO model "
                             f"({type(exc).__name__}: {exc})") from None
        try:
            with open(stats_path, "rb") as fh:
                vn = pickle.load(fh)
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


class ConstantPolicy(Memoryless):
    """Always the same normalized action (e.g. engines off: ``[-1, -1, 0, 0, 0, 0, 0]``)."""

    def __init__(self, action, name: str = "constant") -> None:
        self.action = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        if self.action.shape != (7,):
            raise ValueError(f"action must have shape (7,), got {self.action.shape}")
        self.name = name

    def act(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs)
        return self.action.copy() if obs.ndim == 1 else np.tile(self.action, (len(obs), 1))


def observation_kwargs(policy) -> dict:
    """The env keyword arguments that shape what ``policy`` observes: ``observe_actuators``
    and ``observe_disturbance`` True for a policy trained with them, ``integrator`` True (and
    the ``integrator_zone`` of its training run, if it set one) for a policy that acts on more
    entries than the ``v0`` ones and those, nothing for one that acts on the ``v0`` entries
    alone (the LQR, the LQI, ``v0`` policies)."""
    from airship_gym.envs.kernels import N_ACTUATOR_OBS, N_DISTURBANCE
    from airship_gym.envs.observation import OBS_DIM

    trained = getattr(policy, "env_kwargs", None) or {}
    out = {}
    n = OBS_DIM
    if trained.get("observe_actuators") is True:
        out["observe_actuators"] = True
        n += N_ACTUATOR_OBS
    if trained.get("observe_disturbance") is True:
        out["observe_disturbance"] = True
        n += N_DISTURBANCE
    if int(getattr(policy, "obs_dim", OBS_DIM)) <= n:
        return out
    out["integrator"] = True
    if "integrator_zone" in trained:
        out["integrator_zone"] = trained["integrator_zone"]
    return out


def load_policy(spec: str, wind_max: float = 5.0, env=None) -> Policy:
    """A policy from a short spec: ``"lqr"``, ``"lqi"`` (the LQR with integral action),
    ``"trim-hold"``, ``"mpc"`` (the deployable model-predictive controller,
    :class:`agents.controllers.mpc.MPCController`) or ``"mpc-oracle"`` (the oracle MPC, told
    the true state, airship and wind by the evaluation loop), a name of :data:`PRETRAINED`
    (``"pretrained"`` or ``"robust"``: the shipped robust PPO policy, the default;
    ``"nominal"``: the shipped nominal one),
    a path to a run folder holding ``model.zip`` and ``vecnormalize.pkl`` or to an rl-zoo3
    run folder, or the path of a model ``.zip`` in one of them (an rl-zoo3 run's
    ``best_model.zip``), or of a training checkpoint (``<run>/checkpoints/ckpt_<T>.zip``, with
    its own ``vecnormalize_<T>.pkl`` and the run's ``env_kwargs``; named ``<run>@<T>``).

    ``wind_max`` (m/s, finite, >= 0, within the AS800's holdable envelope) is the top of the
    wind range the LQR-family schedules are designed for. ``env``: for PPO policies, the env
    they must fit (see :meth:`PPOPolicy.load`).

    Raises
    ------
    TypeError, ValueError, FileNotFoundError
        For a spec that is not a string or path, an unknown spec, a bad ``wind_max``, or a
        PPO folder that does not load whole (the message names the missing or mismatched
        part).
    """
    import os

    from airship_gym.util.validation import InputTypeError, check_real, describe

    if not isinstance(spec, (str, os.PathLike)):
        raise InputTypeError(f"policy spec must be a string or a path, got {describe(spec)}")
    if isinstance(spec, str) and spec in ("lqr", "lqi", "trim-hold", "trim_hold"):
        from airship_gym import AirshipParams
        from airship_gym.envs.sampling import Envelope

        top = Envelope.of(AirshipParams.as800()).wind_horizontal
        wind_max = check_real(wind_max, "wind_max", low=0.0, high=top)
    if isinstance(spec, str) and spec in ("mpc", "mpc-oracle"):
        from .controllers import make_controller

        return make_controller(spec)
    if spec == "lqr":
        from .lqr import LQRPolicy

        return LQRPolicy.design(wind_max=wind_max)
    if spec == "lqi":
        from .lqr import LQIPolicy

        return LQIPolicy.design(wind_max=wind_max)
    if spec in ("trim-hold", "trim_hold"):
        from .lqr import TrimHoldPolicy

        return TrimHoldPolicy.design(wind_max=wind_max)
    if isinstance(spec, str) and spec in PRETRAINED:
        from importlib import resources

        folder, name = PRETRAINED[spec]
        return PPOPolicy.load(Path(str(resources.files("agents").joinpath(
            f"pretrained/{folder}"))), name=name, env=env)
    path = Path(spec)
    if path.is_dir():
        return PPOPolicy.load(path, name=path.name, env=env)
    if path.is_file() and path.suffix == ".zip":
        step = path.stem[len("ckpt_"):]
        if path.parent.name == "checkpoints" and path.stem.startswith("ckpt_") and step.isdigit():
            # a training checkpoint: its own normalizer, the run folder's env_kwargs
            run = path.parent.parent
            policy = PPOPolicy.load(path.parent, name=f"{run.name}@{int(step)}",
                                    model_file=path.name, stats_file=f"vecnormalize_{step}.pkl")
            policy.env_kwargs = _training_env_kwargs(run)
            if env is not None:
                policy.check_env(env)
            return policy
        return PPOPolicy.load(path.parent, name=path.parent.name, model_file=path.name, env=env)
    raise ValueError(f"unknown policy {str(spec)!r}: use lqr, lqi, trim-hold, mpc, mpc-oracle, "
                     f"{', '.join(PRETRAINED)} or a run folder (no folder {str(path)!r})")
