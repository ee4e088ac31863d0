"""One recorded episode written as data and drawn (agents/evaluation/rollouts.py): the files hold
the record to the digit, the plot draws what the record says."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from agents.evaluation.rollouts import plot_rollout, rollout, save_rollout
from airship_gym.dynamics import ACTION_NAMES, STATE_NAMES


def _record(T: int = 3) -> dict:
    """A hand-made record of T steps: state k holds k + i / 10 in entry i."""
    states = np.array([[k + i / 10 for i in range(12)] for k in range(T + 1)])
    actions = np.array([[(k - i) / 10 for i in range(7)] for k in range(T)])
    return {"t": np.arange(T + 1) * 0.1, "states": states, "actions": actions,
            "physical": 2.0 * actions, "rewards": np.arange(1.0, T + 1),
            "distance": np.array([5.0, 4.0, 3.0, 2.0][:T + 1]),
            "wind_ned": np.array([3.0, 4.0, 0.5]), "winds": np.tile([3.0, 4.0, 0.5], (T + 1, 1)),
            "terminated": True, "seed": 3, "policy": "lqr", "frames": [], "radius": 5.0}


def test_save_rollout_writes_the_record_to_npz_and_one_csv_row_per_step(tmp_path):
    r = _record()
    paths = save_rollout(r, tmp_path / "out", stem="ep")
    assert [p.name for p in paths] == ["ep.npz", "ep.csv"]
    with np.load(tmp_path / "out" / "ep.npz") as z:
        for k in ("t", "states", "actions", "physical", "rewards", "distance", "wind_ned"):
            np.testing.assert_array_equal(z[k], r[k])
        assert str(z["policy"]) == "lqr" and bool(z["terminated"]) is True
    rows = list(csv.reader((tmp_path / "out" / "ep.csv").read_text().splitlines()))
    assert rows[0] == ["t", *STATE_NAMES, "distance", *(f"cmd_{n}" for n in ACTION_NAMES),
                       "reward"]
    assert len(rows) == 1 + 4 and all(len(x) == 1 + 12 + 1 + 7 + 1 for x in rows)
    # step 1: t 0.10, states 1.0 .. 2.1, distance 4, commands 2 (1 - i) / 10, reward 2
    assert rows[2][:3] == ["0.10", "1", "1.1"] and rows[2][12] == "2.1"
    assert rows[2][13] == "4.0000"
    assert rows[2][14:21] == [f"{2 * (1 - i) / 10:.6g}" for i in range(7)]
    assert rows[2][21] == "2"
    # the last state has no command and no reward after it
    assert rows[4][14:] == ["nan"] * 8 and rows[4][0] == "0.30"


def test_plot_rollout_draws_the_track_the_wind_and_the_return(tmp_path, monkeypatch):
    """The figure of the record: the ground track (east, north), the wind arrow and mean, the
    return in the reward panel's title (1 + 2 + 3 = 6), the speeds in the distance panel's
    (hypot(3, 4) = 5.0 m/s), the title with the policy, seed and termination; a PNG file."""
    import airship_gym.util.plotting as plotting

    drawn = {}
    save = plotting.atomic_savefig

    def keep(fig, path, *args, **kwargs):
        drawn["fig"] = fig
        return save(fig, path, *args, **kwargs)

    monkeypatch.setattr(plotting, "atomic_savefig", keep)
    r = _record()
    path = plot_rollout(r, tmp_path / "ep.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 20_000
    fig = drawn["fig"]
    assert fig._suptitle.get_text() == "lqr: seed 3 (terminated)"
    titles = {a.get_title(): a for a in fig.axes}
    track = titles["ground track (red: wind x 3 s)"].lines[0]
    np.testing.assert_array_equal(track.get_xdata(), r["states"][:, 1])  # east
    np.testing.assert_array_equal(track.get_ydata(), r["states"][:, 0])  # north
    assert "reward (return 6)" in titles
    assert "distance (wind 5.0 m/s horizontal, +0.5 down)" in titles
    attitude = titles["attitude"].lines
    np.testing.assert_allclose(attitude[0].get_ydata(), np.degrees(r["states"][:, 3]))
    thrust = titles["thrust"].lines
    np.testing.assert_array_equal(thrust[2].get_ydata(), r["physical"][:, 6])  # tail motor
    wind = titles["wind of each step (dashed: mean)"]
    assert [ln.get_ydata()[0] for ln in wind.lines[1::2]] == [3.0, 4.0, 0.5]  # the means


def test_a_rollout_records_every_step_and_its_files_round_trip(tmp_path):
    """A short episode of a constant command: T + 1 states and times dt apart, T actions, the
    physical commands of the action map, and the files of that record."""
    from agents.controllers.base import ConstantPolicy
    from airship_gym.envs.actions import action_to_physical

    a = np.array([0.2, 0.2, 0.1, 0.0, 0.0, 0.0, 0.0])
    r = rollout(ConstantPolicy(a), seed=5, wind_ned=[2.0, 0.0, 0.0], max_episode_steps=6)
    assert r["states"].shape == (7, 12) and r["actions"].shape == (6, 7)
    np.testing.assert_allclose(r["t"], 0.1 * np.arange(7), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(r["actions"], np.tile(a, (6, 1)))
    from airship_gym import AirshipModel

    m = AirshipModel()
    np.testing.assert_array_equal(r["physical"], action_to_physical(r["actions"], m.action_low,
                                                                    m.action_high))
    np.testing.assert_array_equal(r["wind_ned"], [2.0, 0.0, 0.0])
    assert r["distance"][0] == pytest.approx(math.hypot(*r["states"][0, :3]), rel=1e-9)
    save_rollout(r, tmp_path)
    with np.load(tmp_path / "rollout.npz") as z:
        np.testing.assert_array_equal(z["states"], r["states"])
