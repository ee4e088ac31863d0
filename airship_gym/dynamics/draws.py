"""The parameter vector of an airship drawn from its uncertainty, without building it.

:func:`parameter_vector` gives ``AirshipModel(dist.draw(z, scale)).P`` to the bit, with the
formulas of :class:`~airship_gym.parameters.AirshipParams` and
:func:`~airship_gym.dynamics.layout.pack` compiled: what an environment's reset needs (0.03 ms
against 0.27 ms for drawing the airship and building its model). It lives beside the layout it
writes, so that :mod:`airship_gym.parameters` imports nothing of the dynamics.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..parameters.airship import AirshipParams
from ..parameters.uncertainty import HEAVINESS, PACKED_FIELDS, ParameterDistribution
from . import layout as L

__all__ = ["parameter_vector", "positive_definite_with_margin"]

#: Order of the values :func:`_pack_draw` works on (its field codes index this tuple).
_VALUE_FIELDS = ("mass", "a_x", "a_z", "J_x", "J_y", "J_z", "J_xz", "C_D0", "eta_Cdc", "eta_k",
                 "fin_lift_slope", "fin_stall_angle", "fin_efficiency", "fin_control_slope",
                 "thrust_max", "tail_thrust_max")
_FIELD_CODES = {HEAVINESS: -1, **{n: i for i, n in enumerate(_VALUE_FIELDS)}}


def _base_values(base: AirshipParams) -> np.ndarray:
    return np.array([float(getattr(base, n)) for n in _VALUE_FIELDS])


@njit(cache=True, nogil=True)
def positive_definite_with_margin(M) -> bool:
    """True when the symmetric (6, 6) ``M`` is positive definite with a margin: every pivot
    ``d_j = M_jj - sum_k L_jk^2`` of its Cholesky factorization ``M = L L^T`` is above 1 % of
    its Frobenius norm. (False does not mean indefinite: the caller then asks
    ``numpy.linalg.eigvalsh``.)"""
    fro = 0.0
    for i in range(6):
        for j in range(6):
            fro += M[i, j] * M[i, j]
    fro = math.sqrt(fro)
    Lc = np.zeros((6, 6))
    for j in range(6):
        d = M[j, j]
        for k in range(j):
            d -= Lc[j, k] * Lc[j, k]
        if not d > 0.01 * fro:
            return False
        Lc[j, j] = math.sqrt(d)
        for i in range(j + 1, 6):
            t = M[i, j]
            for k in range(j):
                t -= Lc[i, k] * Lc[j, k]
            Lc[i, j] = t / Lc[j, j]
    return True


@njit(cache=True, nogil=True)
def _pack_draw(P, Mbar, z, scale, fields, lo, span, nominal, v, const, M_v, J_v, R, wg):
    """Write the airship of uniforms ``z`` into ``P`` (all but the inverse mass matrix) and
    its mass matrix into ``Mbar`` (6, 6), as :class:`AirshipParams` and ``layout.pack``
    compute them. ``v`` (the base values, :data:`_VALUE_FIELDS`) is overwritten with the
    drawn ones. Returns True when ``Mbar`` is positive definite with a margin (every Cholesky
    pivot above 1 % of its Frobenius norm, so that its smallest eigenvalue is above
    1e-12 of the norm); False leaves the check to ``numpy.linalg.eigvalsh``."""
    rho, volume, q_drag, q_fin, half_rho, half = const[0], const[1], const[2], const[3], \
        const[4], const[5]
    eta_cdc = -1.0
    for k in range(fields.shape[0]):
        x = lo[k] + span[k] * z[k]  # ParameterDistribution.values
        if scale != 1.0:
            x = nominal[k] + scale * (x - nominal[k])
        f = fields[k]
        if f < 0:  # heaviness: mass = (1 + heaviness) rho Vol
            v[0] = (1.0 + x) * rho * volume
        else:
            v[f] = x
            if f == 8:
                eta_cdc = x
    mass, a_x, a_z = v[0], v[1], v[2]
    # AirshipParams.__post_init__: OC = (a_x, 0, a_z), S_OC = skew(OC), M_a = m I + M_v,
    # J_a = J + J_v, Mbar = [[M_a, -m S_OC], [m S_OC, J_a]]
    S = np.empty((3, 3))
    S[0, 0], S[0, 1], S[0, 2] = 0.0, -a_z, 0.0
    S[1, 0], S[1, 1], S[1, 2] = a_z, 0.0, -a_x
    S[2, 0], S[2, 1], S[2, 2] = -0.0, a_x, 0.0
    J = np.empty((3, 3))
    J[0, 0], J[0, 1], J[0, 2] = v[3], 0.0, -v[6]
    J[1, 0], J[1, 1], J[1, 2] = 0.0, v[4], 0.0
    J[2, 0], J[2, 1], J[2, 2] = -v[6], 0.0, v[5]
    neg = -mass
    for i in range(3):
        for j in range(3):
            Mbar[i, j] = mass * (1.0 if i == j else 0.0) + M_v[i, j]
            Mbar[i, 3 + j] = neg * S[i, j]
            Mbar[3 + i, j] = mass * S[i, j]
            Mbar[3 + i, 3 + j] = J[i, j] + J_v[i, j]
    # layout.pack
    P[L.I_M] = mass
    P[L.I_AX] = a_x
    P[L.I_AZ] = a_z
    for i in range(3):
        P[L.I_MA + i] = Mbar[i, i]
        for j in range(3):
            P[L.I_JA + 3 * i + j] = Mbar[3 + i, 3 + j]
    P[L.I_QSCD0] = q_drag * v[7]
    P[L.I_ETAK] = v[9]
    P[L.I_FIN_Q] = q_fin * v[12]
    P[L.I_FIN_CLA] = v[10]
    P[L.I_FIN_CNMAX] = v[10] * v[11]
    P[L.I_FIN_CD] = v[13]
    P[L.I_TMAX] = v[14]
    P[L.I_TAIL_MAX] = v[15]
    if eta_cdc >= 0.0:
        s = half_rho * eta_cdc * 2.0
        for k in range(R.shape[0]):
            P[L.I_STRIP + 2 * k + 1] = s * R[k] * wg[k] * half
    return positive_definite_with_margin(Mbar)


def _prepare(dist: ParameterDistribution):
    """What :func:`parameter_vector` needs of ``dist`` and its base airship, computed once
    as :func:`~airship_gym.dynamics.layout.pack` does (None when ``dist`` draws a field
    outside :data:`~airship_gym.parameters.uncertainty.PACKED_FIELDS`)."""
    base, clean = dist.base, dist.ranges
    packed = None
    if set(clean) <= PACKED_FIELDS and len(base.fin_angles) == L.N_FINS \
            and base.n_strips <= L.MAX_STRIPS:
        # what parameter_vector needs of the base airship, computed as layout.pack does
        xg, wg = L._leggauss(int(base.n_strips))
        half = 0.5 * base.length
        xk = half * xg
        R = 0.5 * base.diameter * np.sqrt(np.clip(1.0 - (xk / half) ** 2, 0.0, None))
        half_rho = 0.5 * base.rho
        const = np.array([base.rho, base.volume, half_rho * base.volume ** (2.0 / 3.0),
                          half_rho * base.fin_area, half_rho, half])
        fields = np.array([_FIELD_CODES[n] for n in clean], dtype=np.int64)
        lo = np.array([r[0] for r in clean.values()])
        span = np.array([r[1] - r[0] for r in clean.values()])
        nominal = np.array([base.heaviness if n == HEAVINESS else float(getattr(base, n))
                            for n in clean])
        packed = (L.pack(base), fields, lo, span, nominal, _base_values(base), const,
                  np.ascontiguousarray(base.M_v), np.ascontiguousarray(base.J_v),
                  np.ascontiguousarray(R), np.ascontiguousarray(wg))
    return packed


def parameter_vector(dist: ParameterDistribution, z, scale: float = 1.0) -> np.ndarray | None:
    """``AirshipModel(dist.draw(z, scale)).P`` (the compiled model's parameter vector),
    to the bit, without building the airship: what an environment's reset needs.

    The fields that change are written into the base airship's vector by the formulas of
    :class:`~airship_gym.parameters.airship.AirshipParams` and
    :func:`~airship_gym.dynamics.layout.pack` (compiled, the same operations in the same order; the
    inverse of the mass matrix by ``numpy.linalg.inv`` as there). Returns None when the distribution
    draws a field outside :data:`PACKED_FIELDS`, or when the drawn airship's mass matrix is not
    positive definite (``draw`` then raises the airship's own error). The vector is
    read-only, like the model's. With ``dist.calm_trim_only`` the uniforms are
    :meth:`~airship_gym.parameters.ParameterDistribution.uniforms` ``z``, as in ``draw``.
    """
    if not isinstance(dist, ParameterDistribution):
        raise TypeError(f"dist must be a ParameterDistribution, got {type(dist).__name__}")
    packed = dist.__dict__.get("_packed_vector")
    if packed is None:  # prepared once per distribution, kept on it (a frozen dataclass)
        packed = (_prepare(dist),)
        object.__setattr__(dist, "_packed_vector", packed)
    if packed[0] is None:
        return None
    z = np.asarray(z, dtype=np.float64)
    if z.shape != (dist.n_uniforms,):
        raise ValueError(f"z must have shape ({dist.n_uniforms},), got {z.shape}")
    scale = float(scale)
    if not (0.0 <= scale <= 1.0):
        raise ValueError(f"scale must be in [0, 1], got {scale!r}")
    z = dist.uniforms(z, scale)  # calm_trim_only's mirror, as dist.draw applies it
    base_P, fields, lo, span, nominal, values, const, M_v, J_v, R, wg = packed[0]
    P = base_P.copy()
    Mbar = np.empty((6, 6))
    if not _pack_draw(P, Mbar, z, scale, fields, lo, span, nominal, values.copy(), const,
                      M_v, J_v, R, wg) and np.linalg.eigvalsh(Mbar).min() <= 0.0:
        return None
    P[L.I_MINV:L.I_MINV + 36] = np.linalg.inv(Mbar).ravel()
    P.setflags(write=False)  # like AirshipModel.P
    return P

