"""The disturbance observer (``observe_disturbance=True``): zero on the nominal airship, the
acceleration a heavier airship with a shifted centre of gravity adds, by hand; its filter's
response and its noise variance against their formulas; the layout, the vector env, the
closed loop and the warm start."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.closed_loop.loop import EnvLoop
from agents.controllers.base import ConstantPolicy, observation_kwargs
from airship_gym import AirshipModel
from airship_gym.analysis.trim import trim_station_keeping
from airship_gym.envs.actions import physical_to_action
from airship_gym.envs.station_keeping import (
    DISTURBANCE_NAMES,
    DISTURBANCE_SCALES,
    DISTURBANCE_TAU,
    StationKeepingEnv,
)
from airship_gym.envs.vector import StationKeepingVectorEnv
from tests.helpers import assert_row_flies_as_the_single_env, warm_start_onto_new_entries

DOB = slice(24, 30)  # after the v0 entries and the integrator
#: The documented divisors (m/s^2, rad/s^2) and time constant (s), written out.
SCALES = np.array([0.2, 0.2, 0.2, 0.04, 0.04, 0.04])
TAU = 2.0
#: Engines stopped, everything else centred: no thrust, no fin force at rest.
NO_THRUST = np.array([-1, -1, 0, 0, 0, 0, 0], dtype=np.float32)


def _alpha(dt=0.1):
    return 1.0 - math.exp(-dt / TAU)


def test_on_the_nominal_airship_the_estimate_is_zero_in_turbulence_and_gusts():
    """The observer's model is the plant: the same RK4 from the same state under the same
    applied command and wind, so the residual is zero to the bit, with the actuators as built,
    turbulence and gusts on."""
    env = StationKeepingEnv(integrator=True, observe_disturbance=True, actuators=True,
                            turbulence=1.0, gusts=True)
    obs, _ = env.reset(seed=5)
    np.testing.assert_array_equal(obs[DOB], 0.0)
    rng = np.random.default_rng(1)
    for _ in range(200):
        obs, _, term, trunc, _ = env.step(rng.uniform(-1, 1, 7).astype(np.float32))
        np.testing.assert_array_equal(obs[DOB], 0.0)
        if term or trunc:
            break


def test_a_heavy_airship_with_its_cg_aft_shows_its_weight_and_moment_by_hand():
    """At rest, level, in calm air with no thrust, an airship 5 % heavy with its CG 3 cm aft
    (``a_x = -0.03`` m) and the nominal one (neutral, ``a_x = 0``) differ by the force
    ``h m_B g`` down and the pitch moment ``-a_x (1 + h) m_B g`` of the weight at the CG
    (``r x F`` with ``r = (a_x, 0, a_z)``, ``F = (0, 0, W)``): the nominal airship does not
    move, so the first step's residual is ``M^-1 F`` of the heavy airship's mass matrix (to
    the velocity and pitch the step builds: 3e-3, and 5e-5 m/s^2 on the small surge entry;
    5e-3 by the third step). The estimate after one step is ``alpha`` of it,
    after ``k`` steps of a residual that barely changes ``1 - (1 - alpha)^k``."""
    env = StationKeepingEnv(integrator=True, observe_disturbance=True)
    h, a_x = 0.05, -0.03
    p = env.model.params.with_heaviness(h).replace(a_x=a_x)
    obs, _ = env.reset(seed=0, options={"params": p, "wind_ned": [0.0, 0.0, 0.0],
                                        "initial_state": np.zeros(12)})
    np.testing.assert_array_equal(obs[DOB], 0.0)
    w = (1.0 + h) * p.m_B * p.g
    force = np.array([0.0, 0.0, h * p.m_B * p.g, 0.0, -a_x * w, 0.0])
    want = np.linalg.solve(AirshipModel(p).mass_matrix, force)
    assert want[2] > 0.2 and want[4] > 0.01  # sinks, pitches nose up: both visible
    got = []
    for _ in range(3):
        obs, *_ = env.step(NO_THRUST)
        got.append(obs[DOB].astype(np.float64) * SCALES)
    alpha = _alpha()
    np.testing.assert_allclose(got[0][[0, 2, 4]], alpha * want[[0, 2, 4]], rtol=3e-3,
                               atol=5e-5)
    for k, d in enumerate(got, start=1):  # heave and pitch: the surge coupling grows with q
        np.testing.assert_allclose(d[[2, 4]], (1.0 - (1.0 - alpha) ** k) * want[[2, 4]],
                                   rtol=5e-3)
        np.testing.assert_allclose(d[[1, 3, 5]], 0.0, atol=1e-12)  # symmetric: no sway


def test_with_sensor_noise_the_estimate_has_the_variance_of_its_filter():
    """On the nominal airship the residual is pure measurement noise,
    ``(n[k+1] - n[k]) / dt`` with ``n`` white of deviation ``s``; through
    ``d += alpha (r - d)`` its stationary variance is ``2 alpha^2 s^2 / (dt^2 (2 - alpha))``
    (impulse response 1, then ``-alpha (1 - alpha)^(j-1)``; squares summing to
    ``2 / (2 - alpha)``): INS velocity 0.05 m/s on the forces, gyros 0.3 deg/s on the
    moments."""
    env = StationKeepingEnv(integrator=True, observe_disturbance=True, sensor_noise=True,
                            max_distance=1000.0)
    obs, _ = env.reset(seed=11, options={"wind_ned": [0.0, 0.0, 0.0],
                                         "initial_state": np.zeros(12)})
    np.testing.assert_array_equal(obs[DOB], 0.0)  # the reset's noise is remembered, not shown
    dt, alpha = env.dt, _alpha()
    d = []
    for _ in range(8000):
        obs, *_ = env.step(NO_THRUST)
        d.append(obs[DOB].astype(np.float64) * SCALES)
    d = np.array(d[100:])
    s = np.array([0.05] * 3 + [math.radians(0.3)] * 3)
    want = 2.0 * alpha ** 2 * s ** 2 / (dt ** 2 * (2.0 - alpha))
    # about 7900 correlated samples (time constant 20 steps): each variance within 10 %
    np.testing.assert_allclose(d.var(axis=0), want, rtol=0.1)
    assert np.all(np.abs(d.mean(axis=0)) < 4.0 * np.sqrt(want / 200.0))  # no bias


def test_the_layout_and_the_options_it_joins():
    env = StationKeepingEnv(integrator=True, observe_actuators=True, observe_disturbance=True,
                            privileged=True)
    names = env.obs_names
    assert names[31:37] == DISTURBANCE_NAMES and env.actor_obs_dim == 37
    assert names[37].startswith("true_") and env.obs_dim == 58
    np.testing.assert_array_equal(env.obs_scales[31:37], SCALES)
    assert DISTURBANCE_SCALES == tuple(SCALES) and DISTURBANCE_TAU == TAU
    np.testing.assert_array_equal(env.observation_space.high[31:37], 10.0)
    assert StationKeepingEnv(observe_disturbance=True).obs_dim == 27
    with pytest.raises(TypeError, match="observe_disturbance"):
        StationKeepingEnv(observe_disturbance="yes")


def test_vector_env_row_flies_as_the_single_env():
    kw = dict(actuators=True, integrator=True, observe_disturbance=True, randomize=True,
              sensor_noise=True, turbulence=1.0)
    single = StationKeepingEnv(**kw)
    vec = StationKeepingVectorEnv(num_envs=3, **kw)
    assert vec.single_observation_space == single.observation_space
    assert_row_flies_as_the_single_env(single, vec, seed=41, n_steps=60)


def test_the_closed_loop_holds_the_estimate_as_six_states_that_decay_by_1_minus_alpha():
    """In the loop the estimate is six plant states: under a constant command their block of
    the one-step Jacobian is ``(1 - alpha) I`` (nothing feeds them back into the airship), so
    they add six poles at ``mu = 1 - alpha``; the observer's model stays the AS800 as shipped
    when the loop flies a heavier airship, so there the estimate at the trim is not zero."""
    model = AirshipModel()
    wind = np.array([-3.0, 0.0, 0.0])
    tr = trim_station_keeping(model, wind)
    pol = ConstantPolicy(physical_to_action(tr.action, model.action_low, model.action_high))
    loop = EnvLoop(pol, model, wind, env_kwargs={"observe_disturbance": True})
    assert loop.n_plant == 18 and loop.state_groups()[12:18] == ["disturbance observer"] * 6
    z = loop.initial_state(tr.state, tr.action)
    np.testing.assert_allclose(loop.residual(z), 0.0, atol=1e-6)
    J = loop.jacobian(z)
    alpha = _alpha()
    np.testing.assert_allclose(J[12:18, 12:18], (1.0 - alpha) * np.eye(6), atol=1e-9)
    np.testing.assert_allclose(J[:12, 12:18], 0.0, atol=1e-12)
    mu = np.linalg.eigvals(J)
    assert np.sum(np.abs(mu - (1.0 - alpha)) < 1e-6) == 6
    heavy = AirshipModel(model.params.with_heaviness(0.05))
    loop_h = EnvLoop(pol, heavy, wind, env_kwargs={"observe_disturbance": True})
    x = loop_h.plant_state(tr.state, tr.action)
    x1 = loop_h.phi(x, physical_to_action(tr.action, model.action_low, model.action_high))
    assert x1[12 + 2] > 0.01  # the heavier airship sinks against the nominal's prediction


def test_a_warm_started_policy_acts_as_its_source_then_loads_with_its_layout(tmp_path):
    """From the 24-entry robust policy to 30 entries: the six new columns are zero, so the
    network acts as the source whatever the observer shows; the trained run loads, asks for
    ``observe_disturbance`` and flies an env that has it."""
    pol, _ = warm_start_onto_new_entries(tmp_path / "dob", {"observe_disturbance": True}, 30,
                                         (-5.0, 5.0), seed=3)
    assert observation_kwargs(pol) == {"observe_disturbance": True, "integrator": True}
