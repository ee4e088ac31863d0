"""The compiled right-hand side of Eq. 23: the single source of truth for the airship dynamics.

Eq. 23 of Azinheira, de Paiva & Bueno (JGCD 2002)::

    Mbar_a xdot = F_a + F_g + F_p + F_k + F_w,     x = [V, omega]

with ``V = (u, v, w)`` the inertial velocity of the centre of volume O in body axes and
``omega = (p, q, r)``. Each term is its own function below, named after the paper. Vectors are
tuples of floats (they live in registers; nothing is allocated in the hot path), 6-vectors are
``(force_x, force_y, force_z, torque_x, torque_y, torque_z)``, torques about O.

The full 12-state derivative adds the kinematics: position rate ``S^T V`` and Euler-angle rates
(3-2-1 angles). The simulator, the environments, trim and linearization all call :func:`rhs`
(or its batched twin :func:`rhs_batch`, which calls it row by row).

Integer switches (module constants): ``formulation`` is :data:`KIRCHHOFF` (corrected torque
equation) or :data:`PAPER` (Eq. 21 as printed); ``aero`` is :data:`AERO_OFF`,
:data:`AERO_POTENTIAL` (ideal Munk moment only) or :data:`AERO_FULL`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .layout import (
    FIN_STRIDE,
    I_AX,
    I_AZ,
    I_ENG_X,
    I_ENG_Y,
    I_ENG_Z,
    I_ETAK,
    I_FIN,
    I_FIN_CD,
    I_FIN_CLA,
    I_FIN_CNMAX,
    I_FIN_DMAX,
    I_FIN_Q,
    I_G,
    I_JA,
    I_M,
    I_MA,
    I_MB,
    I_MBA,
    I_MINV,
    I_MU_MAX,
    I_MU_MIN,
    I_MV,
    I_NSTRIP,
    I_QSCD0,
    I_STRIP,
    I_TAIL_MAX,
    I_TAIL_X,
    I_TMAX,
    I_TMIN_RATIO,
    N_FINS,
)

KIRCHHOFF = 0
PAPER = 1
AERO_OFF = 0
AERO_POTENTIAL = 1
AERO_FULL = 2

_JIT = {"cache": True, "fastmath": False, "nogil": True}


# ----------------------------------------------------------------------------- vector helpers
@njit(**_JIT)
def cross(a, b):
    """``a x b`` for 3-tuples."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(**_JIT)
def _diag(P, i, a):
    """``diag(P[i:i+3]) a``."""
    return (P[i] * a[0], P[i + 1] * a[1], P[i + 2] * a[2])


@njit(**_JIT)
def _clip(x, lo, hi):
    return lo if x < lo else (hi if x > hi else x)


# ----------------------------------------------------------------------------- frames
@njit(**_JIT)
def dcm_ned_to_body(phi, theta, psi):
    """Rotation ``S`` from NED to body axes, 3-2-1 Euler angles, as a row-major 9-tuple."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return (ct * cp, ct * sp, -st,
            sf * st * cp - cf * sp, sf * st * sp + cf * cp, sf * ct,
            cf * st * cp + sf * sp, cf * st * sp - sf * cp, cf * ct)


@njit(**_JIT)
def _S_mul(S, a):
    """``S a`` (NED -> body)."""
    return (S[0] * a[0] + S[1] * a[1] + S[2] * a[2],
            S[3] * a[0] + S[4] * a[1] + S[5] * a[2],
            S[6] * a[0] + S[7] * a[1] + S[8] * a[2])


@njit(**_JIT)
def _ST_mul(S, a):
    """``S^T a`` (body -> NED)."""
    return (S[0] * a[0] + S[3] * a[1] + S[6] * a[2],
            S[1] * a[0] + S[4] * a[1] + S[7] * a[2],
            S[2] * a[0] + S[5] * a[1] + S[8] * a[2])


@njit(**_JIT)
def euler_rates(phi, theta, p, q, r):
    """3-2-1 Euler-angle rates from body rates (singular at theta = +/-90 deg)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, tt = math.cos(theta), math.tan(theta)
    a = q * sf + r * cf
    return (p + a * tt, q * cf - r * sf, a / ct)


# ----------------------------------------------------------------------------- Eq. 23 terms
@njit(**_JIT)
def F_g(P, S):
    """Gravity and buoyancy, Eq. 27: ``[S (m - m_B) a_g ; OC x (S m a_g)]``, ``a_g = [0, 0, g]``.

    ``S a_g`` is ``g`` times the third column of ``S``: the local vertical in body axes.
    """
    g = P[I_G]
    ga = (S[2] * g, S[5] * g, S[8] * g)
    dm = P[I_M] - P[I_MB]
    m = P[I_M]
    OC = (P[I_AX], 0.0, P[I_AZ])
    t = cross(OC, (m * ga[0], m * ga[1], m * ga[2]))
    return (dm * ga[0], dm * ga[1], dm * ga[2], t[0], t[1], t[2])


@njit(**_JIT)
def F_k(P, V, w, formulation):
    """Kinematic (Coriolis and centripetal) terms, Eqs. 16 and 21.

    Force (Eq. 16): ``-m omega x (omega x OC) - omega x (M_a V)``.

    Torque, ``formulation == PAPER`` (Eq. 21 as printed):
    ``-omega x (J_a omega) - omega x (OC x m V)``.

    Torque, ``formulation == KIRCHHOFF``: ``-omega x (J_a omega) - m OC x (omega x V)``, the
    rigid-body torque about a moving origin (``dH_O/dt = T_O - V_O x p``; Fossen's
    ``m r_g x (omega x v)``). The potential-flow Munk moment, the remaining Kirchhoff term,
    is counted once, in :func:`F_a`.
    """
    m = P[I_M]
    OC = (P[I_AX], 0.0, P[I_AZ])
    wxOC = cross(w, OC)
    a = cross(w, wxOC)
    b = cross(w, _diag(P, I_MA, V))
    Ja_w = (P[I_JA + 0] * w[0] + P[I_JA + 1] * w[1] + P[I_JA + 2] * w[2],
            P[I_JA + 3] * w[0] + P[I_JA + 4] * w[1] + P[I_JA + 5] * w[2],
            P[I_JA + 6] * w[0] + P[I_JA + 7] * w[1] + P[I_JA + 8] * w[2])
    c = cross(w, Ja_w)
    if formulation == PAPER:
        d = cross(w, cross(OC, (m * V[0], m * V[1], m * V[2])))
    else:
        wxV = cross(w, V)
        d = cross(OC, (m * wxV[0], m * wxV[1], m * wxV[2]))
    return (-m * a[0] - b[0], -m * a[1] - b[1], -m * a[2] - b[2],
            -c[0] - d[0], -c[1] - d[1], -c[2] - d[2])


@njit(**_JIT)
def F_w(P, w, Vw):
    """Wind-induced force, Eqs. 35-38 for a wind constant in NED and ``omega_w = 0``.

    ``Vdot_w = -omega x V_w`` (Eq. 37), so ``F_w = -M_Ba (omega x V_w) + omega x (M_Ba V_w)``
    (Eq. 38), with zero torque. For the spheroid (Eq. 39) this is Eq. 40,
    ``(a - b) [v_w r - w_w q, u_w r, -u_w q]``.
    """
    a = _diag(P, I_MBA, cross(w, Vw))
    b = cross(w, _diag(P, I_MBA, Vw))
    return (b[0] - a[0], b[1] - a[1], b[2] - a[2], 0.0, 0.0, 0.0)


@njit(**_JIT)
def munk_moment(P, Va, eta):
    """Potential-flow hull moment ``-eta V_a x (M_v V_a)`` (Munk).

    For ``V_a = (u, 0, w)`` its pitch component is ``eta (b' - a') u w``: nose-up for a positive
    angle of attack, the classic destabilising airship moment.
    """
    t = cross(Va, _diag(P, I_MV, Va))
    return (-eta * t[0], -eta * t[1], -eta * t[2])


@njit(**_JIT)
def fin_deflection(P, j, u):
    """X-tail mixing for the fin whose slots start at ``j``: elevator ``u[3]``, rudder ``u[4]``,
    aileron ``u[5]`` give ``delta_i = mix_e,i delta_e + mix_r,i delta_r + mix_a,i delta_a``,
    clipped to the surface's deflection limit.
    """
    dmax = P[I_FIN_DMAX]
    return _clip(P[j + 5] * u[3] + P[j + 6] * u[4] + P[j + 7] * u[5], -dmax, dmax)


@njit(**_JIT)
def _fin_force(P, j, Va, w, delta):
    """Normal force of one fin (slots from ``j``) and its moment about O.

    Local air velocity ``V_f = V_a + omega x r_f``; ``u_f`` its chordwise and ``v_n`` its
    normal component. Incidence ``alpha = atan2(v_n, |u_f|)`` (reversed flow mirrored), normal
    force coefficient ``C_N = clip(C_La alpha - C_d delta u_f/|V_p|, -C_Nmax, C_Nmax)`` and
    force ``-0.5 rho S_f eta_f |V_p|^2 C_N`` along the fin normal. Valid at any incidence:
    linear up to the stall angle, capped beyond it; the control term reverses with the flow.
    """
    r = (P[j], P[j + 1], P[j + 2])
    n = (0.0, P[j + 3], P[j + 4])
    wr = cross(w, r)
    uf = Va[0] + wr[0]
    vn = (Va[1] + wr[1]) * n[1] + (Va[2] + wr[2]) * n[2]
    vp2 = uf * uf + vn * vn
    if vp2 == 0.0:
        return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    alpha = math.atan2(vn, abs(uf))
    cn = P[I_FIN_CLA] * alpha - P[I_FIN_CD] * delta * uf / math.sqrt(vp2)
    cmax = P[I_FIN_CNMAX]
    cn = _clip(cn, -cmax, cmax)
    fn = -P[I_FIN_Q] * vp2 * cn
    f = (0.0, fn * n[1], fn * n[2])
    t = cross(r, f)
    return (f[0], f[1], f[2], t[0], t[1], t[2])


@njit(**_JIT)
def F_a(P, Va, w, u, aero):
    """Aerodynamics (not given by the paper): a component build-up valid at any incidence.

    - hull axial drag ``-0.5 rho Vol^(2/3) C_D0 u_a |u_a|``;
    - hull viscous cross-flow, strip integral over the spheroid of the local cross-flow
      ``(v_a + r x, w_a - q x)``: force per length ``-0.5 rho (eta C_dc) 2R(x) |v_c| v_c``, so it
      damps rotation even at zero airspeed;
    - Munk moment ``-eta_k V_a x (M_v V_a)``;
    - four X fins, each with its local velocity, lift slope, stall cap and control deflection.

    ``aero == AERO_POTENTIAL`` keeps only the ideal Munk moment (``eta = 1``), the inviscid
    part that conserves energy with the Kirchhoff formulation. Zero at zero airspeed and rates.
    """
    if aero == AERO_OFF:
        return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if aero == AERO_POTENTIAL:
        t = munk_moment(P, Va, 1.0)
        return (0.0, 0.0, 0.0, t[0], t[1], t[2])
    X = -P[I_QSCD0] * Va[0] * abs(Va[0])
    Y = 0.0
    Z = 0.0
    L = 0.0
    M = 0.0
    N = 0.0
    for k in range(int(P[I_NSTRIP])):
        xk = P[I_STRIP + 2 * k]
        ck = P[I_STRIP + 2 * k + 1]
        vc = Va[1] + w[2] * xk
        wc = Va[2] - w[1] * xk
        s = ck * math.sqrt(vc * vc + wc * wc)
        dY = -s * vc
        dZ = -s * wc
        Y += dY
        Z += dZ
        M -= xk * dZ
        N += xk * dY
    t = munk_moment(P, Va, P[I_ETAK])
    L += t[0]
    M += t[1]
    N += t[2]
    for i in range(N_FINS):
        j = I_FIN + i * FIN_STRIDE
        f = _fin_force(P, j, Va, w, fin_deflection(P, j, u))
        X += f[0]
        Y += f[1]
        Z += f[2]
        L += f[3]
        M += f[4]
        N += f[5]
    return (X, Y, Z, L, M, N)


@njit(**_JIT)
def F_p(P, u):
    """Propulsion (not given by the paper): two vectored engines and the tail motor.

    Engines at ``(x_e, +y_e, z_e)`` (starboard, thrust ``u[0]``) and ``(x_e, -y_e, z_e)`` (port,
    ``u[1]``), each T_min..T_max (T_min = 0 without reverse; ``T_min = P[I_TMIN_RATIO]
    T_max``), tilted together by ``mu = u[2]`` along ``(cos mu, 0, -sin mu)`` (0 forward,
    +90 deg up). More starboard than port thrust yaws the nose to port (negative
    yaw moment). Tail motor: lateral force ``u[6]`` at ``(x_t, 0, 0)``; positive pushes the
    tail to starboard, a negative yaw moment. Commands are saturated at the actuator limits.
    """
    tmax = P[I_TMAX]
    tmin = P[I_TMIN_RATIO] * tmax
    Ts = _clip(u[0], tmin, tmax)
    Tp = _clip(u[1], tmin, tmax)
    mu = _clip(u[2], P[I_MU_MIN], P[I_MU_MAX])
    Tt = _clip(u[6], -P[I_TAIL_MAX], P[I_TAIL_MAX])
    c, s = math.cos(mu), math.sin(mu)
    x, y, z = P[I_ENG_X], P[I_ENG_Y], P[I_ENG_Z]
    T = Ts + Tp
    # r x d with d = (c, 0, -s): (-y s, z c + x s, -y c), summed over both engines.
    L = -y * s * (Ts - Tp)
    M = (z * c + x * s) * T
    N = -y * c * (Ts - Tp) + P[I_TAIL_X] * Tt
    return (T * c, Tt, -T * s, L, M, N)


# ----------------------------------------------------------------------------- assembly
@njit(**_JIT)
def airspeed(x, wind_ned):
    """Airspeed ``V_a = V - S V_w^NED`` (Eq. 36) in body axes, and ``S``."""
    S = dcm_ned_to_body(x[3], x[4], x[5])
    Vw = _S_mul(S, (wind_ned[0], wind_ned[1], wind_ned[2]))
    return (x[6] - Vw[0], x[7] - Vw[1], x[8] - Vw[2]), Vw, S


@njit(**_JIT)
def terms(x, u, wind_ned, P, formulation, aero, out):
    """Write ``F_a, F_g, F_p, F_k, F_w`` (rows of ``out``, shape (5, 6)) at one state."""
    Va, Vw, S = airspeed(x, wind_ned)
    V = (x[6], x[7], x[8])
    w = (x[9], x[10], x[11])
    fa = F_a(P, Va, w, u, aero)
    fg = F_g(P, S)
    fp = F_p(P, u)
    fk = F_k(P, V, w, formulation)
    fw = F_w(P, w, Vw)
    for i in range(6):
        out[0, i] = fa[i]
        out[1, i] = fg[i]
        out[2, i] = fp[i]
        out[3, i] = fk[i]
        out[4, i] = fw[i]


@njit(**_JIT)
def rhs(x, u, wind_ned, P, formulation, aero, out):
    """The 12-state derivative: kinematics plus ``Mbar_a^-1 (F_a + F_g + F_p + F_k + F_w)``.

    ``x = [N, E, D, phi, theta, psi, u, v, w, p, q, r]``; ``u`` the physical action; writes
    ``out`` (12,).
    """
    Va, Vw, S = airspeed(x, wind_ned)
    V = (x[6], x[7], x[8])
    w = (x[9], x[10], x[11])
    fa = F_a(P, Va, w, u, aero)
    fg = F_g(P, S)
    fp = F_p(P, u)
    fk = F_k(P, V, w, formulation)
    fw = F_w(P, w, Vw)
    pos = _ST_mul(S, V)
    eul = euler_rates(x[3], x[4], w[0], w[1], w[2])
    for i in range(3):
        out[i] = pos[i]
        out[3 + i] = eul[i]
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += P[I_MINV + 6 * i + j] * (fa[j] + fg[j] + fp[j] + fk[j] + fw[j])
        out[6 + i] = acc


@njit(parallel=True, **_JIT)
def rhs_batch(X, U, W, P, formulation, aero, out):
    """:func:`rhs` for each row of ``X`` (N, 12), ``U`` (N, n_u), ``W`` (N, 3)."""
    for i in prange(X.shape[0]):
        rhs(X[i], U[i], W[i], P, formulation, aero, out[i])


# ----------------------------------------------------------------------------- integration
@njit(**_JIT)
def rk4(x, u, wind_ned, P, formulation, aero, dt, nsub, work):
    """Advance ``x`` in place by ``nsub`` classical RK4 steps of ``dt / nsub`` (zero-order-hold
    action). ``work`` is scratch of shape (5, 12). Returns False if the state became non-finite.
    """
    h = dt / nsub
    k1, k2, k3, k4, y = work[0], work[1], work[2], work[3], work[4]
    for _ in range(nsub):
        rhs(x, u, wind_ned, P, formulation, aero, k1)
        for i in range(12):
            y[i] = x[i] + 0.5 * h * k1[i]
        rhs(y, u, wind_ned, P, formulation, aero, k2)
        for i in range(12):
            y[i] = x[i] + 0.5 * h * k2[i]
        rhs(y, u, wind_ned, P, formulation, aero, k3)
        for i in range(12):
            y[i] = x[i] + h * k3[i]
        rhs(y, u, wind_ned, P, formulation, aero, k4)
        for i in range(12):
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    for i in range(12):
        if not math.isfinite(x[i]):
            return False
    return True


@njit(**_JIT)
def step_checked(x, x_new, u, wind_ned, P, formulation, aero, dt, nsub, work):
    """One simulator step: ``x_new = rk4(x)``. Returns 0 on success, 1 if ``u`` holds NaN/inf
    (nothing integrated), 2 if the new state is non-finite."""
    for i in range(u.shape[0]):
        if not math.isfinite(u[i]):
            return 1
    for i in range(12):
        x_new[i] = x[i]
    return 0 if rk4(x_new, u, wind_ned, P, formulation, aero, dt, nsub, work) else 2


@njit(parallel=True, **_JIT)
def rk4_batch(X, U, W, P, formulation, aero, dt, nsub, ok):
    """:func:`rk4` for each row of ``X`` (N, 12) in place; ``ok[i]`` False where non-finite.

    Rows are split into one chunk per thread so that each chunk allocates its scratch once.
    """
    n = X.shape[0]
    nchunk = min(n, 64)
    for c in prange(nchunk):
        work = np.empty((5, 12))
        for i in range(c * n // nchunk, (c + 1) * n // nchunk):
            ok[i] = rk4(X[i], U[i], W[i], P, formulation, aero, dt, nsub, work)
