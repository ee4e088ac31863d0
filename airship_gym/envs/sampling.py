"""Sampling of a station-keeping episode: wind, initial state and (optionally) parameters.

One function, :func:`sample_episode`, used by the single and the vector environment alike, so
that sub-environment ``i`` of a vector environment seeded ``s`` starts exactly like a single
environment seeded ``s + i``. It always draws the same count of random numbers from the
generator it is given (options override the drawn values, they do not skip draws), so a
sequence of episodes does not depend on which of them had options.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..dynamics import AirshipModel, core
from ..params import AirshipParams
from ..validation import as_finite_array

__all__ = ["WIND_DISTRIBUTIONS", "Episode", "EpisodeConfig", "holdable_wind_bound",
           "sample_episode", "episode_model"]

_OPTION_KEYS = {"wind_ned", "initial_state"}

#: Distributions of the horizontal wind speed (see :class:`EpisodeConfig`).
WIND_DISTRIBUTIONS = ("speed", "disc")


def holdable_wind_bound(params: AirshipParams) -> float:
    """Upper bound (m/s) of the headwind the engines can hold: full thrust of both engines
    equals the hull's axial drag, ``2 T_max = 0.5 rho Vol^(2/3) C_D0 V^2``.

    The true envelope (trim with fins, attitude and trim margins) is lower, about 13-14 m/s
    for the AS800 against this bound of 14.8 m/s.
    """
    q = 0.5 * params.rho * params.volume ** (2.0 / 3.0) * params.C_D0
    return math.sqrt(2.0 * params.thrust_max / q)


@dataclass(frozen=True)
class EpisodeConfig:
    """Distributions of the episode's random quantities.

    Attributes
    ----------
    wind_max : float
        Largest horizontal wind speed, m/s; direction ~ U(-pi, pi).
    wind_distribution : {"speed", "disc"}
        ``"speed"``: the speed is uniform, ~ U(0, wind_max). ``"disc"``: the horizontal wind
        vector is uniform over the disc of radius ``wind_max``, so the speed has density
        ``2 s / wind_max^2`` (mean ``2/3 wind_max``; the top fifth of the range gets 36 % of
        the episodes instead of 20 %). Both use one random number, so the other draws do not
        change.
    wind_vertical_max : float
        Vertical wind ~ U(-wind_vertical_max, wind_vertical_max), m/s.
    offset_horizontal : float
        Initial horizontal offset from the station, uniform over a disc of this radius, m.
    offset_vertical : float
        Initial vertical offset ~ U(-offset_vertical, offset_vertical), m.
    drift_probability : float
        Probability that the airship starts drifting with the wind (zero airspeed) instead of
        at rest.
    randomize : bool
        Whether to draw heaviness and ``a_z`` per episode.
    heaviness_range, a_z_range : tuple of float
        Uniform ranges of the heaviness ``(m - m_B) / m_B`` and of the CG offset ``a_z`` (m)
        when ``randomize`` is set.
    """

    wind_max: float = 5.0
    wind_distribution: str = "speed"
    wind_vertical_max: float = 0.5
    offset_horizontal: float = 10.0
    offset_vertical: float = 3.0
    drift_probability: float = 0.5
    randomize: bool = False
    heaviness_range: tuple = (-0.05, 0.05)
    a_z_range: tuple = (0.4, 0.8)

    def __post_init__(self) -> None:
        for name in ("wind_max", "wind_vertical_max", "offset_horizontal", "offset_vertical"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float, np.floating, np.integer))
                    and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        if self.wind_distribution not in WIND_DISTRIBUTIONS:
            raise ValueError(f"wind_distribution must be one of {WIND_DISTRIBUTIONS}, got "
                             f"{self.wind_distribution!r}")
        if not (0.0 <= self.drift_probability <= 1.0):
            raise ValueError(f"drift_probability must be in [0, 1], got "
                             f"{self.drift_probability!r}")
        for name in ("heaviness_range", "a_z_range"):
            r = getattr(self, name)
            try:
                lo, hi = (float(v) for v in r)
            except (TypeError, ValueError):
                raise ValueError(f"{name} must be a pair (low, high), got {r!r}") from None
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ValueError(f"{name} must be a finite pair with low <= high, got {r!r}")
        if self.heaviness_range[0] <= -1.0:
            raise ValueError(f"heaviness_range must stay above -1, got {self.heaviness_range!r}")

    def check_envelope(self, params: AirshipParams) -> None:
        """Raise ``ValueError`` if ``wind_max`` exceeds 90 % of :func:`holdable_wind_bound`."""
        bound = 0.9 * holdable_wind_bound(params)
        if self.wind_max > bound:
            raise ValueError(f"wind_max = {self.wind_max} m/s is above the holdable envelope "
                             f"of this airship (about {bound:.1f} m/s): no policy can hold "
                             "the station there")


@dataclass(frozen=True)
class Episode:
    """What :func:`sample_episode` draws.

    Attributes
    ----------
    wind_ned : ndarray (3,)
        Constant wind, NED, m/s (where the air moves to).
    initial_state : ndarray (12,)
        Initial state.
    heaviness, a_z : float or None
        Randomized parameters; ``None`` when randomization is off (the base values hold).
    """

    wind_ned: np.ndarray
    initial_state: np.ndarray
    heaviness: float | None
    a_z: float | None


def sample_episode(rng: np.random.Generator, config: EpisodeConfig,
                   station=(0.0, 0.0, 0.0), options: Mapping | None = None) -> Episode:
    """Draw one episode from ``config`` with ``rng`` (the env's ``np_random``).

    Draws, in this order, from ``rng.random(n)`` (one call, ``n = 8``, or 10 with
    randomization): wind speed, wind direction, vertical wind, offset radius, offset bearing,
    vertical offset, heading, drift flag, then heaviness and ``a_z``.

    Parameters
    ----------
    rng : numpy.random.Generator
    config : EpisodeConfig
    station : array_like (3,)
        Station point, NED, m; the initial position is station + offset.
    options : mapping, optional
        ``"wind_ned"`` (3,) replaces the drawn wind; ``"initial_state"`` (12,) replaces the drawn
        state. Other keys raise ``ValueError``.

    Notes
    -----
    The initial attitude is level (roll = pitch = 0) with a uniform heading, the rates are
    zero, and the velocity is either zero or the wind's (``V = S V_w``: drifting, zero
    airspeed).
    """
    n = 10 if config.randomize else 8
    z = rng.random(n)
    speed = config.wind_max * (z[0] if config.wind_distribution == "speed"
                               else math.sqrt(z[0]))
    direction = math.pi * (2.0 * z[1] - 1.0)
    vertical = config.wind_vertical_max * (2.0 * z[2] - 1.0)
    wind = np.array([speed * math.cos(direction), speed * math.sin(direction), vertical])
    rho = config.offset_horizontal * math.sqrt(z[3])
    bearing = math.pi * (2.0 * z[4] - 1.0)
    dz = config.offset_vertical * (2.0 * z[5] - 1.0)
    psi = math.pi * (2.0 * z[6] - 1.0)
    drift = z[7] < config.drift_probability
    heaviness = a_z = None
    if config.randomize:
        h0, h1 = config.heaviness_range
        a0, a1 = config.a_z_range
        heaviness = h0 + (h1 - h0) * z[8]
        a_z = a0 + (a1 - a0) * z[9]

    state = None
    if options:
        unknown = set(options) - _OPTION_KEYS
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}; valid: "
                             f"{sorted(_OPTION_KEYS)}")
        if options.get("wind_ned") is not None:
            wind = as_finite_array(options["wind_ned"], "options['wind_ned']", 3,
                                   allow_batch=False).copy()
        if options.get("initial_state") is not None:
            state = as_finite_array(options["initial_state"], "options['initial_state']", 12,
                                    allow_batch=False).copy()
    if state is None:
        st = np.asarray(station, dtype=np.float64)
        state = np.zeros(12)
        state[0] = st[0] + rho * math.cos(bearing)
        state[1] = st[1] + rho * math.sin(bearing)
        state[2] = st[2] + dz
        state[5] = psi
        if drift:
            S = core.dcm_ned_to_body(0.0, 0.0, psi)
            for i in range(3):
                state[6 + i] = S[3 * i] * wind[0] + S[3 * i + 1] * wind[1] + S[3 * i + 2] * wind[2]
    return Episode(wind, state, heaviness, a_z)


def episode_model(base: AirshipModel, episode: Episode) -> AirshipModel:
    """The model of ``episode``: ``base`` itself, or a copy with the drawn heaviness and ``a_z``."""
    if episode.heaviness is None:
        return base
    params = base.params.replace(a_z=float(episode.a_z)).with_heaviness(float(episode.heaviness))
    return AirshipModel(params, base.formulation, base.aerodynamics)
