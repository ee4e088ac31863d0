"""The seed paper's closed-form hover analysis (Sec. III.D-F, Eqs. 43-57), done exactly.

Hover (Sec. III.D): airspeed zero, so the inertial velocity equals the wind, ``V = V_w``;
``omega = 0``; level attitude; no aerodynamics, no thrust; neutral buoyancy ``m = m_B``. The
small-perturbation equations are Eq. 44 (with the typo of its row 6 corrected, see below),

    [M_av 0; 0 M_ah] d/dt [du dw dq dv dp dr] = R(V_w) [du ... dr dtheta dphi],

split into the longitudinal state ``[u, w, q, theta]`` and the lateral one ``[v, p, r, phi]``
when the wind lies in the vertical plane (``v_w = 0``, Eqs. 47-50). The paper then replaces
the inverses of ``M_av`` and ``M_ah`` by sparse approximations ``n_ij`` (Eqs. 51-52, valid
for ``a_x ~ 0``, ``J_xz ~ 0``), which gives Eqs. 53-54 and the polynomials of Eqs. 55-56.

Here each is a function of the parameters and the body-axis wind ``(u_w, v_w, w_w)``:

- ``exact`` forms invert ``M_av`` and ``M_ah`` exactly (Eqs. 49-50);
- ``approx`` forms are Eqs. 53-54 as printed, with ``n_ij`` the entries of the exact inverse
  that Eqs. 51-52 keep (the dropped entries, ``n_uw``, ``n_wq``, ``n_vr``, ``n_pr``, are
  first order in ``a_x`` and ``J_xz``);
- :func:`roll_polynomial_eq56` gives Eq. 56 corrected (the printed one swaps two terms, see
  its docstring), or as printed.

Two things follow with exact inverses (``../shared/design/model.md``):

- ``n_uq (m + a) = -m a_z n_qq``, so Eq. 55 reads ``s^2 - n_qq m a_z w_w s + n_qq m g a_z``:
  the pitch pendulum ``omega_theta^2 = n_qq m g a_z`` and its damping depends on the
  vertical wind only;
- ``n_pp m a_z - n_vp (m + b) = 0``, so the longitudinal wind drops out of Eq. 56 entirely:
  the roll pendulum ``omega_phi^2 = n_pp m g a_z`` does not move with ``u_w``.

The functions take ``formulation="paper"`` (Eq. 21 as printed, the paper's analysis) or
``"kirchhoff"`` (the corrected torque ``-m OC x (omega x V)``), the two formulations of
:class:`~airship_gym.AirshipModel`; they differ only in the torque rows of Eq. 44.
"""

from __future__ import annotations

import math

import numpy as np

from ..parameters.airship import AirshipParams
from ..util.validation import as_finite_array

__all__ = [
    "hover_mass_matrices", "hover_coupled", "hover_longitudinal_exact", "hover_lateral_exact",
    "hover_inverse_approx", "hover_longitudinal_approx", "hover_lateral_approx",
    "pitch_polynomial_eq55", "roll_polynomial_eq56", "hover_pendulum_frequencies",
    "HOVER_COUPLED_STATES",
]

#: State order of :func:`hover_coupled` (Eq. 44 reordered, with the two attitude angles).
HOVER_COUPLED_STATES = ("u", "w", "q", "theta", "v", "p", "r", "phi")
_FORMULATIONS = ("paper", "kirchhoff")


def _check(params, wind_body, formulation="paper", lateral_wind_ok=False):
    if not isinstance(params, AirshipParams):
        raise ValueError(f"params must be an AirshipParams, got {type(params).__name__}")
    if formulation not in _FORMULATIONS:
        raise ValueError(f"formulation must be one of {_FORMULATIONS}, got {formulation!r}")
    if abs(params.m - params.m_B) > 1e-9 * params.m_B:
        raise ValueError("the hover analysis of Sec. III.D assumes neutral buoyancy m = m_B; "
                         f"got m = {params.m:.6g} kg, m_B = {params.m_B:.6g} kg")
    wb = as_finite_array(wind_body, "wind_body", 3, allow_batch=False)
    if not lateral_wind_ok and wb[1] != 0.0:
        raise ValueError("Eqs. 47-56 assume a wind in the vertical plane (v_w = 0), got "
                         f"v_w = {wb[1]!r}; use hover_coupled() (Eqs. 44, 57) for a lateral wind")
    return wb


def _symbols(p: AirshipParams):
    """``m, a, b, a_x, a_z, g`` in the paper's notation (``a, b`` = added masses a', b')."""
    return p.m, p.M_v[0, 0], p.M_v[1, 1], p.a_x, p.a_z, p.g


def hover_mass_matrices(params: AirshipParams) -> tuple[np.ndarray, np.ndarray]:
    """``M_av`` and ``M_ah`` of Eq. 46: the longitudinal and lateral blocks of Eq. 45.

    ``M_av`` acts on ``[u, w, q]``, ``M_ah`` on ``[v, p, r]``; together they are ``Mbar_a``
    (Eq. 24) reordered, which is block diagonal in this split for any ``a_x``, ``J_xz``.
    """
    if not isinstance(params, AirshipParams):
        raise ValueError(f"params must be an AirshipParams, got {type(params).__name__}")
    M = params.Mbar_a
    lon, lat = [0, 2, 4], [1, 3, 5]
    return M[np.ix_(lon, lon)].copy(), M[np.ix_(lat, lat)].copy()


def hover_coupled(params: AirshipParams, wind_body, formulation: str = "paper") -> np.ndarray:
    """The full hover linearization, Eq. 44 with exact inverses, for any constant wind.

    Parameters
    ----------
    params : AirshipParams
        Neutrally buoyant airship.
    wind_body : array_like (3,)
        Wind ``(u_w, v_w, w_w)`` in body axes at the level hover attitude, m/s.
    formulation : {"paper", "kirchhoff"}
        Torque equation: Eq. 21 as printed, or the corrected one.

    Returns
    -------
    ndarray (8, 8)
        ``A`` in the state order :data:`HOVER_COUPLED_STATES` = ``[u, w, q, theta, v, p, r,
        phi]``.

    Notes
    -----
    Right-hand side of Eq. 44, ``formulation="paper"``, from Eqs. 27, 16, 21 and 40 with
    ``S ~ I + [dtheta]`` (Eq. 42)::

        u: (m+a)(v_w dr - w_w dq)           v: (m+b)(w_w dp - u_w dr)
        w: (m+b)(u_w dq - v_w dp)           p: m(-g a_z dphi + a_z u_w dr - a_x v_w dq
        q: m(-g a_z dtheta + a_z v_w dr                 - a_x w_w dr)
              + a_x v_w dp)                 r: m(g a_x dphi - a_z u_w dp - a_z v_w dq
                                                      + a_x w_w dp)

    (row 6 as printed has ``g a_z dphi`` and ``a_z w_w dp``: a typo, since Eqs. 43 and 48
    give ``g a_x dphi`` and ``a_x w_w dp``). The force rows come from ``-domega x (M_a V_w)``
    (Eq. 16) plus Eq. 40, which sum to ``-M_Ba (domega x V_w)`` at ``m = m_B``; the torque rows
    from ``-domega x (OC x m V_w)`` (Eq. 21) and gravity. With ``formulation="kirchhoff"`` the
    wind part of the torque is ``-m OC x (domega x V_w)`` instead.
    """
    u_w, v_w, w_w = _check(params, wind_body, formulation, lateral_wind_ok=True)
    m, a, b, ax, az, g = _symbols(params)
    # Index map into the 8-state [u, w, q, theta, v, p, r, phi].
    U, W, Q, TH, V, PP, R, PH = range(8)
    F = np.zeros((6, 8))  # rows: forces/torques on u, w, q, v, p, r
    # Force rows, -M_Ba (domega x V_w): domega x V_w = (q w_w - r v_w, r u_w - p w_w,
    # p v_w - q u_w).
    F[0, R], F[0, Q] = (m + a) * v_w, -(m + a) * w_w
    F[1, Q], F[1, PP] = (m + b) * u_w, -(m + b) * v_w
    F[3, PP], F[3, R] = (m + b) * w_w, -(m + b) * u_w
    # Gravity torque OC x (S m a_g), S a_g ~ g (-dtheta, dphi, 1): (-a_z dphi, -a_z dtheta,
    # a_x dphi) m g (the constant -m g a_x pitch torque is not a perturbation).
    F[2, TH] = -m * g * az
    F[4, PH] = -m * g * az
    F[5, PH] = m * g * ax
    if formulation == "paper":
        # -domega x c, c = OC x V_w = (-a_z v_w, a_z u_w - a_x w_w, a_x v_w).
        c1, c2, c3 = -az * v_w, az * u_w - ax * w_w, ax * v_w
        # -(q c3 - r c2, r c1 - p c3, p c2 - q c1), times m.
        F[4, Q] += -m * c3
        F[4, R] += m * c2
        F[2, R] += -m * c1
        F[2, PP] += m * c3
        F[5, PP] += -m * c2
        F[5, Q] += m * c1
    else:
        # -m OC x (domega x V_w): with d = domega x V_w, OC x d = (-a_z d2, a_z d1 - a_x d3,
        # a_x d2), so the torque is m (a_z d2, -a_z d1 + a_x d3, -a_x d2).
        d1 = np.zeros(8)
        d2 = np.zeros(8)
        d3 = np.zeros(8)
        d1[Q], d1[R] = w_w, -v_w
        d2[R], d2[PP] = u_w, -w_w
        d3[PP], d3[Q] = v_w, -u_w
        F[4] += m * az * d2
        F[2] += m * (-az * d1 + ax * d3)
        F[5] += -m * ax * d2
    M_av, M_ah = hover_mass_matrices(params)
    A = np.zeros((8, 8))
    A[[U, W, Q]] = np.linalg.solve(M_av, F[0:3])
    A[[V, PP, R]] = np.linalg.solve(M_ah, F[3:6])
    A[TH, Q] = 1.0  # dtheta/dt = q at level attitude
    A[PH, PP] = 1.0  # dphi/dt = p
    return A


def hover_longitudinal_exact(params: AirshipParams, wind_body,
                             formulation: str = "paper") -> np.ndarray:
    """``A_v`` of Eq. 49 (from Eq. 47) with the exact inverse of ``M_av``.

    State ``[u, w, q, theta]``; requires ``v_w = 0``::

        A_v = [M_av 0; 0 1]^-1 [[0, 0, -(m+a) w_w, 0],
                                [0, 0,  (m+b) u_w, 0],
                                [0, 0,  0,        -m g a_z],
                                [0, 0,  1,         0]]

    (``formulation="kirchhoff"`` adds ``-m a_z w_w - m a_x u_w`` to the ``(q, q)`` entry
    of the bracket, which cancels the wind exactly: Galilean invariance.)
    """
    _check(params, wind_body, formulation)
    return hover_coupled(params, wind_body, formulation)[:4, :4].copy()


def hover_lateral_exact(params: AirshipParams, wind_body,
                        formulation: str = "paper") -> np.ndarray:
    """``A_h`` of Eq. 50 (from Eq. 48) with the exact inverse of ``M_ah``.

    State ``[v, p, r, phi]``; requires ``v_w = 0``::

        A_h = [M_ah 0; 0 1]^-1 [[0, (m+b) w_w,            -(m+b) u_w,             0],
                                [0, 0,                     m (a_z u_w - a_x w_w), -m g a_z],
                                [0, -m (a_z u_w - a_x w_w), 0,                      m g a_x],
                                [0, 1,                     0,                      0]]
    """
    _check(params, wind_body, formulation)
    return hover_coupled(params, wind_body, formulation)[4:, 4:].copy()


def hover_inverse_approx(params: AirshipParams) -> dict[str, float]:
    """The ``n_ij`` of Eqs. 51-52: entries of the exact inverses that the paper keeps.

    ``M_av^-1 ~ [[n_uu, 0, n_uq], [0, n_ww, 0], [n_uq, 0, n_qq]]`` and
    ``M_ah^-1 ~ [[n_vv, n_vp, 0], [n_vp, n_pp, 0], [0, 0, n_rr]]``. The dropped entries
    (returned too, as ``n_uw``, ``n_wq``, ``n_vr``, ``n_pr``) vanish when ``a_x = J_xz = 0``;
    then the approximation is exact.
    """
    M_av, M_ah = hover_mass_matrices(params)
    Nv, Nh = np.linalg.inv(M_av), np.linalg.inv(M_ah)
    return {"n_uu": Nv[0, 0], "n_ww": Nv[1, 1], "n_qq": Nv[2, 2], "n_uq": Nv[0, 2],
            "n_vv": Nh[0, 0], "n_pp": Nh[1, 1], "n_rr": Nh[2, 2], "n_vp": Nh[0, 1],
            "n_uw": Nv[0, 1], "n_wq": Nv[1, 2], "n_vr": Nh[0, 2], "n_pr": Nh[1, 2]}


def hover_longitudinal_approx(params: AirshipParams, wind_body) -> np.ndarray:
    """``A_v`` of Eq. 53 as printed (formulation "paper", approximate ``n_ij``).

    ::

        [[0, 0, -n_uu (m+a) w_w, -n_uq m g a_z],
         [0, 0,  n_ww (m+b) u_w,  0],
         [0, 0, -n_uq (m+a) w_w, -n_qq m g a_z],
         [0, 0,  1,               0]]
    """
    u_w, _, w_w = _check(params, wind_body)
    m, a, b, ax, az, g = _symbols(params)
    n = hover_inverse_approx(params)
    return np.array([
        [0.0, 0.0, -n["n_uu"] * (m + a) * w_w, -n["n_uq"] * m * g * az],
        [0.0, 0.0, n["n_ww"] * (m + b) * u_w, 0.0],
        [0.0, 0.0, -n["n_uq"] * (m + a) * w_w, -n["n_qq"] * m * g * az],
        [0.0, 0.0, 1.0, 0.0],
    ])


def hover_lateral_approx(params: AirshipParams, wind_body) -> np.ndarray:
    """``A_h`` of Eq. 54 as printed (formulation "paper", approximate ``n_ij``).

    ::

        [[0, n_vv (m+b) w_w, -n_vv (m+b) u_w + n_vp m a_z u_w, -n_vp m g a_z],
         [0, n_vp (m+b) w_w, -n_vp (m+b) u_w + n_pp m a_z u_w, -n_pp m g a_z],
         [0, -n_rr m a_z u_w, 0,                                 n_rr m g a_x],
         [0, 1,               0,                                 0]]

    Besides the dropped inverse entries, Eq. 54 drops the ``a_x w_w`` terms of Eq. 50 (but
    keeps ``n_rr m g a_x``).
    """
    u_w, _, w_w = _check(params, wind_body)
    m, a, b, ax, az, g = _symbols(params)
    n = hover_inverse_approx(params)
    return np.array([
        [0.0, n["n_vv"] * (m + b) * w_w,
         -n["n_vv"] * (m + b) * u_w + n["n_vp"] * m * az * u_w, -n["n_vp"] * m * g * az],
        [0.0, n["n_vp"] * (m + b) * w_w,
         -n["n_vp"] * (m + b) * u_w + n["n_pp"] * m * az * u_w, -n["n_pp"] * m * g * az],
        [0.0, -n["n_rr"] * m * az * u_w, 0.0, n["n_rr"] * m * g * ax],
        [0.0, 1.0, 0.0, 0.0],
    ])


def pitch_polynomial_eq55(params: AirshipParams, wind_body, exact: bool = False) -> np.ndarray:
    """Pitch characteristic polynomial, Eq. 55, highest power first.

    ``exact=False``: Eq. 55 as printed, ``s^2 + n_uq (m+a) w_w s + n_qq m g a_z`` (with
    ``n_uq < 0`` this is ``s^2 - n_qq m a_z w_w s + n_qq m g a_z`` when ``a_x = 0``).
    ``exact=True``: the characteristic polynomial of the ``(q, theta)`` block of the exact
    Eq. 49; ``A_v`` has zero ``u`` and ``w`` columns, so ``det(sI - A_v) = s^2`` times it.
    Formulation "paper" (the paper's analysis).
    """
    wb = _check(params, wind_body)
    if exact:
        A = hover_longitudinal_exact(params, wb)
        return np.array([1.0, -A[2, 2], -A[2, 3]])
    m, a, _, _, az, g = _symbols(params)
    n = hover_inverse_approx(params)
    return np.array([1.0, n["n_uq"] * (m + a) * wb[2], n["n_qq"] * m * g * az])


def roll_polynomial_eq56(params: AirshipParams, wind_body, exact: bool = False,
                         as_printed: bool = False) -> np.ndarray:
    """Lateral characteristic polynomial of ``(p, r, phi)``, Eq. 56, highest power first.

    With ``K = n_pp m a_z - n_vp (m+b)`` the characteristic polynomial of Eq. 54's
    ``(p, r, phi)`` block is (``det(sI - A)`` expanded along the ``phi`` row)::

        s^3 - n_vp (m+b) w_w s^2 + (n_pp m g a_z + u_w^2 K n_rr m a_z) s
            - u_w K n_rr m g a_x

    The printed Eq. 56 has the last two coefficients' wind terms exchanged,
    ``+ m g (n_pp a_z - n_rr a_x u_w K) s + u_w K n_rr m a_z u_w``, which is dimensionally
    inconsistent (its ``s`` term has units 1/s^3, its constant 1/s^2); ``as_printed=True``
    returns that version. The two agree when ``a_x = 0`` and ``K = 0``; with exact inverses
    ``K = 0`` whenever ``a_x = J_xz = 0``.

    ``exact=True``: the characteristic polynomial of the ``(p, r, phi)`` block of the exact
    Eq. 50 (its ``v`` column is zero, so ``det(sI - A_h) = s`` times it). Formulation
    "paper".
    """
    wb = _check(params, wind_body)
    if exact:
        if as_printed:
            raise ValueError("as_printed applies to the approximate (exact=False) polynomial")
        A = hover_lateral_exact(params, wb)[1:, 1:]
        return np.real(np.poly(A))
    u_w, _, w_w = wb
    m, a, b, ax, az, g = _symbols(params)
    n = hover_inverse_approx(params)
    K = n["n_pp"] * m * az - n["n_vp"] * (m + b)
    c2 = -n["n_vp"] * (m + b) * w_w
    if as_printed:
        return np.array([1.0, c2, m * g * (n["n_pp"] * az - n["n_rr"] * ax * u_w * K),
                         u_w * K * n["n_rr"] * m * az * u_w])
    return np.array([1.0, c2, n["n_pp"] * m * g * az + u_w**2 * K * n["n_rr"] * m * az,
                     -u_w * K * n["n_rr"] * m * g * ax])


def hover_pendulum_frequencies(params: AirshipParams) -> tuple[float, float]:
    """Undamped hover pendulum frequencies ``(omega_theta, omega_phi)``, rad/s.

    ``omega_theta^2 = n_qq m g a_z``, ``n_qq = 1 / (J_y + M_qdot - (m a_z)^2 / (m + a'))``
    and ``omega_phi^2 = n_pp m g a_z``, ``n_pp = 1 / (J_x + L_pdot - (m a_z)^2 / (m + b'))``
    (exact inverses; ``a_x = J_xz = 0`` assumed by the formula, the entries themselves are
    taken from the exact inverses).
    """
    _check(params, (0.0, 0.0, 0.0))
    n = hover_inverse_approx(params)
    m, _, _, _, az, g = _symbols(params)
    return math.sqrt(n["n_qq"] * m * g * az), math.sqrt(n["n_pp"] * m * g * az)
