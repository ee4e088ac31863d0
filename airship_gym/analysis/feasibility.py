"""Trim feasibility of station keeping: is there an equilibrium within the actuator limits, and
if not, by how much does it miss?

A station-keeping case is an airship (:class:`~airship_gym.parameters.AirshipParams`) in a
mean wind. It is *feasible* when the station-keeping trim of :mod:`.trim` (zero ground
velocity at the station, nose into the horizontal wind, roll and pitch within 45 deg) exists
with every actuator inside its limits: its solver from its own starts, then (where those find
none) from pitched starts and by continuation in wind speed, up from calm air and down from a
wind 2 m/s stronger (a heavy airship has nose-up trim branches that level starts miss).
Where it does not, :func:`trim_feasibility` reports what the trim needs beyond the limits,
two ways:

- ``excess``: the trim with every actuator limit widened (thrust to 4 times its maximum both
  ways, vectoring all round, fins to 60 deg, tail motor to 4 times its thrust) that goes
  least beyond the limits: it minimizes ``sum_i (e_i / s_i)^2`` over the trims, ``e_i`` the
  excess over limit ``i`` (thrust below ``thrust_min`` and above ``thrust_max`` per engine,
  the vectoring angle below ``vectoring_min`` and above ``vectoring_max``, the largest fin
  surface deflection above ``fin_max_deflection``, the tail thrust beyond
  ``tail_thrust_max``), ``s_i`` the scale of that actuator (``thrust_max``, 90 deg,
  ``fin_max_deflection``, ``tail_thrust_max``), plus a 1e-6 share of the trim's effort to
  make it unique. Its physical command is ``needed.action``.
- ``alone``: per actuator group (``thrust``, ``vectoring``, ``fins``, ``tail``), the same with
  only that group's limits widened and the others held: the smallest change of that one
  limit that gives a trim (None when widening it alone gives none).

:func:`classify` sorts a case into ``"feasible"`` (within the airship's own limits),
``"reversible_only"`` (feasible only with the ``"reversible"`` actuator-limit variant:
reversible propellers and +/-120 deg of vectoring) and ``"infeasible"`` (neither). Both are
cached per (airship, wind, limits).

Fin surfaces: the elevator, rudder and aileron are mixed onto the four X-tail surfaces and each
surface saturates at ``fin_max_deflection``; the largest surface deflection is
``|elevator| + |rudder| + |aileron|``, which is what is held against the limit.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from ..dynamics.model import AirshipModel
from ..parameters.airship import ACTUATOR_LIMIT_FIELDS, AirshipParams
from ..util.validation import InputTypeError, as_finite_array, describe
from . import trim as _trim
from .trim import TrimResult

__all__ = ["CLASSES", "FEASIBLE", "GROUPS", "INFEASIBLE", "REVERSIBLE_ONLY", "Feasibility",
           "classify", "relaxed_limits", "trim_feasibility"]

FEASIBLE = "feasible"
REVERSIBLE_ONLY = "reversible_only"
INFEASIBLE = "infeasible"
#: The classes of :func:`classify`, best first.
CLASSES = (FEASIBLE, REVERSIBLE_ONLY, INFEASIBLE)
#: Actuator groups and the limits each holds.
GROUPS = {"thrust": ("thrust_min", "thrust_max"), "vectoring": ("vectoring_min", "vectoring_max"),
          "fins": ("fin_max_deflection",), "tail": ("tail_thrust_max",)}
#: Widened limits: thrust and tail thrust this many times their maximum, fins to this angle.
RELAX_FACTOR = 4.0
RELAXED_FIN = math.radians(60.0)
#: A case is feasible when every scaled excess is below this.
EXCESS_TOL = 1e-6
#: Pitch attitudes (rad) of the further starts of a trim the level starts do not find.
_PITCH_STARTS = (-0.7, -0.35, 0.35, 0.7)
#: Largest step (m/s) and the head start above the wind (m/s) of the continuation in speed.
_SPEED_STEP = 0.1
_SPEED_ABOVE = 2.0
#: Effort weight in the least-excess objective (makes the redundant actuators unique).
_EFFORT_WEIGHT = 1e-6


@dataclass(frozen=True, eq=False)
class Feasibility:
    """Whether a station-keeping trim exists within actuator limits, and what it misses by.

    Attributes
    ----------
    feasible : bool
        A trim exists with every actuator inside ``limits``.
    wind_ned : tuple of float
        The mean wind, NED, m/s.
    limits : dict
        The limits checked (:data:`~airship_gym.parameters.airship.ACTUATOR_LIMIT_FIELDS`, N
        and rad) and ``name`` (the variant's name, or None for the airship's own).
    trim : TrimResult or None
        The trim within the limits (None when infeasible).
    needed : TrimResult or None
        The trim with all limits widened that goes least beyond them (the trim itself when
        feasible; None if there is none even with the widened limits).
    excess : dict
        Per limit of ``limits``: how far ``needed`` goes beyond it (N, rad; 0 inside), and
        ``"scaled"``: the largest excess over its actuator's scale.
    alone : dict
        Per group of :data:`GROUPS`: ``{limit: excess}`` of the least-excess trim with only
        that group widened, or None if that gives no trim (all zeros when feasible).
    """

    feasible: bool
    wind_ned: tuple
    limits: dict
    trim: TrimResult | None
    needed: TrimResult | None
    excess: dict
    alone: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        """JSON-friendly summary, angles in degrees."""
        def conv(k, v):
            if v is None:
                return None
            return math.degrees(v) if k.startswith(("vectoring", "fin")) else v

        needed = None
        if self.needed is not None:
            u = self.needed.action
            needed = {"thrust_starboard": float(u[0]), "thrust_port": float(u[1]),
                      "vectoring_deg": math.degrees(u[2]),
                      "fin_deg": math.degrees(abs(u[3]) + abs(u[4]) + abs(u[5])),
                      "tail_thrust": float(u[6]),
                      "pitch_deg": math.degrees(self.needed.state[4]),
                      "roll_deg": math.degrees(self.needed.state[3])}
        return {"feasible": self.feasible, "wind_ned": list(self.wind_ned),
                "limits": {k: conv(k, v) if k != "name" else v for k, v in self.limits.items()},
                "needed": needed,
                "excess": {k: conv(k, v) if k != "scaled" else v
                           for k, v in self.excess.items()},
                "alone": {g: (None if e is None else {k: conv(k, v) for k, v in e.items()})
                          for g, e in self.alone.items()}}


def relaxed_limits(params: AirshipParams, groups=tuple(GROUPS)) -> AirshipParams:
    """``params`` with the limits of ``groups`` widened (see the module docstring)."""
    changes = {}
    t, tt = params.thrust_max, params.tail_thrust_max
    if "thrust" in groups:
        changes.update(thrust_min=-RELAX_FACTOR * t, thrust_max=RELAX_FACTOR * t)
    if "vectoring" in groups:
        changes.update(vectoring_min=-math.pi, vectoring_max=math.pi)
    if "fins" in groups:
        changes.update(fin_max_deflection=max(RELAXED_FIN, params.fin_max_deflection))
    if "tail" in groups:
        changes.update(tail_thrust_max=RELAX_FACTOR * tt)
    return params.replace(**changes)


def _with_limits(params: AirshipParams, limits) -> tuple[AirshipParams, str | None]:
    if limits is None or isinstance(limits, str):
        return params.with_actuator_limits(limits), limits
    if isinstance(limits, Mapping):
        bad = sorted(set(limits) - set(ACTUATOR_LIMIT_FIELDS))
        if bad:
            raise ValueError(f"limits: unknown actuator limits {bad}; valid: "
                             f"{list(ACTUATOR_LIMIT_FIELDS)}")
        return params.replace(**{k: float(v) for k, v in limits.items()}), "custom"
    raise InputTypeError(f"limits must be None, a variant name or a mapping of actuator "
                         f"limits, got {describe(limits)}")


def _excess(p: AirshipParams, u: np.ndarray) -> dict:
    """Excess of command ``u`` (7,) over the limits of ``p``, per limit (N, rad)."""
    thrust = np.array([u[0], u[1]])
    fin = abs(u[3]) + abs(u[4]) + abs(u[5])
    return {"thrust_min": float(np.max(np.maximum(p.thrust_min - thrust, 0.0))),
            "thrust_max": float(np.max(np.maximum(thrust - p.thrust_max, 0.0))),
            "vectoring_min": float(max(p.vectoring_min - u[2], 0.0)),
            "vectoring_max": float(max(u[2] - p.vectoring_max, 0.0)),
            "fin_max_deflection": float(max(fin - p.fin_max_deflection, 0.0)),
            "tail_thrust_max": float(max(abs(u[6]) - p.tail_thrust_max, 0.0))}


def _scales(p: AirshipParams) -> dict:
    return {"thrust_min": p.thrust_max, "thrust_max": p.thrust_max,
            "vectoring_min": math.pi / 2, "vectoring_max": math.pi / 2,
            "fin_max_deflection": p.fin_max_deflection, "tail_thrust_max": p.tail_thrust_max}


def _scaled(p: AirshipParams, e: dict) -> float:
    s = _scales(p)
    return max(e[k] / s[k] for k in e)


def _mirror(z: np.ndarray) -> np.ndarray:
    """The same thrust vector the other way: both thrusts negated, the vectoring angle turned
    by 180 deg (into (-180, 180])."""
    m = z.copy()
    m[2:4] = -z[2:4]
    m[4] = z[4] - math.copysign(math.pi, z[4]) if z[4] != 0.0 else math.pi
    return m


def _least_excess(p: AirshipParams, wind: np.ndarray, groups, starts) -> TrimResult | None:
    """The trim with the limits of ``groups`` widened that goes least beyond those of ``p``,
    from the starts ``starts`` (``[phi, theta, u_0 .. u_6]``, physical; each clipped into the
    widened bounds) and the solver's own guess; None if no start converges to a trim."""
    model = AirshipModel(relaxed_limits(p, groups))
    psi = math.atan2(-wind[1], -wind[0]) if math.hypot(wind[0], wind[1]) > 0 else 0.0
    prob = _trim._station_problem(model, wind, psi, np.zeros(3))
    scales = _scales(p)
    keys = list(scales)
    s = np.array([scales[k] for k in keys])

    def objective(y):
        _, u = prob.split(y)
        e = _excess(p, u)
        v = np.array([e[k] for k in keys]) / s
        return 0.5 * float(v @ v) + _EFFORT_WEIGHT * prob.effort(y)

    cons = {"type": "eq", "fun": prob.g, "jac": lambda y: prob.jac(prob.g, y)}
    bounds = list(zip(prob.lo, prob.hi, strict=True))
    best, best_f = None, math.inf
    for z0 in [*starts, None]:
        y0 = prob.guess() if z0 is None else np.clip(z0 / prob.scale, prob.lo, prob.hi)
        res = minimize(objective, y0, method="SLSQP", bounds=bounds, constraints=[cons],
                       options={"ftol": 1e-14, "maxiter": 400})
        y = np.clip(res.x, prob.lo, prob.hi)
        y = prob.polish(y, (y > prob.lo + 1e-9) & (y < prob.hi - 1e-9))
        if np.linalg.norm(prob.g(y)) < 1e-9 and objective(y) < best_f - 1e-15:
            best, best_f = y, objective(y)
    if best is None:
        return None
    return _trim._result(prob, best, "station_keeping", True,
                         {"least_excess_over": list(groups), "relative_direction_deg": 0.0})


def _station_trim(model: AirshipModel, wind: np.ndarray) -> TrimResult | None:
    """:func:`~.trim.trim_station_keeping` nose into the wind (its solver and starts), or
    None where it finds no trim (without the envelope search its error message runs)."""
    psi = math.atan2(-wind[1], -wind[0]) if math.hypot(wind[0], wind[1]) > 0 else 0.0
    prob = _trim._station_problem(model, wind, psi, np.zeros(3))
    y, notes = _trim._solve(prob, [prob.guess(), np.zeros(prob.n_att + 7)])
    if y is None:  # more starts: the guess pitched (a heavy airship has nose-up trim
        starts = []  # branches up to the 45 deg attitude limit that level starts miss)
        for theta in _PITCH_STARTS:
            y0 = prob.guess()
            y0[1] = theta
            starts.append(y0)
        y, more = _trim._solve(prob, starts)
        notes += "; pitched starts: " + more
    if y is None:  # continuation in wind speed, up from calm air and down from a stronger wind
        y = _speed_continuation(model, wind, psi)
        notes += "; continuation in wind speed: " + ("converged" if y is not None else "failed")
    if y is None:
        return None
    return _trim._result(prob, y, "station_keeping", True,
                         {"solver": notes, "relative_direction_deg": 0.0})


def _speed_continuation(model: AirshipModel, wind: np.ndarray, psi: float):
    """The trim of ``wind`` reached by steps of at most :data:`_SPEED_STEP` in horizontal
    wind speed from calm air, or down from :data:`_SPEED_ABOVE` m/s more (the same direction
    and vertical wind); None if neither path gets there."""
    speed = math.hypot(wind[0], wind[1])
    unit = np.array([math.cos(psi + math.pi), math.sin(psi + math.pi), 0.0])  # nose into it
    for a, b in ((0.0, speed), (speed + _SPEED_ABOVE, speed)):
        n = max(1, int(math.ceil(abs(b - a) / _SPEED_STEP)))
        y = None
        for U in np.linspace(a, b, n + 1):
            w = unit * U
            w[2] = wind[2]
            prob = _trim._station_problem(model, np.ascontiguousarray(w), psi, np.zeros(3))
            starts = [y] if y is not None else [prob.guess(), np.zeros(prob.n_att + 7)]
            y, _ = _trim._solve(prob, starts)
            if y is None:
                break
        if y is not None:
            return y
    return None


def _z(tr: TrimResult) -> np.ndarray:
    return np.concatenate([tr.state[3:5], tr.action])


def trim_feasibility(params: AirshipParams, wind_ned=(0.0, 0.0, 0.0), limits=None,
                     alone: bool = True) -> Feasibility:
    """Whether the station-keeping trim of ``params`` in ``wind_ned`` exists within the
    actuator limits, and if not what it needs beyond them (see the module docstring).

    Parameters
    ----------
    params : AirshipParams
        The airship.
    wind_ned : array_like (3,)
        The mean wind, NED, m/s.
    limits : None, str or mapping
        None: the airship's own limits; a variant name (``"reversible"``,
        :meth:`AirshipParams.with_actuator_limits`); or a mapping of some of
        :data:`~airship_gym.parameters.airship.ACTUATOR_LIMIT_FIELDS` to values (N, rad).
    alone : bool
        Also solve, for an infeasible case, each group widened alone (four more solves).

    Returns
    -------
    Feasibility
        Cached per (airship, wind, limits).

    Raises
    ------
    ValueError, TypeError
        For a ``params`` that is not an AirshipParams, a bad wind, an unknown variant or
        limit.
    """
    if not isinstance(params, AirshipParams):
        raise InputTypeError(f"params must be an AirshipParams, got {describe(params)}")
    w = as_finite_array(wind_ned, "wind_ned", 3, allow_batch=False)
    p, name = _with_limits(params, limits)
    return _feasibility_cached(p, tuple(float(v) for v in w), name, bool(alone))


@functools.lru_cache(maxsize=8192)
def _feasibility_cached(p: AirshipParams, wind: tuple, name, alone: bool) -> Feasibility:
    w = np.array(wind)
    lim = {**p.actuator_limits(), "name": name}
    zeros = {k: 0.0 for k in ACTUATOR_LIMIT_FIELDS}
    tr = _station_trim(AirshipModel(p), w)
    if tr is not None:
        return Feasibility(True, wind, lim, tr, tr, {**zeros, "scaled": 0.0},
                           {g: {k: 0.0 for k in GROUPS[g]} for g in GROUPS})
    # starts: the least-effort trim with every limit widened, and its mirror image
    starts = []
    wide = _station_trim(AirshipModel(relaxed_limits(p)), w)
    if wide is not None:
        starts = [_z(wide), _mirror(_z(wide))]
    per_group, group_trims = {}, []
    if alone:
        for g, keys in GROUPS.items():
            r = _least_excess(p, w, (g,), starts)
            per_group[g] = None if r is None else {k: _excess(p, r.action)[k] for k in keys}
            if r is not None:
                group_trims.append(_z(r))
    needed = _least_excess(p, w, tuple(GROUPS), starts + group_trims)
    if needed is None:
        return Feasibility(False, wind, lim, None, None, {**{k: math.nan for k in zeros},
                                                          "scaled": math.inf},
                           per_group or {g: None for g in GROUPS})
    e = _excess(p, needed.action)
    scaled = _scaled(p, e)
    if scaled < EXCESS_TOL:  # the widened trim lies inside the limits: a trim the solver missed
        return Feasibility(True, wind, lim, needed, needed, {**zeros, "scaled": 0.0},
                           {g: {k: 0.0 for k in GROUPS[g]} for g in GROUPS})
    return Feasibility(False, wind, lim, None, needed, {**e, "scaled": scaled}, per_group)


def classify(params: AirshipParams, wind_ned=(0.0, 0.0, 0.0)) -> str:
    """``"feasible"`` (a trim within the airship's own limits), ``"reversible_only"`` (only
    with the ``"reversible"`` variant) or ``"infeasible"`` (neither); cached."""
    if trim_feasibility(params, wind_ned, alone=False).feasible:
        return FEASIBLE
    if trim_feasibility(params, wind_ned, "reversible", alone=False).feasible:
        return REVERSIBLE_ONLY
    return INFEASIBLE
