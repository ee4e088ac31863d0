"""Linearization of the airship model by central differences of its own right-hand side.

Eq. 29 of Azinheira, de Paiva & Bueno (JGCD 2002)::

    delta xdot = A delta x + B delta u,   A = df/dx,  B = df/du   at (x0, u0, V_w^NED)

with ``f`` the 12-state right-hand side of :class:`~airship_gym.AirshipModel` (Eq. 23 plus the
kinematics). There is no second copy of the dynamics here: ``A`` and ``B`` are differences of
:func:`airship_gym.dynamics.core.rhs`, the function the simulator integrates.

The longitudinal and lateral subsystems of Eqs. 30-31 are the rows and columns
``[u, w, q, theta]`` and ``[v, p, r, phi]`` of ``A``. They are decoupled from each other only
when the operating point is symmetric (wings level, no sideslip, no lateral wind, ``J_xz``
coupling aside); :func:`coupling` measures what the extraction leaves out.
"""

from __future__ import annotations

import numpy as np

from ..dynamics import core
from ..dynamics.model import STATE_NAMES, AirshipModel
from ..util.validation import as_finite_array

__all__ = ["linearize", "longitudinal", "lateral", "coupling", "controllable_rank",
           "LONGITUDINAL_STATES",
           "LATERAL_STATES", "LONGITUDINAL_INDEX", "LATERAL_INDEX", "DEFAULT_EPS"]

#: State order of the longitudinal subsystem (Eq. 30) and of the lateral one (Eq. 31).
LONGITUDINAL_STATES = ("u", "w", "q", "theta")
LATERAL_STATES = ("v", "p", "r", "phi")
LONGITUDINAL_INDEX = tuple(STATE_NAMES.index(s) for s in LONGITUDINAL_STATES)
LATERAL_INDEX = tuple(STATE_NAMES.index(s) for s in LATERAL_STATES)

#: Default relative step: the step for a variable ``z`` is ``DEFAULT_EPS * max(1, |z|)``.
#: Central differences have truncation error ``h^2 f''' / 6`` and round-off ``1e-16 |f| / h``;
#: ``h ~ 1e-5`` balances them near 1e-11 for the O(1) scales of this model.
DEFAULT_EPS = 1e-5


def _rhs_function(model: AirshipModel):
    """``f(x, u, w) -> xdot`` on the compiled core, without per-call input checks."""
    out = np.empty(12)
    P, form, aero = model.P, model._form, model.aero

    def f(x, u, w):
        core.rhs(x, u, w, P, form, aero, out)
        return out.copy()

    return f


def _steps(z: np.ndarray, eps, n: int, name: str) -> np.ndarray:
    if eps is None:
        eps = DEFAULT_EPS
    e = np.asarray(eps, dtype=float)
    if e.ndim == 0:
        e = np.full(n, float(e))
    if e.shape != (n,) or not np.all(np.isfinite(e)) or np.any(e <= 0):
        raise ValueError(f"{name} must be a positive finite scalar or ({n},) array, got {eps!r}")
    return e * np.maximum(1.0, np.abs(z))


def linearize(model: AirshipModel, state, action, wind_ned=(0.0, 0.0, 0.0), eps=None,
              *, return_info: bool = False):
    """Jacobians ``A = df/dx`` (12x12) and ``B = df/du`` (12 x n_u) of the model at a point.

    Parameters
    ----------
    model : AirshipModel
        The dynamics (formulation and aerodynamics as configured).
    state : array_like (12,)
        Operating state ``[N, E, D, phi, theta, psi, u, v, w, p, q, r]``; it need not be an
        equilibrium (the paper's hover linearization is about level attitude even when
        ``a_x != 0`` makes that a non-equilibrium).
    action : array_like (7,)
        Operating action in physical units.
    wind_ned : array_like (3,)
        Constant wind, NED, m/s.
    eps : float or array_like, optional
        Relative step; a scalar, or an array of 12 + n_u values (states then actions). The
        step for variable ``z`` is ``eps * max(1, |z|)``. Default :data:`DEFAULT_EPS`.
    return_info : bool
        Also return a dict describing one-sided action derivatives.

    Returns
    -------
    A : ndarray (12, 12)
    B : ndarray (12, n_u)
    info : dict, only if ``return_info``
        ``one_sided``: ``{action name: "forward" | "backward"}`` for actions within a step of
        a bound (the model saturates there, so only the inward derivative exists; it is the
        one reported); ``beyond_bound``: names of actions outside their bounds (the model
        clips them: their column of ``B`` is zero); ``eps_state``, ``eps_action``: the
        absolute steps used.

    Notes
    -----
    ``A``: central differences ``D(h) = (f(x + h) - f(x - h)) / 2h`` combined as
    ``2 D(h/2) - D(h)``. For smooth terms this is second order, like ``D(h)``; the hull
    cross-flow ``|v| v`` and the fin forces are homogeneous of degree 2 in the local airspeed,
    so at zero airspeed (hover) their true slope is zero while ``D(h)`` returns ``c h``; the
    combination cancels that exactly, which keeps the hover's neutral poles at the origin.

    ``B``: central differences; within a step of a bound the second-order one-sided
    difference ``(-3 f(u) + 4 f(u + h) - f(u + 2h)) / 2h`` (mirrored for an upper bound).
    """
    if not isinstance(model, AirshipModel):
        raise ValueError(f"model must be an AirshipModel, got {type(model).__name__}")
    x0 = as_finite_array(state, "state", 12, allow_batch=False).copy()
    u0 = as_finite_array(action, "action", model.n_action, allow_batch=False).copy()
    w = as_finite_array(wind_ned, "wind_ned", 3, allow_batch=False).copy()
    n_u = model.n_action
    if eps is not None and np.ndim(eps) == 1:
        e = np.asarray(eps, dtype=float)
        if e.shape != (12 + n_u,):
            raise ValueError(f"eps must be a scalar or have shape ({12 + n_u},), got {e.shape}")
        hx = _steps(x0, e[:12], 12, "eps")
        hu = _steps(u0, e[12:], n_u, "eps")
    else:
        hx = _steps(x0, eps, 12, "eps")
        hu = _steps(u0, eps, n_u, "eps")
    f = _rhs_function(model)

    def central(j, h):
        xp, xm = x0.copy(), x0.copy()
        xp[j] += h
        xm[j] -= h
        return (f(xp, u0, w) - f(xm, u0, w)) / (2.0 * h)

    A = np.empty((12, 12))
    for j in range(12):
        # D(h) = f' + O(h^2) for smooth terms, but f' + c h for the aerodynamic terms that are
        # homogeneous of degree 2 in the local airspeed (|v| v cross-flow, fin forces) at a
        # zero local airspeed; 2 D(h/2) - D(h) is exact for those and still O(h^2) otherwise.
        A[:, j] = 2.0 * central(j, 0.5 * hx[j]) - central(j, hx[j])

    B = np.empty((12, n_u))
    lo, hi = model.action_low, model.action_high
    one_sided: dict[str, str] = {}
    beyond: list[str] = []
    f0 = None
    for j in range(n_u):
        name = model.action_names[j]
        h = hu[j]
        if u0[j] < lo[j] or u0[j] > hi[j]:
            beyond.append(name)
        up, um = u0.copy(), u0.copy()
        if u0[j] - h < lo[j] <= u0[j] or u0[j] + h > hi[j] >= u0[j]:
            # One-sided: the model clips at the bound, so only the inward slope exists.
            sign = 1.0 if u0[j] - h < lo[j] <= u0[j] else -1.0
            one_sided[name] = "forward" if sign > 0 else "backward"
            if f0 is None:
                f0 = f(x0, u0, w)
            up[j] += sign * h
            um[j] += 2.0 * sign * h
            B[:, j] = sign * (-3.0 * f0 + 4.0 * f(x0, up, w) - f(x0, um, w)) / (2.0 * h)
        else:
            up[j] += h
            um[j] -= h
            B[:, j] = (f(x0, up, w) - f(x0, um, w)) / (2.0 * h)
    if return_info:
        return A, B, {"one_sided": one_sided, "beyond_bound": beyond, "eps_state": hx,
                      "eps_action": hu}
    return A, B


def _square(A, name: str = "A") -> np.ndarray:
    A = np.asarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f"{name} must be a square matrix, got shape {A.shape}")
    if not np.all(np.isfinite(A)):
        raise ValueError(f"{name} contains NaN or inf")
    return A


def controllable_rank(A, B, rel_tol: float = 1e-10) -> int:
    """Rank of the controllability matrix ``[B, AB, ..., A^(n-1) B]``.

    ``n - rank`` directions of the state cannot be moved by any input, so no feedback
    ``u = K x`` changes their poles. Singular values below ``rel_tol`` times the largest count
    as zero: at the AS800's station-keeping trims in 1-5 m/s of wind the smallest is above
    3e-6 of the largest (rank 12); at the calm hover the two uncontrollable ones are 1e-21.

    Raises
    ------
    ValueError
        If ``A`` is not square, ``B`` has another row count, or either holds NaN or inf.
    """
    A = _square(A)
    B = np.asarray(B, dtype=float)
    if B.ndim != 2 or B.shape[0] != A.shape[0]:
        raise ValueError(f"B must have {A.shape[0]} rows, got shape {B.shape}")
    if not np.all(np.isfinite(B)):
        raise ValueError("B contains NaN or inf")
    blocks = [B]
    for _ in range(A.shape[0] - 1):
        blocks.append(A @ blocks[-1])
    sv = np.linalg.svd(np.hstack(blocks), compute_uv=False)
    if sv.size == 0 or sv[0] == 0.0:
        return 0
    return int(np.sum(sv > rel_tol * sv[0]))


def _sub(A, idx, which: str) -> np.ndarray:
    A = _square(A)
    if A.shape != (12, 12):
        raise ValueError(f"{which}() needs the full 12x12 A, got shape {A.shape}")
    return A[np.ix_(idx, idx)].copy()


def longitudinal(A) -> np.ndarray:
    """The longitudinal subsystem ``A_v`` of Eq. 30: rows and columns ``[u, w, q, theta]``."""
    return _sub(A, LONGITUDINAL_INDEX, "longitudinal")


def lateral(A) -> np.ndarray:
    """The lateral subsystem ``A_h`` of Eq. 31: rows and columns ``[v, p, r, phi]``."""
    return _sub(A, LATERAL_INDEX, "lateral")


def coupling(A) -> float:
    """Size of the longitudinal-lateral coupling the subsystem extraction drops.

    Returns the largest absolute entry of the off-diagonal blocks ``A[lon, lat]`` and
    ``A[lat, lon]`` (mixed units); zero at a symmetric operating point, nonzero e.g. in a
    lateral wind (Eq. 57).
    """
    A = _square(A)
    if A.shape != (12, 12):
        raise ValueError(f"coupling() needs the full 12x12 A, got shape {A.shape}")
    lon, lat = list(LONGITUDINAL_INDEX), list(LATERAL_INDEX)
    return float(max(np.abs(A[np.ix_(lon, lat)]).max(), np.abs(A[np.ix_(lat, lon)]).max()))
