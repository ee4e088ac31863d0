"""The station-keeping environment's contract: API checkers, determinism, reward, episode end,
the pure observation/action/reward functions, sampling and rendering."""

from __future__ import annotations

import math
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest

import airship_gym
from airship_gym.envs import (
    ENV_ID,
    INFO_KEYS,
    OBS_DIM,
    REWARD_TERMS,
    EpisodeConfig,
    StationKeepingEnv,
    action_to_physical,
    make_station_keeping,
    observe,
    observe64,
    physical_to_action,
    reward_terms,
    sample_episode,
)
from airship_gym.envs.sampling import holdable_wind_bound

CALM = {"wind_max": 0.0, "wind_vertical_max": 0.0}
HOVER = np.array([-1.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0], dtype=np.float32)  # engines off


def at_station(**over):
    x = np.zeros(12)
    for k, v in over.items():
        x[airship_gym.STATE_NAMES.index(k)] = v
    return x


def rollout(env, seed, n, action_seed=None):
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed if action_seed is None else action_seed)
    out = [(obs, 0.0, False, False, info)]
    for _ in range(n):
        step = env.step(env.action_space.sample())
        out.append(step)
        if step[2] or step[3]:
            break
    return out


# ---------------------------------------------------------------------------- API checkers
@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_gymnasium_check_env_passes_without_warnings(monkeypatch, render_mode):
    from gymnasium.utils.env_checker import check_env

    if render_mode is not None:  # the checker draws a frame
        pytest.importorskip("pygame")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    env = gym.make(ENV_ID, render_mode=render_mode)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        # without render_mode the checker would still make the env in each render mode
        check_env(env.unwrapped, skip_render_check=render_mode is None)
    assert [str(w.message) for w in caught] == []


def test_sb3_check_env_passes_without_warnings():
    from stable_baselines3.common.env_checker import check_env

    env = gym.make(ENV_ID)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, warn=True)
    assert [str(w.message) for w in caught] == []


def test_registered_with_time_limit_and_vector_entry_point():
    spec = gym.spec(ENV_ID)
    assert spec.max_episode_steps == 1200
    assert spec.vector_entry_point == "airship_gym.envs.vector:StationKeepingVectorEnv"
    env = gym.make(ENV_ID)
    assert isinstance(env, gym.wrappers.TimeLimit)
    assert isinstance(env.unwrapped, StationKeepingEnv)


def test_gym_make_passes_keyword_arguments():
    env = gym.make(ENV_ID, wind_max=2.0, wind_vertical_max=0.1, dt=0.2, radius=3.0,
                   reward_weights={"energy": 0.2}, formulation="paper")
    u = env.unwrapped
    assert (u.config.wind_max, u.config.wind_vertical_max, u.dt, u.radius) == (2.0, 0.1, 0.2, 3.0)
    assert u.reward_weights.energy == 0.2 and u.reward_weights.position == 1.0
    assert u.model.formulation == "paper"
    assert u.metadata["render_fps"] == 5
    for seed in range(20):
        _, info = env.reset(seed=seed)
        assert np.hypot(*info["wind_ned"][:2]) <= 2.0 and abs(info["wind_ned"][2]) <= 0.1


@pytest.mark.parametrize("kwargs, match", [
    ({"wind_max": 20.0}, "holdable envelope"),
    ({"wind_max": -1.0}, "wind_max"),
    ({"dt": 0.0}, "dt"),
    ({"radius": 120.0}, "max_distance"),
    ({"max_angle_deg": 95.0}, "max_angle_deg"),
    ({"render_mode": "ascii"}, "render_mode"),
    ({"reward_weights": {"speed": 1.0}}, "unknown reward weights"),
    ({"reward_weights": {"energy": -1.0}}, "energy"),
    ({"formulation": "newton"}, "formulation"),
    ({"heaviness_range": (0.1, -0.1)}, "heaviness_range"),
    ({"wind_distribution": "weibull"}, "wind_distribution"),
])
def test_bad_constructor_arguments_raise_value_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        StationKeepingEnv(**kwargs)


def test_wind_envelope_bound_is_thrust_equals_axial_drag():
    p = airship_gym.AirshipParams.as800()
    v = holdable_wind_bound(p)
    drag = 0.5 * p.rho * p.volume ** (2 / 3) * p.C_D0 * v**2
    assert drag == pytest.approx(2 * p.thrust_max)
    assert 13.0 < v < 16.0


# ---------------------------------------------------------------------------- determinism
def test_seeded_runs_are_bit_identical():
    a = rollout(gym.make(ENV_ID), 7, 300)
    b = rollout(gym.make(ENV_ID), 7, 300)
    assert len(a) == len(b)
    for (o1, r1, t1, u1, i1), (o2, r2, t2, u2, i2) in zip(a, b, strict=True):
        assert o1.tobytes() == o2.tobytes()
        assert (r1, t1, u1) == (r2, t2, u2)
        assert i1.keys() == i2.keys()
        for k in i1:
            assert np.array_equal(i1[k], i2[k])


def test_different_seeds_give_different_episodes():
    env = gym.make(ENV_ID)
    o1, i1 = env.reset(seed=1)
    o2, i2 = env.reset(seed=2)
    assert not np.array_equal(o1, o2)
    assert not np.array_equal(i1["wind_ned"], i2["wind_ned"])


def test_pickled_env_continues_identically():
    env = gym.make(ENV_ID)
    env.reset(seed=3)
    a = np.full(7, 0.3, dtype=np.float32)
    for _ in range(20):
        env.step(a)
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(30):
        s1, s2 = env.step(a), clone.step(a)
        assert s1[0].tobytes() == s2[0].tobytes() and s1[1] == s2[1]


def test_pickled_env_with_a_renderer_continues_and_renders():
    pytest.importorskip("pygame")
    env = gym.make(ENV_ID, render_mode="rgb_array")
    env.reset(seed=3)
    env.render()
    a = np.full(7, 0.3, dtype=np.float32)
    clone = pickle.loads(pickle.dumps(env))
    s1, s2 = env.step(a), clone.step(a)
    assert s1[0].tobytes() == s2[0].tobytes()
    assert np.array_equal(clone.render(), env.render())


# ---------------------------------------------------------------------------- actions
def test_action_mapping_hits_the_physical_bounds():
    m = airship_gym.AirshipModel()
    low, high = m.action_low, m.action_high
    assert np.array_equal(action_to_physical(-np.ones(7)), low)
    assert np.array_equal(action_to_physical(np.ones(7)), high)
    mid = action_to_physical(np.zeros(7))
    # half propeller speed is a quarter of the engines' 25 N; the rest maps to its middle
    assert mid[0] == mid[1] == 6.25 and mid[2] == 0.0 and mid[6] == 0.0
    assert mid[3] == mid[4] == mid[5] == 0.0
    a = np.random.default_rng(0).uniform(-1, 1, (50, 7))
    assert np.allclose(physical_to_action(action_to_physical(a)), a, atol=1e-14)
    assert np.array_equal(action_to_physical(np.full(7, 3.0)), high)  # clipped


def test_engines_are_commanded_by_propeller_speed():
    """Thrust = 25 N ((a + 1) / 2)^2: 0.23 N (the station at 1 m/s) at a = -0.808, zero slope
    at the stop, the slope 25 N * s of the speed fraction s elsewhere; other entries affine."""
    low, high = airship_gym.AirshipModel().action_low, airship_gym.AirshipModel().action_high
    a = np.zeros(7)
    a[:2] = 2 * np.sqrt(0.23 / 25.0) - 1
    assert a[0] == pytest.approx(-0.80817, abs=1e-5)
    assert action_to_physical(a)[:2] == pytest.approx([0.23, 0.23], rel=1e-12)
    h = 1e-6
    for a0, slope in ((-1.0, 0.0), (0.0, 12.5), (1.0, 25.0), (-0.80817, 25 * 0.095915)):
        for side in (-1, 1):  # one-sided differences: the clip at -1 has no kink
            b = np.zeros(7)
            b[0] = a0
            c = b.copy()
            c[0] = a0 + side * h
            d = (action_to_physical(c)[0] - action_to_physical(b)[0]) / (side * h)
            if not (a0 == 1.0 and side == 1):  # past the top stop the thrust stays at 25 N
                assert d == pytest.approx(slope, abs=2e-5), (a0, side)
    lin = np.linspace(-1, 1, 9)
    b = np.zeros((9, 7))
    b[:, 3] = lin
    b[:, 6] = lin
    u = action_to_physical(b)
    np.testing.assert_allclose(u[:, 3], low[3] + (lin + 1) / 2 * (high[3] - low[3]), atol=1e-15)
    np.testing.assert_allclose(u[:, 6], lin * 5.0, atol=1e-15)
    # unclipped inverse: monotonic through the stop (odd extension of the square root)
    u = np.zeros((3, 7))
    u[:, 0] = [-0.25, 0.0, 0.25]
    raw = physical_to_action(u, low, high, clip=False)[:, 0]
    np.testing.assert_allclose(raw, [-1.2, -1.0, -0.8], atol=1e-14)
    assert physical_to_action(u, low, high)[0, 0] == -1.0


def test_env_and_vector_env_fly_the_mapped_command():
    """The compiled steps use the same action map as ``action_to_physical``: one env step and
    one vector-env step equal the simulator's step under the mapped physical command."""
    from airship_gym import ConstantWind, Simulator
    from airship_gym.envs.vector import StationKeepingVectorEnv

    a = np.array([-0.5, 0.2, 0.3, -0.2, 0.1, 0.4, -0.6], dtype=np.float32)
    u = action_to_physical(a)
    assert u[0] == pytest.approx(25.0 * 0.25**2) and u[1] == pytest.approx(25.0 * 0.6**2)
    wind = np.array([-2.0, 1.0, 0.0])
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0, options={"wind_ned": wind})
    x0 = env.state.copy()
    env.step(a)
    sim = Simulator(env.model, ConstantWind(wind), state=x0)
    sim.step(u)
    np.testing.assert_allclose(env.state, sim.state, rtol=0, atol=1e-12)
    venv = StationKeepingVectorEnv(num_envs=2)
    venv.reset(seed=0, options={"wind_ned": wind})
    xv = venv.states.copy()
    venv.step(np.tile(a, (2, 1)))
    for i in range(2):
        sim = Simulator(env.model, ConstantWind(wind), state=xv[i])
        sim.step(u)
        np.testing.assert_allclose(venv.states[i], sim.state, rtol=0, atol=1e-12)


def test_action_mapping_rejects_nan():
    with pytest.raises(ValueError, match="NaN"):
        action_to_physical([0, 0, np.nan, 0, 0, 0, 0])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nan_or_inf_action_raises_and_leaves_the_state(bad):
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    before = env.unwrapped.state
    a = np.zeros(7, dtype=np.float32)
    a[3] = bad
    with pytest.raises(ValueError, match="NaN or inf"):
        env.step(a)
    assert np.array_equal(env.unwrapped.state, before)


@pytest.mark.parametrize("bad", [np.zeros(6), np.zeros((1, 7)), "full thrust"])
def test_malformed_action_raises_value_error(bad):
    env = StationKeepingEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(bad)


def test_out_of_range_actions_are_clipped():
    e1, e2 = StationKeepingEnv(), StationKeepingEnv()
    e1.reset(seed=4)
    e2.reset(seed=4)
    big = np.array([5.0, -3.0, 2.0, -9.0, 1.5, 7.0, -2.0])
    for _ in range(10):
        o1, r1, *_ = e1.step(big)
        o2, r2, *_ = e2.step(np.clip(big, -1, 1))
        assert o1.tobytes() == o2.tobytes() and r1 == r2
    assert np.array_equal(e1.prev_action, np.clip(big, -1, 1))
    assert np.array_equal(o1[14:], np.clip(big, -1, 1).astype(np.float32))


def test_list_and_float64_actions_match_float32():
    e1, e2 = StationKeepingEnv(), StationKeepingEnv()
    e1.reset(seed=5)
    e2.reset(seed=5)
    a = np.array([0.25, -0.5, 0.125, 0.0, 0.75, -0.25, 0.5], dtype=np.float32)
    assert e1.step(a)[0].tobytes() == e2.step(a.tolist())[0].tobytes()


# ---------------------------------------------------------------------------- observation
def test_step_observation_is_the_pure_observe_function():
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=11)
    u = env.unwrapped
    assert np.array_equal(obs, observe(u.state, u.station, u.wind_ned, u.prev_action))
    env.action_space.seed(0)
    for _ in range(50):
        obs, *_ = env.step(env.action_space.sample())
        ref = observe(u.state, u.station, u.wind_ned, u.prev_action)
        assert obs.dtype == np.float32 and obs.shape == (OBS_DIM,)
        assert np.array_equal(obs, ref)
        assert np.array_equal(observe64(u.state, u.station, u.wind_ned, u.prev_action)
                              .astype(np.float32), ref)


def test_observation_is_invariant_to_turning_the_scene_about_the_vertical():
    x = np.array([4.0, -3.0, 1.0, 0.1, -0.05, 0.3, 1.2, -0.4, 0.2, 0.02, -0.03, 0.05])
    wind = np.array([2.0, 1.0, 0.3])
    prev = np.linspace(-0.5, 0.5, 7)
    o = observe64(x, (0, 0, 0), wind, prev)
    for turn in (0.7, -2.0, math.pi):
        c, s = math.cos(turn), math.sin(turn)
        xr = x.copy()
        xr[0], xr[1] = c * x[0] - s * x[1], s * x[0] + c * x[1]
        xr[5] = x[5] + turn  # body velocities and rates are unchanged by the turn
        wr = np.array([c * wind[0] - s * wind[1], s * wind[0] + c * wind[1], wind[2]])
        assert np.allclose(observe64(xr, (0, 0, 0), wr, prev), o, atol=1e-12)


def test_observation_reads_wind_only_through_the_airspeed():
    x = at_station(N=2.0, psi=0.4, u=1.0)
    wind = np.array([1.0, -2.0, 0.2])
    o0, o1 = observe64(x, (0, 0, 0), (0, 0, 0)), observe64(x, (0, 0, 0), wind)
    changed = np.flatnonzero(o0 != o1)
    assert set(changed) <= {11, 12, 13}
    va = airship_gym.AirshipModel().airspeed(x, wind)
    assert np.allclose(o1[11:14] * 5.0, va)


def test_observation_position_is_in_the_heading_frame():
    # station 10 m north; airship heading east: the station lies to its left (negative right).
    o = observe64(at_station(psi=math.pi / 2), (10.0, 0.0, 0.0))
    assert o[0] == pytest.approx(0.0, abs=1e-12)
    assert o[1] == pytest.approx(1.0)  # airship is 10 m right of the station, scale 10 m


def test_observation_is_clipped_to_the_space():
    env = StationKeepingEnv(max_distance=300.0)
    obs, _ = env.reset(seed=0, options={"initial_state": at_station(N=200.0, u=80.0, p=9.0)})
    assert env.observation_space.contains(obs)
    assert obs[0] == 10.0 and obs[8] == 10.0


def test_bad_observe_inputs_raise_value_error():
    with pytest.raises(ValueError, match="state"):
        observe(np.zeros(11))
    with pytest.raises(ValueError, match="wind_ned"):
        observe(np.zeros(12), wind_ned=(0, np.nan, 0))
    with pytest.raises(ValueError, match="scales"):
        observe(np.zeros(12), scales=np.zeros(OBS_DIM))


# ---------------------------------------------------------------------------- reward
def test_reward_terms_are_in_info_and_sum_to_the_reward():
    env = gym.make(ENV_ID, wind_max=4.0)
    u = env.unwrapped
    env.reset(seed=21)
    env.action_space.seed(21)
    for _ in range(200):
        prev = u.prev_action
        a = env.action_space.sample()
        obs, r, term, trunc, info = env.step(a)
        assert tuple(info) == INFO_KEYS
        terms = [info[f"reward_{t}"] for t in REWARD_TERMS]
        assert r == pytest.approx(math.fsum(terms), abs=1e-12)
        ref = reward_terms(u.state, a, prev, u.station, term, u.reward_weights, u.radius)
        assert terms == pytest.approx(list(ref.values()), abs=1e-12)
        if term or trunc:
            break


def test_reward_prefers_the_centre_of_the_radius():
    rew = [reward_terms(at_station(N=d), HOVER, HOVER)["position"] for d in (0, 2.5, 5, 10, 40)]
    assert rew[0] == 1.0 and rew[2] == pytest.approx(0.5)
    assert all(a > b for a, b in zip(rew, rew[1:]))


def test_reward_still_pulls_towards_the_station_from_the_edge_of_the_sphere():
    """1 / (1 + d/R): 1/11 at 50 m, 1/21 at 100 m, and a pull of R / (R + d)^2 per metre."""
    def pos(d):
        return reward_terms(at_station(N=d), HOVER, HOVER)["position"]
    assert pos(50.0) == pytest.approx(1 / 11) and pos(100.0) == pytest.approx(1 / 21)
    assert (pos(79.0) - pos(81.0)) / 2.0 == pytest.approx(5.0 / 85.0 ** 2, rel=1e-3)


def test_position_is_not_clipped_inside_the_termination_sphere():
    env = StationKeepingEnv(**CALM)
    assert env.max_distance == 100.0
    obs, _ = env.reset(seed=0, options={"initial_state": at_station(N=99.0)})
    assert obs[0] == pytest.approx(9.9, rel=1e-6)  # forward offset / 10 m, below its bound 10


def test_perfect_hover_in_calm_air_scores_the_maximum_to_truncation():
    env = gym.make(ENV_ID, **CALM)
    env.reset(seed=0, options={"initial_state": np.zeros(12)})
    total, steps = 0.0, 0
    while True:
        _, r, term, trunc, info = env.step(HOVER)
        total += r
        steps += 1
        if term or trunc:
            break
    assert trunc and not term and steps == 1200
    assert info["is_success"] and info["distance"] < 1e-6
    assert total > 0.999 * 1200


def test_trim_hold_from_a_random_start_in_calm_air_runs_to_truncation():
    env = gym.make(ENV_ID, **CALM)
    _, info0 = env.reset(seed=8)
    rewards = []
    while True:
        _, r, term, trunc, info = env.step(HOVER)
        rewards.append(r)
        if term or trunc:
            break
    assert trunc and not term and len(rewards) == 1200
    # neutral buoyancy, engines off, still air: the airship stays where it started
    assert info["distance"] == pytest.approx(info0["distance"], abs=1e-6)
    assert min(rewards) > 0


def test_random_policy_episode_in_calm_air_runs_to_truncation():
    env = gym.make(ENV_ID, **CALM)
    steps = rollout(env, 2, 2000)
    assert len(steps) == 1201
    assert steps[-1][3] and not steps[-1][2]
    assert all(np.all(np.isfinite(s[0])) and math.isfinite(s[1]) for s in steps)


# ---------------------------------------------------------------------------- episode end
def _one_step(x0, action=HOVER, **kwargs):
    env = StationKeepingEnv(**CALM, **kwargs)
    env.reset(seed=0, options={"initial_state": x0})
    return env, env.step(action)


def test_leaving_the_sphere_terminates_with_the_penalty():
    env, (obs, r, term, trunc, info) = _one_step(at_station(N=99.9, u=5.0))
    assert term and not trunc and not info["diverged"]
    assert info["distance"] > 100.0 and info["reward_termination"] == -20.0
    env, (_, _, term, _, info) = _one_step(at_station(N=99.9, u=-5.0))
    assert not term and info["reward_termination"] == 0.0


@pytest.mark.parametrize("angle", ["phi", "theta"])
def test_roll_or_pitch_beyond_60_degrees_terminates(angle):
    rate = {"phi": "p", "theta": "q"}[angle]
    _, (_, _, term, _, info) = _one_step(at_station(**{angle: math.radians(59.5), rate: 1.0}))
    assert term and not info["diverged"] and info["distance"] < 50
    _, (_, _, term, _, _) = _one_step(at_station(**{angle: math.radians(59.5), rate: -1.0}))
    assert not term


def test_non_finite_state_terminates_and_is_flagged():
    """A state the reset refuses (1e180 m/s) written into the env's row: the step overflows,
    ends the episode with the flag and keeps the last finite state."""
    from airship_gym.envs import kernels as K

    x0 = at_station(u=1e180, w=1e180)
    env = StationKeepingEnv(**CALM)
    env.reset(seed=0, options={"initial_state": at_station()})
    env._E[K.E_X:K.E_X + 12] = x0
    obs, r, term, trunc, info = env.step(HOVER)
    assert term and info["diverged"]
    assert np.array_equal(env.state, x0)  # the last finite state is kept
    assert np.all(np.isfinite(obs)) and math.isfinite(r)
    assert info["reward_termination"] == -20.0


def test_termination_limits_are_arguments():
    _, (_, _, term, _, _) = _one_step(at_station(N=19.95, u=2.0), max_distance=20.0)
    assert term
    _, (_, _, term, _, _) = _one_step(at_station(phi=math.radians(29.9), p=0.5),
                                      max_angle_deg=30.0)
    assert term


def test_make_station_keeping_sets_the_time_limit_in_seconds():
    env = make_station_keeping(episode_seconds=3.0, dt=0.5, **CALM)
    env.reset(seed=0)
    flags = [env.step(HOVER)[3] for _ in range(6)]
    assert flags == [False] * 5 + [True]


# ---------------------------------------------------------------------------- starting state
def test_sampled_episodes_respect_their_ranges():
    cfg = EpisodeConfig()
    rng = np.random.default_rng(0)
    m = airship_gym.AirshipModel()
    drifting = 0
    for _ in range(400):
        ep = sample_episode(rng, cfg)
        x, w = ep.initial_state, ep.wind_ned
        assert np.hypot(w[0], w[1]) <= 5.0 and abs(w[2]) <= 0.5
        assert np.hypot(x[0], x[1]) <= 10.0 and abs(x[2]) <= 3.0
        assert x[3] == x[4] == 0.0 and np.all(x[9:] == 0.0) and abs(x[5]) <= math.pi
        va = m.airspeed(x, w)
        if np.any(x[6:9] != 0.0):
            drifting += 1
            assert np.allclose(va, 0.0, atol=1e-12)
        assert ep.heaviness is None and ep.a_z is None
    assert 150 < drifting < 250


def test_disc_wind_distribution_has_the_disc_moments_and_keeps_the_other_draws():
    """Uniform over the disc of radius W: E[s] = 2W/3, E[s^2] = W^2/2, P(s > 0.8 W) = 0.36
    (uniform speed: W/2, W^2/3, 0.2); the direction and the rest of the episode are the same
    draws."""
    W, n = 5.0, 4000
    speed_cfg, disc_cfg = EpisodeConfig(wind_max=W), EpisodeConfig(wind_max=W,
                                                                    wind_distribution="disc")
    r1, r2 = np.random.default_rng(3), np.random.default_rng(3)
    s1, s2 = np.empty(n), np.empty(n)
    for i in range(n):
        e1, e2 = sample_episode(r1, speed_cfg), sample_episode(r2, disc_cfg)
        s1[i], s2[i] = np.hypot(*e1.wind_ned[:2]), np.hypot(*e2.wind_ned[:2])
        assert np.array_equal(e1.initial_state[:6], e2.initial_state[:6])
        assert e1.wind_ned[2] == e2.wind_ned[2]
        if s1[i] > 0:
            assert np.allclose(e2.wind_ned[:2] / s2[i], e1.wind_ned[:2] / s1[i])
    # standard errors with n = 4000: about 0.02 W on the mean, 0.008 on the fraction
    assert s2.mean() == pytest.approx(2 * W / 3, abs=0.06 * W / 2)
    assert np.mean(s2 ** 2) == pytest.approx(W ** 2 / 2, rel=0.04)
    assert np.mean(s2 > 0.8 * W) == pytest.approx(0.36, abs=0.025)
    assert s1.mean() == pytest.approx(W / 2, abs=0.06 * W / 2)
    assert np.mean(s1 > 0.8 * W) == pytest.approx(0.20, abs=0.025)
    assert s2.max() <= W


def test_reset_options_replace_wind_and_state():
    env = gym.make(ENV_ID)
    x0 = at_station(N=3.0, E=-2.0, psi=1.0)
    obs, info = env.reset(seed=0, options={"wind_ned": [1.0, 2.0, 0.0], "initial_state": x0})
    assert np.array_equal(info["wind_ned"], [1.0, 2.0, 0.0])
    assert np.array_equal(env.unwrapped.state, x0)
    assert info["distance"] == pytest.approx(math.hypot(3.0, 2.0))
    # the reset distance is the CV's from the station alone, whatever the wind blows (a
    # vertical wind lies next to the station in the env's state)
    _, info = env.reset(seed=0, options={"wind_ned": [1.0, 2.0, 0.4], "initial_state": x0})
    assert info["distance"] == pytest.approx(math.hypot(3.0, 2.0), rel=1e-12)
    from airship_gym.envs.vector import StationKeepingVectorEnv

    venv = StationKeepingVectorEnv(num_envs=2)
    _, vinfo = venv.reset(seed=0, options={"wind_ned": [[1.0, 2.0, 0.4], [0.0, 0.0, -0.3]],
                                           "initial_state": x0})
    np.testing.assert_allclose(vinfo["distance"], math.hypot(3.0, 2.0), rtol=1e-12)
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"wind": [1, 0, 0]})
    with pytest.raises(ValueError, match="initial_state"):
        env.reset(options={"initial_state": [0.0] * 11})


def test_options_do_not_shift_the_random_stream():
    e1, e2 = StationKeepingEnv(), StationKeepingEnv()
    e1.reset(seed=9)
    e2.reset(seed=9, options={"wind_ned": [0.0, 0.0, 0.0]})
    assert np.array_equal(e1.reset()[1]["wind_ned"], e2.reset()[1]["wind_ned"])


def test_domain_randomisation_is_off_by_default_and_draws_in_range_when_on():
    env = StationKeepingEnv()
    env.reset(seed=0)
    assert env.params is env.model.params
    env = StationKeepingEnv(randomize=True, heaviness_range=(-0.04, 0.02), a_z_range=(0.5, 0.7))
    seen = set()
    for seed in range(10):
        env.reset(seed=seed)
        p = env.params
        assert -0.04 <= p.heaviness <= 0.02 and 0.5 <= p.a_z <= 0.7
        assert np.array_equal(env._P, airship_gym.AirshipModel(p).P)
        seen.add((round(p.heaviness, 9), round(p.a_z, 9)))
    assert len(seen) == 10


def test_heavy_airship_sinks_with_engines_off():
    env = StationKeepingEnv(**CALM, randomize=True, heaviness_range=(0.05, 0.05),
                            a_z_range=(0.6, 0.6))
    env.reset(seed=0, options={"initial_state": np.zeros(12)})
    for _ in range(50):
        env.step(HOVER)
    assert env.state[2] > 0.5  # D positive down


# ---------------------------------------------------------------------------- rendering
def test_rgb_array_render_shows_the_airship_where_it_is():
    pytest.importorskip("pygame")
    from airship_gym.envs import rendering

    env = gym.make(ENV_ID, render_mode="rgb_array", **CALM)
    env.reset(seed=0, options={"initial_state": at_station(N=10.0, E=-10.0)})
    frame = env.render()
    assert frame.shape == (400, 800, 3) and frame.dtype == np.uint8
    hull = np.all(frame == rendering._HULL, axis=-1)
    top = hull[:, :400]
    assert top.sum() > 200
    rows, cols = np.nonzero(top)
    # top view: station at the panel centre, north up, east right, 8 px per m (25 m extent)
    assert cols.mean() == pytest.approx(200 - 80, abs=6)
    assert rows.mean() == pytest.approx(200 - 80, abs=6)
    assert hull[:, 400:].sum() > 200  # side view
    for _ in range(10):
        env.step(np.zeros(7, dtype=np.float32))
    assert not np.array_equal(env.render(), frame)


def test_render_without_mode_warns_and_returns_none():
    env = StationKeepingEnv()
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_human_render_runs_headless(monkeypatch):
    pytest.importorskip("pygame")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    env = gym.make(ENV_ID, render_mode="human")
    env.reset(seed=0)
    for _ in range(3):
        env.step(env.action_space.sample())
    assert env.render() is None
    env.close()
    env.close()


def test_record_video_writes_a_file(tmp_path):
    pytest.importorskip("pygame")
    pytest.importorskip("moviepy")
    env = gym.wrappers.RecordVideo(gym.make(ENV_ID, render_mode="rgb_array"),
                                   str(tmp_path / "videos"), episode_trigger=lambda i: True,
                                   disable_logger=True)
    env.reset(seed=0)
    for _ in range(15):
        env.step(env.action_space.sample())
    env.close()
    files = list((tmp_path / "videos").glob("*.mp4"))
    assert files and files[0].stat().st_size > 1000


def test_missing_pygame_gives_an_install_hint(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "pygame", None)  # makes `import pygame` fail
    env = StationKeepingEnv(render_mode="rgb_array")
    env.reset(seed=0)
    with pytest.raises(gym.error.DependencyNotInstalled, match="pip install pygame-ce"):
        env.render()


def test_the_default_vertical_wind_is_uniform_within_half_a_metre_per_second():
    """``wind_vertical_max`` defaults to 0.5 m/s, in the env and in both registered ids: 400
    resets blow vertical winds inside +/-0.5 m/s, with a spread of a uniform's (std 0.5 /
    sqrt(3) = 0.289 within 10 %) and the largest above 0.48 (the chance of all 400 below is
    0.96^400 ~ 1e-7)."""
    for env in (StationKeepingEnv(), gym.make(ENV_ID).unwrapped,
                gym.make("airship_gym/StationKeeping-v1").unwrapped):
        assert env.config.wind_vertical_max == 0.5
    env = StationKeepingEnv()
    w = np.array([env.reset(seed=s)[1]["wind_ned"][2] for s in range(400)])
    assert np.abs(w).max() <= 0.5 and np.abs(w).max() > 0.48
    assert w.std() == pytest.approx(0.5 / math.sqrt(3.0), rel=0.1)
