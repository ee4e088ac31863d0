"""Controllers by name, with string entry points (nothing is imported until it is made)."""

from __future__ import annotations

from importlib import import_module
from typing import Any

__all__ = ["REGISTRY", "make_controller", "register"]

#: name -> ("module:callable", keyword arguments).
REGISTRY: dict[str, tuple[str, dict[str, Any]]] = {
    "mpc": ("agents.controllers.mpc:MPCController", {"variant": "deployable"}),
    "mpc-oracle": ("agents.controllers.mpc:MPCController", {"variant": "oracle"}),
}


def register(name: str, entry_point: str, **kwargs: Any) -> None:
    """Register ``entry_point`` (``"module:callable"``) under ``name``."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"name must be a non-empty string, got {name!r}")
    if not isinstance(entry_point, str) or entry_point.count(":") != 1:
        raise ValueError(f"entry_point must be 'module:callable', got {entry_point!r}")
    REGISTRY[name] = (entry_point, dict(kwargs))


def make_controller(name: str, **kwargs: Any):
    """The controller registered as ``name``, built with its registered keyword arguments
    updated by ``kwargs``.

    Raises
    ------
    ValueError
        For a name that is not registered (the message lists the registered ones).
    """
    if name not in REGISTRY:
        raise ValueError(f"unknown controller {name!r}; registered: {sorted(REGISTRY)}")
    entry, defaults = REGISTRY[name]
    module, attr = entry.split(":")
    return getattr(import_module(module), attr)(**{**defaults, **kwargs})
