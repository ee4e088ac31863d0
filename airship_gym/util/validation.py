"""Input checks shared by the parameters, model, simulator, environments and scripts.

One layer for every public entry point: each check takes the value and the name the caller
knows it by (``"wind_max"``, ``"options['wind_ned'][2]"``, ``"--step"``) and returns the value
in its working form, or raises an error whose message names the argument, shows its value and
says what is allowed::

    >>> check_real("0.1", "dt", low=0.0, low_open=True)
    Traceback (most recent call last):
    ...
    airship_gym.util.validation.InputTypeError: dt must be a finite real number > 0, got '0.1' (str)

Rules: booleans are ``True``/``False`` only (``"False"``, ``0`` or ``[False]`` are refused, not
read as truthy); numbers are real (``bool``, ``str`` and ``complex`` are refused, not
converted); arrays have a real dtype (complex refused rather than cast, which would drop the
imaginary part), the expected shape and, unless said otherwise, finite entries.

A wrong *type* raises :class:`InputTypeError`, a subclass of both ``TypeError`` and
``ValueError`` (code that caught ``ValueError`` for any bad input keeps working); a wrong
*value* (range, shape, NaN) raises ``ValueError``.

These checks run where a value enters (constructors, ``reset`` options, parameter files,
script arguments), not in the step loops: an action that is already a float array of the
right shape goes straight to the compiled step, which flags NaN itself.
"""

from __future__ import annotations

import math
import numbers
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np

__all__ = ["InputTypeError", "as_finite_array", "check_array", "check_bool", "check_choice",
           "check_int", "check_mapping", "check_output_dir", "check_pair", "check_real",
           "check_seed", "describe", "is_real", "named"]

_REAL_KINDS = "fiu"


class InputTypeError(TypeError, ValueError):
    """An argument of the wrong type (a ``TypeError``, and a ``ValueError`` for callers that
    catch ``ValueError`` for any bad input)."""


def describe(value, limit: int = 80) -> str:
    """``repr(value)`` shortened to ``limit`` characters, with the type for non-floats."""
    if isinstance(value, np.ndarray):
        text = np.array2string(value, threshold=8, max_line_width=10_000, separator=", ")
        text = f"array({' '.join(text.split())}, dtype={value.dtype})"
    else:
        text = " ".join(repr(value).split("\n"))
    if len(text) > limit:
        text = text[:limit - 3] + "..."
    if isinstance(value, (float, np.ndarray)):
        return text
    return f"{text} ({type(value).__name__})"


class named:
    """Context manager: a ``ValueError``/``TypeError`` raised inside is re-raised with
    ``"<name>: "`` in front of its message, unless the message names ``name`` already.

    Used where an argument is handed to a constructor that names only its own fields
    (``actuators={"fin_rate": 0}`` -> ``"actuators: ActuatorModel.fin_rate must be > 0"``).
    """

    def __init__(self, name: str) -> None:
        self.name = name

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc is None or not isinstance(exc, (TypeError, ValueError)):
            return False
        if self.name in str(exc):
            return False
        cls = exc_type if exc_type in (TypeError, ValueError, InputTypeError) else (
            InputTypeError if isinstance(exc, TypeError) else ValueError)
        raise cls(f"{self.name}: {exc}") from None


# ---------------------------------------------------------------------------- scalars
def check_bool(value, name: str) -> bool:
    """``value`` if it is ``True`` or ``False`` (a Python or NumPy bool); else
    :class:`InputTypeError`."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise InputTypeError(f"{name} must be True or False, got {describe(value)}")


def is_real(value) -> bool:
    """Whether ``value`` is a real number: an int or float (Python or NumPy, or a 0-d real
    array), not a bool."""
    if isinstance(value, (bool, np.bool_)):
        return False
    if isinstance(value, numbers.Real):
        return True
    return isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in _REAL_KINDS


def _interval(low, high, low_open, high_open) -> str:
    if low is None and high is None:
        return ""
    if high is None:
        return f" {'>' if low_open else '>='} {low:g}"
    if low is None:
        return f" {'<' if high_open else '<='} {high:g}"
    return f" in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"


def check_real(value, name: str, *, low: float | None = None, high: float | None = None,
               low_open: bool = False, high_open: bool = False,
               allow_inf: bool = False) -> float:
    """``value`` as a float: a real number (not bool, str or complex), finite unless
    ``allow_inf``, within ``[low, high]`` (open ends with ``low_open``/``high_open``).

    Raises
    ------
    InputTypeError
        If ``value`` is not a real number.
    ValueError
        If it is NaN, infinite (without ``allow_inf``) or out of range.
    """
    finite = "a real number" if allow_inf else "a finite real number"
    allowed = finite + _interval(low, high, low_open, high_open)
    if not is_real(value):
        raise InputTypeError(f"{name} must be {allowed}, got {describe(value)}")
    try:
        x = float(value)
    except OverflowError:  # an int beyond the float range
        raise ValueError(f"{name} must be {allowed}, got {describe(value)}") from None
    if math.isnan(x) or (math.isinf(x) and not allow_inf):
        raise ValueError(f"{name} must be {allowed}, got {describe(value)}")
    if low is not None and (x <= low if low_open else x < low):
        raise ValueError(f"{name} must be {allowed}, got {describe(value)}")
    if high is not None and (x >= high if high_open else x > high):
        raise ValueError(f"{name} must be {allowed}, got {describe(value)}")
    return x


def check_int(value, name: str, *, low: int | None = None, high: int | None = None) -> int:
    """``value`` as an int: an integer (Python or NumPy, not bool; a float is refused even
    when whole) within ``[low, high]``."""
    allowed = "an integer" + _interval(low, high, False, False)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise InputTypeError(f"{name} must be {allowed}, got {describe(value)}")
    v = int(value)
    if (low is not None and v < low) or (high is not None and v > high):
        raise ValueError(f"{name} must be {allowed}, got {describe(value)}")
    return v


def check_seed(value, name: str = "seed") -> int | None:
    """A random seed: None or an integer >= 0."""
    if value is None:
        return None
    return check_int(value, name, low=0)


def check_choice(value, name: str, choices):
    """``value`` if it is one of ``choices`` (compared by equality, any type)."""
    choices = tuple(choices)
    try:
        ok = any(isinstance(value, type(c)) and value == c for c in choices)
    except Exception:  # noqa: BLE001  (objects whose == raises or is ambiguous)
        ok = False
    if not ok:
        raise (InputTypeError if not isinstance(value, str) and all(
            isinstance(c, str) for c in choices) else ValueError)(
            f"{name} must be one of {list(choices)}, got {describe(value)}")
    return value


def check_pair(value, name: str, *, low: float | None = None, high: float | None = None,
               low_open: bool = False) -> tuple[float, float]:
    """A ``(low, high)`` pair of finite real numbers with ``low <= high``, each within the
    bounds given."""
    if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__len__"):
        raise InputTypeError(f"{name} must be a (low, high) pair of numbers, got "
                             f"{describe(value)}")
    if len(value) != 2:
        raise ValueError(f"{name} must be a (low, high) pair, got {describe(value)}")
    lo = check_real(value[0], f"{name}[0]", low=low, high=high, low_open=low_open)
    hi = check_real(value[1], f"{name}[1]", low=low, high=high, low_open=low_open)
    if lo > hi:
        raise ValueError(f"{name} must have low <= high, got {describe(value)}")
    return lo, hi


def check_mapping(value, name: str, allow_none: bool = True) -> Mapping | None:
    """``value`` if it is a mapping (or None with ``allow_none``)."""
    if value is None and allow_none:
        return None
    if not isinstance(value, Mapping):
        raise InputTypeError(f"{name} must be a dict{' or None' if allow_none else ''}, got "
                             f"{describe(value)}")
    return value


# ---------------------------------------------------------------------------- arrays
def _shape_text(shapes) -> str:
    def one(s):
        inner = ", ".join("N" if d is None else str(d) for d in s)
        return f"({inner},)" if len(s) == 1 else f"({inner})"
    return " or ".join(one(s) for s in shapes)


def check_array(value, name: str, shape, *, finite: bool = True) -> np.ndarray:
    """``value`` as a C-contiguous float64 array of one of the allowed shapes.

    Parameters
    ----------
    value : array_like
        Real numbers: an integer or float dtype, or objects that are all real numbers (Python
        integers beyond int64 are read as floats; one beyond the float range is refused).
        Complex values are refused (casting would drop the imaginary part), so are booleans,
        strings and other objects.
    name : str
        The argument's name in the messages.
    shape : tuple or list of tuples
        Allowed shapes; ``None`` stands for any length >= 1, e.g. ``[(3,), (None, 3)]``.
    finite : bool
        Refuse NaN and infinite entries (the message gives the first one's index).

    Raises
    ------
    InputTypeError
        For a value that is not an array of real numbers.
    ValueError
        For another shape or a non-finite entry.
    """
    shapes = [shape] if not shape or not isinstance(shape[0], (tuple, list)) else list(shape)
    if isinstance(value, np.ndarray):
        arr = value
    else:
        if isinstance(value, (str, bytes, Mapping)) or value is None:
            raise InputTypeError(f"{name} must be an array of real numbers of shape "
                                 f"{_shape_text(shapes)}, got {describe(value)}")
        try:
            arr = np.asarray(value)
        except (TypeError, ValueError):  # ragged nesting
            raise ValueError(f"{name} must be an array of real numbers of shape "
                             f"{_shape_text(shapes)}, got {describe(value)}") from None
    if arr.dtype.kind == "O" and arr.size and all(is_real(v) for v in arr.flat):
        # Python integers beyond int64 (and mixes of them with floats) come as objects
        flat = []
        for i, v in enumerate(arr.flat):
            try:
                flat.append(float(v))
            except OverflowError:
                where = ", ".join(str(int(k)) for k in np.unravel_index(i, arr.shape))
                raise ValueError(f"{name} must hold real numbers within the float range "
                                 f"(|x| < 1.8e308), got an integer of {len(str(abs(int(v))))} "
                                 f"digits at index [{where}]: {describe(value)}") from None
        arr = np.array(flat, dtype=np.float64).reshape(arr.shape)
    if arr.dtype.kind not in _REAL_KINDS:
        what = {"c": "complex", "b": "boolean", "U": "string", "S": "bytes"}.get(
            arr.dtype.kind, "non-numeric")
        where = ""
        if arr.dtype.kind == "c":
            nz = np.argwhere(arr.imag != 0)
            where = (f" (imaginary part at index [{', '.join(str(int(i)) for i in nz[0])}])"
                     if len(nz) else " (imaginary parts zero: pass its .real)")
        raise InputTypeError(f"{name} must hold real numbers, got {what} values{where}: "
                             f"{describe(value)}")
    ok = any(arr.ndim == len(s) and all((d is None and n >= 1) or n == d
                                         for n, d in zip(arr.shape, s, strict=True))
             for s in shapes)
    if not ok:
        raise ValueError(f"{name} must have shape {_shape_text(shapes)}, got shape "
                         f"{arr.shape}: {describe(value)}")
    arr = np.ascontiguousarray(arr, dtype=np.float64)
    if finite and not np.isfinite(arr).all():
        bad = np.argwhere(~np.isfinite(arr))[0]
        where = ", ".join(str(int(i)) for i in bad)
        raise ValueError(f"{name} contains NaN or inf (at index [{where}]); it must be "
                         f"finite: {describe(value)}")
    return arr


def as_finite_array(value, name: str, last_dim: int, allow_batch: bool = True) -> np.ndarray:
    """``value`` as a C-contiguous float64 array of shape ``(last_dim,)`` or ``(N, last_dim)``.

    :func:`check_array` with those shapes: real dtypes only (complex refused), every entry
    finite.

    Raises
    ------
    InputTypeError
        If ``value`` is not an array of real numbers.
    ValueError
        If the shape is wrong or any entry is NaN or infinite; the message names ``name``.
    """
    shapes = [(last_dim,), (None, last_dim)] if allow_batch else [(last_dim,)]
    return check_array(value, name, shapes)


# ---------------------------------------------------------------------------- files
def check_output_dir(path, name: str = "--out") -> Path:
    """Make sure results can be written into the folder ``path`` before any work starts.

    Creates the folder (and its parents) if needed, then writes and removes a temporary file
    in it: a folder that cannot be created or written to raises ``ValueError`` naming
    ``name``, so that a long run is not thrown away at its end.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise InputTypeError(f"{name} must be a folder path, got {describe(path)}")
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ValueError(f"{name} {str(p)!r} is a file, not a folder")
    try:
        p.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=p, prefix=".write-check-"):
            pass
    except OSError as exc:
        raise ValueError(f"{name} {str(p)!r}: cannot write there "
                         f"({exc.strerror or type(exc).__name__}); choose another folder"
                         ) from None
    return p
