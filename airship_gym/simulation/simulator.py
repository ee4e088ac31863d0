"""The airship simulator: state, parameters, wind and time; no rewards, no spaces."""

from __future__ import annotations

import math

import numpy as np

from ..dynamics import core
from ..dynamics.model import AirshipModel
from ..util.validation import InputTypeError, as_finite_array, check_real, describe
from .wind import ConstantWind, NoWind

__all__ = ["Simulator", "DEFAULT_SUBSTEP", "MAX_SUBSTEP", "MAX_SUBSTEPS"]

#: Largest RK4 substep (s) used by default: 0.1 s control steps take 2 substeps. At this step
#: the integration error over a 20 s manoeuvre is below 1e-5 against DOP853 (see the tests).
DEFAULT_SUBSTEP = 0.05
#: Largest ``max_substep`` accepted, s (beyond it RK4 leaves the stability region of the
#: airship's fast modes at any airspeed; the simulation would only flag its divergence).
MAX_SUBSTEP = 1.0
#: Most RK4 substeps one step may take: 5000 s at the default substep, a few tenths of a second
#: of computing. A longer ``dt`` is refused rather than left running for minutes.
MAX_SUBSTEPS = 100_000


def substeps_for(dt: float, max_substep: float = DEFAULT_SUBSTEP) -> int:
    """Number of equal RK4 substeps of at most ``max_substep`` seconds in ``dt``.

    Raises
    ------
    ValueError
        If ``dt`` is not a finite number > 0, or needs more than :data:`MAX_SUBSTEPS`
        substeps (``dt > MAX_SUBSTEPS * max_substep``); ``InputTypeError`` if it is not a real
        number.
    """
    dt = check_real(dt, "dt", low=0.0, low_open=True)
    ratio = dt / max_substep
    if not ratio - 1e-9 <= MAX_SUBSTEPS:
        raise ValueError(f"dt must be at most {MAX_SUBSTEPS * max_substep:g} s (it is split into "
                         f"RK4 substeps of at most {max_substep:g} s, at most {MAX_SUBSTEPS} "
                         f"per step), got {describe(dt)}")
    return max(1, math.ceil(ratio - 1e-9))


class Simulator:
    """Integrates an :class:`AirshipModel` with fixed-step RK4 under zero-order-hold actions.

    Parameters
    ----------
    model : AirshipModel, optional
        The dynamics (the AS800 with the Kirchhoff formulation and full aerodynamics if omitted).
    wind : ConstantWind, optional
        The wind (still air if omitted): any object with ``velocity_ned(t, position_ned)``.
    state : array_like (12,), optional
        Initial state (at rest at the origin, level, heading north if omitted).
    dt : float
        Default step (s) of :meth:`step`, > 0 and at most ``MAX_SUBSTEPS * max_substep``
        (5000 s at the default substep).
    max_substep : float
        Largest RK4 substep (s), in (0, 1]; ``dt`` is split into equal substeps no longer than
        this.

    Raises
    ------
    TypeError, ValueError
        For an argument of the wrong type or out of range; the message names it.

    Attributes
    ----------
    state : ndarray (12,)
        Current state (a copy is returned by :meth:`step`).
    time : float
        Simulated time, s.
    diverged : bool
        True once a step produced a non-finite state; the state is then left at its last finite
        value and further steps raise ``RuntimeError``.
    """

    def __init__(self, model: AirshipModel | None = None, wind: ConstantWind | None = None,
                 state=None, dt: float = 0.1, max_substep: float = DEFAULT_SUBSTEP) -> None:
        if model is not None and not isinstance(model, AirshipModel):
            raise InputTypeError(f"model must be an AirshipModel or None, got {describe(model)}")
        if wind is not None and not callable(getattr(wind, "velocity_ned", None)):
            raise InputTypeError(f"wind must be None or a wind model with velocity_ned(t, "
                                 f"position_ned) (ConstantWind, DrydenTurbulence, Gust, ...), got "
                                 f"{describe(wind)}")
        self.model = model if model is not None else AirshipModel()
        self.wind = wind if wind is not None else NoWind()
        self.max_substep = check_real(max_substep, "max_substep", low=0.0, high=MAX_SUBSTEP,
                                      low_open=True)
        self._nsub = substeps_for(dt, self.max_substep)
        self.dt = float(dt)
        self._work = np.empty((5, 12))
        self.reset(np.zeros(12) if state is None else state)

    def reset(self, state, time: float = 0.0) -> np.ndarray:
        """Set the state (12,) and time; returns a copy of the state."""
        self.state = as_finite_array(state, "state", 12, allow_batch=False).copy()
        self._next = np.empty(12)
        self.time = check_real(time, "time")
        self.diverged = False
        return self.state.copy()

    @property
    def wind_ned(self) -> np.ndarray:
        """Wind velocity at the current time and position, NED, m/s."""
        return np.ascontiguousarray(self.wind.velocity_ned(self.time, self.state[:3]),
                                    dtype=np.float64)

    def step(self, action, dt: float | None = None) -> np.ndarray:
        """Hold ``action`` (physical units, (7,)) for ``dt`` seconds; return the new state.

        Raises ``ValueError`` for a wrong shape or NaN/inf action, ``TypeError`` for one that is
        not real numbers (complex included), and either for a bad ``dt`` (see
        :func:`substeps_for`). If the state becomes non-finite the step is undone (the state
        keeps its last finite value) and :attr:`diverged` is set.
        """
        if self.diverged:
            raise RuntimeError("the simulation diverged; call reset() first")
        if not (type(action) is np.ndarray and action.dtype == np.float64
                and action.shape == (self.model.n_action,)):
            action = as_finite_array(action, "action", self.model.n_action, allow_batch=False)
        if dt is None:
            dt, nsub = self.dt, self._nsub
        else:
            nsub = substeps_for(dt, self.max_substep)
            dt = float(dt)
        m = self.model
        code = core.step_checked(self.state, self._next, action, self.wind_ned, m.P, m._form,
                                 m.aero, dt, nsub, self._work)
        if code == 1:
            as_finite_array(action, "action", m.n_action, allow_batch=False)  # raises
        if code == 0:
            self.state, self._next = self._next, self.state
            self.time += dt
        else:
            self.diverged = True
        return self.state.copy()

    def rollout(self, actions, dt: float | None = None) -> np.ndarray:
        """Apply a sequence of actions (T, 7); return the states (T + 1, 12), starting now.

        Stops early (fewer rows) if the simulation diverges.
        """
        actions = as_finite_array(actions, "actions", self.model.n_action)
        actions = np.atleast_2d(actions)
        states = [self.state.copy()]
        for u in actions:
            s = self.step(u, dt)
            if self.diverged:
                break
            states.append(s)
        return np.array(states)
