"""Actuators and sensors as built: lags, rate limits, a command delay and sensor noise.

The bare model of the paper applies each command at once and observes the state exactly. A
built airship does neither. With ``actuators`` on, every command channel (in normalized action
units, the engines by propeller speed) follows a first-order lag with a rate limit,

    da/dt = clip((c - a) / tau, -r, r),

solved exactly over each control step for the held command ``c``: while ``|c - a| > r tau``
the actuator slews at the rate ``r``, then it closes exponentially. The airship is driven by
the mean of ``a`` over the step (exact for the forces that are affine in the command; the
engine thrust, quadratic in the speed, takes the mean speed). With ``tau = 0`` and no rate
limit the actuator is the command, and the bare model is recovered to the last bit. With
``command_delay`` on, the command of step ``k`` is applied at step ``k + 1``.

With ``sensor_noise`` on, white Gaussian noise of the standard deviations of
:class:`SensorModel` is added to each observed quantity before it is scaled (position,
inertial velocity, roll and pitch, body rates, air data; the previous command is known
exactly). The time constants, rates and standard deviations are estimates, written with their
reasons in ``airship_gym/data/as800.yaml`` (groups ``actuators`` and ``sensors``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from importlib import resources

import numpy as np
import yaml
from numba import njit

from ..dynamics.layout import N_ACTIONS

__all__ = ["ActuatorModel", "N_NOISE", "SensorModel", "actuator_response"]

#: Noise channels of the observation: position (3), velocity (3), roll and pitch (2), body
#: rates (3), air data (3).
N_NOISE = 14


def _data_group(group: str) -> dict:
    text = resources.files("airship_gym").joinpath("data/as800.yaml").read_text()
    return {k: v["value"] for k, v in yaml.safe_load(text)[group].items()}


def _number(owner: str, name: str, value, strict: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{owner}.{name} must be a real number, got {value!r}")
    v = float(value)
    if math.isnan(v) or v < 0 or (strict and v == 0):
        raise ValueError(f"{owner}.{name} must be {'> 0' if strict else '>= 0'} (inf allowed "
                         f"for a rate), got {value!r}")
    return v


def _coerce_common(cls, spec, name: str):
    """The forms an env argument of ``cls`` shares: ``(True, model)`` for None/False (None),
    True (as built), a ``cls`` or a mapping of fields over the as-built values; ``(False,
    None)`` for anything else."""
    if spec is None or spec is False:
        return True, None
    if spec is True:
        return True, cls.as_built()
    if isinstance(spec, cls):
        return True, spec
    if isinstance(spec, Mapping):
        unknown = set(spec) - {f.name for f in fields(cls)}
        if unknown:
            raise ValueError(f"{name}: unknown fields {sorted(unknown)}; valid: "
                             f"{[f.name for f in fields(cls)]}")
        return True, replace(cls.as_built(), **dict(spec))
    return False, None


@dataclass(frozen=True)
class ActuatorModel:
    """Lags (s) and rate limits of the command channels (physical units per second).

    ``inf`` rate means no rate limit, ``tau = 0`` no lag. :meth:`as_built` reads the data file.
    """

    engine_tau: float = 0.0
    engine_rate: float = math.inf      # fraction of full propeller speed per second
    vectoring_tau: float = 0.0
    vectoring_rate: float = math.inf   # deg/s
    fin_tau: float = 0.0
    fin_rate: float = math.inf         # deg/s
    tail_tau: float = 0.0
    tail_rate: float = math.inf        # fraction of the full tail thrust (either way) per second

    def __post_init__(self) -> None:
        for f in fields(self):
            v = _number("ActuatorModel", f.name, getattr(self, f.name),
                        strict=f.name.endswith("_rate"))
            if f.name.endswith("_tau") and not math.isfinite(v):
                raise ValueError(f"ActuatorModel.{f.name} must be finite, got {v!r}")
            object.__setattr__(self, f.name, v)

    @classmethod
    def as_built(cls) -> ActuatorModel:
        """The estimates of ``as800.yaml`` (group ``actuators``)."""
        return cls(**_data_group("actuators"))

    @property
    def ideal(self) -> bool:
        """True when every channel follows its command at once."""
        return all(getattr(self, f.name) == (0.0 if f.name.endswith("_tau") else math.inf)
                   for f in fields(self))

    @classmethod
    def coerce(cls, spec) -> ActuatorModel | None:
        """The env's ``actuators`` argument: None/False (ideal), True (:meth:`as_built`), a
        mapping of fields (overriding the as-built values) or an ActuatorModel."""
        done, model = _coerce_common(cls, spec, "actuators")
        if done:
            return model
        raise TypeError(f"actuators must be None, a bool, a mapping or an ActuatorModel, got "
                        f"{spec!r}")

    def normalized(self, low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(tau (7,), rate (7,))`` in normalized action units per second for the bounds."""
        tau = np.array([self.engine_tau] * 2 + [self.vectoring_tau] + [self.fin_tau] * 3
                       + [self.tail_tau])
        span = np.asarray(high, dtype=float) - np.asarray(low, dtype=float)
        rate = np.empty(N_ACTIONS)
        # speed fraction 0..1 <-> a -1..1; reversible engines (low < 0): a is the signed
        # speed fraction itself
        rate[0:2] = self.engine_rate * (1.0 if float(low[0]) < 0.0 else 2.0)
        rate[2] = 2.0 * math.radians(self.vectoring_rate) / span[2]
        rate[3:6] = 2.0 * math.radians(self.fin_rate) / span[3:6]
        rate[6] = self.tail_rate                         # thrust fraction -1..1 <-> a -1..1
        return tau, rate


@dataclass(frozen=True)
class SensorModel:
    """Standard deviations of the white observation noise (m, m/s, deg, deg/s, m/s)."""

    position_horizontal: float = 0.0
    position_vertical: float = 0.0
    velocity: float = 0.0
    attitude: float = 0.0
    rates: float = 0.0
    airspeed: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = _number("SensorModel", f.name, getattr(self, f.name))
            if not math.isfinite(v):
                raise ValueError(f"SensorModel.{f.name} must be finite, got {v!r}")
            object.__setattr__(self, f.name, v)

    @classmethod
    def as_built(cls) -> SensorModel:
        """The estimates of ``as800.yaml`` (group ``sensors``)."""
        return cls(**_data_group("sensors"))

    @classmethod
    def coerce(cls, spec) -> SensorModel | None:
        """The env's ``sensor_noise`` argument: None/False (exact), True (:meth:`as_built`), a
        number ``k >= 0`` (as built times ``k``), a mapping of fields or a SensorModel."""
        done, model = _coerce_common(cls, spec, "sensor_noise")
        if done:
            return model
        if isinstance(spec, (int, float, np.integer, np.floating)):
            k = _number("SensorModel", "scale", spec)
            if not math.isfinite(k):
                raise ValueError(f"sensor_noise scale must be finite, got {spec!r}")
            b = cls.as_built()
            return cls(**{f.name: k * getattr(b, f.name) for f in fields(cls)})
        raise TypeError(f"sensor_noise must be None, a bool, a number, a mapping or a "
                        f"SensorModel, got {spec!r}")

    def vector(self) -> np.ndarray:
        """Standard deviations (N_NOISE,) in SI units (m, m/s, rad, rad/s, m/s)."""
        return np.array([self.position_horizontal] * 2 + [self.position_vertical]
                        + [self.velocity] * 3 + [math.radians(self.attitude)] * 2
                        + [math.radians(self.rates)] * 3 + [self.airspeed] * 3)


@njit(cache=True, nogil=True)
def actuator_response(a0, c, tau, rate, dt):
    """Exact response of ``da/dt = clip((c - a) / tau, -rate, rate)`` over ``dt``.

    Returns ``(a1, mean)``: the actuator at the end of the step and its mean over the step.
    ``tau = 0`` is a pure rate limit, ``rate = inf`` a pure lag, both an ideal actuator.
    """
    e0 = c - a0
    if e0 == 0.0 or (tau <= 0.0 and rate == math.inf):
        return c, c
    sgn = 1.0 if e0 > 0.0 else -1.0
    ae0 = abs(e0)
    # slewing phase: |e| shrinks at the rate until it reaches rate * tau
    e_knee = rate * tau
    if ae0 > e_knee:
        t1 = (ae0 - e_knee) / rate
    else:
        t1 = 0.0
    if t1 >= dt:
        a1 = a0 + sgn * rate * dt
        return a1, a0 + sgn * rate * 0.5 * dt
    # mean of the slewing part
    if t1 > 0.0:
        s_lin = t1 * (a0 + sgn * rate * 0.5 * t1)
        e1 = sgn * e_knee
    else:
        s_lin = 0.0
        e1 = e0
    t2 = dt - t1
    if tau <= 0.0:
        return c, (s_lin + t2 * c) / dt
    decay = math.exp(-t2 / tau)
    a1 = c - e1 * decay
    s_exp = t2 * c - e1 * tau * (1.0 - decay)
    return a1, (s_lin + s_exp) / dt
