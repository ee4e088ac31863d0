"""Packing of :class:`~airship_gym.parameters.airship.AirshipParams` into the compiled core's
flat vector.

The compiled right-hand side takes one float64 vector ``P`` (one array argument is the
cheapest thing to pass into numba); the integer constants below name its slots. ``pack`` is
the only writer of that vector.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from ..parameters.airship import AirshipParams

N_FINS = 4
MAX_STRIPS = 32

# scalar slots
I_M = 0  # mass m, kg
I_MB = 1  # buoyancy mass m_B, kg
I_G = 2  # gravity, m/s^2
I_RHO = 3  # air density, kg/m^3
I_AX = 4  # CG offset a_x, m
I_AZ = 5  # CG offset a_z, m
I_MA = 6  # diag of M_a = m I + M_v (3)
I_MBA = 9  # diag of M_Ba = m_B I + M_v (3)
I_MV = 12  # diag of M_v (3)
I_JA = 15  # J_a = J + J_v, row-major (9)
I_MINV = 24  # inverse of Mbar_a, row-major (36)
I_QSCD0 = 60  # 0.5 rho Vol^(2/3) C_D0
I_ETAK = 61  # Munk efficiency eta_k
I_NSTRIP = 62  # number of strip stations
I_FIN_Q = 63  # 0.5 rho S_f eta_f
I_FIN_CLA = 64  # fin normal-force slope, 1/rad
I_FIN_CNMAX = 65  # fin normal-force cap (slope * stall angle)
I_FIN_CD = 66  # fin control slope, 1/rad
I_FIN_DMAX = 67  # surface deflection limit, rad
I_ENG_X = 68
I_ENG_Y = 69
I_ENG_Z = 70
I_TMAX = 71  # max thrust per engine, N
I_MU_MIN = 72
I_MU_MAX = 73
I_TAIL_X = 74
I_TAIL_MAX = 75
I_FIN = 76  # per fin: x, y, z, n_y, n_z, mix_e, mix_r, mix_a (8 each)
FIN_STRIDE = 8
I_STRIP = I_FIN + N_FINS * FIN_STRIDE  # per station: x_k, c_k (2 each)
#: Least thrust per engine over the maximum, thrust_min / thrust_max (0: no reverse; -1:
#: reversible, as much backwards as forwards). A ratio, so that a drawn thrust_max (a gain
#: on the engines) scales the reverse thrust with it.
I_TMIN_RATIO = I_STRIP + 2 * MAX_STRIPS
SIZE = I_TMIN_RATIO + 1

#: Action layout of the model, physical units.
ACTION_NAMES = ("thrust_starboard", "thrust_port", "vectoring", "elevator", "rudder", "aileron",
                "tail_thrust")
ACTION_UNITS = ("N", "N", "rad", "rad", "rad", "rad", "N")
N_ACTIONS = len(ACTION_NAMES)


@functools.cache
def _leggauss(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [-1, 1] (cached: the environments rebuild the
    parameter vector at every randomized reset)."""
    xg, wg = np.polynomial.legendre.leggauss(n)
    xg.setflags(write=False)
    wg.setflags(write=False)
    return xg, wg


def pack(p: AirshipParams) -> np.ndarray:
    """Flatten ``p`` into the parameter vector of the compiled core."""
    if len(p.fin_angles) != N_FINS:
        raise ValueError(f"AirshipParams.fin_angles must hold {N_FINS} fins, got "
                         f"{len(p.fin_angles)}")
    if p.n_strips > MAX_STRIPS:
        raise ValueError(f"AirshipParams.n_strips must be <= {MAX_STRIPS}, got {p.n_strips}")
    P = np.zeros(SIZE)
    P[I_M], P[I_MB], P[I_G], P[I_RHO] = p.m, p.m_B, p.g, p.rho
    P[I_AX], P[I_AZ] = p.a_x, p.a_z
    P[I_MA:I_MA + 3] = np.diag(p.M_a)
    P[I_MBA:I_MBA + 3] = np.diag(p.M_Ba)
    P[I_MV:I_MV + 3] = np.diag(p.M_v)
    P[I_JA:I_JA + 9] = p.J_a.ravel()
    P[I_MINV:I_MINV + 36] = p.Mbar_a_inv.ravel()
    P[I_QSCD0] = 0.5 * p.rho * p.volume ** (2.0 / 3.0) * p.C_D0
    P[I_ETAK] = p.eta_k
    P[I_NSTRIP] = p.n_strips
    P[I_FIN_Q] = 0.5 * p.rho * p.fin_area * p.fin_efficiency
    P[I_FIN_CLA] = p.fin_lift_slope
    P[I_FIN_CNMAX] = p.fin_lift_slope * p.fin_stall_angle
    P[I_FIN_CD] = p.fin_control_slope
    P[I_FIN_DMAX] = p.fin_max_deflection
    P[I_ENG_X], P[I_ENG_Y], P[I_ENG_Z] = p.engine_x, p.engine_y, p.engine_z
    P[I_TMAX] = p.thrust_max
    P[I_TMIN_RATIO] = p.thrust_min / p.thrust_max
    P[I_MU_MIN], P[I_MU_MAX] = p.vectoring_min, p.vectoring_max
    P[I_TAIL_X], P[I_TAIL_MAX] = p.tail_x, p.tail_thrust_max
    for i, gam in enumerate(p.fin_angles):
        c, s = math.cos(gam), math.sin(gam)
        # X-tail mixing: elevator acts on fins with a vertical normal component, rudder on
        # those with a lateral one, aileron on all alike (signs chosen so that positive
        # elevator / rudder / aileron give negative pitch / yaw / roll moments).
        sc = float(np.sign(round(c, 12)))
        ss = float(np.sign(round(s, 12)))
        j = I_FIN + i * FIN_STRIDE
        P[j:j + FIN_STRIDE] = [p.fin_x, p.fin_radius * c, p.fin_radius * s, -s, c,
                               -sc, -ss, -1.0]
    # Cross-flow strip integral over the spheroid hull, x in [-L/2, L/2]:
    # c_k = 0.5 rho (eta C_dc) 2 R(x_k) w_k, so that the station force is -c_k |v_c| v_c.
    xg, wg = _leggauss(int(p.n_strips))
    half = 0.5 * p.length
    xk = half * xg
    R = 0.5 * p.diameter * np.sqrt(np.clip(1.0 - (xk / half) ** 2, 0.0, None))
    ck = 0.5 * p.rho * p.eta_Cdc * 2.0 * R * wg * half
    for k in range(int(p.n_strips)):
        P[I_STRIP + 2 * k] = xk[k]
        P[I_STRIP + 2 * k + 1] = ck[k]
    return P


def action_bounds(p: AirshipParams) -> tuple[np.ndarray, np.ndarray]:
    """Physical lower and upper bounds of the model's action vector (``ACTION_NAMES`` order):
    the actuator limits of ``p`` (``thrust_min .. thrust_max`` per engine, the vectoring
    range, ``+/- fin_max_deflection`` per fin control, ``+/- tail_thrust_max``)."""
    d = p.fin_max_deflection
    t0 = float(p.thrust_min)
    low = np.array([t0, t0, p.vectoring_min, -d, -d, -d, -p.tail_thrust_max])
    high = np.array([p.thrust_max, p.thrust_max, p.vectoring_max, d, d, d, p.tail_thrust_max])
    return low, high
