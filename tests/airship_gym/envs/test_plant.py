"""The env's deterministic model (airship_gym/envs/plant.py): one plant step is one env step
with the noise, turbulence and gusts off, and its observation is the env's."""

from __future__ import annotations

import numpy as np
import pytest

from airship_gym import AirshipModel
from airship_gym.analysis.trim import trim_station_keeping
from airship_gym.envs import StationKeepingEnv
from airship_gym.envs import kernels as K
from airship_gym.envs.actions import physical_to_action
from airship_gym.envs.plant import EnvPlant

CONFIGS = [
    ({}, (("airship", 12),)),
    ({"actuators": True}, (("airship", 12), ("actuator", 7))),
    ({"actuators": True, "command_delay": True, "integrator": True},
     (("airship", 12), ("actuator", 7), ("delayed command", 7), ("integrator", 3))),
    ({"observe_actuators": True, "observe_disturbance": True},
     (("airship", 12), ("actuator", 7), ("disturbance observer", 6))),
]
OFFSETS = {"airship": K.E_X, "actuator": K.E_ACT, "delayed command": K.E_DELAY,
           "integrator": K.E_INT, "disturbance observer": K.E_DOB}


@pytest.mark.parametrize("kw,slots", CONFIGS)
def test_plant_steps_and_observes_as_the_env(kw, slots):
    """Thirty steps of random actions from a drawn start: the plant's state is the env's row
    (the same compiled step: equal to 1e-12) and its observation the env's (float32)."""
    wind = np.array([-2.5, 1.0, 0.2])
    env = StationKeepingEnv(**kw)
    obs, _ = env.reset(seed=11, options={"wind_ned": wind})
    plant = EnvPlant(kw, wind_ned=wind, station=env.station)
    assert plant.slots == slots
    assert plant.n_state == sum(n for _, n in slots) == len(plant.state_groups())
    assert plant.is_airship_only == (len(slots) == 1)

    def env_state():
        return np.concatenate([env._E[OFFSETS[name]:OFFSETS[name] + n] for name, n in slots])

    x = env_state()
    a_prev = env.prev_action
    np.testing.assert_allclose(plant.observe(x, a_prev), obs, rtol=0, atol=1e-6)
    rng = np.random.default_rng(5)
    for _ in range(30):
        a = rng.uniform(-1.0, 1.0, 7)
        obs, *_ = env.step(a.astype(np.float32))
        x = plant.step(x, a.astype(np.float32))
        np.testing.assert_allclose(x, env_state(), rtol=0, atol=1e-12)
        np.testing.assert_allclose(plant.observe(x, env.prev_action), obs, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(x[:12], env.state)


@pytest.mark.parametrize("kw", [c[0] for c in CONFIGS[:3]])
def test_trim_state_is_a_fixed_point(kw):
    """At a station-keeping trim held by its own command the plant does not move: the airship,
    the actuators on the command, the delayed command equal to it, the integrator at zero."""
    wind = np.array([-3.0, 0.0, 0.0])
    model = AirshipModel()
    tr = trim_station_keeping(model, wind)
    plant = EnvPlant(kw, wind_ned=wind)
    x = plant.trim_state(tr.state, tr.action)
    a0 = physical_to_action(tr.action, model.action_low, model.action_high)
    if plant.n_state > 12:  # the actuators sit on the command
        np.testing.assert_allclose(x[12:19], a0, rtol=0, atol=1e-15)
    x1 = plant.step(x, a0)
    np.testing.assert_allclose(x1, x, rtol=0, atol=1e-6)
    assert plant.integrator_saturated(x) == []


def test_wind_and_station_are_copies_and_checked():
    plant = EnvPlant()
    w = plant.wind
    w[0] = 7.0
    assert plant.wind[0] == 0.0
    with pytest.raises(ValueError, match="wind_ned must be 3 finite numbers"):
        plant.wind = (np.nan, 0.0, 0.0)
    with pytest.raises(ValueError, match="station must be 3 finite numbers"):
        EnvPlant(station=(0.0, 0.0))
    with pytest.raises(ValueError, match=r"x must have shape \(12,\)"):
        plant.step(np.zeros(13), np.zeros(7))
    with pytest.raises(ValueError, match=r"a must have shape \(7,\)"):
        plant.step(np.zeros(12), np.zeros(6))
    with pytest.raises(ValueError, match="a contains NaN or inf"):
        plant.step(np.zeros(12), np.full(7, np.inf))
    with pytest.raises(TypeError, match="env_kwargs must be a dict"):
        EnvPlant(["integrator"])


def test_only_the_plant_kwargs_shape_it():
    """Noise, turbulence and randomization are not part of the deterministic plant."""
    kw = {"integrator": True, "sensor_noise": True, "turbulence": 1.0, "randomize": True}
    assert EnvPlant.plant_kwargs(kw) == {"integrator": True}
    assert EnvPlant(kw).slots == (("airship", 12), ("integrator", 3))
