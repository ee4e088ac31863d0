"""The first-look simulation: the airship drifts with the air and swings at its pendulum periods."""

from __future__ import annotations

import numpy as np

from airship_gym.analysis.demo import drift_and_swing, measured_period, plot_drift


def test_measured_period_of_a_sine():
    t = np.linspace(0, 20, 2001)
    assert abs(measured_period(t, np.sin(2 * np.pi * t / 3.0)) - 3.0) < 1e-4


def test_unpowered_airship_drifts_with_the_wind_and_swings(tmp_path):
    r = drift_and_swing(wind_ned=(-2.0, -2.0, 0.0), seconds=120.0)
    v_end = (r.states[-1, :3] - r.states[-21, :3]) / (r.t[-1] - r.t[-21])
    np.testing.assert_allclose(v_end, r.wind_ned, atol=0.06)  # dragged along by the air
    assert r.airspeed[0] > 2.5 and r.airspeed[-1] < 0.1
    # small swings at near-zero airspeed: the exact hover pendulum periods (light damping)
    assert abs(r.roll_period / r.roll_period_exact - 1) < 0.01
    assert abs(r.pitch_period / r.pitch_period_exact - 1) < 0.02
    out = tmp_path / "demo.png"
    plot_drift(r, out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
