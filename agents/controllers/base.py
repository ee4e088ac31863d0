"""The interface every station-keeping controller of ``agents`` offers.

A controller acts on a batch of observations and keeps whatever memory it needs between steps
of an episode. The evaluation loop (:func:`agents.eval_lib.run_episodes`), the rollouts and
the closed-loop check call only what is declared here.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["Controller"]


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
