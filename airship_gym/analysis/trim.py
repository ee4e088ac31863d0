"""Operating points of the airship model: hover, straight flight and station keeping.

Every trim here has ``omega = 0`` and a prescribed inertial velocity ``V^NED``:

- **hover** (Sec. III.D): the airship drifts with the air, ``V^NED = V_w^NED``, airspeed 0;
- **level flight** (Sec. IV.B): straight and level relative to the air at airspeed ``V_a``
  along the heading, ``V^NED = V_w^NED + V_a (cos psi, sin psi, 0)``;
- **station keeping**: fixed over the ground, ``V^NED = 0``, so the airspeed is ``-V_w``.

The body-axis state velocity is ``V = S(phi, theta, psi) V^NED``. With ``omega = 0`` the
Euler-angle rates vanish, so a trim nulls the six accelerations of Eq. 23,

    Mbar_a^-1 (F_a + F_g + F_p + F_k + F_w) = 0,

by choosing the roll and pitch attitude and the seven actuators. That leaves three degrees of
freedom, spent on the least actuator effort

    J = sum_i c_i (u_i / r_i)^2,

with ``r_i`` the actuator ranges (25 N per engine, 5 N tail motor, 25 deg per fin control)
and ``c_i = 1``; the vectoring angle costs nothing physical, so it carries only a small
``c = 1e-4`` that fixes it where thrust is zero. The problem is solved by SLSQP with
derivatives that respect the actuator bounds (one-sided at a bound, where the model
saturates), then polished by minimum-norm Newton steps on the free variables to a residual
near machine precision.

``F_k`` and ``F_w`` vanish at ``omega = 0`` in both formulations (Eqs. 16, 21, 38), so the
trims do not depend on the formulation; their linearizations do, except at station keeping
(``V = 0`` as well), where the two torque equations differ only at second order.

The station-keeping envelope, the largest wind the actuators can hold, is found by
maximizing the wind speed subject to the same trim equations and bounds
(:func:`max_holdable_wind`). A station-keeping trim asked for beyond it raises
``ValueError`` naming that largest wind.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from ..dynamics import core
from ..dynamics.model import AirshipModel
from ..util.validation import as_finite_array

__all__ = ["TrimResult", "trim_hover", "trim_level_flight", "trim_station_keeping",
           "max_holdable_wind", "envelope_trim", "wind_from_relative_direction", "TRIM_TOL"]

#: A trim is accepted when the norm of its residual is below this.
TRIM_TOL = 1e-10
#: Pitch and roll attitude allowed in a trim, rad.
ATTITUDE_LIMIT = math.radians(45.0)
#: Effort weight of each actuator (ACTION_NAMES order), applied to the command over its range.
EFFORT_WEIGHTS = np.array([1.0, 1.0, 1e-4, 1.0, 1.0, 1.0, 1.0])
#: Weight on the attitude (rad): tiny, it only makes the optimum unique where it is flat.
ATTITUDE_WEIGHT = 1e-6


@dataclass(frozen=True, eq=False)
class TrimResult:
    """An equilibrium of the model.

    Attributes
    ----------
    kind : str
        ``"hover"``, ``"level_flight"`` or ``"station_keeping"``.
    state : ndarray (12,)
        Trim state ``[N, E, D, phi, theta, psi, u, v, w, p, q, r]``.
    action : ndarray (7,)
        Trim action, physical units.
    wind_ned : ndarray (3,)
        The wind, NED, m/s.
    residual : float
        Norm of the derivatives that must vanish: for station keeping all twelve; for hover
        and level flight the last nine (attitude rates and accelerations), since the
        position moves at the prescribed ground velocity (``info["ground_velocity_ned"]``).
    saturated : tuple of str
        Names of the actions at a bound (there the model is not differentiable: the
        linearization's ``B`` column is one-sided).
    info : dict
        ``airspeed`` (body, m/s), ``effort`` (the cost ``J``), ``ground_velocity_ned``,
        ``residual_of`` (what ``residual`` measures), ``attitude_at_limit``, solver notes.
    """

    kind: str
    state: np.ndarray
    action: np.ndarray
    wind_ned: np.ndarray
    residual: float
    saturated: tuple
    info: dict = field(default_factory=dict, compare=False)

    @property
    def attitude_deg(self) -> tuple[float, float, float]:
        """``(phi, theta, psi)`` in degrees."""
        return tuple(math.degrees(a) for a in self.state[3:6])

    def as_dict(self) -> dict:
        """JSON-friendly summary."""
        return {"kind": self.kind, "state": self.state.tolist(), "action": self.action.tolist(),
                "wind_ned": self.wind_ned.tolist(), "residual": self.residual,
                "saturated": list(self.saturated),
                "airspeed": np.asarray(self.info.get("airspeed", [])).tolist(),
                "effort": self.info.get("effort")}


# ----------------------------------------------------------------------------- helpers
def _check_model(model) -> AirshipModel:
    if not isinstance(model, AirshipModel):
        raise ValueError(f"model must be an AirshipModel, got {type(model).__name__}")
    return model


def _finite_scalar(value, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def wind_from_relative_direction(speed: float, relative_direction_deg: float,
                                 heading: float = 0.0) -> np.ndarray:
    """NED wind of ``speed`` blowing *from* ``relative_direction_deg`` off the nose.

    0 is a headwind (the air comes from where the nose points), 90 a wind from starboard.
    ``heading`` in rad. Returns ``-speed (cos(psi + beta), sin(psi + beta), 0)``.
    """
    speed = _finite_scalar(speed, "speed")
    b = math.radians(_finite_scalar(relative_direction_deg, "relative_direction_deg"))
    psi = _finite_scalar(heading, "heading")
    return -speed * np.array([math.cos(psi + b), math.sin(psi + b), 0.0])


def _dcm(phi, theta, psi) -> np.ndarray:
    return np.array(core.dcm_ned_to_body(phi, theta, psi)).reshape(3, 3)


def _box_jacobian(fun, y, lo, hi, h=1e-6) -> np.ndarray:
    """Jacobian of ``fun`` at ``y`` in the box ``[lo, hi]``: central differences of step
    ``h``, or second-order one-sided ones pointing into the box within ``h`` of a bound (the
    model clips its actuators there, so a difference across the bound would be wrong)."""
    f0 = None
    cols = []
    for j in range(y.size):
        yp, ym = y.copy(), y.copy()
        if y[j] - h < lo[j]:
            if f0 is None:
                f0 = fun(y)
            yp[j] += h
            ym[j] += 2 * h
            cols.append((-3 * f0 + 4 * fun(yp) - fun(ym)) / (2 * h))
        elif y[j] + h > hi[j]:
            if f0 is None:
                f0 = fun(y)
            yp[j] -= h
            ym[j] -= 2 * h
            cols.append((3 * f0 - 4 * fun(yp) + fun(ym)) / (2 * h))
        else:
            yp[j] += h
            ym[j] -= h
            cols.append((fun(yp) - fun(ym)) / (2 * h))
    return np.column_stack(cols)


class _Problem:
    """The trim equations in scaled variables ``y = z / scale``.

    ``z = [phi, theta, u_0 .. u_6]`` (or the actions only if the attitude is fixed); the
    state is built with ``omega = 0`` and body velocity ``S V^NED``.
    """

    def __init__(self, model: AirshipModel, wind, psi, position, v_ned_fn, attitude=None):
        self.model = model
        self.wind = np.ascontiguousarray(wind, dtype=float)
        self.psi = float(psi)
        self.position = np.asarray(position, dtype=float)
        self.v_ned_fn = v_ned_fn
        self.fixed_att = None if attitude is None else np.asarray(attitude[:2], dtype=float)
        lo, hi = model.action_low, model.action_high
        rng = hi - lo
        # Scales: 1 rad for the attitude; the actuator range (half range if symmetric).
        a_scale = np.where(lo < 0, 0.5 * rng, rng)
        att = 0 if self.fixed_att is not None else 2
        self.n_att = att
        self.scale = np.concatenate([np.ones(att), a_scale])
        self.lo = np.concatenate([np.full(att, -ATTITUDE_LIMIT), lo]) / self.scale
        self.hi = np.concatenate([np.full(att, ATTITUDE_LIMIT), hi]) / self.scale
        self.cost = np.concatenate([np.full(att, ATTITUDE_WEIGHT), EFFORT_WEIGHTS])
        self._out = np.empty(12)

    def split(self, y):
        z = np.asarray(y, dtype=float) * self.scale
        att = z[:2] if self.fixed_att is None else self.fixed_att
        return att, np.ascontiguousarray(z[self.n_att:])

    def state(self, y, wind=None) -> np.ndarray:
        att, _ = self.split(y)
        wind = self.wind if wind is None else wind
        S = _dcm(att[0], att[1], self.psi)
        x = np.zeros(12)
        x[0:3] = self.position
        x[3:6] = att[0], att[1], self.psi
        x[6:9] = S @ self.v_ned_fn(wind)
        return x

    def derivatives(self, y, wind=None) -> np.ndarray:
        wind = self.wind if wind is None else np.ascontiguousarray(wind, dtype=float)
        x = self.state(y, wind)
        _, u = self.split(y)
        m = self.model
        core.rhs(x, u, wind, m.P, m._form, m.aero, self._out)
        return self._out.copy()

    def g(self, y, wind=None) -> np.ndarray:
        return self.derivatives(y, wind)[6:12]

    def jac(self, fun, y, h=1e-6) -> np.ndarray:
        """Jacobian of ``fun`` at ``y``: central, or one-sided (inward) within ``h`` of a bound."""
        return _box_jacobian(fun, y, self.lo, self.hi, h)

    def effort(self, y) -> float:
        return float(0.5 * np.sum(self.cost * np.asarray(y) ** 2))

    def guess(self) -> np.ndarray:
        """Level attitude, propulsion balancing the other forces at zero action."""
        y = np.zeros(self.n_att + 7)
        m = self.model
        x = self.state(y)
        out = np.empty((5, 6))
        core.terms(x, np.zeros(7), self.wind, m.P, m._form, m.aero, out)
        need = -(out[0] + out[1] + out[3] + out[4])  # -(F_a + F_g + F_k + F_w)
        T = math.hypot(need[0], need[2])
        mu = math.atan2(-need[2], need[0]) if T > 0 else 0.0
        mu = min(max(mu, m.action_low[2]), m.action_high[2])
        z = np.array([T / 2, T / 2, mu, 0.0, 0.0, 0.0, need[1]])
        z = np.clip(z, m.action_low, m.action_high)
        y[self.n_att:] = z / self.scale[self.n_att:]
        return np.clip(y, self.lo, self.hi)

    def polish(self, y, free=None, iters=30) -> np.ndarray:
        """Minimum-norm Newton steps on the variables off their bounds."""
        y = np.clip(y.copy(), self.lo, self.hi)
        if free is None:
            free = (y > self.lo + 1e-9) & (y < self.hi - 1e-9)
        for _ in range(iters):
            g = self.g(y)
            if np.linalg.norm(g) < 1e-14:
                break
            J = self.jac(self.g, y)[:, free]
            if J.shape[1] == 0:
                break
            step = np.linalg.lstsq(J, -g, rcond=1e-12)[0]
            y_new = y.copy()
            y_new[free] = np.clip(y[free] + step, self.lo[free], self.hi[free])
            if np.linalg.norm(self.g(y_new)) >= np.linalg.norm(g):
                break
            y = y_new
        return y


def _solve(prob: _Problem, starts) -> tuple[np.ndarray | None, str]:
    """Least-effort trim from each start; of those that converge, the one of least effort.

    SLSQP finds a local minimum of the effort: near the envelope's limit the guess can lead
    to an asymmetric trim (rolled, the tail motor on) of half again the effort of the
    symmetric one another start finds, so every start is tried."""
    cons = {"type": "eq", "fun": prob.g, "jac": lambda y: prob.jac(prob.g, y)}
    bounds = list(zip(prob.lo, prob.hi, strict=True))
    notes = []
    best, best_effort = None, math.inf
    for y0 in starts:
        if y0 is None:
            continue
        y0 = np.clip(np.asarray(y0, dtype=float), prob.lo, prob.hi)
        res = minimize(prob.effort, y0, jac=lambda y: prob.cost * y, method="SLSQP",
                       bounds=bounds, constraints=[cons],
                       options={"ftol": 1e-14, "maxiter": 300})
        y = prob.polish(res.x)
        r = float(np.linalg.norm(prob.g(y)))
        notes.append(f"SLSQP {res.status} ({res.message}), |g| = {r:.2e}")
        if r < TRIM_TOL and prob.effort(y) < best_effort - 1e-12:
            best, best_effort = y, prob.effort(y)
    return best, "; ".join(notes)


def _result(prob: _Problem, y, kind: str, all_states: bool, extra=None) -> TrimResult:
    m = prob.model
    x = prob.state(y)
    _, u = prob.split(y)
    d = prob.derivatives(y)
    resid = float(np.linalg.norm(d if all_states else d[3:]))
    tol = 1e-9 * (m.action_high - m.action_low)
    sat = tuple(n for n, v, lo, hi, t in zip(m.action_names, u, m.action_low, m.action_high,
                                             tol, strict=True)
                if v <= lo + t or v >= hi - t)
    att_lim = bool(prob.fixed_att is None
                   and np.any(np.abs(np.abs(x[3:5]) - ATTITUDE_LIMIT) < 1e-9))
    info = {"airspeed": m.airspeed(x, prob.wind), "effort": prob.effort(y),
            "ground_velocity_ned": prob.v_ned_fn(prob.wind),
            "residual_of": "all 12 derivatives" if all_states else
            "derivatives[3:] (attitude rates and accelerations)",
            "attitude_at_limit": att_lim}
    if extra:
        info.update(extra)
    return TrimResult(kind, x, u.copy(), prob.wind.copy(), resid, sat, info)


# ----------------------------------------------------------------------------- public trims
def trim_hover(model: AirshipModel, wind_ned=(0.0, 0.0, 0.0), attitude=None,
               heading: float = 0.0, position=(0.0, 0.0, 0.0)) -> TrimResult:
    """Hover drifting with the wind: airspeed zero (the paper's Sec. III.D operating point).

    Parameters
    ----------
    model : AirshipModel
    wind_ned : array_like (3,)
        Constant wind, NED, m/s; the airship moves with it (``V^NED = V_w^NED``).
    attitude : array_like (3,), optional
        ``(phi, theta, psi)`` in rad to hold fixed; only the actuators are then solved (the
        residual shows whether that attitude is an equilibrium, e.g. level attitude with
        ``a_x != 0`` is not). If omitted, roll and pitch are solved and the heading is
        ``heading``.
    heading : float
        Heading psi, rad, when ``attitude`` is omitted.
    position : array_like (3,)
        NED position of the state, m.

    Returns
    -------
    TrimResult
        ``kind="hover"``; ``residual`` is the norm of ``derivatives[3:]``. At neutral
        buoyancy with ``a_x = 0`` it is the level attitude with all actuators at zero.

    Raises
    ------
    ValueError
        Bad input, or no hover trim within the actuator limits (e.g. too heavy).
    """
    model = _check_model(model)
    w = as_finite_array(wind_ned, "wind_ned", 3, allow_batch=False).copy()
    pos = as_finite_array(position, "position", 3, allow_batch=False)
    if attitude is not None:
        att = as_finite_array(attitude, "attitude", 3, allow_batch=False)
        psi = float(att[2])
    else:
        att = None
        psi = _finite_scalar(heading, "heading")
    prob = _Problem(model, w, psi, pos, lambda wind: np.asarray(wind, dtype=float).copy(), att)
    y, notes = _solve(prob, [prob.guess(), np.zeros(prob.n_att + 7)])
    if y is None:
        if att is not None:
            # A fixed attitude need not be an equilibrium: report the least-squares point.
            y0 = prob.guess()
            y = prob.polish(y0)
            return _result(prob, y, "hover", False, {"solver": notes, "equilibrium": False})
        raise ValueError(f"no hover trim within the actuator limits in wind {w.tolist()} m/s "
                         f"(heaviness {model.params.heaviness:+.3g}); solver: {notes}")
    return _result(prob, y, "hover", False, {"solver": notes, "equilibrium": True})


def trim_level_flight(model: AirshipModel, airspeed: float, heading: float = 0.0,
                      wind_ned=(0.0, 0.0, 0.0), position=(0.0, 0.0, 0.0)) -> TrimResult:
    """Steady straight and level flight relative to the air (the paper's Sec. IV.B).

    Parameters
    ----------
    model : AirshipModel
    airspeed : float
        Airspeed ``V_a >= 0`` along the heading, horizontal, m/s (2 m/s in Sec. IV.B).
    heading : float
        Heading psi, rad; the air-relative velocity is ``V_a (cos psi, sin psi, 0)`` (no
        sideslip), so a crosswind makes the ground track differ from the heading.
    wind_ned : array_like (3,)
        Constant wind, NED, m/s.
    position : array_like (3,)
        NED position of the state, m.

    Returns
    -------
    TrimResult
        ``kind="level_flight"``; ``residual`` is the norm of ``derivatives[3:]``.

    Raises
    ------
    ValueError
        Bad input, or the airspeed is beyond what the actuators can hold.
    """
    model = _check_model(model)
    va = _finite_scalar(airspeed, "airspeed")
    if va < 0:
        raise ValueError(f"airspeed must be >= 0, got {airspeed!r}")
    psi = _finite_scalar(heading, "heading")
    w = as_finite_array(wind_ned, "wind_ned", 3, allow_batch=False).copy()
    pos = as_finite_array(position, "position", 3, allow_batch=False)
    d = np.array([math.cos(psi), math.sin(psi), 0.0])
    prob = _Problem(model, w, psi, pos, lambda wind: np.asarray(wind, dtype=float) + va * d)
    y, notes = _solve(prob, [prob.guess(), np.zeros(prob.n_att + 7)])
    if y is None:
        limit = max_holdable_wind(model, 0.0)
        raise ValueError(f"no level-flight trim at airspeed {va:.4g} m/s within the actuator "
                         f"limits (the largest holdable airspeed straight ahead is about "
                         f"{limit:.4g} m/s); solver: {notes}")
    return _result(prob, y, "level_flight", False, {"solver": notes})


def _relative_direction(wind_ned, psi) -> float:
    """Direction the horizontal wind comes from, deg off the nose (0 = headwind)."""
    w = np.asarray(wind_ned, dtype=float)
    if math.hypot(w[0], w[1]) == 0.0:
        return 0.0
    frm = math.atan2(-w[1], -w[0])  # bearing the air comes from
    return (math.degrees(frm - psi) + 180.0) % 360.0 - 180.0


def _station_problem(model, w, psi, pos) -> _Problem:
    return _Problem(model, w, psi, pos, lambda wind: np.zeros(3))


def trim_station_keeping(model: AirshipModel, wind_ned=(0.0, 0.0, 0.0),
                         position=(0.0, 0.0, 0.0), heading: float | None = None) -> TrimResult:
    """Station keeping: zero inertial velocity at a fixed point, least actuator effort.

    Parameters
    ----------
    model : AirshipModel
    wind_ned : array_like (3,)
        Constant wind, NED, m/s; the airspeed is ``-S V_w^NED``.
    position : array_like (3,)
        The station, NED, m.
    heading : float, optional
        Heading psi, rad. ``None`` (default): nose into the horizontal wind, heading 0 in a
        calm or purely vertical wind.

    Returns
    -------
    TrimResult
        ``kind="station_keeping"``; ``residual`` is the norm of all twelve derivatives. In
        calm air at neutral buoyancy every actuator is at zero, the thrusts on their lower
        bound (listed in ``saturated``).

    Raises
    ------
    ValueError
        Bad input, or a wind beyond the station-keeping envelope; the message gives the
        largest holdable wind from that direction (:func:`max_holdable_wind`).
    """
    model = _check_model(model)
    w = as_finite_array(wind_ned, "wind_ned", 3, allow_batch=False).copy()
    pos = as_finite_array(position, "position", 3, allow_batch=False)
    if heading is None:
        psi = math.atan2(-w[1], -w[0]) if math.hypot(w[0], w[1]) > 0 else 0.0
    else:
        psi = _finite_scalar(heading, "heading")
    prob = _station_problem(model, w, psi, pos)
    speed = float(math.hypot(w[0], w[1]))
    beta = _relative_direction(w, psi)
    starts = [prob.guess(), np.zeros(prob.n_att + 7)]
    y, notes = _solve(prob, starts)
    if y is None and beta != 0.0 and speed > 0.0:
        # Off the nose: continue in direction from the headwind trim at this speed.
        y = _direction_continuation(model, speed, beta, psi, pos, w[2])
        notes += "; continuation in wind direction from the headwind trim: " + (
            "converged" if y is not None else "failed")
        if y is not None:
            y, more = _solve(prob, [y])
            notes += "; " + more
    if y is None:
        limit, _ = _envelope(model, beta)
        where = (f"a {speed:.4g} m/s wind from {beta:.1f} deg off the nose"
                 + ("" if w[2] == 0 else f" (vertical {w[2]:.3g} m/s)"))
        if speed > limit * (1.0 - 1e-7) or w[2] != 0.0:
            raise ValueError(f"no station-keeping trim: {where} is beyond the envelope; the "
                             f"largest holdable wind from that direction is {limit:.4f} m/s")
        raise ValueError(f"no station-keeping trim found for {where}, although the largest "
                         f"holdable wind from that direction is {limit:.4f} m/s: off the nose "
                         "the holdable winds need not form an interval (light winds are "
                         f"harder to hold than moderate ones); solver: {notes}")
    return _result(prob, y, "station_keeping", True,
                   {"solver": notes, "relative_direction_deg": beta})


#: Largest step (deg) of a continuation in wind direction.
_DIRECTION_STEP = 0.25


def _direction_continuation(model, speed, beta, psi, pos, w_down=0.0, y_start=None):
    """Station-keeping trim for a wind from ``beta`` deg off the nose, reached from the
    headwind trim at the same speed through steps of at most 0.25 deg; None if a step fails.
    """
    n = max(1, int(math.ceil(abs(beta) / _DIRECTION_STEP)))
    y = y_start
    for b in np.linspace(0.0, beta, n + 1):
        w = wind_from_relative_direction(speed, b, psi)
        w[2] = w_down
        prob = _station_problem(model, w, psi, pos)
        y, _ = _solve(prob, [y, prob.guess()] if y is not None else [prob.guess()])
        if y is None:
            return None
    return y


# ----------------------------------------------------------------------------- envelope
def max_holdable_wind(model: AirshipModel, relative_direction_deg: float = 0.0) -> float:
    """The station-keeping envelope: the largest horizontal wind the actuators can hold.

    Parameters
    ----------
    model : AirshipModel
    relative_direction_deg : float
        Direction the wind comes from, deg off the nose, at a fixed heading: 0 is a headwind
        (the airship's best case: station keeping heads into the wind), 90 a wind from
        starboard.

    Returns
    -------
    float
        Wind speed, m/s. At this speed some actuator is on its bound (for a headwind the
        thrust of both engines); see ``envelope_trim`` for the trim there.

    Notes
    -----
    Solved as ``max U`` subject to the six trim equations of station keeping with the wind
    ``-U (cos beta, sin beta, 0)`` at heading 0, over roll, pitch and the actuators within
    their bounds, by SLSQP from the strongest trim found by continuation (in wind speed from
    ``beta``, and in direction from headwind trims). For a headwind the holdable winds are
    the interval up to the thrust limit. Off the nose the search is local, and the holdable
    winds need not form an interval: a few degrees off, moderate winds can be held (the roll
    attitude is cheap against the aerodynamic moments) where light ones cannot. Straight from
    the side (90 deg) nothing can be held: with no axial airspeed the engines must be idle.
    Cached per parameters, formulation, aerodynamics and direction.
    """
    model = _check_model(model)
    beta = _finite_scalar(relative_direction_deg, "relative_direction_deg")
    return _envelope(model, beta)[0]


def envelope_trim(model: AirshipModel, relative_direction_deg: float = 0.0) -> TrimResult:
    """The station-keeping trim at the envelope's limit (see :func:`max_holdable_wind`)."""
    model = _check_model(model)
    beta = _finite_scalar(relative_direction_deg, "relative_direction_deg")
    U, y = _envelope(model, beta)
    w = wind_from_relative_direction(U, beta)
    prob = _station_problem(model, w, 0.0, np.zeros(3))
    return _result(prob, y, "station_keeping", True, {"relative_direction_deg": beta,
                                                      "envelope_limit": U})


def _envelope(model: AirshipModel, beta: float) -> tuple[float, np.ndarray]:
    key = round((beta + 180.0) % 360.0 - 180.0, 9)
    return _envelope_cached(model.params, model.formulation, model.aerodynamics, key)


@functools.lru_cache(maxsize=64)
def _envelope_cached(params, formulation, aerodynamics, beta) -> tuple[float, np.ndarray]:
    model = AirshipModel(params, formulation, aerodynamics)
    unit = wind_from_relative_direction(1.0, beta)
    prob = _station_problem(model, unit, 0.0, np.zeros(3))
    origin = np.zeros(3)

    def feasible_path(direction):
        """Trims at growing wind 0.5 * 1.5^k from ``direction``, until one fails."""
        path, y, U = [], None, 0.5
        d_unit = wind_from_relative_direction(1.0, direction)
        while U < 100.0:
            pb = _station_problem(model, d_unit * U, 0.0, origin)
            y, _ = _solve(pb, [y, pb.guess()] if y is not None else [pb.guess()])
            if y is None:
                break
            path.append((U, y))
            U *= 1.5
        return path

    # Feasible starts: trims at growing wind straight from beta, and headwind trims carried
    # over to beta by continuation in direction (off the nose the holdable winds need not
    # form an interval, so both are needed).
    starts = feasible_path(beta)
    if beta != 0.0:
        for U, y0 in feasible_path(0.0)[::2]:
            y = _direction_continuation(model, U, beta, 0.0, origin, 0.0, y0)
            if y is not None:
                starts.append((U, y))
    if not starts:
        return 0.0, np.zeros(9)
    U_ok, y_ok = max(starts, key=lambda s: s[0])

    U_SCALE = 10.0
    lo = np.append(prob.lo, 0.0)
    hi = np.append(prob.hi, 20.0)
    cost = prob.cost

    def g(yu):
        return prob.g(yu[:-1], unit * (yu[-1] * U_SCALE))

    def jac(yu):
        return _box_jacobian(g, yu, lo, hi)

    # Maximize U; the effort term (tiny weight) keeps the redundant actuators determined.
    def fun(yu):
        return -yu[-1] + 1e-6 * 0.5 * np.sum(cost * yu[:-1] ** 2)

    def grad(yu):
        return np.append(1e-6 * cost * yu[:-1], -1.0)

    yu0 = np.append(y_ok, U_ok / U_SCALE)
    res = minimize(fun, yu0, jac=grad, method="SLSQP", bounds=list(zip(lo, hi, strict=True)),
                   constraints=[{"type": "eq", "fun": g, "jac": jac}],
                   options={"ftol": 1e-15, "maxiter": 500})
    yu = np.clip(res.x, lo, hi)
    U_max = float(yu[-1] * U_SCALE)
    # Polish the trim at U_max with the actuators on their bounds held there.
    prob.wind = np.ascontiguousarray(unit * U_max)
    y = prob.polish(yu[:-1])
    if np.linalg.norm(prob.g(y)) > TRIM_TOL or U_max < U_ok:
        # SLSQP did not improve on the best trim found: keep that one.
        prob.wind = np.ascontiguousarray(unit * U_ok)
        return U_ok, y_ok
    return U_max, y
