"""Small numerical helpers shared by the test files (no dynamics here)."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp


def integrate_reference(model, x0, actions, wind, dt, rtol=1e-10, atol=1e-10):
    """DOP853 solution under zero-order-hold actions; states at each step boundary."""
    states = [np.asarray(x0, dtype=float)]
    x = states[0]
    wind = np.asarray(wind, dtype=float)
    for u in actions:
        sol = solve_ivp(lambda t, y, u=u: model.derivatives(y, u, wind), (0.0, dt), x,
                        method="DOP853", rtol=rtol, atol=atol)
        x = sol.y[:, -1]
        states.append(x)
    return np.array(states)


def closest(values, target):
    """Distance from ``target`` to the nearest entry of ``values``."""
    return np.min(np.abs(np.asarray(values) - target))
