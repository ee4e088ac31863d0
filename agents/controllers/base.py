"""The interface every station-keeping controller of ``agents`` offers, and what all of them
share.

A controller acts on a batch of observations and keeps whatever memory it needs between steps
of an episode. The evaluation loop (:func:`agents.evaluation.episodes.run_episodes`), the
rollouts and the closed-loop check (:mod:`agents.closed_loop.check`) call only what is declared
here.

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

**The linearization interface** of the closed-loop check (:class:`Linearizable`): a controller
that can tell the derivatives of its law offers ``jacobians(obs, memory)``; one that can tell
its command before the clip to [-1, 1] offers ``act_unclipped(obs)``. The check uses the first
if there is one, else central differences (of ``act_unclipped`` when there is one).

**Saving and loading**: a controller is made by name or from a folder
(:func:`agents.controllers.registry.load_policy`); a PPO policy loads from its run folder
(:meth:`agents.controllers.ppo.policy.PPOPolicy.load`, the format read in one place,
:mod:`agents.controllers.ppo.run`), which training writes; the LQR family and the MPC are
designed from the model when made, with nothing to save.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["Controller", "ConstantPolicy", "Linearizable", "Memoryless", "Policy",
           "check_memory", "observation_kwargs"]


@runtime_checkable
class Controller(Protocol):
    """A station-keeping controller.

    Attributes
    ----------
    name : str
        Public name, used in tables and reports.
    privileged : bool, optional
        True for an oracle: :meth:`act` then takes ``truth=`` (the true state, mean wind,
        airship and station of every episode), which the evaluation loop supplies. Absent or
        False: the controller sees the env's observation only.
    env_kwargs : dict, optional
        Env keyword arguments the controller was built for (what it observes).
    """

    name: str

    def act(self, obs: np.ndarray, **kwargs: Any) -> np.ndarray:
        """Normalized actions (n, 7) in [-1, 1] for observations (n, obs_dim)."""

    def reset(self) -> None:
        """Start of new episodes: forget the memory."""

    def get_memory(self) -> np.ndarray:
        """The memory as a vector (empty for a memoryless controller)."""

    def set_memory(self, memory) -> None:
        """Set the memory from :meth:`get_memory`'s vector."""


@runtime_checkable
class Linearizable(Protocol):
    """A controller that gives the closed-loop check the derivatives of its law at ``(o, m)``
    (e.g. by autograd, where finite differences of a float32 network are below its
    resolution)."""

    def jacobians(self, obs: np.ndarray, memory=None) -> tuple[np.ndarray, np.ndarray,
                                                               np.ndarray, np.ndarray]:
        """``(Pi_o, Pi_m, G_o, G_m)`` at one observation ``obs`` (float64) and memory
        ``memory``: the derivatives of the action (7 x obs, 7 x n_m) and of the next memory
        (n_m x obs, n_m x n_m), the rows of clipped actions zero."""

    def clipped_inputs(self, obs: np.ndarray) -> np.ndarray:
        """The indices of the entries of ``obs`` the controller sees clipped (their columns of
        ``Pi_o`` are zero: the closed-loop check reports them)."""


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
