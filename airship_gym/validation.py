"""Input checks shared by the model, simulator and environments."""

from __future__ import annotations

import numpy as np

__all__ = ["as_finite_array"]


def as_finite_array(value, name: str, last_dim: int, allow_batch: bool = True) -> np.ndarray:
    """``value`` as a C-contiguous float64 array of shape ``(last_dim,)`` or ``(N, last_dim)``.

    Raises
    ------
    ValueError
        If the shape is wrong or any entry is NaN or infinite; the message names ``name``.
    """
    try:
        arr = np.ascontiguousarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric, got {value!r}") from exc
    ok_shape = arr.shape == (last_dim,) or (allow_batch and arr.ndim == 2
                                            and arr.shape[1] == last_dim and arr.shape[0] > 0)
    if not ok_shape:
        want = f"({last_dim},)" + (f" or (N, {last_dim})" if allow_batch else "")
        raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))
        raise ValueError(f"{name} contains NaN or inf (at index {tuple(bad[0])})")
    return arr
