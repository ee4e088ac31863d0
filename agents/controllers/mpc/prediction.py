"""The MPC's prediction model: the project's compiled RK4 step and its Jacobians.

Nothing here restates Eq. 23. A prediction stage of length ``h`` is
:func:`airship_gym.dynamics.core.rk4` (the step the environments fly) applied to the physical
action of the stage's *virtual* input; its Jacobians are finite differences of
:func:`airship_gym.dynamics.core.rhs` (the same compiled right-hand side), carried over the stage
by the RK4 map of the linear part over each substep ``g`` of the stage, ``Phi = I + gJ +
(gJ)^2/2 + (gJ)^3/6 + (gJ)^4/24`` (exactly what one RK4 substep does to a linear system), with
``J`` taken at the substep's start and the substeps chained. The affine term ``c`` of each
stage comes from the nonlinear step itself, so along the linearization trajectory the QP's
prediction is the simulator's, whatever the Jacobians' error.

Virtual inputs ``v = [F_x, F_z, dT, elevator, rudder, aileron, T_t]``: the two engines' total
thrust vector in body axes (N; ``F_z`` positive down), the differential thrust ``T_s - T_p``
(N), the three surface commands (rad) and the tail thrust (N). The engines' force is linear in
``(F_x, F_z)``, so the thrust set is convex (a half disk for engines that do not reverse, a
disk for engines that do), where thrust and vectoring angle are not (at zero thrust the angle
does nothing). :func:`virtual_to_physical` maps back; below :data:`HOLD_THRUST` it keeps the
last vectoring angle, so that a servo is not swung about for a force it cannot feel.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from airship_gym.dynamics import core

__all__ = ["N_STATE", "N_VIRTUAL", "HOLD_THRUST", "virtual_to_physical", "physical_to_virtual",
           "rollout", "linearize_stages"]

N_STATE = 12
N_VIRTUAL = 7
#: Total thrust (N) below which the mapping keeps the previous vectoring angle.
HOLD_THRUST = 0.05
_JIT = {"cache": True, "fastmath": False, "nogil": True}


@njit(**_JIT)
def _to_physical(v, limits, mu_hold, hold, u):
    """Physical action ``u`` (7) of virtual input ``v`` (7); ``limits`` = [t_min, t_max,
    mu_min, mu_max, d_max, tail_max] of one engine; below the total thrust ``hold`` the angle
    ``mu_hold`` is kept. Returns the vectoring angle used."""
    tmin, tmax, mumin, mumax = limits[0], limits[1], limits[2], limits[3]
    fx, fz, dt = v[0], v[1], v[2]
    T = math.hypot(fx, fz)
    if T < hold:
        mu = min(max(mu_hold, mumin), mumax)
        c, s = math.cos(mu), -math.sin(mu)
        T = fx * c + fz * s  # the force's projection on the held direction
        if tmin >= 0.0 and T < 0.0:
            T = 0.0
    else:
        mu = math.atan2(-fz, fx)
        if mu > mumax or mu < mumin:
            # outside the servo's range: reversed thrust the other way, if the engines reverse
            mu_r = math.atan2(fz, -fx)
            if tmin < 0.0 and mumin <= mu_r <= mumax:
                mu = mu_r
                T = -T
            else:
                mu = min(max(mu, mumin), mumax)
                T = max(fx * math.cos(mu) - fz * math.sin(mu), 0.0 if tmin >= 0.0 else -1e300)
    ts = 0.5 * (T + dt)
    tp = 0.5 * (T - dt)
    u[0] = min(max(ts, tmin), tmax)
    u[1] = min(max(tp, tmin), tmax)
    u[2] = mu
    u[3] = v[3]
    u[4] = v[4]
    u[5] = v[5]
    u[6] = v[6]
    return mu


def virtual_to_physical(v, limits, mu_hold=0.0, hold=HOLD_THRUST) -> tuple[np.ndarray, float]:
    """Physical action (7,) of one virtual input (7,) and the vectoring angle it uses.

    ``limits`` is ``[t_min, t_max, mu_min, mu_max, d_max, tail_max]`` (per engine, rad);
    ``mu_hold`` the angle kept below the total thrust ``hold`` (N; 0: never held, the
    prediction's map, in which the engines' force is exactly ``(F_x, F_z)``).
    """
    u = np.zeros(7)
    mu = _to_physical(np.asarray(v, dtype=np.float64), np.asarray(limits, dtype=np.float64),
                      float(mu_hold), float(hold), u)
    return u, mu


def physical_to_virtual(u) -> np.ndarray:
    """Virtual input(s) (..., 7) of physical action(s) (..., 7)."""
    u = np.asarray(u, dtype=np.float64)
    T = u[..., 0] + u[..., 1]
    return np.stack([T * np.cos(u[..., 2]), -T * np.sin(u[..., 2]), u[..., 0] - u[..., 1],
                     u[..., 3], u[..., 4], u[..., 5], u[..., 6]], -1)


@njit(**_JIT)
def _add_disturbance(x, h, dist, out):
    """A constant NED acceleration ``dist`` over a stage of ``h`` s: the velocity gains
    ``h S(x) dist`` (body axes) and the position ``h^2 dist / 2`` (NED). Without the position
    term the plan of a balanced airship rises by ``h^2 |dist| / 2`` a stage and the loop
    settles below the station (0.34 m for a 3 % heavy airship)."""
    if dist[0] == 0.0 and dist[1] == 0.0 and dist[2] == 0.0:
        return
    a = core._S_mul(core.dcm_ned_to_body(x[3], x[4], x[5]), (dist[0], dist[1], dist[2]))
    for i in range(3):
        out[6 + i] += h * a[i]
        out[i] += 0.5 * h * h * dist[i]


@njit(**_JIT)
def _stage(x, v, wind, dist, P, form, aero, h, nsub, limits, u, work, out):
    _to_physical(v, limits, 0.0, 0.0, u)
    for i in range(12):
        out[i] = x[i]
    ok = core.rk4(out, u, wind, P, form, aero, h, nsub, work)
    _add_disturbance(x, h, dist, out)
    return ok


@njit(**_JIT)
def rollout(x0, V, H, NSUB, wind, dist, P, form, aero, limits, X):
    """Simulate the virtual inputs ``V`` (N, 7) over stages of lengths ``H`` (N,) from ``x0``
    in the wind ``wind`` with the disturbance ``dist`` (NED acceleration, m/s^2); writes ``X``
    (N + 1, 12). Returns False if the state became non-finite."""
    n = V.shape[0]
    u = np.zeros(7)
    work = np.zeros((5, 12))
    for i in range(12):
        X[0, i] = x0[i]
    ok = True
    for k in range(n):
        ok = _stage(X[k], V[k], wind, dist, P, form, aero, H[k], NSUB[k], limits, u, work,
                    X[k + 1]) and ok
    return ok


@njit(**_JIT)
def _jacobians(x, v, u, wind, P, form, aero, limits, f0, f1, xp, vp, up, J, Ju):
    """Forward-difference Jacobians of the right-hand side at ``(x, v)`` into ``J``, ``Ju``."""
    _to_physical(v, limits, 0.0, 0.0, u)
    core.rhs(x, u, wind, P, form, aero, f0)
    for j in range(12):
        for i in range(12):
            xp[i] = x[i]
        e = 1e-6 * max(1.0, abs(x[j]))
        xp[j] += e
        core.rhs(xp, u, wind, P, form, aero, f1)
        for i in range(12):
            J[i, j] = (f1[i] - f0[i]) / e
    for j in range(7):
        for i in range(7):
            vp[i] = v[i]
        e = 1e-6 * max(1.0, abs(v[j]))
        vp[j] += e
        _to_physical(vp, limits, 0.0, 0.0, up)
        core.rhs(x, up, wind, P, form, aero, f1)
        for i in range(12):
            Ju[i, j] = (f1[i] - f0[i]) / e


@njit(**_JIT)
def _linearize_one(Xb, Vb, H, NSUB, wind, dist, P, form, aero, limits, A, B, C):
    n = Vb.shape[0]
    u = np.zeros(7)
    up = np.zeros(7)
    work = np.zeros((5, 12))
    f0 = np.zeros(12)
    f1 = np.zeros(12)
    xp = np.zeros(12)
    vp = np.zeros(7)
    xs = np.zeros(12)
    J = np.zeros((12, 12))
    Ju = np.zeros((12, 7))
    eye = np.eye(12)
    for k in range(n):
        v = Vb[k]
        ns = NSUB[k]
        g = H[k] / ns
        Ad = eye.copy()
        Bd = np.zeros((12, 7))
        for i in range(12):
            xs[i] = Xb[k, i]
        for _ in range(ns):
            # RK4 of the linear part frozen at the substep's start: Phi = sum (gJ)^m / m!,
            # Gam = g sum (gJ)^m / (m+1)! Ju; chained over the substeps
            _jacobians(xs, v, u, wind, P, form, aero, limits, f0, f1, xp, vp, up, J, Ju)
            gJ = g * J
            term = eye.copy()
            Phi = eye.copy()
            S = eye.copy()
            fact = 1.0
            for m in range(1, 5):
                term = term @ gJ
                fact *= m
                Phi += term / fact
                if m < 4:
                    S += term / (fact * (m + 1))
            Bd = Phi @ Bd + g * (S @ Ju)
            Ad = Phi @ Ad
            core.rk4(xs, u, wind, P, form, aero, g, 1, work)
        A[k] = Ad
        B[k] = Bd
        # affine term: the nonlinear stage minus its linear part at the trajectory point
        _add_disturbance(Xb[k], H[k], dist, xs)
        for i in range(12):
            s = xs[i]
            for j in range(12):
                s -= A[k, i, j] * Xb[k, j]
            for j in range(7):
                s -= B[k, i, j] * v[j]
            C[k, i] = s


@njit(**_JIT)
def _linearize_batch(XB, VB, H, NSUB, W, D, PP, form, aero, LIM, A, B, C):
    # serial: a parallel launch costs more than a batch of airships' stages (measured: 10 ms
    # against 0.5 ms for one airship on a busy two-core machine); spread episodes over
    # processes instead (``workers`` of the evaluation)
    for e in range(XB.shape[0]):
        _linearize_one(XB[e], VB[e], H, NSUB, W[e], D[e], PP[e], form, aero, LIM[e], A[e],
                       B[e], C[e])


def linearize_stages(Xb, Vb, H, nsub, wind, P, form, aero, limits, dist=(0.0, 0.0, 0.0)):
    """Stage matrices along trajectories, for one airship or a batch.

    Parameters
    ----------
    Xb : ndarray (E, N + 1, 12) or (N + 1, 12)
        States of the linearization trajectory (only the first N are used).
    Vb : ndarray (E, N, 7) or (N, 7)
        Virtual inputs of the linearization trajectory.
    H, nsub : ndarray (N,)
        Stage lengths (s) and RK4 substeps per stage.
    wind, P, limits, dist : ndarray (E, 3), (E, P_SIZE), (E, 6), (E, 3) or one of each
        Mean wind (NED), packed parameters, actuator limits and the disturbance (a constant
        NED acceleration, m/s^2, added to the velocity derivative; zero for the oracle).
    form, aero : int
        The model's formulation and aerodynamics codes.

    Returns
    -------
    A : ndarray (..., N, 12, 12)
    B : ndarray (..., N, 12, 7)
    c : ndarray (..., N, 12)
        With ``x_{k+1} ~ A_k x_k + B_k v_k + c_k``, exact (to the RK4 step) at ``(Xb_k, Vb_k)``.
    """
    single = np.ndim(Xb) == 2
    XB = np.ascontiguousarray(Xb[None] if single else Xb, dtype=np.float64)
    VB = np.ascontiguousarray(Vb[None] if single else Vb, dtype=np.float64)
    E, n = VB.shape[0], VB.shape[1]
    W = np.ascontiguousarray(np.broadcast_to(wind, (E, 3)), dtype=np.float64)
    PP = np.ascontiguousarray(np.broadcast_to(P, (E, np.shape(P)[-1])), dtype=np.float64)
    LIM = np.ascontiguousarray(np.broadcast_to(limits, (E, 6)), dtype=np.float64)
    D = np.ascontiguousarray(np.broadcast_to(dist, (E, 3)), dtype=np.float64)
    A = np.zeros((E, n, 12, 12))
    B = np.zeros((E, n, 12, 7))
    C = np.zeros((E, n, 12))
    _linearize_batch(XB, VB, np.asarray(H, dtype=np.float64),
                     np.asarray(nsub, dtype=np.int64), W, D, PP, int(form), int(aero), LIM,
                     A, B, C)
    if single:
        return A[0], B[0], C[0]
    return A, B, C
