"""Plotting helpers: lazy matplotlib import (an optional dependency) and atomic PNG writes."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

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
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=path.suffix)
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=dpi)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; give the usual mode
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
    return path
