"""Sampling of a station-keeping episode: wind, initial state and (optionally) parameters.

One function, :func:`sample_episode`, used by the single and the vector environment alike, so
that sub-environment ``i`` of a vector environment seeded ``s`` starts exactly like a single
environment seeded ``s + i``. It always draws the same count of random numbers from the
generator it is given (options override the drawn values, they do not skip draws), so a
sequence of episodes does not depend on which of them had options.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..dynamics import AirshipModel, core
from ..dynamics import layout as L
from ..dynamics.draws import parameter_vector
from ..dynamics.layout import MAX_STRIPS, N_FINS
from ..parameters.airship import AirshipParams
from ..parameters.uncertainty import ParameterDistribution
from ..simulation.wind import (
    Gust,
    GustDistribution,
    _handbook_coefficients,
    gusts_from_spec,
    turbulence_from_spec,
)
from ..util.validation import (
    InputTypeError,
    check_array,
    check_bool,
    check_choice,
    check_mapping,
    check_pair,
    check_real,
    describe,
    named,
)

__all__ = ["CONTROL_PERIOD", "WIND_DISTRIBUTIONS", "ENVELOPE_FRACTION", "Envelope", "Episode",
           "EpisodeConfig", "CheckedOptions", "check_options", "holdable_vertical_wind_bound",
           "holdable_wind_bound", "sample_episode", "episode_model", "episode_parameter_vector"]

OPTION_KEYS = ("wind_ned", "initial_state", "params", "turbulence", "gusts")
#: The station-keeping env's default control period, s (one step; its episodes' turbulence is
#: discretized at it).
CONTROL_PERIOD = 0.1
_OPTION_KEYS = set(OPTION_KEYS)
#: Share of the thrust-equals-drag bounds an episode's winds may reach (the true envelope, with
#: fins, attitude and trim margins, lies below the bounds).
ENVELOPE_FRACTION = 0.9
#: Largest speed (m/s, inertial and relative to the air) and body rate (rad/s) of a start. The
#: compiled step (RK4, substeps of at most 0.05 s) gives finite, plausible first steps up to
#: 150 m/s and 50 rad/s (measured from rest in calm air), but a start 200 m/s sideways, or
#: turning at 100 rad/s, blows the state up to 1e19 within one step, unflagged.
START_SPEED = 100.0
START_RATE = 20.0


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


def holdable_vertical_wind_bound(params: AirshipParams) -> float:
    """Upper bound (m/s) of the vertical wind the engines can hold: full thrust of both engines
    vectored vertically equals the hull's cross-flow drag,
    ``2 T_max sin(mu) = 0.5 rho (eta C_dc) (pi L D / 4) w^2``.

    ``pi L D / 4`` is the spheroid's planform area (the integral of its local diameter along the
    hull, the strip integral of the model's cross-flow drag), ``mu`` the largest vectoring
    angle towards the vertical (90 deg for the AS800, up or down), capped at 90 deg. The fins
    add drag, so the true bound is lower; 2.65 m/s for the AS800. Never above
    :func:`holdable_wind_bound` (an airship without cross-flow drag is held to that).
    """
    reach = max(min(params.vectoring_max, math.pi / 2), min(-params.vectoring_min, math.pi / 2))
    thrust = 2.0 * params.thrust_max * max(math.sin(reach), 0.0)
    q = 0.5 * params.rho * params.eta_Cdc * math.pi * params.length * params.diameter / 4.0
    bound = math.sqrt(thrust / q) if q > 0 else math.inf
    return min(bound, holdable_wind_bound(params))


@dataclass(frozen=True)
class Envelope:
    """What a reset accepts: the winds the airship can hold and the starts the env can fly.

    Build it with :meth:`of`. A mean wind (drawn or given) must have a horizontal speed of at
    most :attr:`wind_horizontal` and a vertical one of at most :attr:`wind_vertical`; a gust
    likewise (its peak vector), a turbulence at most ``wind_horizontal / 3`` per axis (its
    3-sigma excursions stay within the bound). A start must lie inside the termination limits
    (distance below ``max_distance``, roll and pitch below ``max_angle``: the episode would
    end before its first step) with a speed and airspeed of at most :data:`START_SPEED`
    (100 m/s) and body rates of at most :data:`START_RATE` (20 rad/s), inside the range the
    compiled step flies without blowing up.

    Attributes
    ----------
    wind_horizontal, wind_vertical : float
        ``ENVELOPE_FRACTION`` (0.9) of :func:`holdable_wind_bound` and
        :func:`holdable_vertical_wind_bound`, m/s (13.3 and 2.39 for the AS800).
    max_distance : float
        Termination distance, m.
    max_angle : float
        Termination roll and pitch, rad.
    """

    wind_horizontal: float
    wind_vertical: float
    max_distance: float = math.inf
    max_angle: float = math.pi / 2

    @classmethod
    def of(cls, params: AirshipParams, max_distance: float = math.inf,
           max_angle: float = math.pi / 2) -> Envelope:
        """The envelope of the airship ``params`` with the env's termination limits."""
        return cls(ENVELOPE_FRACTION * holdable_wind_bound(params),
                   ENVELOPE_FRACTION * holdable_vertical_wind_bound(params),
                   float(max_distance), float(max_angle))

    @property
    def turbulence_sigma(self) -> float:
        """Largest turbulence intensity (sigma, per axis) accepted, m/s."""
        return self.wind_horizontal / 3.0

    def check_wind(self, wind: np.ndarray, name: str) -> None:
        """Raise ``ValueError`` naming ``name`` if the wind vector (3,) leaves the envelope."""
        h = math.hypot(wind[0], wind[1])
        if h > self.wind_horizontal:
            raise ValueError(f"{name} = {_vec(wind)} m/s has a horizontal speed of {h:.3g} m/s, "
                             f"above the holdable envelope of this airship "
                             f"({self.wind_horizontal:.3g} m/s = {ENVELOPE_FRACTION:g} x the "
                             "thrust-equals-drag bound): no policy can hold the station there")
        if abs(wind[2]) > self.wind_vertical:
            raise ValueError(f"{name} = {_vec(wind)} m/s has a vertical speed of "
                             f"{abs(wind[2]):.3g} m/s, above the holdable vertical wind of this "
                             f"airship ({self.wind_vertical:.3g} m/s = {ENVELOPE_FRACTION:g} x "
                             "the bound of vectored thrust against cross-flow drag)")

    def check_gust(self, gust, name: str) -> None:
        """Raise ``ValueError`` if a :class:`Gust` (its peak) or a
        :class:`GustDistribution` (its largest) leaves the envelope."""
        if isinstance(gust, Gust):
            self.check_wind(gust.amplitude * np.asarray(gust.direction_ned), f"{name} (peak)")
        elif isinstance(gust, GustDistribution):
            top = gust.amplitude[1]
            self.check_wind(np.array([top, 0.0, 0.0]), f"{name} (largest amplitude)")
            self.check_wind(np.array([0.0, 0.0, top * gust.vertical_fraction]),
                            f"{name} (largest vertical part)")

    def check_turbulence(self, turbulence, name: str) -> None:
        """Raise ``ValueError`` if a turbulence model's intensity exceeds
        :attr:`turbulence_sigma`."""
        if turbulence is None:
            return
        sigma = float(np.max(turbulence.sigma))
        if sigma > self.turbulence_sigma:
            raise ValueError(f"{name} has an intensity of {sigma:.3g} m/s (largest sigma), above "
                             f"a third of the holdable wind ({self.turbulence_sigma:.3g} m/s): "
                             "its gusts would leave the envelope")

    def check_state(self, state: np.ndarray, name: str, station=(0.0, 0.0, 0.0),
                    wind: np.ndarray | None = None) -> None:
        """Raise ``ValueError`` naming ``name`` if the start ``state`` (12,) is terminal or too
        fast (its airspeed checked when the ``wind`` is known)."""
        d = math.dist(state[:3], tuple(station))
        if d >= self.max_distance:
            raise ValueError(f"{name} starts {d:.4g} m from the station, at or beyond "
                             f"max_distance ({self.max_distance:g} m): the episode would end "
                             "before its first step")
        for i, angle in ((3, "roll"), (4, "pitch")):
            if abs(state[i]) >= self.max_angle:
                raise ValueError(f"{name} starts with a {angle} of "
                                 f"{math.degrees(state[i]):.4g} deg, at or beyond max_angle_deg "
                                 f"({math.degrees(self.max_angle):.4g} deg)")
        speed = math.sqrt(float(state[6:9] @ state[6:9]))
        if speed > START_SPEED:
            raise ValueError(f"{name} starts at {speed:.4g} m/s, above the {START_SPEED:g} m/s "
                             "a start may have")
        rate = math.sqrt(float(state[9:12] @ state[9:12]))
        if rate > START_RATE:
            raise ValueError(f"{name} starts turning at {rate:.4g} rad/s, above the "
                             f"{START_RATE:g} rad/s a start may have")
        if wind is not None:
            S = np.array(core.dcm_ned_to_body(state[3], state[4], state[5])).reshape(3, 3)
            air = float(np.linalg.norm(state[6:9] - S @ wind))
            if air > START_SPEED:
                raise ValueError(f"{name} starts at an airspeed of {air:.4g} m/s in its wind, "
                                 f"above the {START_SPEED:g} m/s a start may have")


def _vec(v) -> str:
    return "[" + ", ".join(f"{float(x):.4g}" for x in v) + "]"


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
        Whether to draw the airship per episode from ``parameters``.
    heaviness_range, a_z_range : tuple of float or None
        Uniform ranges of the heaviness ``(m - m_B) / m_B`` and of the CG offset ``a_z`` (m)
        when ``randomize`` is set; None keeps the data file's ranges.
    parameters : ParameterDistribution or None
        The distribution of the airship (built by the environment from the data file and the
        ranges above); None without randomization.
    turbulence : None, float or dict
        Dryden turbulence of each episode's mean wind
        (:func:`airship_gym.simulation.wind.turbulence_from_spec`): None, a scale on the handbook
        intensities, or the keyword arguments of
        :class:`~airship_gym.simulation.wind.DrydenTurbulence`.
    gusts : None, Gust or GustDistribution
        A fixed gust in every episode, or one drawn per episode.
    dt : float
        Control period, s (the turbulence is discretized at it).
    uncertainty_scale : float
        In [0, 1]: shrinks the parameter ranges about the env's airship, and scales a
        numeric turbulence spec and the gust amplitudes (1: as configured; a curriculum
        raises it from 0, :meth:`StationKeepingEnv.set_uncertainty_scale`).
    actuator_limits : str or None
        The env's named actuator-limit variant
        (:meth:`~airship_gym.parameters.AirshipParams.with_actuator_limits`), applied by
        :func:`check_options` to the airship of a ``params`` reset option as well; None (the
        default) leaves every airship's own limits.
    """

    wind_max: float = 5.0
    wind_distribution: str = "speed"
    wind_vertical_max: float = 0.5
    offset_horizontal: float = 10.0
    offset_vertical: float = 3.0
    drift_probability: float = 0.5
    randomize: bool = False
    heaviness_range: tuple | None = None
    a_z_range: tuple | None = None
    parameters: ParameterDistribution | None = None
    turbulence: object = None
    gusts: object = None
    dt: float = CONTROL_PERIOD
    uncertainty_scale: float = 1.0
    actuator_limits: str | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name in ("wind_max", "wind_vertical_max", "offset_horizontal", "offset_vertical"):
            set_(self, name, check_real(getattr(self, name), name, low=0.0))
        check_choice(self.wind_distribution, "wind_distribution", WIND_DISTRIBUTIONS)
        set_(self, "drift_probability", check_real(self.drift_probability, "drift_probability",
                                                   low=0.0, high=1.0))
        set_(self, "randomize", check_bool(self.randomize, "randomize"))
        set_(self, "dt", check_real(self.dt, "dt", low=0.0, low_open=True))
        for name in ("heaviness_range", "a_z_range"):
            r = getattr(self, name)
            if r is None:
                continue
            if not self.randomize:
                raise ValueError(f"{name} = {describe(r)} needs randomize=True (it is the "
                                 "range the airship is drawn from)")
            set_(self, name, check_pair(r, name, low=-1.0 if name == "heaviness_range" else None,
                                        low_open=True))
        if self.parameters is not None and not isinstance(self.parameters,
                                                          ParameterDistribution):
            raise InputTypeError(f"parameters must be a ParameterDistribution or None, got "
                                 f"{describe(self.parameters)}")
        u = self.uncertainty_scale
        if isinstance(u, bool) or not isinstance(u, (int, float, np.integer, np.floating)) \
                or not (0.0 <= float(u) <= 1.0):
            raise ValueError(f"uncertainty_scale must be a number in [0, 1], got {u!r}")
        with named("gusts"):
            set_(self, "gusts", gusts_from_spec(self.gusts))
        with named("turbulence"):
            turbulence_from_spec(self.turbulence, (1.0, 0.0, 0.0))  # validates the spec
        if self.randomize and self.parameters is None:
            raise ValueError("randomize=True needs a parameter distribution")
        if self.actuator_limits is not None:  # validates the name
            AirshipParams.as800().with_actuator_limits(self.actuator_limits)

    @property
    def n_uniforms(self) -> int:
        """How many uniforms :func:`sample_episode` draws per episode (fixed per config)."""
        n = 8
        if self.randomize:
            n += self.parameters.n_uniforms
        if isinstance(self.gusts, GustDistribution):
            n += GustDistribution.N_UNIFORMS
        return n

    def check_envelope(self, params: AirshipParams | Envelope,
                       max_distance: float = math.inf) -> None:
        """Raise ``ValueError`` if the episodes this config draws can leave the envelope.

        ``wind_max`` above :attr:`Envelope.wind_horizontal` (90 % of
        :func:`holdable_wind_bound`), ``wind_vertical_max`` above
        :attr:`Envelope.wind_vertical`, starting offsets reaching ``max_distance``, a
        turbulence whose intensity at ``wind_max`` exceeds :attr:`Envelope.turbulence_sigma`,
        or gusts beyond the wind bounds. ``params``: the airship, or its :class:`Envelope`.
        """
        env = params if isinstance(params, Envelope) else Envelope.of(params, max_distance)
        if self.wind_max > env.wind_horizontal:
            raise ValueError(f"wind_max = {self.wind_max} m/s is above the holdable envelope "
                             f"of this airship (about {env.wind_horizontal:.1f} m/s): no policy "
                             "can hold the station there")
        if self.wind_vertical_max > env.wind_vertical:
            raise ValueError(f"wind_vertical_max = {self.wind_vertical_max} m/s is above the "
                             f"holdable vertical wind of this airship (about "
                             f"{env.wind_vertical:.2f} m/s: {ENVELOPE_FRACTION:g} x full "
                             "vectored thrust against the hull's cross-flow drag)")
        reach = math.hypot(self.offset_horizontal, self.offset_vertical)
        if reach >= env.max_distance:
            raise ValueError(f"offset_horizontal = {self.offset_horizontal} m and "
                             f"offset_vertical = {self.offset_vertical} m reach {reach:.4g} m, "
                             f"at or beyond max_distance ({env.max_distance:g} m): episodes "
                             "would start terminated")
        with named("turbulence"):
            env.check_turbulence(turbulence_from_spec(self.turbulence, (self.wind_max, 0.0, 0.0)),
                                 f"turbulence at wind_max = {self.wind_max} m/s")
        env.check_gust(self.gusts, "gusts")

class _Deferred:
    """A value built on first use: ``fn(*args)`` (an episode's airship, turbulence or gust,
    which the compiled step does not need)."""

    __slots__ = ("fn", "args")

    def __init__(self, fn, *args) -> None:
        self.fn, self.args = fn, args


class Episode:
    """What :func:`sample_episode` draws.

    Attributes
    ----------
    wind_ned : ndarray (3,)
        Mean wind, NED, m/s (where the air moves to).
    initial_state : ndarray (12,)
        Initial state.
    params : AirshipParams or None
        The episode's airship (drawn, or given by the ``params`` option); None: the env's.
    turbulence : DrydenTurbulence or None
        The episode's turbulence model (about its mean wind).
    turbulence_coefficients : ndarray or None
        Its exact discretization at the env's ``dt`` (what the compiled step runs).
    gust : Gust or None
        The episode's gust.
    gains : ndarray (2,)
        Engine and tail thrust of the episode's airship over those the action map assumes
        (the drawn ``thrust_max`` and ``tail_thrust_max`` over the env's): 1 on the nominal
        airship.
    noise_seed : int
        Seed of the airship's own generator (turbulence and sensor noise).
    parameter_vector : ndarray or None
        The compiled model's parameter vector of a drawn airship
        (:func:`~airship_gym.dynamics.draws.parameter_vector`), or None
        (the env's airship, or one given by the ``params`` option: its model packs it).

    Notes
    -----
    A reset needs only the packed forms (the parameter vector, the turbulence coefficients,
    the packed gust); the drawn :class:`~airship_gym.parameters.airship.AirshipParams`,
    :class:`~airship_gym.simulation.wind.DrydenTurbulence` and
    :class:`~airship_gym.simulation.wind.Gust` are built from the same draws when first read (the
    same objects an eager build gives), which saves most of a randomized reset's time.
    """

    __slots__ = ("wind_ned", "initial_state", "turbulence_coefficients", "gains", "noise_seed",
                 "parameter_vector", "_params", "_turbulence", "_gust", "_packed_gust")

    def __init__(self, wind_ned, initial_state, params=None, turbulence=None,
                 turbulence_coefficients=None, gust=None, gains=None, noise_seed: int = 0,
                 parameter_vector=None, packed_gust=None) -> None:
        set_ = object.__setattr__
        set_(self, "wind_ned", wind_ned)
        set_(self, "initial_state", initial_state)
        set_(self, "_params", params)
        set_(self, "_turbulence", turbulence)
        set_(self, "turbulence_coefficients", turbulence_coefficients)
        set_(self, "_gust", gust)
        set_(self, "gains", np.ones(2) if gains is None else gains)
        set_(self, "noise_seed", noise_seed)
        set_(self, "parameter_vector", parameter_vector)
        if packed_gust is None and isinstance(gust, Gust):
            packed_gust = gust.pack()
        set_(self, "_packed_gust", packed_gust)

    def __setattr__(self, name, value):
        raise AttributeError(f"Episode is read-only (cannot set {name!r})")

    def __reduce__(self):
        return (Episode, (self.wind_ned, self.initial_state, self._params, self._turbulence,
                          self.turbulence_coefficients, self._gust, self.gains, self.noise_seed,
                          self.parameter_vector, self._packed_gust))

    def _resolve(self, name: str):
        v = getattr(self, name)
        if isinstance(v, _Deferred):
            v = v.fn(*v.args)
            object.__setattr__(self, name, v)
        return v

    @property
    def params(self) -> AirshipParams | None:
        return self._resolve("_params")

    @property
    def turbulence(self):
        return self._resolve("_turbulence")

    @property
    def gust(self) -> Gust | None:
        return self._resolve("_gust")

    @property
    def heaviness(self) -> float | None:
        """The drawn airship's heaviness (None when the env's airship holds)."""
        return None if self.params is None else self.params.heaviness

    @property
    def a_z(self) -> float | None:
        """The drawn airship's ``a_z`` (None when the env's airship holds)."""
        return None if self.params is None else self.params.a_z

    @property
    def packed_gust(self) -> np.ndarray | None:
        """The gust packed for the compiled step (GUST_SIZE,), a copy, or None."""
        return None if self._packed_gust is None else self._packed_gust.copy()

    def __repr__(self) -> str:
        return (f"Episode(wind_ned={self.wind_ned.tolist()}, "
                f"initial_state={self.initial_state.tolist()}, params={self.params!r}, "
                f"turbulence={self.turbulence!r}, gust={self.gust!r}, "
                f"gains={self.gains.tolist()}, noise_seed={self.noise_seed})")


class CheckedOptions(dict):
    """Reset options validated by :func:`check_options` (a dict: ``wind_ned`` and
    ``initial_state`` as float64 arrays, ``turbulence`` and ``gusts`` as given, ``params``
    an AirshipParams). :func:`sample_episode` does not check them again."""


def check_options(options, config: EpisodeConfig, envelope: Envelope | None = None,
                  station=(0.0, 0.0, 0.0), base_params: AirshipParams | None = None,
                  name: str = "options", row: int | None = None) -> CheckedOptions:
    """Validate the reset ``options`` of one episode; return them in working form.

    Parameters
    ----------
    options : mapping or None
        The keys of :data:`OPTION_KEYS` (see :func:`sample_episode`).
    config : EpisodeConfig
        The env's configuration (its ``wind_max`` is the worst case of a drawn wind).
    envelope : Envelope, optional
        The env's envelope (of ``base_params``, no termination limits, if omitted). With a
        ``params`` option the winds are checked against that airship's own bounds.
    station : array_like (3,)
        The station, NED, m.
    base_params : AirshipParams, optional
        The env's airship (the AS800 if omitted).
    name : str
        How the messages name the options (``"options"``).
    row : int, optional
        The sub-environment of a vector env: the messages then name
        ``options['wind_ned'][row]`` and the like.

    Raises
    ------
    TypeError, ValueError
        For an unknown key, a value of the wrong type, shape or range, NaN or inf, complex
        values, a wind outside the envelope (:meth:`Envelope.check_wind`), a start that is
        terminal or too fast (:meth:`Envelope.check_state`), a
        turbulence or gust beyond the envelope, or a gust distribution (which belongs in the
        env's ``gusts``). The message names the option.
    """
    if isinstance(options, CheckedOptions):
        return options
    out = CheckedOptions()
    if options is None:
        return out
    check_mapping(options, name)
    unknown = sorted((k for k in options if k not in _OPTION_KEYS), key=str)
    if unknown:
        raise ValueError(f"unknown reset {name} {unknown}; valid: {list(OPTION_KEYS)}")
    base = base_params if base_params is not None else AirshipParams.as800()
    if envelope is None:
        envelope = Envelope.of(base)

    def label(key: str) -> str:
        return f"{name}[{key!r}]" + ("" if row is None else f"[{row}] (sub-environment {row})")

    params = options.get("params")
    if params is not None:
        if not isinstance(params, AirshipParams):
            raise InputTypeError(f"{label('params')} must be an AirshipParams or None, got "
                                 f"{describe(params)}")
        if len(params.fin_angles) != N_FINS or params.n_strips > MAX_STRIPS:
            raise ValueError(f"{label('params')} must have {N_FINS} fins and at most "
                             f"{MAX_STRIPS} strips (the compiled model's layout), got "
                             f"{len(params.fin_angles)} and {params.n_strips}")
        # the env's actuator limits hold for every airship it flies
        params = params.with_actuator_limits(config.actuator_limits)
        out["params"] = params
        envelope = Envelope.of(params, envelope.max_distance, envelope.max_angle)
    wind = None
    if options.get("wind_ned") is not None:
        wind = check_array(options["wind_ned"], label("wind_ned"), (3,)).copy()
        envelope.check_wind(wind, label("wind_ned"))
        out["wind_ned"] = wind
    if options.get("initial_state") is not None:
        x = check_array(options["initial_state"], label("initial_state"), (12,)).copy()
        envelope.check_state(x, label("initial_state"), station, wind)
        out["initial_state"] = x
    if "turbulence" in options or (wind is not None and config.turbulence is not None):
        spec = options["turbulence"] if "turbulence" in options else config.turbulence
        worst = wind if wind is not None else (config.wind_max, 0.0, 0.0)
        what = label("turbulence") if "turbulence" in options else (
            f"the env's turbulence in {label('wind_ned')}")
        with named(what):
            envelope.check_turbulence(turbulence_from_spec(spec, worst), what)
        if "turbulence" in options:
            out["turbulence"] = spec
    if "gusts" in options:
        with named(label("gusts")):
            g = gusts_from_spec(options["gusts"])
        if isinstance(g, GustDistribution):
            raise ValueError(f"{label('gusts')} must be None, a Gust or a dict of Gust's "
                             "arguments (a distribution belongs in the env's `gusts`)")
        envelope.check_gust(g, label("gusts"))
        out["gusts"] = g
    return out


def sample_episode(rng: np.random.Generator, config: EpisodeConfig,
                   station=(0.0, 0.0, 0.0), options: Mapping | None = None,
                   base_params: AirshipParams | None = None,
                   envelope: Envelope | None = None) -> Episode:
    """Draw one episode from ``config`` with ``rng`` (the env's ``np_random``).

    Draws, in this order, one ``rng.random(n)`` call (``n = config.n_uniforms``): wind speed,
    wind direction, vertical wind, offset radius, offset bearing, vertical offset, heading,
    drift flag, then (with randomization) one uniform per parameter of
    ``config.parameters``, then (with random gusts) the gust's uniforms; then one
    ``rng.integers`` for the seed of the airship's own generator. Options replace drawn values;
    they never change how many numbers are drawn, so a sequence of episodes does not depend on
    which of them had options.

    Parameters
    ----------
    rng : numpy.random.Generator
    config : EpisodeConfig
    station : array_like (3,)
        Station point, NED, m; the initial position is station + offset.
    options : mapping, optional
        ``"wind_ned"`` (3,) replaces the drawn mean wind; ``"initial_state"`` (12,) the drawn
        state; ``"params"`` (AirshipParams) the airship (with the config's
        ``actuator_limits`` applied); ``"turbulence"`` and ``"gusts"`` (the
        env's keyword forms) this episode's turbulence and gust. Validated by
        :func:`check_options` (unless they are its :class:`CheckedOptions`) before anything
        is drawn: other keys, bad values and winds or starts outside the ``envelope`` raise.
    base_params : AirshipParams, optional
        The env's airship (thrust gains are relative to it; the AS800 if omitted).
    envelope : Envelope, optional
        What the options may ask for (:meth:`Envelope.of` ``base_params`` if omitted).

    Notes
    -----
    The initial attitude is level (roll = pitch = 0) with a uniform heading, the rates are
    zero, and the velocity is either zero or the mean wind's (``V = S V_w``: drifting, zero
    airspeed).
    """
    if options:
        options = check_options(options, config, envelope, station, base_params)
    z = rng.random(config.n_uniforms)
    noise_seed = int(rng.integers(0, 2**63 - 1))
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
    k = 8
    scale = config.uncertainty_scale
    params = P = None
    if config.randomize:
        m = config.parameters.n_uniforms
        zp = z[k:k + m]
        P = parameter_vector(config.parameters, zp, scale)
        if P is None:
            params = config.parameters.draw(zp, scale)
        else:  # the airship itself is built when first read
            params = _Deferred(config.parameters.draw, zp, scale)
        k += m
    turbulence_spec = config.turbulence
    gusts = config.gusts
    gust = packed_gust = None
    if isinstance(gusts, GustDistribution):
        zg = z[k:k + GustDistribution.N_UNIFORMS]
        if scale == 1.0:
            packed_gust = gusts._draw_packed(zg)
            if packed_gust is not None:
                gust = _Deferred(gusts.draw, zg)
        else:
            gust = gusts.draw(zg)
        k += GustDistribution.N_UNIFORMS
    elif isinstance(gusts, Gust):
        gust = gusts
    if scale != 1.0:
        if gust is not None:
            gust = Gust(gust.amplitude * scale, gust.rise_time, gust.direction_ned,
                        gust.start_time, gust.hold_time)
        if isinstance(turbulence_spec, (int, float)) and not isinstance(turbulence_spec, bool):
            turbulence_spec = turbulence_spec * scale

    state = None
    if options:
        if "wind_ned" in options:
            wind = options["wind_ned"]
        if "initial_state" in options:
            state = options["initial_state"]
        if "params" in options:
            params, P = options["params"], None
        if "turbulence" in options:
            turbulence_spec = options["turbulence"]
        if "gusts" in options:
            gust, packed_gust = options["gusts"], None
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
    turbulence = coefficients = None
    if isinstance(turbulence_spec, numbers.Real):  # the handbook's, scaled (True is 1)
        coefficients = _handbook_coefficients(wind, float(turbulence_spec), config.dt)
        if coefficients is not None:  # the object itself is built when first read
            turbulence = _Deferred(turbulence_from_spec, turbulence_spec, wind)
    elif turbulence_spec is not None:
        turbulence = turbulence_from_spec(turbulence_spec, wind)
        if turbulence is not None:
            coefficients = turbulence.coefficients(config.dt)
    gains = np.ones(2)
    if params is not None:
        base = base_params if base_params is not None else AirshipParams.as800()
        if P is not None:  # the drawn thrusts, as the airship holds them
            thrust, tail = P[L.I_TMAX], P[L.I_TAIL_MAX]
        else:
            thrust, tail = params.thrust_max, params.tail_thrust_max
        gains[0] = thrust / base.thrust_max
        gains[1] = tail / base.tail_thrust_max
    if isinstance(gust, Gust):
        packed_gust = gust.pack()
    return Episode(wind, state, params, turbulence, coefficients, gust, gains, noise_seed,
                   P, packed_gust)


def episode_model(base: AirshipModel, episode: Episode) -> AirshipModel:
    """The model of ``episode``: ``base`` itself, or one of the episode's airship."""
    if episode.params is None or episode.params is base.params:
        return base
    return AirshipModel(episode.params, base.formulation, base.aerodynamics)


def episode_parameter_vector(base: AirshipModel, episode: Episode) -> np.ndarray:
    """The compiled model's parameter vector of ``episode`` (that of :func:`episode_model`):
    the drawn one when the draw packed it, else the model's."""
    if episode.parameter_vector is not None:
        return episode.parameter_vector
    return episode_model(base, episode).P
