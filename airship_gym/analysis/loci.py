"""Pole loci over a wind sweep: the seed paper's Figs. 2-5 and the station-keeping trims.

A *case* fixes the operating point family (hover, 2 m/s airspeed, station keeping) and the
wind direction; :func:`sweep` trims and linearizes the model at each wind speed and names
the modes (:func:`~airship_gym.analysis.modes`). :func:`track` follows each of the twelve
poles from one wind speed to the next (optimal assignment on the distance between
successive eigenvalues), so a mode keeps its zero-wind name as it moves or changes character.

The cases (:data:`CASES`; heading north, wind per unit speed in NED):

==========================  ================================  ===============================
case                        operating point                   wind
==========================  ================================  ===============================
``fig2``                    hover, airspeed 0                 ``u_w > 0``: ``(U, 0, 0)``
``fig3``                    hover, airspeed 0                 from starboard, ``(0, -U, 0)``
``fig4``                    level flight at 2 m/s airspeed    ``u_w > 0``
``fig4_headwind``           level flight at 2 m/s airspeed    ``u_w < 0``: ``(-U, 0, 0)``
``fig5``                    level flight at 2 m/s airspeed    from starboard
``station_headwind``        station keeping, nose into wind   ``(-U, 0, 0)``, to the envelope
``station_crosswind``       station keeping, heading fixed    from starboard, to the envelope
``station_crosswind_free``  station keeping, nose into wind   from starboard
==========================  ================================  ===============================

The paper sweeps a "longitudinal wind" ``u_w`` from 0 to 5 m/s without a sign, and a
"lateral wind (from the right of the airship)"; ``u_w > 0`` (the air moving forward along
the hull) is taken for the former, and the headwind variant is kept as well, since the sign
matters for the "paper" formulation at 2 m/s airspeed (the inertial speed is ``2 + u_w``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..dynamics.model import AirshipModel
from .linearize import linearize
from .modes import Mode, modes, poles
from .trim import (
    TrimResult,
    max_holdable_wind,
    trim_hover,
    trim_level_flight,
    trim_station_keeping,
)

__all__ = ["CASES", "Case", "LocusPoint", "Locus", "Track", "sweep", "track",
           "default_speeds"]

#: Airspeed of the paper's near-hover cases (Sec. IV.B), m/s.
PAPER_AIRSPEED = 2.0
#: The paper's wind range, m/s.
PAPER_WIND_RANGE = (0.0, 5.0)


@dataclass(frozen=True)
class Case:
    """An operating-point family swept over wind speed.

    Attributes
    ----------
    key : str
        Short name, e.g. ``"fig2"``.
    title : str
        Human-readable description.
    direction : str
        ``"longitudinal"`` or ``"lateral"``: the wind axis.
    kind : str
        ``"hover"``, ``"level_flight"`` or ``"station_keeping"``.
    wind_unit : tuple
        Wind per unit speed in NED with the airship heading north (so also in body axes at
        the level trims): ``(1, 0, 0)`` is the paper's ``u_w > 0`` (the air moving forward
        along the hull), ``(-1, 0, 0)`` a headwind, ``(0, -1, 0)`` a wind from starboard.
    paper_figure : int or None
        The paper's figure number.
    fixed_heading : bool
        Station keeping only: hold heading 0 instead of turning into the wind.
    """

    key: str
    title: str
    direction: str
    kind: str
    wind_unit: tuple
    paper_figure: int | None = None
    fixed_heading: bool = False

    def wind(self, speed: float) -> np.ndarray:
        """Wind velocity in NED for ``speed``, m/s."""
        return float(speed) * np.asarray(self.wind_unit, dtype=float)

    def trim(self, model: AirshipModel, speed: float) -> TrimResult:
        """The case's trim at wind ``speed``."""
        w = self.wind(speed)
        if self.kind == "hover":
            return trim_hover(model, w)
        if self.kind == "level_flight":
            return trim_level_flight(model, PAPER_AIRSPEED, 0.0, w)
        return trim_station_keeping(model, w, heading=0.0 if self.fixed_heading else None)

    def envelope(self, model: AirshipModel) -> float:
        """Largest wind of the case (station keeping: :func:`max_holdable_wind`)."""
        if self.kind != "station_keeping":
            return PAPER_WIND_RANGE[1]
        if self.fixed_heading:
            w = np.asarray(self.wind_unit, dtype=float)
            beta = math.degrees(math.atan2(-w[1], -w[0]))  # off the nose, heading 0
            return max_holdable_wind(model, beta)
        return max_holdable_wind(model, 0.0)


_AHEAD, _BEHIND, _STARBOARD = (-1.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, -1.0, 0.0)
CASES = {
    "fig2": Case("fig2", "Hover (airspeed 0), longitudinal wind u_w > 0", "longitudinal",
                 "hover", _BEHIND, 2),
    "fig3": Case("fig3", "Hover (airspeed 0), lateral wind from starboard", "lateral", "hover",
                 _STARBOARD, 3),
    "fig4": Case("fig4", "2 m/s airspeed, longitudinal wind u_w > 0", "longitudinal",
                 "level_flight", _BEHIND, 4),
    "fig4_headwind": Case("fig4_headwind", "2 m/s airspeed, longitudinal wind u_w < 0 "
                          "(headwind)", "longitudinal", "level_flight", _AHEAD, 4),
    "fig5": Case("fig5", "2 m/s airspeed, lateral wind from starboard", "lateral",
                 "level_flight", _STARBOARD, 5),
    "station_headwind": Case("station_headwind", "Station keeping, headwind (nose into wind)",
                             "longitudinal", "station_keeping", _AHEAD),
    "station_crosswind": Case("station_crosswind",
                              "Station keeping, wind from starboard at fixed heading",
                              "lateral", "station_keeping", _STARBOARD, fixed_heading=True),
    "station_crosswind_free": Case("station_crosswind_free",
                                   "Station keeping, wind from starboard, nose into wind",
                                   "lateral", "station_keeping", _STARBOARD),
}


@dataclass
class LocusPoint:
    """Trim, linearization and modes at one wind speed."""

    speed: float
    trim: TrimResult
    A: np.ndarray
    B: np.ndarray
    poles: np.ndarray
    modes: list[Mode]
    one_sided: dict = field(default_factory=dict)


@dataclass
class Track:
    """One pole followed over the sweep.

    Attributes
    ----------
    label : str
        Name of its mode at the first wind speed where it is not neutral (e.g.
        ``"pitch pendulum"``), ``"neutral"`` if it stays at the origin.
    group : str
        ``"longitudinal"`` or ``"lateral"`` (of that mode).
    eigenvalues : ndarray (n_speeds,) complex
    names : list of str
        Its mode's name at each speed (it may change, e.g. a pendulum that turns real).
    upper : bool
        True for a real pole or the upper member of a complex pair (where it first
        oscillates); the lower members mirror them (plots and claims use the upper ones).
    neutral : bool
        True if it stays at the origin over the whole sweep.
    """

    label: str
    group: str
    eigenvalues: np.ndarray
    names: list
    upper: bool
    neutral: bool

    @property
    def wn(self) -> np.ndarray:
        """Natural frequency over the sweep, rad/s."""
        return np.abs(self.eigenvalues)

    @property
    def zeta(self) -> np.ndarray:
        """Damping ratio over the sweep (NaN at the origin)."""
        wn = self.wn
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(wn > 0, -self.eigenvalues.real / np.where(wn > 0, wn, 1.0), np.nan)


@dataclass
class Locus:
    """A swept case for one model: points and tracked poles."""

    case: Case
    formulation: str
    aerodynamics: str
    speeds: np.ndarray
    points: list[LocusPoint]
    tracks: list[Track]

    def track(self, label: str, group: str | None = None) -> Track:
        """The upper track labelled ``label`` (and in ``group``, if given)."""
        for t in self.tracks:
            if t.upper and t.label == label and (group is None or t.group == group):
                return t
        raise KeyError(f"no track labelled {label!r} in {self.case.key} "
                       f"({self.formulation}); labels: "
                       f"{sorted({t.label for t in self.tracks})}")

    def as_dict(self) -> dict:
        """JSON-friendly: trims and named poles at each speed, and the tracks."""
        return {
            "case": self.case.key, "title": self.case.title,
            "paper_figure": self.case.paper_figure, "formulation": self.formulation,
            "aerodynamics": self.aerodynamics, "wind_speeds": self.speeds.tolist(),
            "points": [{"wind_speed": p.speed, "trim": p.trim.as_dict(),
                        "one_sided_B": p.one_sided,
                        "modes": [md.as_dict() for md in p.modes]} for p in self.points],
            "tracks": [{"label": t.label, "group": t.group, "upper": t.upper,
                        "neutral": t.neutral, "re": t.eigenvalues.real.tolist(),
                        "im": t.eigenvalues.imag.tolist(), "names": t.names}
                       for t in self.tracks],
        }


def default_speeds(case: Case, model: AirshipModel, n: int = 21) -> np.ndarray:
    """``n`` wind speeds from 0 to the paper's 5 m/s, or to the envelope for station keeping
    (the last point just inside it, at ``(1 - 1e-6)`` of the limit)."""
    top = case.envelope(model)
    if case.kind == "station_keeping":
        top *= 1.0 - 1e-6
    if top <= 0.0:
        return np.array([0.0])
    return np.linspace(0.0, top, n)


def _mode_of(point_modes: Sequence[Mode], lam: complex) -> Mode:
    """The mode a (possibly lower, conjugate) eigenvalue belongs to."""
    def dist(md: Mode) -> float:
        e = md.eigenvalue
        return min(abs(lam - e), abs(lam - np.conj(e)))
    return min(point_modes, key=dist)


def track(points: Sequence[LocusPoint]) -> list[Track]:
    """Follow every pole across successive points by optimal assignment.

    The cost of continuing pole ``i`` at one speed as pole ``j`` at the next is their
    distance in the complex plane; :func:`scipy.optimize.linear_sum_assignment` minimizes the
    total. Each track is labelled with its mode's name at the first point.
    """
    if not points:
        return []
    lam0 = points[0].poles
    paths = [[complex(l)] for l in lam0]
    for p in points[1:]:
        prev = np.array([path[-1] for path in paths])
        cur = p.poles
        cost = np.abs(prev[:, None] - cur[None, :])
        r, c = linear_sum_assignment(cost)
        for i, j in zip(r, c, strict=True):
            paths[i].append(complex(cur[j]))
    tracks = []
    for path in paths:
        ev = np.array(path)
        mds = [_mode_of(p.modes, l) for p, l in zip(points, ev, strict=True)]
        # Label: the mode's name at the first speed where it is not neutral (the poles at
        # the origin are interchangeable there), else "neutral".
        first = next((md for md in mds if not md.neutral), None)
        label = first.name if first is not None else "neutral"
        group = (first or mds[0]).group
        # Upper member of a pair: positive imaginary part where it first oscillates.
        k = next((i for i, l in enumerate(ev) if abs(l.imag) > 0), 0)
        tracks.append(Track(label, group, ev, [md.name for md in mds], bool(ev[k].imag >= 0),
                            first is None))
    return tracks


def sweep(model: AirshipModel, case: Case | str, speeds=None,
          progress: Callable | None = None) -> Locus:
    """Trim, linearize and name the modes of ``model`` over a wind sweep of ``case``.

    Parameters
    ----------
    model : AirshipModel
    case : Case or str
        One of :data:`CASES` or its key.
    speeds : array_like, optional
        Wind speeds, m/s (default :func:`default_speeds`).
    progress : callable, optional
        Wraps the iterable of speeds (e.g. ``tqdm.tqdm``).

    Returns
    -------
    Locus
    """
    if isinstance(case, str):
        if case not in CASES:
            raise ValueError(f"case must be one of {sorted(CASES)}, got {case!r}")
        case = CASES[case]
    if speeds is None:
        speeds = default_speeds(case, model)
    speeds = np.asarray(speeds, dtype=float)
    if speeds.ndim != 1 or speeds.size == 0 or not np.all(np.isfinite(speeds)) \
            or np.any(speeds < 0):
        raise ValueError(f"speeds must be a non-empty 1-D array of finite speeds >= 0, "
                         f"got {speeds!r}")
    it = progress(speeds) if progress is not None else speeds
    pts = []
    for U in it:
        tr = case.trim(model, float(U))
        A, B, info = linearize(model, tr.state, tr.action, tr.wind_ned, return_info=True)
        pts.append(LocusPoint(float(U), tr, A, B, poles(A), modes(A, params=model.params,
                                                                  state=tr.state),
                              info["one_sided"]))
    return Locus(case, model.formulation, model.aerodynamics, speeds, pts, track(pts))


def relative_change(values: np.ndarray) -> float:
    """``(v[-1] - v[0]) / |v[0]|`` (NaN if ``v[0]`` is 0)."""
    v0 = float(values[0])
    return (float(values[-1]) - v0) / abs(v0) if v0 != 0 else math.nan
