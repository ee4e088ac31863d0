"""Python face of the compiled dynamics: :class:`AirshipModel`."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..parameters.airship import AirshipParams
from ..util.validation import InputTypeError, as_finite_array, check_array, check_choice, describe
from . import core
from .layout import ACTION_NAMES, ACTION_UNITS, N_ACTIONS, action_bounds, pack

__all__ = ["AirshipModel", "STATE_NAMES", "FORMULATIONS", "AERO_MODES"]

#: State layout: NED position of the CV (m), 3-2-1 Euler angles (rad), inertial velocity of
#: the CV in body axes (m/s), body rates (rad/s).
STATE_NAMES = ("N", "E", "D", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
FORMULATIONS = {"kirchhoff": core.KIRCHHOFF, "paper": core.PAPER}
AERO_MODES = {"off": core.AERO_OFF, "potential": core.AERO_POTENTIAL, "full": core.AERO_FULL}
TERM_NAMES = ("F_a", "F_g", "F_p", "F_k", "F_w")


def _aero_code(aerodynamics) -> int:
    if isinstance(aerodynamics, (bool, np.bool_)):
        return core.AERO_FULL if aerodynamics else core.AERO_OFF
    if aerodynamics is None:
        return core.AERO_OFF
    if isinstance(aerodynamics, str) and aerodynamics in AERO_MODES:
        return AERO_MODES[aerodynamics]
    cls = ValueError if isinstance(aerodynamics, str) else InputTypeError
    raise cls(f"aerodynamics must be True, False, None or one of {sorted(AERO_MODES)}, "
              f"got {describe(aerodynamics)}")


class AirshipModel:
    """The nonlinear airship model of Eq. 23, for one airship or a batch.

    Parameters
    ----------
    params : AirshipParams, optional
        Physical parameters; the AS800 default if omitted.
    formulation : {"kirchhoff", "paper"}
        ``"kirchhoff"`` (default) uses the corrected torque equation (energy-conserving,
        Galilean invariant); ``"paper"`` uses Eq. 21 exactly as printed, to reproduce the
        paper's analysis. See ``docs/model.md``.
    aerodynamics : bool or {"full", "potential", "off"}
        ``True``/``"full"``: the component build-up; ``"potential"``: only the ideal Munk
        moment; ``False``/``None``/``"off"``: no aerodynamic term.

    Raises
    ------
    TypeError, ValueError
        For an argument of the wrong type or value; the message names it. The evaluation
        methods take real arrays only (complex, boolean or string entries raise
        ``TypeError``; a wrong shape or NaN/inf ``ValueError``).

    Notes
    -----
    State ``[N, E, D, phi, theta, psi, u, v, w, p, q, r]`` (:data:`STATE_NAMES`), action in
    physical units (:attr:`action_names`), wind constant in NED (m/s).
    """

    def __init__(self, params: AirshipParams | None = None, formulation: str = "kirchhoff",
                 aerodynamics=True) -> None:
        if params is None:
            params = AirshipParams.as800()
        if not isinstance(params, AirshipParams):
            raise InputTypeError(f"params must be an AirshipParams or None, got "
                                 f"{describe(params)}")
        check_choice(formulation, "formulation", sorted(FORMULATIONS))
        self.params = params
        self.formulation = formulation
        self.aero = _aero_code(aerodynamics)
        self.aerodynamics = {v: k for k, v in AERO_MODES.items()}[self.aero]
        self._form = FORMULATIONS[formulation]
        self.P = pack(params)
        self.P.setflags(write=False)
        low, high = action_bounds(params)
        low.setflags(write=False)
        high.setflags(write=False)
        self.action_low, self.action_high = low, high

    # ------------------------------------------------------------------ descriptors
    action_names = ACTION_NAMES
    action_units = ACTION_UNITS
    state_names = STATE_NAMES
    n_state = 12
    n_action = N_ACTIONS

    @property
    def mass_matrix(self) -> np.ndarray:
        """The generalized apparent mass matrix ``Mbar_a`` (6x6) of Eq. 24."""
        return self.params.Mbar_a

    def __repr__(self) -> str:
        return (f"AirshipModel({self.params.name}, formulation={self.formulation!r}, "
                f"aerodynamics={self.aerodynamics!r})")

    def __reduce__(self):
        return (_rebuild, (self.params, self.formulation, self.aerodynamics))

    # ------------------------------------------------------------------ evaluation
    def _check(self, state, action, wind_ned):
        x = as_finite_array(state, "state", 12)
        u = as_finite_array(action, "action", N_ACTIONS)
        w = as_finite_array(wind_ned, "wind_ned", 3)
        if x.ndim == 1 and u.ndim == 1 and w.ndim == 1:
            return x, u, w, False
        n = max(a.shape[0] for a in (x, u, w) if a.ndim == 2)
        out = []
        for a, name in ((x, "state"), (u, "action"), (w, "wind_ned")):
            if a.ndim == 2 and a.shape[0] != n:
                raise ValueError(f"{name} has {a.shape[0]} rows, expected {n}")
            out.append(np.ascontiguousarray(np.broadcast_to(a, (n, a.shape[-1]))))
        return out[0], out[1], out[2], True

    def derivatives(self, state, action, wind_ned=(0.0, 0.0, 0.0)) -> np.ndarray:
        """State derivative ``xdot`` for shape (12,) or a batch (N, 12).

        ``action`` (7,) or (N, 7) in physical units, ``wind_ned`` (3,) or (N, 3), m/s; 1-D
        arguments broadcast over a batch. Raises ``ValueError`` for wrong shapes or NaN/inf.
        """
        x, u, w, batch = self._check(state, action, wind_ned)
        out = np.empty_like(x)
        if batch:
            core.rhs_batch(x, u, w, self.P, self._form, self.aero, out)
        else:
            core.rhs(x, u, w, self.P, self._form, self.aero, out)
        return out

    def terms(self, state, action, wind_ned=(0.0, 0.0, 0.0)) -> Mapping[str, np.ndarray]:
        """The right-hand-side terms of Eq. 23 at one state: ``F_a, F_g, F_p, F_k, F_w``.

        Each is a 6-vector ``[force (N), torque about O (N m)]`` in body axes; their sum, times
        ``Mbar_a^-1``, is the acceleration part of :meth:`derivatives`.
        """
        x = as_finite_array(state, "state", 12, allow_batch=False)
        u = as_finite_array(action, "action", N_ACTIONS, allow_batch=False)
        w = as_finite_array(wind_ned, "wind_ned", 3, allow_batch=False)
        out = np.empty((5, 6))
        core.terms(x, u, w, self.P, self._form, self.aero, out)
        return {name: out[i].copy() for i, name in enumerate(TERM_NAMES)}

    def airspeed(self, state, wind_ned=(0.0, 0.0, 0.0)) -> np.ndarray:
        """Airspeed vector ``V_a = V - S V_w^NED`` in body axes (3,), m/s."""
        x = as_finite_array(state, "state", 12, allow_batch=False)
        w = as_finite_array(wind_ned, "wind_ned", 3, allow_batch=False)
        return np.array(core.airspeed(x, w)[0])

    def energy(self, state, wind_ned=(0.0, 0.0, 0.0)) -> float:
        """Mechanical energy ``1/2 x^T Mbar_a x + U`` in the frame moving with the air mass.

        ``x = [V_a, omega]``; ``U = -(m - m_B) g D - m g (S^T OC)_D`` (gravity on the CG,
        buoyancy on the CV). Conserved by ``"kirchhoff"`` without viscous aerodynamics.
        """
        x = as_finite_array(state, "state", 12, allow_batch=False)
        va = self.airspeed(x, wind_ned)
        xv = np.concatenate([va, x[9:12]])
        p = self.params
        S = np.array(core.dcm_ned_to_body(x[3], x[4], x[5])).reshape(3, 3)
        U = -(p.m - p.m_B) * p.g * x[2] - p.m * p.g * (S.T @ p.OC)[2]
        return 0.5 * xv @ p.Mbar_a @ xv + U

    def clip_action(self, action) -> np.ndarray:
        """``action`` (7,) or (N, 7), physical units, saturated at the physical limits (what
        the actuators deliver). Raises ``ValueError`` for a wrong shape or NaN/inf,
        ``TypeError`` for values that are not real numbers."""
        u = check_array(action, "action", [(N_ACTIONS,), (None, N_ACTIONS)])
        return np.clip(u, self.action_low, self.action_high)


def _rebuild(params, formulation, aerodynamics):
    return AirshipModel(params, formulation, aerodynamics)
