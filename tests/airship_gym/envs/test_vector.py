"""The batched vector environment and its SB3 adapter: same trajectories as single envs."""

from __future__ import annotations

import os
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import airship_gym  # noqa: F401  (registers the id)
from airship_gym.envs import ENV_ID, OBS_DIM
from airship_gym.envs.sb3 import make_sb3_vec_env
from airship_gym.envs.vector import StationKeepingVectorEnv

# Short episodes in a small sphere: terminations, truncations and autoresets within ~100 steps.
SHORT = {"max_distance": 9.0, "max_episode_steps": 25, "offset_horizontal": 8.0}


def make_pair(n, mode=AutoresetMode.NEXT_STEP, **kwargs):
    kw = {**SHORT, **kwargs}
    vec = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point",
                       autoreset_mode=mode, **kw)
    sync = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="sync",
                        vector_kwargs={"autoreset_mode": mode}, **kw)
    return vec, sync


def assert_same(a, b, path="info"):
    if isinstance(a, dict):
        assert a.keys() == b.keys(), f"{path}: {sorted(a)} != {sorted(b)}"
        for k in a:
            assert_same(a[k], b[k], f"{path}[{k!r}]")
    elif isinstance(a, np.ndarray) and a.dtype == object:
        assert a.shape == b.shape
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert (x is None) == (y is None), f"{path}[{i}]"
            if x is not None:
                assert_same(x, y, f"{path}[{i}]")
    else:
        a, b = np.asarray(a), np.asarray(b)
        assert a.dtype == b.dtype, f"{path}: {a.dtype} != {b.dtype}"
        assert a.shape == b.shape and a.tobytes() == b.tobytes(), f"{path} differs"


def run_both(vec, sync, seed, n_steps, options=None):
    out_v = vec.reset(seed=seed, options=options)
    out_s = sync.reset(seed=seed, options=options)
    assert_same(out_v[0], out_s[0], "obs")
    assert_same(out_v[1], out_s[1])
    rng = np.random.default_rng(seed)
    ends = 0
    for _ in range(n_steps):
        a = rng.uniform(-1.2, 1.2, vec.action_space.shape).astype(np.float32)
        sv, ss = vec.step(a), sync.step(a)
        for name, x, y in zip(("obs", "reward", "terminated", "truncated", "info"), sv, ss,
                              strict=True):
            assert_same(x, y, name)
        ends += int(np.sum(sv[2] | sv[3]))
    return ends


# ---------------------------------------------------------------------------- construction
def test_make_vec_uses_the_native_vector_env():
    envs = gym.make_vec(ENV_ID, num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(envs, StationKeepingVectorEnv)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert envs.max_episode_steps == 1200
    assert envs.observation_space.shape == (3, OBS_DIM)
    assert envs.action_space.shape == (3, 7)
    assert envs.single_observation_space == gym.make(ENV_ID).observation_space
    # the default mode of make_vec is the vector entry point too
    assert isinstance(gym.make_vec(ENV_ID, num_envs=2), StationKeepingVectorEnv)


@pytest.mark.parametrize("kwargs, match", [
    ({"num_envs": 0}, "num_envs"),
    ({"max_episode_steps": 0}, "max_episode_steps"),
    ({"autoreset_mode": "sometimes"}, "autoreset_mode"),
    ({"render_mode": "human"}, "render_mode"),
    ({"wind_max": 30.0}, "holdable"),
])
def test_bad_vector_arguments_raise_value_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        StationKeepingVectorEnv(**{"num_envs": 2, **kwargs})


# ---------------------------------------------------------------------------- equivalence
def test_vector_env_equals_single_envs_with_next_step_autoreset():
    vec, sync = make_pair(5)
    assert run_both(vec, sync, seed=42, n_steps=120) >= 10


def test_vector_env_equals_single_envs_with_same_step_autoreset():
    vec, sync = make_pair(4, AutoresetMode.SAME_STEP, wind_max=3.0)
    assert run_both(vec, sync, seed=3, n_steps=100) >= 8


def test_vector_env_equals_single_envs_with_domain_randomisation():
    vec, sync = make_pair(3, randomize=True)
    assert run_both(vec, sync, seed=8, n_steps=80) >= 4
    params = vec.sub_env_values("params")
    assert len({p.heaviness for p in params}) == 3
    assert [p.heaviness for p in params] == [e.unwrapped.params.heaviness for e in sync.envs]


def test_vector_env_equals_single_envs_with_reset_options():
    vec, sync = make_pair(3)
    run_both(vec, sync, seed=1, n_steps=40,
             options={"wind_ned": [2.0, -1.0, 0.1], "initial_state": np.zeros(12)})
    assert np.array_equal(vec.reset(seed=0, options={"wind_ned": [[1, 0, 0], [0, 1, 0],
                                                                   [0, 0, 0.5]]})[1]["wind_ned"],
                          [[1, 0, 0], [0, 1, 0], [0, 0, 0.5]])


def test_a_start_on_the_radius_is_a_success_in_both_envs():
    """``is_success`` is ``distance <= radius``: a start exactly 5 m north of the station
    succeeds at reset, one 5.000001 m north does not, in the env and the vector env."""
    on, out = np.zeros(12), np.zeros(12)
    on[0], out[0] = 5.0, 5.000001
    vec = StationKeepingVectorEnv(2)
    _, info = vec.reset(seed=0, options={"initial_state": [on, out], "wind_ned": [0, 0, 0]})
    np.testing.assert_array_equal(info["distance"], [5.0, 5.000001])
    np.testing.assert_array_equal(info["is_success"], [True, False])
    from airship_gym.envs.station_keeping import StationKeepingEnv

    single = StationKeepingEnv()
    for x, want in ((on, True), (out, False)):
        _, i1 = single.reset(seed=0, options={"initial_state": x, "wind_ned": [0, 0, 0]})
        assert bool(i1["is_success"]) is want


def test_threaded_and_serial_steps_are_identical():
    a = StationKeepingVectorEnv(300, num_threads=3, **SHORT)
    b = StationKeepingVectorEnv(300, num_threads=1, **SHORT)
    assert StationKeepingVectorEnv(300).num_threads == min(300, os.cpu_count())
    assert StationKeepingVectorEnv(64).num_threads == 1
    a.reset(seed=5)
    b.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(40):
        act = rng.uniform(-1, 1, (300, 7))
        sa, sb = a.step(act), b.step(act)
        for x, y in zip(sa[:4], sb[:4], strict=True):
            assert np.asarray(x).tobytes() == np.asarray(y).tobytes()
    a.close()
    with pytest.raises(ValueError, match="num_threads"):
        StationKeepingVectorEnv(4, num_threads=0)


def test_seeding_is_deterministic_and_per_env():
    envs = StationKeepingVectorEnv(4)
    o1, _ = envs.reset(seed=10)
    o2, _ = envs.reset(seed=10)
    assert np.array_equal(o1, o2)
    assert envs.np_random_seed == (10, 11, 12, 13)
    o3, _ = envs.reset(seed=[13, 12, 11, 10])
    assert np.array_equal(o3, o1[::-1])


def test_disabled_autoreset_needs_a_reset_mask():
    envs = StationKeepingVectorEnv(2, max_episode_steps=3, autoreset_mode="Disabled")
    envs.reset(seed=0)
    a = np.zeros((2, 7), np.float32)
    for _ in range(3):
        _, _, term, trunc, _ = envs.step(a)
    assert trunc.all()
    with pytest.raises(RuntimeError, match="reset_mask"):
        envs.step(a)
    before = envs.states
    obs, info = envs.reset(options={"reset_mask": np.array([True, False])})
    assert info["_distance"].tolist() == [True, False]
    assert np.array_equal(envs.states[1], before[1]) and not np.array_equal(envs.states[0],
                                                                            before[0])
    with pytest.raises(RuntimeError, match="reset_mask"):
        envs.step(a)  # env 1 still finished
    envs.reset(options={"reset_mask": np.array([False, True])})
    envs.step(a)


def test_nan_action_raises_before_any_airship_moves():
    envs = StationKeepingVectorEnv(3)
    envs.reset(seed=0)
    before = envs.states
    a = np.zeros((3, 7))
    a[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"NaN or inf \(environments \[2\]\)"):
        envs.step(a)
    assert np.array_equal(envs.states, before)
    with pytest.raises(ValueError, match="shape"):
        envs.step(np.zeros((2, 7)))


def test_step_before_reset_raises():
    with pytest.raises(RuntimeError, match="reset"):
        StationKeepingVectorEnv(2).step(np.zeros((2, 7)))


@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_vector_render_and_pickle(render_mode):
    if render_mode is not None:
        pytest.importorskip("pygame")
    envs = StationKeepingVectorEnv(3, render_mode=render_mode, render_envs=2)
    envs.reset(seed=0)
    for _ in range(5):
        envs.step(np.zeros((3, 7), np.float32))
    if render_mode is not None:
        frames = envs.render()
        assert len(frames) == 2 and frames[0].shape == (400, 800, 3)
        assert frames[0].dtype == np.uint8
    clone = pickle.loads(pickle.dumps(envs))
    a = np.full((3, 7), 0.2)
    assert np.array_equal(envs.step(a)[0], clone.step(a)[0])


# ---------------------------------------------------------------------------- SB3 adapter
def test_sb3_adapter_equals_dummy_vec_env_of_single_envs():
    from stable_baselines3.common.vec_env import DummyVecEnv

    n = 3
    kw = {"max_distance": 9.0, "offset_horizontal": 8.0}
    ours = make_sb3_vec_env(n, seed=7, max_episode_steps=25, **kw)
    ref = DummyVecEnv([lambda: gym.make(ENV_ID, max_episode_steps=25, **kw)] * n)
    ref.seed(7)
    assert np.array_equal(ours.reset(), ref.reset())
    rng = np.random.default_rng(0)
    dones = 0
    for _ in range(90):
        a = rng.uniform(-1, 1, (n, 7)).astype(np.float32)
        o1, r1, d1, i1 = ours.step(a)
        o2, r2, d2, i2 = ref.step(a)
        assert np.array_equal(o1, o2) and np.array_equal(r1, r2) and np.array_equal(d1, d2)
        assert r1.dtype == r2.dtype == np.float32
        for x, y in zip(i1, i2, strict=True):
            assert x["TimeLimit.truncated"] == y["TimeLimit.truncated"]
            assert x["is_success"] == y["is_success"] and x["distance"] == y["distance"]
            assert ("terminal_observation" in x) == ("terminal_observation" in y)
            if "terminal_observation" in x:
                assert np.array_equal(x["terminal_observation"], y["terminal_observation"])
        dones += int(d1.sum())
    assert dones >= 5


def test_sb3_adapter_attributes_and_seed():
    venv = make_sb3_vec_env(2, render_mode="rgb_array")
    assert venv.get_attr("render_mode") == ["rgb_array", "rgb_array"]
    assert venv.get_attr("dt") == [0.1, 0.1]
    assert venv.get_attr("metadata")[0]["render_fps"] == 10
    assert venv.env_is_wrapped(gym.Wrapper) == [False, False]
    assert venv.seed(5) == [5, 6]
    obs = venv.reset()
    ref = StationKeepingVectorEnv(2).reset(seed=5)[0]
    assert np.array_equal(obs, ref)
    states = venv.get_attr("state")
    assert len(states) == 2 and not np.array_equal(states[0], states[1])
    assert venv.get_attr("np_random_seed", indices=[1]) == [6]
    assert venv.reset_infos[0].keys() == {"wind_ned", "distance", "is_success", "diverged"}
    with pytest.raises(AttributeError):
        venv.set_attr("dt", 0.2)
    with pytest.raises(ValueError, match="info_keys"):
        make_sb3_vec_env(2, info_keys=("speed",))


def test_sub_env_values_are_each_row_s_own_state_wind_and_last_action():
    """``sub_env_values`` (what ``get_attr`` reads): each row's 12 states, mean wind and the
    7 entries of its last action, as the single env of the same seed has them."""
    from airship_gym.envs.station_keeping import StationKeepingEnv

    vec = StationKeepingVectorEnv(2)
    vec.reset(seed=3)
    a = np.array([[0.1, 0.2, 0.3, -0.1, 0.0, 0.2, -0.3], [0.5, -0.5, 0.0, 0.1, 0.2, 0.3, 0.4]])
    vec.step(a)
    single = StationKeepingEnv()
    single.reset(seed=4)  # row 1
    single.step(a[1])
    states, winds, prev = (vec.sub_env_values(k) for k in ("state", "wind_ned", "prev_action"))
    assert [x.shape for x in states + winds + prev] == [(12,)] * 2 + [(3,)] * 2 + [(7,)] * 2
    np.testing.assert_array_equal(states[1], single.state)
    np.testing.assert_array_equal(np.array(states), vec.states)
    np.testing.assert_array_equal(winds[1], single.episode.wind_ned)
    np.testing.assert_array_equal(np.array(prev), a)
    assert vec.sub_env_values("state", indices=[1])[0].tolist() == states[1].tolist()


def test_current_winds_are_each_row_s_wind_of_the_next_step():
    """``current_winds_ned`` (what the oracle MPC is told): in turbulence each row's mean wind
    plus its turbulence, as the single env of the same seed has it (``current_wind_ned``),
    and not the mean wind; without turbulence or gusts, the mean wind itself."""
    from airship_gym.envs.station_keeping import StationKeepingEnv

    vec = StationKeepingVectorEnv(2, turbulence=1.0)
    vec.reset(seed=5)
    single = StationKeepingEnv(turbulence=1.0)
    single.reset(seed=6)  # row 1
    a = np.zeros((2, 7))
    for _ in range(20):
        vec.step(a)
        single.step(a[1])
    np.testing.assert_array_equal(vec.current_winds_ned[1], single.current_wind_ned)
    assert np.linalg.norm(vec.current_winds_ned - vec.winds_ned, axis=1).min() > 1e-3
    calm = StationKeepingVectorEnv(2)
    calm.reset(seed=5)
    calm.step(a)
    np.testing.assert_array_equal(calm.current_winds_ned, calm.winds_ned)


def test_sb3_adapter_renders():
    pytest.importorskip("pygame")
    venv = make_sb3_vec_env(2, render_mode="rgb_array")
    venv.reset()
    img = venv.render(mode="rgb_array")
    assert img.ndim == 3 and img.dtype == np.uint8


def test_sb3_options_reach_the_listed_envs():
    venv = make_sb3_vec_env(3, seed=0)
    venv.set_options([{}, {"wind_ned": [0.0, 3.0, 0.0]}, {}])
    venv.reset()
    winds = venv.get_attr("wind_ned")
    assert np.array_equal(winds[1], [0.0, 3.0, 0.0])
    assert not np.array_equal(winds[0], [0.0, 3.0, 0.0])


def test_sb3_options_for_every_env_reset_each_to_its_own():
    """Options on every row: each airship starts in its own wind (and the same seed with the
    same options gives the same first observation as a single env), none reset twice."""
    winds = [[0.0, 3.0, 0.0], [-2.0, 0.0, 0.1], [1.0, 1.0, 0.0]]
    venv = make_sb3_vec_env(3, seed=0)
    venv.set_options([{"wind_ned": w} for w in winds])
    obs = venv.reset()
    np.testing.assert_array_equal(np.array(venv.get_attr("wind_ned")), winds)
    from airship_gym.envs.station_keeping import StationKeepingEnv

    for i, w in enumerate(winds):
        o, _ = StationKeepingEnv().reset(seed=i, options={"wind_ned": w})
        np.testing.assert_array_equal(obs[i], o)


def test_ppo_trains_on_the_adapter_under_vecnormalize_and_vecmonitor():
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    venv = VecNormalize(VecMonitor(make_sb3_vec_env(4, seed=0, max_episode_steps=50)))
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0,
                device="cpu")
    model.learn(total_timesteps=512)
    assert model.num_timesteps == 512
    assert len(model.ep_info_buffer) >= 4  # VecMonitor saw finished episodes
    assert venv.obs_rms.count > 500


def test_the_single_env_s_render_clock_starts_at_zero_at_every_reset():
    """The env's snapshot for its renderer (no display library needed): the clock is
    ``k dt`` after ``k`` steps of an episode, from 0 again after the next reset."""
    from airship_gym.envs.station_keeping import StationKeepingEnv

    env = StationKeepingEnv(render_mode="rgb_array")
    for seed in (1, 2):
        env.reset(seed=seed)
        assert env.render_snapshot().time == 0.0
        for _ in range(4):
            env.step(np.zeros(7, np.float32))
        assert env.render_snapshot().time == pytest.approx(4 * env.dt, rel=1e-15)


def test_the_render_snapshots_are_the_rows_state_clock_and_distance():
    """What the vector env hands its renderer for each rendered row after k steps: the row's
    state, station and wind of the step, its clock ``k dt`` and its distance; the renderer
    swapped for a recorder, so no display library is needed."""
    from airship_gym.envs.vector import StationKeepingVectorEnv

    class Recorder:
        def __init__(self):
            self.snaps = []

        def render(self, snap):
            self.snaps.append(snap)
            return np.zeros((2, 2, 3), np.uint8)

    venv = StationKeepingVectorEnv(num_envs=3, render_mode="rgb_array", render_envs=2)
    venv.reset(seed=5)
    venv._renderer = rec = Recorder()
    k = 7
    for _ in range(k):
        _, _, _, _, info = venv.step(np.zeros((3, 7), np.float32))
    frames = venv.render()
    assert len(frames) == 2 and len(rec.snaps) == 2
    for i, snap in enumerate(rec.snaps):
        assert snap.time == pytest.approx(k * venv.template.dt, rel=1e-15)
        assert snap.distance == pytest.approx(info["distance"][i], rel=1e-12)
        np.testing.assert_array_equal(snap.state, venv.states[i])
        np.testing.assert_array_equal(snap.wind_ned, info["wind_ned"][i])
        assert len(snap.trail) == k + 1
        # the trail: the start, then the CV after each step, as (north, east, down) points
        assert snap.trail.shape == (k + 1, 3)
        np.testing.assert_array_equal(snap.trail[-1], venv.states[i, :3])
    # before any reset there is no trail yet: an empty list of 3-D points; by default only
    # the first sub-environment is drawn
    fresh = StationKeepingVectorEnv(num_envs=3, render_mode="rgb_array")
    fresh._renderer = rec = Recorder()
    assert len(fresh.render()) == 1 and len(rec.snaps) == 1
    assert rec.snaps[0].trail.shape == (0, 3)


def test_render_envs_zero_renders_no_sub_environment():
    envs = StationKeepingVectorEnv(2, render_mode="rgb_array", render_envs=0)
    assert envs.render_envs == 0
    envs.reset(seed=0)
    envs.step(np.zeros((2, 7), np.float32))
    assert envs.render() == ()


def test_the_vector_env_defaults_to_one_airship():
    envs = StationKeepingVectorEnv()
    assert envs.num_envs == 1
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (1, OBS_DIM)


def test_from_256_airships_the_vector_env_steps_on_every_core():
    import os

    assert StationKeepingVectorEnv(255).num_threads == 1
    assert StationKeepingVectorEnv(256).num_threads == min(os.cpu_count() or 1, 256)
    assert StationKeepingVectorEnv(256, num_threads=1).num_threads == 1
