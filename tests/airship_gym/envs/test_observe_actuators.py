"""The observed actuator positions (``observe_actuators=True``): what the entries hold, hand
computed from the lags and rate limits; the layout; the vector env; the closed loop; a policy
trained on them, warm started, loaded and checked."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.closed_loop.loop import ClosedLoop, EnvLoop, env_loop_class
from agents.controllers.base import ConstantPolicy, observation_kwargs
from airship_gym import AirshipModel
from airship_gym.analysis.trim import trim_station_keeping
from airship_gym.envs.actions import physical_to_action
from airship_gym.envs.station_keeping import (
    ACTUATOR_OBS_NAMES,
    StationKeepingEnv,
    observation_layout,
)
from airship_gym.envs.vector import StationKeepingVectorEnv
from tests.helpers import assert_row_flies_as_the_single_env, warm_start_onto_new_entries

ACT = slice(24, 31)  # after the v0 entries and the integrator


def test_the_entries_follow_the_as_built_lags_and_rate_limits_by_hand():
    """Every channel commanded from the zero action to +1 (as-built actuators, dt 0.1 s):

    * vectoring: rate limit 90 deg/s over its 180 deg span, 1 /s in action units, lag 0.15 s.
      It slews 0.1 a step while the error exceeds rate * tau = 0.15; in step 9 it slews for
      0.05 s, then decays: ``1 - 0.15 exp(-0.05 / 0.15)``;
    * engines: 1 /s of speed, 2 /s in action units, lag 0.3 s (knee 0.6): 0.2, 0.4, then
      ``1 - 0.6 exp(-0.1 / 0.3)``;
    * fins: 100 deg/s over a 50 deg span, 4 /s, lag 0.1 s (knee 0.4): 0.4, then a slew of
      0.05 s and ``1 - 0.4 exp(-0.05 / 0.1)``;
    * tail motor: lag 0.2 s, no rate limit: ``1 - exp(-0.1 k / 0.2)``.
    """
    env = StationKeepingEnv(actuators=True, integrator=True, observe_actuators=True)
    obs, _ = env.reset(seed=3)
    np.testing.assert_array_equal(obs[ACT], 0.0)  # the zero action at the start
    got = []
    for _ in range(9):
        obs, *_ = env.step(np.ones(7, dtype=np.float32))
        got.append(obs[ACT].astype(np.float64))
        np.testing.assert_array_equal(obs[ACT], env.actuator_state.astype(np.float32))
    got = np.array(got)
    np.testing.assert_allclose(got[:8, 2], 0.1 * np.arange(1, 9), rtol=0, atol=1e-6)
    assert got[8, 2] == pytest.approx(1.0 - 0.15 * math.exp(-0.05 / 0.15), abs=1e-6)
    for ch in (0, 1):
        np.testing.assert_allclose(got[:3, ch], [0.2, 0.4, 1.0 - 0.6 * math.exp(-1.0 / 3.0)],
                                   rtol=0, atol=1e-6)
    for ch in (3, 4, 5):
        np.testing.assert_allclose(got[:2, ch], [0.4, 1.0 - 0.4 * math.exp(-0.5)],
                                   rtol=0, atol=1e-6)
    np.testing.assert_allclose(got[:, 6], 1.0 - np.exp(-0.1 * np.arange(1, 10) / 0.2),
                               rtol=0, atol=1e-6)


def test_ideal_actuators_show_the_applied_command_and_the_delay_shifts_it():
    rng = np.random.default_rng(1)
    acts = rng.uniform(-1.3, 1.3, (4, 7)).astype(np.float32)  # beyond the bounds: clipped
    for delay in (False, True):
        env = StationKeepingEnv(observe_actuators=True, command_delay=delay)
        obs, _ = env.reset(seed=0)
        assert obs.shape == (28,)
        applied = [np.zeros(7, dtype=np.float32)]
        for a in acts:
            obs, *_ = env.step(a)
            applied.append(np.clip(a, -1.0, 1.0))
            want = applied[-2] if delay else applied[-1]
            np.testing.assert_array_equal(obs[21:28], want)
            np.testing.assert_array_equal(env.actuator_state, want.astype(np.float64))
            if not delay:  # then also the previous-action entries
                np.testing.assert_array_equal(obs[21:28], obs[14:21])


def test_the_layout_names_bounds_and_the_privileged_block_after_it():
    names, scales, high = observation_layout(True, True)
    assert names[24:] == ACTUATOR_OBS_NAMES == tuple(f"act_{n}" for n in (
        "thrust_starboard", "thrust_port", "vectoring", "elevator", "rudder", "aileron",
        "tail_thrust"))
    np.testing.assert_array_equal(scales[24:], 1.0)
    np.testing.assert_array_equal(high[24:], 1.0)
    for integrator, n in ((False, 28), (True, 31)):
        env = StationKeepingEnv(integrator=integrator, observe_actuators=True, privileged=True,
                                actuators=True, sensor_noise=True)
        assert env.actor_obs_dim == n and env.obs_dim == n + 21
        assert env.obs_names[n - 7:n] == ACTUATOR_OBS_NAMES
        assert env.obs_names[n] == "true_pos_forward"
        obs, _ = env.reset(seed=2)
        for _ in range(5):
            obs, *_ = env.step(np.full(7, 0.5, dtype=np.float32))
        np.testing.assert_array_equal(obs[n - 7:n], env.actuator_state.astype(np.float32))
        bare = StationKeepingEnv(integrator=integrator, actuators=True)
        bare.reset(seed=2)
        for _ in range(5):
            ob, *_ = bare.step(np.full(7, 0.5, dtype=np.float32))
        np.testing.assert_array_equal(obs[n:], ob[:21])  # noise-free, the same airship
    with pytest.raises(TypeError, match="observe_actuators"):
        StationKeepingEnv(observe_actuators="yes")
    assert StationKeepingEnv(observe_actuators=False).obs_dim == 21


def test_vector_env_row_flies_as_the_single_env():
    kw = dict(actuators=True, integrator=True, observe_actuators=True, randomize=True,
              sensor_noise=True, turbulence=1.0)
    single = StationKeepingEnv(**kw)
    vec = StationKeepingVectorEnv(num_envs=3, **kw)
    assert vec.single_observation_space == single.observation_space
    assert_row_flies_as_the_single_env(single, vec, seed=40, n_steps=60)


@pytest.fixture(scope="module")
def trim():
    model = AirshipModel()
    wind = np.array([-3.0, 0.0, 0.0])
    return model, wind, trim_station_keeping(model, wind)


def test_the_closed_loop_holds_observed_ideal_actuators_as_states(trim):
    """Observed ideal actuators are seven more plant states, each the command of the last
    step: under a constant command they add seven poles at mu = 0 to the plain loop's and
    change none; the loop's observation reads them from the state."""
    model, wind, tr = trim
    pol = ConstantPolicy(physical_to_action(tr.action, model.action_low, model.action_high))
    kw = {"observe_actuators": True}
    assert env_loop_class(kw) is not ClosedLoop
    loop = EnvLoop(pol, model, wind, env_kwargs=kw)
    assert loop.n_plant == 19 and loop.state_groups()[12:19] == ["actuator"] * 7
    z = loop.initial_state(tr.state, tr.action)
    np.testing.assert_allclose(loop.residual(z), 0.0, atol=1e-6)
    mu = np.linalg.eigvals(loop.jacobian(z))
    plain = ClosedLoop(pol, model, wind)
    mu0 = np.linalg.eigvals(plain.jacobian(plain.initial_state(tr.state, tr.action)))
    assert np.sum(np.abs(mu) < 1e-6) == np.sum(np.abs(mu0) < 1e-6) + 7
    for m in mu0[np.abs(mu0) > 1e-6]:
        assert np.min(np.abs(mu - m)) < 1e-6
    x, a_prev, _ = loop.split(z)
    x = x.copy()
    x[12:19] = np.linspace(-0.9, 0.9, 7)
    np.testing.assert_allclose(loop.obs(x, a_prev)[21:28], x[12:19], rtol=0, atol=1e-15)
    # lagged and observed: the same seven states, not a second copy
    assert EnvLoop(pol, model, wind, env_kwargs={**kw, "actuators": True}).n_plant == 19


def test_a_warm_started_policy_acts_as_its_source_then_loads_with_its_layout(tmp_path):
    """From the 24-entry robust policy to 31 entries: the seven new columns are zero, so the
    network acts as the source whatever the actuators show; the trained run loads, asks for
    ``observe_actuators`` and flies an env that has it (a learning rate of 1e-12: the
    update leaves the copy as it was)."""
    pol, _ = warm_start_onto_new_entries(tmp_path / "oa", {"observe_actuators": True}, 31,
                                         (-1.0, 1.0), seed=2)
    assert observation_kwargs(pol) == {"observe_actuators": True, "integrator": True}
    env = StationKeepingEnv(**observation_kwargs(pol))
    o, _ = env.reset(seed=0)
    assert np.all(np.isfinite(pol.act(o)))
