"""The robust task: turbulence and gusts in the compiled step, the airship drawn from its
uncertainty, actuators and sensors as built, the command delay and the integrator (v1)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import airship_gym  # noqa: F401  (registers the ids)
from airship_gym import AirshipModel, AirshipParams
from airship_gym.envs import ROBUST_DEFAULTS, ROBUST_ENV_ID
from airship_gym.envs import kernels as K
from airship_gym.envs.actions import action_to_physical
from airship_gym.envs.avionics import ActuatorModel, SensorModel, actuator_response
from airship_gym.envs.station_keeping import StationKeepingEnv
from airship_gym.envs.vector import StationKeepingVectorEnv
from airship_gym.parameters.uncertainty import ParameterDistribution
from airship_gym.simulation.simulator import Simulator
from airship_gym.simulation.wind import ConstantWind, Gust
from tests.helpers import assert_row_flies_as_the_single_env

ALL_ON = dict(randomize=True, turbulence=1.0, gusts=True, actuators=True, sensor_noise=True,
              command_delay=True, integrator=True)
CALM_AT_REST = np.zeros(12)
#: Engines stopped, everything else centred: no force on a neutral airship at rest.
OFF = np.array([-1.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0])


def _fine_response(a0, c, tau, rate, dt, n=200_000):
    """Midpoint integration of da/dt = clip((c - a) / tau, -rate, rate): end value and mean."""
    h = dt / n
    a, s = a0, 0.0
    for _ in range(n):
        d = max(-rate, min(rate, (c - a) / tau)) if tau > 0 else math.copysign(rate, c - a)
        am = a + 0.5 * h * d
        dm = max(-rate, min(rate, (c - am) / tau)) if tau > 0 else math.copysign(rate, c - am)
        s += h * am
        a += h * dm
    return a, s / dt


# ----------------------------------------------------------------------------- actuators
def test_pure_lag_follows_the_exponential_and_its_mean():
    a1, mean = actuator_response(0.0, 1.0, 0.1, math.inf, 0.1)
    assert a1 == pytest.approx(1.0 - math.exp(-1.0), abs=1e-15)
    # mean of 1 - e^{-t/tau} over [0, dt] = 1 - tau/dt (1 - e^{-dt/tau})
    assert mean == pytest.approx(1.0 - (1.0 - math.exp(-1.0)), abs=1e-15)


def test_pure_rate_limit_slews_linearly():
    a1, mean = actuator_response(-1.0, 1.0, 0.0, 2.0, 0.1)
    assert (a1, mean) == pytest.approx((-0.8, -0.9), abs=1e-15)
    a1, mean = actuator_response(0.0, 0.1, 0.0, 2.0, 0.1)  # reaches the command at 0.05 s
    assert a1 == 0.1 and mean == pytest.approx((0.05 * 0.05 + 0.1 * 0.05) / 0.1, abs=1e-15)


@pytest.mark.parametrize("a0, c, tau, rate", [(-1.0, 1.0, 0.3, 2.0), (0.5, -0.2, 0.1, 4.0),
                                              (0.0, 0.05, 0.15, 1.0), (0.3, 0.9, 0.2, 1.0)])
def test_rate_limited_lag_matches_fine_integration(a0, c, tau, rate):
    a1, mean = actuator_response(a0, c, tau, rate, 0.1)
    a_ref, m_ref = _fine_response(a0, c, tau, rate, 0.1)
    assert a1 == pytest.approx(a_ref, abs=1e-9)
    assert mean == pytest.approx(m_ref, abs=1e-9)


def test_ideal_channel_is_the_command_to_the_bit():
    for c in (0.3, -0.7, 1.0 / 3.0):
        assert actuator_response(0.11, c, 0.0, math.inf, 0.1) == (c, c)


def test_as_built_actuators_come_from_the_data_file_in_normalized_units():
    act = ActuatorModel.as_built()
    low, high = AirshipModel().action_low, AirshipModel().action_high
    tau, rate = act.normalized(low, high)
    np.testing.assert_allclose(tau, [0.3, 0.3, 0.15, 0.1, 0.1, 0.1, 0.2])
    # engines: speed fraction 1/s -> 2/s in a; vectoring 90 deg/s over 180 deg -> 1/s;
    # fins 100 deg/s over 50 deg -> 4/s; tail: no limit
    np.testing.assert_allclose(rate, [2.0, 2.0, 1.0, 4.0, 4.0, 4.0, math.inf])


def test_a_rate_limited_tail_motor_slews_its_thrust_at_the_given_fraction_per_second():
    """The tail action is the thrust over its maximum (-5..+5 N <-> -1..1), so a tail rate of
    0.5 of the full thrust per second moves the action 0.5 per second: from off to full
    starboard thrust in 2 s, 0.25 N per 0.1 s step."""
    low, high = AirshipModel().action_low, AirshipModel().action_high
    assert ActuatorModel(tail_rate=0.5).normalized(low, high)[1][6] == 0.5
    env = StationKeepingEnv(actuators={"tail_tau": 0.0, "tail_rate": 0.5})
    env.reset(seed=0, options={"initial_state": CALM_AT_REST, "wind_ned": [0.0, 0.0, 0.0]})
    a = np.zeros(7)
    a[0] = a[1] = -1.0  # engines off
    a[6] = 1.0
    for k in range(1, 25):
        env.step(a)
        assert env.actuator_state[6] == pytest.approx(min(1.0, 0.05 * k), abs=1e-12)
        assert env.actuator_state[6] * 5.0 == pytest.approx(min(5.0, 0.25 * k), abs=1e-11)


def test_env_vectoring_follows_the_rate_limited_lag():
    env = StationKeepingEnv(actuators=True)
    env.reset(seed=0, options={"initial_state": CALM_AT_REST, "wind_ned": [0.0, 0.0, 0.0]})
    a = np.zeros(7)
    a[2] = 1.0  # vectoring to +90 deg: slews at 1/s until within rate * tau = 0.15
    expected = 0.0
    for k in range(12):
        env.step(a)
        expected, _ = actuator_response(expected, 1.0, 0.15, 1.0, 0.1)
        assert env.actuator_state[2] == pytest.approx(expected, abs=1e-15)
    # 0.85 of slewing takes 0.85 s, then the exponential: after 1.2 s, 0.15 e^{-0.35/0.15} left
    assert expected == pytest.approx(1.0 - 0.15 * math.exp(-0.35 / 0.15), abs=1e-12)


def test_env_drives_the_airship_with_the_actuator_mean():
    """One step with actuators on equals the simulator under the mean actuator command."""
    env = StationKeepingEnv(actuators=True)
    x0 = CALM_AT_REST.copy()
    env.reset(seed=0, options={"initial_state": x0, "wind_ned": [1.0, -2.0, 0.0]})
    a = np.array([0.6, -0.2, 0.5, 0.3, -0.4, 0.1, 0.8])
    tau, rate = ActuatorModel.as_built().normalized(env.model.action_low, env.model.action_high)
    mean = np.array([actuator_response(0.0, a[i], tau[i], rate[i], 0.1)[1] for i in range(7)])
    env.step(a)
    sim = Simulator(env.model, ConstantWind((1.0, -2.0, 0.0)), state=x0)
    ref = sim.step(action_to_physical(mean, env.model.action_low, env.model.action_high))
    np.testing.assert_allclose(env.state, ref, rtol=0, atol=1e-13)


def test_command_delay_applies_each_command_one_step_late():
    x0 = CALM_AT_REST.copy()
    opts = {"initial_state": x0, "wind_ned": [2.0, 0.0, 0.0]}
    a1 = np.array([0.5, 0.4, 0.2, 0.1, 0.0, 0.0, 0.3])
    a2 = -a1
    late = StationKeepingEnv(command_delay=True)
    late.reset(seed=0, options=opts)
    late.step(a1)
    late.step(a2)
    now = StationKeepingEnv()
    now.reset(seed=0, options=opts)
    now.step(np.zeros(7))   # the delayed env applied the zero action first
    now.step(a1)
    np.testing.assert_array_equal(late.state, now.state)


def test_everything_off_is_the_bare_v0_step_to_the_bit():
    kw = dict(turbulence=None, gusts=None, actuators=False, sensor_noise=False,
              command_delay=False, integrator=False)
    a, b = StationKeepingEnv(), StationKeepingEnv(**kw)
    oa, _ = a.reset(seed=5)
    ob, _ = b.reset(seed=5)
    rng = np.random.default_rng(1)
    for _ in range(50):
        act = rng.uniform(-1, 1, 7)
        ra, rb = a.step(act), b.step(act)
        np.testing.assert_array_equal(ra[0], rb[0])
        assert ra[1] == rb[1]


# ----------------------------------------------------------------------------- sensors
def test_sensor_noise_has_the_documented_standard_deviations():
    """Reset observations of one fixed state: the noise of each entry, in SI units, has the
    standard deviation of the data file (4000 draws: sampling error of a std 1.1 %), and no
    bias: the airship sits off the station on all three axes at a heading of 40 deg, so a
    noisy entry that measured another axis would be off by metres."""
    env = StationKeepingEnv(sensor_noise=True)
    x0 = np.zeros(12)
    x0[:3] = 3.0, -4.0, 2.0
    x0[3], x0[4] = 0.05, -0.03  # small attitude: the noise enters sin(phi) ~ phi
    x0[5] = math.radians(40.0)  # the horizontal noise is isotropic: turned, the same spread
    opts = {"initial_state": x0, "wind_ned": [2.0, 1.0, 0.0]}
    clean, _ = StationKeepingEnv().reset(seed=0, options=opts)
    obs = np.array([env.reset(seed=s, options=opts)[0] for s in range(4000)], dtype=float)
    noise = (obs - clean)[:, :14] * env.obs_scales[:14]
    sd = SensorModel.as_built().vector()
    sd[6:8] *= np.cos([0.05, 0.03])  # d sin(x) = cos(x) dx
    np.testing.assert_allclose(noise.std(axis=0), sd, rtol=0.05)
    np.testing.assert_allclose(noise.mean(axis=0), 0.0, atol=4 * sd.max() / math.sqrt(4000))
    np.testing.assert_array_equal(obs[:, 14:], np.broadcast_to(clean[14:], (4000, 7)))
    # every entry its own normal: the 91 correlations within 4.4 sampling errors (1/sqrt(4000))
    corr = np.corrcoef(noise.T)
    assert np.abs(corr - np.eye(14)).max() < 0.07


def test_noisy_observations_are_clipped_to_the_observation_space_bounds():
    """Noise far beyond the signal: the measured sines of roll and pitch are clipped to +/-1
    (a sine's range), every other noisy entry to +/-10 in its scale, like the clean ones; so
    the observation stays in the observation space."""
    env = StationKeepingEnv(sensor_noise={"attitude": 300.0, "rates": 3000.0,
                                          "velocity": 100.0, "airspeed": 100.0})
    obs = np.array([env.reset(seed=s, options={"initial_state": CALM_AT_REST,
                                               "wind_ned": [0.0, 0.0, 0.0]})[0]
                    for s in range(200)], dtype=float)
    assert all(env.observation_space.contains(o.astype(np.float32)) for o in obs)
    high = np.abs(obs).max(axis=0)
    np.testing.assert_array_equal(high[6:8], [1.0, 1.0])
    np.testing.assert_array_equal(high[3:6], [10.0, 10.0, 10.0])
    np.testing.assert_array_equal(high[8:14], [10.0] * 6)


def test_sensor_noise_leaves_the_dynamics_and_reward_alone():
    opts = {"initial_state": CALM_AT_REST, "wind_ned": [3.0, 0.0, 0.0]}
    a, b = StationKeepingEnv(sensor_noise=True), StationKeepingEnv()
    a.reset(seed=2, options=opts)
    b.reset(seed=2, options=opts)
    act = np.array([0.2, 0.1, 0.0, 0.3, -0.1, 0.0, 0.2])
    for _ in range(20):
        ra, rb = a.step(act), b.step(act)
        assert ra[1] == rb[1]
    np.testing.assert_array_equal(a.state, b.state)


# ----------------------------------------------------------------------------- integrator
def test_integrator_integrates_the_error_inside_the_zone_with_anti_windup():
    env = StationKeepingEnv(integrator=True)
    x0 = np.zeros(12)
    x0[:3] = (3.0, -3.8, 1.0)  # 4.94 m away: inside the 5 m zone
    x0[8] = 0.02  # sinking slowly: it leaves the zone after a while
    obs, _ = env.reset(seed=0, options={"initial_state": x0, "wind_ned": [0.0, 0.0, 0.0]})
    assert obs.shape == (24,) and np.all(obs[21:] == 0)
    I = np.zeros(3)
    held = 0
    for k in range(150):
        obs, *_ = env.step(OFF)
        e = env.state[:3]
        if np.linalg.norm(e) <= 5.0:
            I = np.clip(I + 0.1 * np.clip(e, -5.0, 5.0), -30.0, 30.0)
        else:
            held += 1
        np.testing.assert_allclose(env.integrated_error, I, rtol=0, atol=1e-12)
    assert env.integrated_error[1] == -30.0  # about -3.8 m s per second: clamped after ~8 s
    assert held > 0  # and it held once the airship had left the zone
    psi = env.state[5]
    c, s = math.cos(psi), math.sin(psi)
    expect = np.array([c * I[0] + s * I[1], -s * I[0] + c * I[1], I[2]]) / 10.0
    np.testing.assert_allclose(obs[21:], expect, rtol=1e-6)


def test_integrator_holds_outside_the_zone():
    env = StationKeepingEnv(integrator=True)
    x0 = np.zeros(12)
    x0[:3] = (6.0, 0.0, 0.0)
    env.reset(seed=0, options={"initial_state": x0, "wind_ned": [0.0, 0.0, 0.0]})
    for _ in range(20):
        env.step(OFF)
    assert np.linalg.norm(env.state[:3]) > 5.0
    np.testing.assert_array_equal(env.integrated_error, 0.0)


def test_v1_is_registered_with_the_robust_defaults_and_v0_stays_bare():
    env = gym.make(ROBUST_ENV_ID)
    u = env.unwrapped
    assert env.observation_space.shape == (24,)
    assert u.integrator and u.parameters is not None and u.sensor_noise is not None
    assert u.actuators is not None and u.config.turbulence == ROBUST_DEFAULTS["turbulence"]
    v0 = gym.make("airship_gym/StationKeeping-v0").unwrapped
    assert v0.observation_space.shape == (21,)
    assert v0.parameters is None and v0.actuators is None and v0.sensor_noise is None


# ----------------------------------------------------------------------------- wind
def test_env_turbulence_has_the_model_variance_along_and_across_the_mean_wind():
    """Short scale lengths (time constant 1 s) so that 60 episodes of 120 s give the variance
    to about 2 %: the wind of each step minus the mean, in the wind axes."""
    mean = np.array([0.0, 5.0, 0.0])  # towards the east: u axis east, v axis south
    env = StationKeepingEnv(turbulence={"sigma": (0.6, 0.4, 0.3),
                                        "scale_lengths": (5.0, 5.0, 5.0)})
    winds = []
    for ep in range(60):
        env.reset(seed=ep, options={"wind_ned": mean, "initial_state": CALM_AT_REST})
        for _ in range(1200):
            *_, info = env.step(np.zeros(7))
            winds.append(info["wind_ned"] - mean)
    w = np.array(winds)
    u, v, d = w[:, 1], -w[:, 0], w[:, 2]
    assert u.std() == pytest.approx(0.6, rel=0.05)
    assert v.std() == pytest.approx(0.4, rel=0.05)
    assert d.std() == pytest.approx(0.3, rel=0.05)


def test_env_gust_is_the_one_cosine_in_time():
    env = StationKeepingEnv()
    g = Gust(2.0, 4.0, (1.0, 0.0, 0.0), start_time=1.0, hold_time=3.0)
    _, info = env.reset(seed=0, options={"wind_ned": [0.0, 1.0, 0.0], "gusts": g,
                                         "initial_state": CALM_AT_REST})
    assert info["wind_ned"] == pytest.approx([0.0, 1.0, 0.0])  # the wind of the first step
    seen = []
    for _ in range(120):
        *_, info = env.step(np.zeros(7))
        seen.append(info["wind_ned"])
    seen = np.array(seen)  # seen[k]: the wind over [k dt, (k + 1) dt), the gust at k dt
    t = np.arange(len(seen)) * 0.1
    expect = np.array([g.velocity(tk) for tk in t]) + [0.0, 1.0, 0.0]
    np.testing.assert_allclose(seen, expect, atol=1e-12)
    assert seen[30, 0] == pytest.approx(1.0, abs=1e-12)   # mid-rise, t = 3 s: A / 2
    assert seen[60, 0] == pytest.approx(2.0, abs=1e-12)   # holding


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_a_gust_along_one_axis_alone_blows_in_the_env_and_the_vector_env(axis):
    # a gust with a single non-zero NED component (a purely vertical one included) still
    # blows: peak A = 1.5 m/s on that axis, A / 2 at mid-rise (t0 + T / 2 = 2 s), nothing else
    d = np.zeros(3)
    d[axis] = 1.0
    g = Gust(1.5, 2.0, d, start_time=1.0, hold_time=5.0)
    opts = {"wind_ned": [0.0, 0.0, 0.0], "gusts": g, "initial_state": CALM_AT_REST}
    env = StationKeepingEnv()
    env.reset(seed=0, options=opts)
    venv = StationKeepingVectorEnv(2)
    venv.reset(seed=0, options=opts)
    seen, vseen = [], []
    for _ in range(40):
        *_, info = env.step(np.zeros(7))
        seen.append(info["wind_ned"])
        *_, vinfo = venv.step(np.zeros((2, 7)))
        vseen.append(vinfo["wind_ned"][1])
    seen = np.array(seen)
    expect = np.zeros((40, 3))
    expect[20, axis], expect[35, axis] = 0.75, 1.5   # t = 2 s (mid-rise), 3.5 s (holding)
    np.testing.assert_allclose(seen[[20, 35]], expect[[20, 35]], atol=1e-12)
    np.testing.assert_allclose(seen[:10], 0.0, atol=1e-12)   # before t0 = 1 s
    others = [k for k in range(3) if k != axis]
    np.testing.assert_allclose(seen[:, others], 0.0, atol=1e-12)
    np.testing.assert_array_equal(np.array(vseen), seen)


# ----------------------------------------------------------------------------- the airship
def test_randomized_airships_stay_in_their_ranges_and_move_the_thrust_gain():
    env = StationKeepingEnv(randomize=True)
    dist = ParameterDistribution.from_file()
    for s in range(20):
        env.reset(seed=s)
        p = env.params
        for name, (lo, hi) in dist.ranges.items():
            v = p.heaviness if name == "heaviness" else getattr(p, name)
            assert lo - 1e-12 <= v <= hi + 1e-12, name
        np.testing.assert_allclose(env.episode.gains,
                                   [p.thrust_max / 25.0, p.tail_thrust_max / 5.0])


def test_drawn_thrust_gain_scales_the_engines():
    """An airship whose engines give 27.5 N at full speed flies the nominal map times 1.1."""
    base = AirshipParams.as800()
    strong = base.replace(thrust_max=27.5)
    env = StationKeepingEnv()
    env.reset(seed=0, options={"params": strong, "initial_state": CALM_AT_REST,
                               "wind_ned": [0.0, 0.0, 0.0]})
    a = np.array([0.4, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0])
    env.step(a)
    u = action_to_physical(a)
    u[:2] *= 1.1
    ref = Simulator(AirshipModel(strong), state=CALM_AT_REST).step(u)
    np.testing.assert_allclose(env.state, ref, rtol=0, atol=1e-13)


# ----------------------------------------------------------------------------- determinism
def test_vector_env_equals_the_single_env_with_everything_on():
    single = StationKeepingEnv(**ALL_ON)
    vec = StationKeepingVectorEnv(num_envs=3, **ALL_ON)
    assert_row_flies_as_the_single_env(single, vec, seed=10, n_steps=200)


def test_same_seed_same_trajectory_other_seed_other_one():
    def run(seed):
        env = StationKeepingEnv(**ALL_ON)
        obs = [env.reset(seed=seed)[0]]
        for _ in range(50):
            obs.append(env.step(np.full(7, 0.1))[0])
        return np.array(obs)
    np.testing.assert_array_equal(run(3), run(3))
    assert np.abs(run(3) - run(4)).max() > 1e-3


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kwargs, exc, match", [
    ({"turbulence": -1.0}, ValueError, "turbulence"),
    ({"turbulence": {"sigma": -0.5}}, ValueError, "sigma"),
    ({"gusts": {"amplitude": float("nan"), "rise_time": 2.0, "direction_ned": (1, 0, 0)}},
     ValueError, "amplitude"),
    ({"randomize": True, "heaviness_range": (0.1, -0.1)}, ValueError, "heaviness"),
    ({"randomize": True, "parameter_ranges": {"J_x": (-5.0, 10.0)}}, ValueError, "J_x"),
    ({"randomize": True, "parameter_ranges": {"wingspan": (1.0, 2.0)}}, ValueError, "wingspan"),
    ({"randomize": "False"}, TypeError, "randomize"),
    ({"integrator": 1}, TypeError, "integrator"),
    ({"actuators": {"fin_rate": 0.0}}, ValueError, "fin_rate"),
    ({"actuators": {"fin_tau": -0.1}}, ValueError, "fin_tau"),
    ({"sensor_noise": -1.0}, ValueError, "scale"),
    ({"sensor_noise": {"gyro": 0.1}}, ValueError, "gyro"),
    ({"parameter_ranges": {"J_x": (30.0, 50.0)}}, ValueError, "randomize"),
])
def test_bad_robustness_arguments_raise_naming_them(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        StationKeepingEnv(**kwargs)


def test_bad_reset_options_raise_naming_them():
    env = StationKeepingEnv()
    with pytest.raises(TypeError, match="params"):
        env.reset(seed=0, options={"params": {"J_x": 3.0}})
    with pytest.raises(ValueError, match="turbulence"):
        env.reset(seed=0, options={"turbulence": -2.0})


def test_step_before_reset_is_refused():
    with pytest.raises(gym.error.ResetNeeded):
        StationKeepingEnv().step(np.zeros(7))


def test_kernel_layout_has_no_overlaps():
    """Every block of the ``E`` row starts where the one before it ends, the last ends at
    ``E_SIZE``."""
    from airship_gym.simulation.wind import GUST_SIZE, TURB_STATES

    sizes = {"E_X": 12, "E_PREV": 7, "E_WIND": 3, "E_STATION": 3, "E_REWARD": 1, "E_DIST": 1,
             "E_TERMS": K.N_TERMS, "E_MEAN": 3, "E_TIME": 1, "E_TON": 1, "E_TS": TURB_STATES,
             "E_GUST": GUST_SIZE, "E_ACT": 7, "E_DELAY": 7, "E_INT": K.N_INTEGRATOR,
             "E_GAIN": 2, "E_WSTEP": 3, "E_TC": K.TURB_COEF_SIZE, "E_DOB": K.N_DISTURBANCE,
             "E_DN": K.N_DISTURBANCE}
    assert {n for n in dir(K) if n.startswith("E_") and n != "E_SIZE"} == set(sizes)
    blocks = sorted((getattr(K, n), n) for n in sizes)
    assert blocks[0][0] == 0
    for (start, name), (nxt, _) in zip(blocks, blocks[1:] + [(K.E_SIZE, "end")]):
        assert start + sizes[name] == nxt, name


# ----------------------------------------------------------------------------- curriculum
def test_uncertainty_scale_shrinks_the_draws_about_the_nominal_airship():
    env = StationKeepingEnv(randomize=True, gusts=True, turbulence=1.0)
    env.set_uncertainty_scale(0.0)
    env.reset(seed=4)
    p0 = AirshipParams.as800()
    assert env.params.heaviness == pytest.approx(0.0, abs=1e-15)
    assert env.params.J_y == pytest.approx(p0.J_y) and env.params.eta_k == pytest.approx(0.8)
    assert env.episode.turbulence is None and env.episode.gust.amplitude == 0.0
    full = StationKeepingEnv(randomize=True, gusts=True, turbulence=1.0)
    full.reset(seed=4)
    env.set_uncertainty_scale(0.5)
    env.reset(seed=4)
    assert env.params.heaviness == pytest.approx(0.5 * full.params.heaviness)
    assert env.params.J_y - p0.J_y == pytest.approx(0.5 * (full.params.J_y - p0.J_y))
    assert env.episode.gust.amplitude == pytest.approx(0.5 * full.episode.gust.amplitude)
    np.testing.assert_allclose(env.episode.turbulence.sigma, 0.5 * full.episode.turbulence.sigma)
    with pytest.raises(ValueError, match="uncertainty_scale"):
        env.set_uncertainty_scale(1.5)


def test_curriculum_ramps_linearly_then_holds():
    from agents.training.curriculum import uncertainty_scale

    assert uncertainty_scale(0, 1000, 0.4) == 0.0
    assert uncertainty_scale(200, 1000, 0.4) == pytest.approx(0.5)
    assert uncertainty_scale(400, 1000, 0.4) == 1.0
    assert uncertainty_scale(900, 1000, 0.4) == 1.0
    with pytest.raises(ValueError, match="uncertainty_ramp"):
        uncertainty_scale(0, 1000, 0.0)


def test_vector_env_takes_the_scale_through_the_sb3_adapter():
    from airship_gym.envs.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env(num_envs=2, seed=0, randomize=True)
    venv.env_method("set_uncertainty_scale", 0.0)
    venv.reset()
    assert [p.heaviness for p in venv.get_attr("params")] == [0.0, 0.0]


def test_the_integrator_zone_decides_where_the_integrator_runs():
    """A start at rest 8 m below the station, engines stopped, in calm air (an equilibrium of
    the neutrally buoyant airship, so it stays there): with the
    5 m zone the integrator holds at 0; with integrator_zone=None it integrates the error,
    clamped to 5 m per axis, 0.5 m s a 0.1 s step, to the 30 m s clamp; 10 m integrates
    too; bad zones are refused naming the argument."""
    import gymnasium as gym

    x0 = np.zeros(12)
    x0[2] = 8.0
    got = {}
    for zone in (5.0, None, 10.0):
        env = gym.make("airship_gym/StationKeeping-v0", integrator=True,
                       integrator_zone=zone).unwrapped
        env.reset(seed=0, options={"wind_ned": [0.0, 0.0, 0.0], "initial_state": x0})
        stop = np.array([-1, -1, 0, 0, 0, 0, 0], dtype=np.float32)
        for k in range(70):
            obs, *_ = env.step(stop)
            if k == 29 and zone is None:  # 30 steps of 0.5 m s
                assert float(obs[23]) * 10.0 == pytest.approx(15.0, rel=1e-6)
        assert env.state[2] == pytest.approx(8.0, abs=1e-6)
        got[zone] = float(obs[23]) * 10.0
    assert got[5.0] == 0.0
    assert got[None] == pytest.approx(30.0, abs=1e-9)
    assert got[10.0] == pytest.approx(30.0, abs=1e-9)
    for bad in (0.0, -1.0, float("nan"), "5"):
        with pytest.raises((ValueError, TypeError), match="integrator_zone"):
            gym.make("airship_gym/StationKeeping-v0", integrator=True, integrator_zone=bad)
