"""Plotting helpers: lazy matplotlib import (an optional dependency) and atomic PNG writes."""

from __future__ import annotations

from pathlib import Path

from .io import atomic_write

__all__ = ["pyplot", "atomic_savefig"]


def pyplot():
    """``matplotlib.pyplot`` with the headless Agg backend, or an ImportError with a hint."""
    try:
        import matplotlib
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise ImportError("plots need matplotlib: pip install 'airship_gym[plot]'") from exc
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def atomic_savefig(fig, path, dpi: int = 100) -> Path:
    """Save ``fig`` to ``path`` through a temporary file and a rename."""
    return atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi))
