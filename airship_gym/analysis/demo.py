"""A first look at the model: the AS800 released in a wind, drifting and swinging.

Used by ``scripts/demo.py``; kept in the library so that the tests check the same numbers the
script prints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..dynamics.model import AirshipModel
from ..simulation.simulator import Simulator
from ..simulation.wind import ConstantWind
from .hover_analytic import hover_pendulum_frequencies

__all__ = ["DriftResult", "drift_and_swing", "measured_period"]


def measured_period(t: np.ndarray, y: np.ndarray) -> float:
    """Mean period of an oscillation from its upward zero crossings (linear interpolation)."""
    y = y - np.mean(y)
    i = np.nonzero((y[:-1] < 0) & (y[1:] >= 0))[0]
    if len(i) < 2:
        return float("nan")
    tc = t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])
    return float(np.mean(np.diff(tc)))


@dataclass
class DriftResult:
    """Trajectory and summary numbers of :func:`drift_and_swing`."""

    t: np.ndarray
    states: np.ndarray
    wind_ned: np.ndarray
    airspeed: np.ndarray
    pitch_period: float
    roll_period: float
    pitch_period_exact: float
    roll_period_exact: float


def drift_and_swing(wind_ned=(-2.0, -2.0, 0.0), seconds: float = 120.0, dt: float = 0.05,
                    pitch0_deg: float = 10.0, roll0_deg: float = 5.0,
                    model: AirshipModel | None = None) -> DriftResult:
    """Release the airship at rest, pitched and rolled, with no thrust, in a constant wind.

    The wind drags it along (airspeed decays through drag towards zero: the hull has no
    lift-free equilibrium other than drifting with the air) while it swings in pitch and roll
    like a double pendulum about its centre of volume.
    """
    model = model or AirshipModel()
    wind = np.asarray(wind_ned, dtype=float)
    x0 = np.zeros(12)
    x0[2] = -50.0
    x0[3], x0[4] = math.radians(roll0_deg), math.radians(pitch0_deg)
    sim = Simulator(model, ConstantWind(wind), state=x0, dt=dt)
    n = int(round(seconds / dt))
    states = sim.rollout(np.zeros((n, model.n_action)))
    t = np.arange(len(states)) * dt
    va = np.array([np.linalg.norm(model.airspeed(s, wind)) for s in states])
    wt, wp = hover_pendulum_frequencies(model.params)
    return DriftResult(t=t, states=states, wind_ned=wind, airspeed=va,
                       pitch_period=measured_period(t, states[:, 4]),
                       roll_period=measured_period(t, states[:, 3]),
                       pitch_period_exact=2 * math.pi / wt, roll_period_exact=2 * math.pi / wp)


def plot_drift(result: DriftResult, path) -> None:
    """Write a PNG: ground track with the wind, attitude, and airspeed against time."""
    from ..util.plotting import atomic_savefig, pyplot

    plt = pyplot()
    s, t = result.states, result.t
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    ax[0].plot(s[:, 1], s[:, 0], lw=1.5)
    ax[0].plot(s[0, 1], s[0, 0], "ko", label="release")
    w = result.wind_ned
    ax[0].annotate("", xy=(s[0, 1] + 40 * w[1], s[0, 0] + 40 * w[0]), xytext=(s[0, 1], s[0, 0]),
                   arrowprops={"arrowstyle": "->", "color": "tab:red"})
    ax[0].set(xlabel="East (m)", ylabel="North (m)", title="ground track (red: wind x 40 s)")
    ax[0].axis("equal")
    ax[0].legend(loc="best")
    ax[1].plot(t, np.degrees(s[:, 4]), label="pitch")
    ax[1].plot(t, np.degrees(s[:, 3]), label="roll")
    ax[1].set(xlabel="t (s)", ylabel="deg",
              title=f"pendulums: T = {result.pitch_period:.2f} s, {result.roll_period:.2f} s")
    ax[1].legend()
    ax[2].plot(t, result.airspeed)
    ax[2].set(xlabel="t (s)", ylabel="m/s", title="airspeed (drifting towards the wind)")
    for a in ax:
        a.grid(alpha=0.3)
    fig.tight_layout()
    atomic_savefig(fig, path)
    plt.close(fig)
