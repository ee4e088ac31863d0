"""Atomic file writes: every result and checkpoint goes to a temporary file first, then a rename.

A killed process therefore leaves either the previous complete file or the new complete file,
never a truncated one.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import yaml

from airship_gym.util.io import atomic_write, atomic_write_text

__all__ = ["atomic_write", "atomic_write_text", "atomic_write_json", "atomic_write_yaml",
           "append_jsonl"]


def atomic_write_json(path: str | Path, obj: Any) -> Path:
    """Write ``obj`` as indented JSON atomically."""
    return atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=False, default=_default)
                             + "\n")


def atomic_write_yaml(path: str | Path, obj: Any) -> Path:
    """Write ``obj`` as YAML atomically."""
    return atomic_write_text(path, yaml.safe_dump(obj, sort_keys=False))


def append_jsonl(path: str | Path, obj: Any) -> None:
    """Append one JSON line (a single ``write`` of a complete line)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as fh:
        fh.write(json.dumps(obj, default=_default) + "\n")


def _default(o):
    import numpy as np

    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serializable: {type(o).__name__}")
