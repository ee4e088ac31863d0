"""Every registered env id is pinned by reference trajectories.

``tests/data/reference_trajectories.npz`` (written by ``scripts/make_reference_trajectories.py``)
holds, for each ``airship_gym/`` id, four cases of ``gym.make(env_id)``: seeds 0 and 1 with the
drawn start, seed 2 from a start that leaves the 100 m sphere and seed 3 from a start 4.5 m from
the station (inside the integrator's zone), each under the same fixed 30-step action sequence.
A change to the dynamics, reward, observation, action map, starting state or episode end of a
registered id fails here: such a change gets a new id (CHANGELOG.md), and the script is rerun
to add its reference.

Observations are float32 and compared to one float32 rounding (a float64 difference of 1e-16
can flip the last bit); the true state and the rewards are float64, to 1e-10 relative; the
flags exactly.
"""

from __future__ import annotations

import importlib.util

import gymnasium as gym
import numpy as np
import pytest

import airship_gym  # noqa: F401  (registers the ids)
from tests.helpers import ROOT

DATA = ROOT / "tests" / "data" / "reference_trajectories.npz"

_spec = importlib.util.spec_from_file_location(
    "make_reference_trajectories", ROOT / "scripts" / "make_reference_trajectories.py")
mrt = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(mrt)

REF = np.load(DATA)
IDS = mrt.registered_ids()
FLOAT32_ULP = float(np.finfo(np.float32).eps)


def test_every_registered_id_has_a_reference_and_no_reference_lacks_its_id():
    assert IDS == ["airship_gym/StationKeeping-v0", "airship_gym/StationKeeping-v1"]
    assert sorted(REF["ids"].tolist()) == IDS


def test_the_reference_actions_are_the_documented_sequence():
    a = REF["actions"]
    assert a.shape == (30, 7)
    np.testing.assert_array_equal(a, mrt.reference_actions())
    assert a[0, 0] == 0.0 and a[5, 2] == pytest.approx(0.6 * np.sin(3.0), abs=0, rel=1e-15)
    assert np.abs(a).max() <= 0.6


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("case", mrt.CASES, ids=[c[0] for c in mrt.CASES])
def test_the_id_reproduces_its_reference_trajectory(env_id, case):
    name, seed, options = case
    got = mrt.rollout(env_id, seed, options, REF["actions"])
    ref = {f: REF[mrt.key(env_id, name, f)] for f in got}
    for f in ("terminated", "truncated"):
        np.testing.assert_array_equal(got[f], ref[f], err_msg=f)
    assert got["obs"].dtype == np.float32 and got["obs"].shape == ref["obs"].shape
    np.testing.assert_allclose(got["obs"], ref["obs"], rtol=FLOAT32_ULP, atol=1e-30)
    np.testing.assert_allclose(got["state"], ref["state"], rtol=1e-10, atol=1e-300)
    np.testing.assert_allclose(got["reward"], ref["reward"], rtol=1e-10, atol=1e-300)


@pytest.mark.parametrize("env_id", IDS)
def test_the_cases_cover_a_full_window_and_a_termination(env_id):
    """Seeds 0 and 1 run the 30 steps; the terminating case ends on the step that leaves the
    sphere, with the -20 penalty on top of a position term of about 1 / (1 + 100 / 5)."""
    for name in ("seed0", "seed1"):
        assert REF[mrt.key(env_id, name, "reward")].shape == (30,)
        assert not REF[mrt.key(env_id, name, "terminated")].any()
    term = REF[mrt.key(env_id, "terminating", "terminated")]
    r = REF[mrt.key(env_id, "terminating", "reward")]
    state = REF[mrt.key(env_id, "terminating", "state")]
    assert term[-1] and not term[:-1].any()
    assert np.linalg.norm(state[-1, :3]) > 100.0 > np.linalg.norm(state[-2, :3])
    assert -20.0 < r[-1] < -20.0 + 1.0 / 21.0


def test_the_observation_sizes_are_those_of_the_version_history():
    """v0 observes 21 entries, v1 24 (the integrated position error appended)."""
    assert REF[mrt.key(IDS[0], "seed0", "obs")].shape == (31, 21)
    assert REF[mrt.key(IDS[1], "seed0", "obs")].shape == (31, 24)
    for env_id, n in zip(IDS, (21, 24), strict=True):
        env = gym.make(env_id)
        assert env.observation_space.shape == (n,)
        env.close()


def test_the_script_refuses_to_overwrite_a_changed_reference(tmp_path):
    """A stored case that changed is reported and, without --allow-changed, kept."""
    new = {"a.seed0.reward": np.array([1.0, 2.0]), "ids": np.array(["x"])}
    path = tmp_path / "ref.npz"
    np.savez(path, **{"a.seed0.reward": np.array([1.0, 2.0 + 1e-9]), "ids": np.array(["x"])})
    with np.load(path) as old:
        assert mrt.changed_keys(new, old) == ["a.seed0.reward"]
    np.savez(path, **{"a.seed0.reward": np.array([1.0, 2.0 * (1 + 1e-11)])})
    with np.load(path) as old:
        assert mrt.changed_keys(new, old) == []
