"""Poles and named modes of a linearized airship model.

:func:`poles` returns the eigenvalues of ``A``, deflating first the states the linearization
leaves exactly decoupled: a zero column ``j`` (nothing depends on state ``j``, e.g. the
position) or a zero row (state ``j`` stays constant, e.g. the yaw rate at hover without
aerodynamics). Either makes ``A`` block triangular after a permutation, so ``0`` is an
eigenvalue and the rest are the eigenvalues of ``A`` without row and column ``j``. Deflating
them exactly matters: the hover has four double zero poles (position and velocity, heading and
yaw rate, in Jordan blocks of size 2), and a general eigensolver places such poles only to
``sqrt(machine precision)``.

:func:`modes` names each pole (one entry per real pole, one per complex pair) from its
eigenvector. The eigenvector's velocity components are weighted by the diagonal of the mass
matrix ``Mbar_a`` (Eq. 24), giving the kinetic-energy share of each degree of freedom
(surge, sway, heave, roll, pitch, yaw); the largest share names the mode. Oscillatory roll
and pitch modes are the pendulums of Sec. III.D.

Given the operating state, the velocity part is the perturbation of the inertial velocity
*vector*, in body axes, ``dv = dV + S d(S^T) V`` (with ``V`` the state's velocity): the
state's ``(u, v, w)`` are body-axis components, and when an airship drifting with a wind
rolls, its drift velocity turns in body axes although the vector, and the motion relative to
the air, do not change. (The wind is constant in NED, so the vector perturbations of the
inertial and of the air-relative velocity are the same.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..dynamics import core
from ..dynamics.model import STATE_NAMES
from ..parameters.airship import AirshipParams
from ..util.validation import as_finite_array

__all__ = ["Mode", "poles", "modes", "mode_table", "DOF_OF_STATE", "LONGITUDINAL_DOFS",
           "LATERAL_DOFS"]

#: Degree of freedom each state belongs to.
DOF_OF_STATE = {"N": "surge", "u": "surge", "E": "sway", "v": "sway", "D": "heave",
                "w": "heave", "phi": "roll", "p": "roll", "theta": "pitch", "q": "pitch",
                "psi": "yaw", "r": "yaw"}
LONGITUDINAL_DOFS = ("surge", "heave", "pitch")
LATERAL_DOFS = ("sway", "roll", "yaw")
#: A mode is named after two degrees of freedom when the second holds this energy share.
COMPOUND_SHARE = 0.35
_VELOCITY = {"u": 0, "v": 1, "w": 2, "p": 3, "q": 4, "r": 5}  # index into diag(Mbar_a)
_NEUTRAL_NAME = {"N": "north position", "E": "east position", "D": "altitude",
                 "phi": "roll angle", "theta": "pitch angle", "psi": "heading",
                 "u": "surge", "v": "sway", "w": "heave", "p": "roll rate", "q": "pitch rate",
                 "r": "yaw rate"}


@dataclass(frozen=True)
class Mode:
    """One pole (or conjugate pair) of a linear model, with its name.

    Attributes
    ----------
    eigenvalue : complex
        The pole, 1/s (of a pair, the one with positive imaginary part).
    wn : float
        Natural frequency ``|lambda|``, rad/s.
    zeta : float
        Damping ratio ``-Re(lambda) / |lambda|`` (1 for a stable real pole, -1 for an
        unstable one, NaN for a neutral pole).
    name : str
        E.g. ``"pitch pendulum"``, ``"roll pendulum"``, ``"surge"``, ``"yaw subsidence"``,
        ``"heading (neutral)"``; ``"heave-pitch oscillation"`` when a second degree of freedom
        holds at least 35 % of the energy. Real poles: ``surge``/``sway``/``heave`` or
        ``<dof> subsidence`` when stable, ``<dof> divergence`` when unstable.
    dof : str
        Dominant degree of freedom.
    group : str
        ``"longitudinal"`` (surge, heave, pitch) or ``"lateral"`` (sway, roll, yaw).
    shares : dict
        Kinetic-energy share of each degree of freedom in the eigenvector (sums to 1); for a
        pole at the origin with no velocity part, the share of the displacement states.
    vector : ndarray
        Eigenvector (complex), in the state order of ``A``, unit norm.
    oscillatory : bool
        True for a complex pair.
    neutral : bool
        True for a pole at the origin (within ``zero_tol``).
    """

    eigenvalue: complex
    wn: float
    zeta: float
    name: str
    dof: str
    group: str
    shares: dict = field(default_factory=dict, compare=False)
    vector: np.ndarray = field(default=None, compare=False, repr=False)
    oscillatory: bool = False
    neutral: bool = False

    @property
    def period(self) -> float:
        """Damped period ``2 pi / Im(lambda)`` (s), infinite for a real pole."""
        im = abs(self.eigenvalue.imag)
        return 2.0 * math.pi / im if im > 0 else math.inf

    def as_dict(self) -> dict:
        """JSON-friendly summary (no eigenvector)."""
        return {"name": self.name, "re": float(self.eigenvalue.real),
                "im": float(self.eigenvalue.imag), "wn": float(self.wn),
                "zeta": None if math.isnan(self.zeta) else float(self.zeta), "dof": self.dof,
                "group": self.group, "oscillatory": self.oscillatory, "neutral": self.neutral,
                "shares": {k: float(v) for k, v in self.shares.items()}}


def _square(A) -> np.ndarray:
    A = np.asarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
        raise ValueError(f"A must be a non-empty square matrix, got shape {A.shape}")
    if not np.all(np.isfinite(A)):
        raise ValueError("A contains NaN or inf")
    return A


def _deflate(A: np.ndarray, tol: float):
    """Indices kept, and ``(index, kind)`` of the states deflated (``kind`` "column"/"row")."""
    keep = list(range(A.shape[0]))
    removed: list[tuple[int, str]] = []
    while keep:
        sub = np.abs(A[np.ix_(keep, keep)])
        zc = np.flatnonzero(sub.max(axis=0) <= tol)
        if zc.size:
            removed += [(keep[i], "column") for i in zc]
            keep = [k for i, k in enumerate(keep) if i not in set(zc)]
            continue
        zr = np.flatnonzero(sub.max(axis=1) <= tol)
        if zr.size:
            removed += [(keep[i], "row") for i in zr]
            keep = [k for i, k in enumerate(keep) if i not in set(zr)]
            continue
        break
    return keep, removed


#: Default deflation threshold, relative to ``max(1, max |A|)``: entries this small are below
#: the accuracy of the central differences of :func:`~airship_gym.analysis.linearize`
#: (about 1e-10 relative) and are treated as zero.
DEFLATE_RTOL = 1e-9


def _tol(A: np.ndarray, deflate_tol: float | None) -> float:
    if deflate_tol is None:
        return DEFLATE_RTOL * max(1.0, float(np.abs(A).max()))
    return float(deflate_tol)


def poles(A, deflate_tol: float | None = None) -> np.ndarray:
    """Eigenvalues of ``A``, with exactly decoupled states deflated (see the module notes).

    Parameters
    ----------
    A : array_like (n, n)
    deflate_tol : float, optional
        A row or column is zero if no entry exceeds this (default
        ``DEFLATE_RTOL max(1, max|A|)`` with ``DEFLATE_RTOL = 1e-9``: below the accuracy of
        the differences, far below any physical coupling).

    Returns
    -------
    ndarray (n,) complex
        Sorted by real part, then imaginary part.
    """
    A = _square(A)
    keep, removed = _deflate(A, _tol(A, deflate_tol))
    lam = np.linalg.eigvals(A[np.ix_(keep, keep)]) if keep else np.empty(0, complex)
    lam = np.concatenate([np.zeros(len(removed), complex), lam.astype(complex)])
    return lam[np.lexsort((lam.imag, lam.real))]


def _weights(names, params: AirshipParams) -> np.ndarray:
    """Kinetic weight of each state: ``diag(Mbar_a)`` for velocities, 0 for displacements."""
    d = np.diag(params.Mbar_a)
    return np.array([d[_VELOCITY[s]] if s in _VELOCITY else 0.0 for s in names])


def _rotation_jacobian(state) -> np.ndarray:
    """``S d(S^T V)/d(phi, theta, psi)`` (3x3) at the state, central differences."""
    x = as_finite_array(state, "state", 12, allow_batch=False)
    S0 = np.array(core.dcm_ned_to_body(*x[3:6])).reshape(3, 3)
    J = np.empty((3, 3))
    h = 1e-6
    for k in range(3):
        ang_p, ang_m = x[3:6].copy(), x[3:6].copy()
        ang_p[k] += h
        ang_m[k] -= h
        Sp = np.array(core.dcm_ned_to_body(*ang_p)).reshape(3, 3)
        Sm = np.array(core.dcm_ned_to_body(*ang_m)).reshape(3, 3)
        J[:, k] = S0 @ ((Sp - Sm).T @ x[6:9]) / (2.0 * h)
    return J


def _velocity_vector(vec: np.ndarray, names, J: np.ndarray | None) -> np.ndarray:
    """Replace the ``(u, v, w)`` parts of ``vec`` by ``dV + J dTheta`` (angles present)."""
    if J is None:
        return vec
    out = vec.copy()
    ang = {"phi": 0, "theta": 1, "psi": 2}
    for i, s in enumerate(names):
        if s in ("u", "v", "w"):
            k = "uvw".index(s)
            out[i] = vec[i] + sum(J[k, ang[t]] * vec[j] for j, t in enumerate(names) if t in ang)
    return out


def _shares(vec: np.ndarray, names, w: np.ndarray, neutral: bool) -> dict:
    e = w * np.abs(vec) ** 2
    if e.sum() <= 1e-12 * max(1.0, np.abs(vec).max() ** 2 * w.max()):
        # No velocity part (a neutral displacement mode): use the displacement states.
        e = np.array([abs(c) ** 2 if s not in _VELOCITY else 0.0
                      for c, s in zip(vec, names, strict=True)])
        if e.sum() == 0.0:
            e = np.abs(vec) ** 2
    out: dict[str, float] = {}
    for s, v in zip(names, e, strict=True):
        d = DOF_OF_STATE[s]
        out[d] = out.get(d, 0.0) + float(v)
    tot = sum(out.values())
    return {k: v / tot for k, v in sorted(out.items(), key=lambda kv: -kv[1])}


def _name(shares: dict, lam: complex, oscillatory: bool, neutral: bool,
          neutral_state=None) -> str:
    """Name from the energy shares: the dominant degree of freedom, joined by the second one
    when that holds at least :data:`COMPOUND_SHARE` of the energy."""
    dofs = list(shares)
    if neutral:
        return f"{_NEUTRAL_NAME.get(neutral_state, dofs[0])} (neutral)"
    dof = dofs[0]
    if len(dofs) > 1 and shares[dofs[1]] >= COMPOUND_SHARE:
        dof = f"{dofs[0]}-{dofs[1]}"
    if oscillatory:
        return f"{dof} pendulum" if dof in ("pitch", "roll") else f"{dof} oscillation"
    if lam.real > 0:
        return f"{dof} divergence"
    return dof if dof in ("surge", "sway", "heave") else f"{dof} subsidence"


def _null_vector(M: np.ndarray) -> np.ndarray:
    _, _, vh = np.linalg.svd(M)
    return vh[-1].conj()


def modes(A, state_names=None, params: AirshipParams | None = None, zero_tol: float = 1e-5,
          deflate_tol: float | None = None, state=None) -> list[Mode]:
    """Poles of ``A`` with natural frequency, damping ratio and a name from the eigenvectors.

    Parameters
    ----------
    A : array_like (n, n)
        State matrix, e.g. from :func:`~airship_gym.analysis.linearize` (12x12) or a 4x4
        subsystem.
    state_names : sequence of str, optional
        Names of the states of ``A`` (from :data:`~airship_gym.STATE_NAMES`); required unless
        ``A`` is 12x12. E.g. :data:`~airship_gym.analysis.LONGITUDINAL_STATES`.
    params : AirshipParams, optional
        For the kinetic-energy weights (the AS800 default if omitted).
    zero_tol : float
        Poles with ``|lambda| < zero_tol`` (1/s) are neutral (a time constant over a day:
        the cross-flow drag ``|v| v`` has zero slope at zero airspeed, and its central
        difference leaves poles of order ``eps`` there).
    deflate_tol : float, optional
        See :func:`poles`.
    state : array_like (12,), optional
        The operating state of ``A``. If given, the energy shares use the perturbation of the
        velocity vector (see the module notes); otherwise the body-axis components.

    Returns
    -------
    list of Mode
        One per real pole and one per complex pair, sorted by natural frequency (neutral
        poles first).
    """
    A = _square(A)
    n = A.shape[0]
    if state_names is None:
        if n != 12:
            raise ValueError(f"state_names is required for a {n}x{n} A (only 12x12 defaults "
                             "to STATE_NAMES)")
        state_names = STATE_NAMES
    names = tuple(state_names)
    if len(names) != n or any(s not in DOF_OF_STATE for s in names):
        raise ValueError(f"state_names must be {n} names from {STATE_NAMES}, got {names!r}")
    if params is None:
        params = AirshipParams.as800()
    w = _weights(names, params)
    J = None if state is None else _rotation_jacobian(state)
    keep, removed = _deflate(A, _tol(A, deflate_tol))
    out: list[Mode] = []
    for j, _kind in removed:
        vec = np.zeros(n, complex)
        vec[j] = 1.0
        dof = DOF_OF_STATE[names[j]]
        out.append(Mode(0j, 0.0, math.nan, _name({dof: 1.0}, 0j, False, True, names[j]), dof,
                        "longitudinal" if dof in LONGITUDINAL_DOFS else "lateral",
                        {dof: 1.0}, vec, False, True))
    if keep:
        Ak = A[np.ix_(keep, keep)]
        lam, V = np.linalg.eig(Ak)
        scale = max(1.0, float(np.abs(A).max()))
        used = np.zeros(lam.size, bool)
        for i in np.argsort(np.abs(lam)):
            if used[i]:
                continue
            li = complex(lam[i])
            osc = abs(li.imag) > zero_tol
            if osc:
                # Pair it with its conjugate, report the upper one.
                cand = [k for k in range(lam.size) if not used[k] and k != i]
                k = min(cand, key=lambda k: abs(lam[k] - np.conj(li)))
                used[k] = True
                used[i] = True
                if li.imag < 0:
                    li, i = complex(lam[k]), k
            used[i] = True
            neutral = abs(li) < zero_tol
            if neutral:
                li = complex(li.real, 0.0) if not osc else li
            vec = np.zeros(n, complex)
            if not neutral and abs(li) > 1e-9 * scale:
                # Full eigenvector (the deflated states included) from the null space of
                # A - lambda I: lambda is simple there once away from the origin.
                vec = _null_vector(A - li * np.eye(n))
            else:
                vec[keep] = V[:, i]
            vec = vec / np.linalg.norm(vec)
            sh = _shares(_velocity_vector(vec, names, J), names, w, neutral)
            dof = next(iter(sh))
            ns = None
            if neutral:
                # A neutral mode is named after the displacement it leaves free (heading,
                # position) if it has one, else after its velocity.
                disp = np.array([abs(c) if s not in _VELOCITY else 0.0
                                 for c, s in zip(vec, names, strict=True)])
                if disp.max() > 1e-6:
                    ns = names[int(np.argmax(disp))]
                else:
                    ns = names[int(np.argmax(np.abs(vec) * np.sqrt(w)))]
                dof = DOF_OF_STATE[ns]
            wn = abs(li)
            zeta = -li.real / wn if wn > 0 and not neutral else math.nan
            out.append(Mode(li, wn, zeta, _name(sh, li, osc, neutral, ns), dof,
                            "longitudinal" if dof in LONGITUDINAL_DOFS else "lateral",
                            sh, vec, osc, neutral))
    out.sort(key=lambda md: (not md.neutral, md.wn, md.eigenvalue.imag))
    return out


def mode_table(mode_list, title: str | None = None) -> str:
    """Markdown table of modes: name, eigenvalue, natural frequency, damping, period, shares."""
    lines = []
    if title:
        lines += [f"**{title}**", ""]
    lines += ["| mode | eigenvalue (1/s) | wn (rad/s) | zeta | period (s) | energy shares |",
              "|---|---|---|---|---|---|"]
    for md in mode_list:
        lam = md.eigenvalue
        ev = f"{lam.real:.4g}" if not md.oscillatory else f"{lam.real:.4g} ± {lam.imag:.4g}j"
        zeta = "-" if math.isnan(md.zeta) else f"{round(md.zeta, 3) + 0.0:.3f}"
        per = "-" if math.isinf(md.period) else f"{md.period:.2f}"
        sh = ", ".join(f"{k} {v:.0%}" for k, v in md.shares.items() if v >= 0.05)
        lines.append(f"| {md.name} | {ev} | {md.wn:.4g} | {zeta} | {per} | {sh} |")
    return "\n".join(lines) + "\n"
