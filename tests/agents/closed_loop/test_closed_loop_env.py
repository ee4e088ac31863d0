"""The closed-loop check of a configured environment: actuator, delayed-command and
integrator states in the linearized loop (agents/closed_loop/loop.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.closed_loop.check import WindCase, check_policy, discrete_poles_to_s
from agents.closed_loop.loop import ClosedLoop, EnvLoop, env_loop_class
from agents.controllers.base import ConstantPolicy
from airship_gym import AirshipModel
from airship_gym.analysis.trim import trim_station_keeping
from airship_gym.envs.actions import physical_to_action
from airship_gym.envs.avionics import ActuatorModel

WIND = np.array([-3.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def trim():
    model = AirshipModel()
    tr = trim_station_keeping(model, WIND)
    return model, tr


def _constant(tr, model):
    return ConstantPolicy(physical_to_action(tr.action, model.action_low, model.action_high))


def test_bare_env_loop_is_the_plain_loop(trim):
    """With no env-side state the env's compiled step is the plain loop's RK4 step."""
    model, tr = trim
    pol = _constant(tr, model)
    a, b = ClosedLoop(pol, model, WIND), EnvLoop(pol, model, WIND, env_kwargs={})
    assert b.n_plant == 12
    z = a.initial_state(tr.state, tr.action)
    np.testing.assert_array_equal(a.step(z), b.step(z))
    np.testing.assert_allclose(b.jacobian(z), a.jacobian(z), rtol=0, atol=1e-8)


def test_actuator_states_add_the_lag_poles_minus_one_over_tau(trim):
    """A constant command at the trim: the loop's poles are the airship's sampled open-loop
    poles, the seven actuator lags at exactly mu = exp(-dt / tau) (s = -1 / tau: the rate
    limits are inactive at rest) and the one-step action memory at mu = 0."""
    model, tr = trim
    loop = EnvLoop(_constant(tr, model), model, WIND, env_kwargs={"actuators": True})
    assert loop.n_plant == 19 and loop.n == 26
    z = loop.initial_state(tr.state, tr.action)
    np.testing.assert_allclose(loop.residual(z)[:12], 0.0, atol=1e-6)  # the trim is at rest
    mu = np.linalg.eigvals(loop.jacobian(z))
    tau = ActuatorModel.as_built().normalized(model.action_low, model.action_high)[0]
    for t in tau:
        assert np.min(np.abs(mu - math.exp(-0.1 / t))) < 1e-7
    s = discrete_poles_to_s(mu, 0.1)
    for t in tau:
        assert np.min(np.abs(s - (-1.0 / t))) < 1e-5
    # the airship block: the ZOH open-loop poles of the trim linearization
    plain = ClosedLoop(_constant(tr, model), model, WIND)
    mu12 = np.linalg.eigvals(plain.jacobian(plain.initial_state(tr.state, tr.action))[:12, :12])
    for m in mu12:
        assert np.min(np.abs(mu - m)) < 1e-6


def test_delayed_command_and_integrator_states_have_their_poles(trim):
    """The delayed command holds the last command (mu = 0 under a constant policy) and the
    integrator integrates (mu = 1, three of them, inside its zone)."""
    model, tr = trim
    loop = EnvLoop(_constant(tr, model), model, WIND,
                   env_kwargs={"command_delay": True, "integrator": True})
    assert loop.n_plant == 12 + 7 + 3
    assert loop.state_groups()[12:22] == ["delayed command"] * 7 + ["integrator"] * 3
    z = loop.initial_state(tr.state, tr.action)
    mu = np.linalg.eigvals(loop.jacobian(z))
    plain = ClosedLoop(_constant(tr, model), model, WIND)
    mu0 = np.linalg.eigvals(plain.jacobian(plain.initial_state(tr.state, tr.action)))
    # the plain loop's own four mu = 1 (among them the position N, E, D, which no force
    # depends on) and exactly three more, the integrators; mu = 0: the plain loop's 7 action
    # memories and exactly 7 more, the delayed commands
    assert np.sum(np.abs(mu0 - 1.0) < 1e-6) == 4 and np.sum(np.abs(mu0) < 1e-6) == 7
    assert np.sum(np.abs(mu - 1.0) < 1e-6) == 4 + 3
    assert np.sum(np.abs(mu) < 1e-6) == 7 + 7
    o = loop.obs(*loop.split(z)[:2])
    assert o.shape == (24,)


def test_env_loop_class_is_the_plain_loop_without_env_states():
    assert env_loop_class({}) is ClosedLoop
    assert env_loop_class({"sensor_noise": True, "turbulence": 1.0}) is ClosedLoop
    assert env_loop_class({"actuators": True}) is not ClosedLoop


def test_lqi_through_the_actuators_removes_the_offset_on_a_heavy_airship():
    """The check's plumbing: the LQI (integral action in its memory) flown through the as-built
    actuators on a 3 % heavy airship in a 3 m/s headwind settles at the station."""
    from agents.controllers.lqr.policies import LQIPolicy

    heavy = AirshipModel(AirshipModel().params.with_heaviness(0.03))
    lqi = LQIPolicy.design(wind_max=4.0)
    rep = check_policy(lqi, [WindCase(3.0, "headwind", tuple(WIND))], model=heavy,
                       loop_class=env_loop_class({"actuators": True}))
    c = rep["cases"][0]["policy"]
    assert c["offset"] < 1e-4
    assert len(c["poles"]) == 12 + 7 + 7 + 3


@pytest.mark.parametrize("option, value, n_plant", [
    ("integrator", True, 12 + 3), ("actuators", True, 12 + 7), ("command_delay", True, 12 + 7),
    ("observe_actuators", True, 12 + 7), ("observe_disturbance", True, 12 + 6)])
def test_each_env_state_alone_gets_the_env_loop(trim, option, value, n_plant):
    """Each option of :data:`airship_gym.envs.plant.PLANT_KWARGS` alone (the integrator of a ``v1``
    env without actuators or delay among them) gives the env's loop with its states, not the
    memoryless plain loop; so does the check's default loop of a policy trained with it."""
    from airship_gym.envs.plant import PLANT_KWARGS, EnvPlant

    assert option in PLANT_KWARGS
    kw = {option: value, "turbulence": 1.0, "sensor_noise": True}
    assert EnvPlant.plant_kwargs(kw) == {option: value}
    cls = env_loop_class(kw)
    assert cls is not ClosedLoop
    model, tr = trim
    pol = _constant(tr, model)
    loop = cls(pol, model, WIND)
    assert loop.n_plant == n_plant and loop.n == n_plant + 7  # + the previous action
    if option == "integrator":
        assert loop.state_groups()[12:15] == ["integrator"] * 3
        pol.env_kwargs = {"integrator": True}
        rep = check_policy(pol, [WindCase(3.0, "headwind", tuple(WIND))], model=model,
                           settle_seconds=1.0)
        assert len(rep["cases"][0]["policy"]["poles"]) == 12 + 3 + 7



def test_a_v1_policy_without_its_config_gets_the_integrators_loop(monkeypatch):
    """A policy that acts on 24 entries (v0's 21 and the integrator's 3) but carries no
    training config (a run folder without config.yml) is given the loop with the integrator."""
    import agents.closed_loop.check as check
    from agents.closed_loop.check import check_policy

    seen = []

    class Stop(Exception):
        pass

    def record(kwargs):
        seen.append(dict(kwargs or {}))
        raise Stop

    class V1Stub:
        name = "v1-stub"
        obs_dim = 24
        env_kwargs: dict = {}

        def act(self, obs):
            raise AssertionError("not reached")

    monkeypatch.setattr(check, "env_loop_class", record)
    with pytest.raises(Stop):
        check_policy(V1Stub())
    assert seen == [{"integrator": True}]
