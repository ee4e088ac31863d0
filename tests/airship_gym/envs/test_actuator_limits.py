"""Actuator limits as data-file entries, and the named ``"reversible"`` variant."""

from __future__ import annotations

import math
from importlib import resources

import gymnasium as gym
import numpy as np
import pytest
import yaml

import airship_gym  # noqa: F401  (registers the ids)
from airship_gym import AirshipModel, AirshipParams
from airship_gym.dynamics import layout as L
from airship_gym.dynamics.draws import parameter_vector
from airship_gym.envs import kernels as K
from airship_gym.envs.actions import action_to_physical, physical_to_action
from airship_gym.envs.avionics import ActuatorModel
from airship_gym.envs.rewards import reward_terms
from airship_gym.parameters.airship import ACTUATOR_LIMIT_FIELDS, actuator_limit_variants
from airship_gym.parameters.uncertainty import ParameterDistribution

P0 = AirshipParams.as800()
REV = P0.with_actuator_limits("reversible")
D = math.radians(25.0)


def _data():
    return yaml.safe_load(resources.files("airship_gym").joinpath("data/as800.yaml").read_text())


# ---------------------------------------------------------------------------- data file
def test_every_actuator_limit_is_a_data_file_entry_with_tag_note_and_reason():
    data = _data()
    where = {"thrust_min": ("propulsion", "thrust_min"), "thrust_max": ("propulsion", "thrust_max"),
             "vectoring_min": ("propulsion", "vectoring_min"),
             "vectoring_max": ("propulsion", "vectoring_max"),
             "fin_max_deflection": ("fins", "max_deflection"),
             "tail_thrust_max": ("propulsion", "tail_thrust_max")}
    assert set(where) == set(ACTUATOR_LIMIT_FIELDS)
    for field, (group, key) in where.items():
        entry = data[group][key]
        assert entry["tag"] == "E", field
        assert entry["note"], field
        assert entry.get("why"), field  # a reason, or a range with its reason
    assert data["propulsion"]["thrust_min"]["value"] == 0.0


def test_the_default_limits_are_todays_numbers():
    assert P0.actuator_limits() == {"thrust_min": 0.0, "thrust_max": 25.0,
                                    "vectoring_min": -math.pi / 2, "vectoring_max": math.pi / 2,
                                    "fin_max_deflection": D, "tail_thrust_max": 5.0}
    low, high = L.action_bounds(P0)
    np.testing.assert_array_equal(low, [0.0, 0.0, -math.pi / 2, -D, -D, -D, -5.0])
    np.testing.assert_array_equal(high, [25.0, 25.0, math.pi / 2, D, D, D, 5.0])
    assert L.pack(P0)[L.I_TMIN_RATIO] == 0.0


def test_a_file_without_thrust_min_reads_as_no_reverse(tmp_path):
    data = _data()
    del data["propulsion"]["thrust_min"]
    path = tmp_path / "old.yaml"
    path.write_text(yaml.safe_dump(data))
    assert AirshipParams.from_file(path) == P0


def test_a_file_can_set_its_own_thrust_min(tmp_path):
    data = _data()
    data["propulsion"]["thrust_min"]["value"] = -10.0
    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump(data))
    p = AirshipParams.from_file(path)
    assert p.thrust_min == -10.0
    assert L.action_bounds(p)[0][0] == -10.0
    assert L.pack(p)[L.I_TMIN_RATIO] == -0.4


@pytest.mark.parametrize("changes, match", [
    ({"thrust_min": 25.0}, "thrust_min must be below thrust_max"),
    ({"thrust_min": float("nan")}, "thrust_min must be finite"),
    ({"vectoring_min": -4.0}, "vectoring_min must be >= -180 deg"),
    ({"vectoring_max": 3.2}, "vectoring_max must be <= 180 deg"),
])
def test_bad_limits_are_refused_naming_the_field(changes, match):
    with pytest.raises(ValueError, match=match):
        P0.replace(**changes)


# ---------------------------------------------------------------------------- the variant
def test_the_reversible_variant_reverses_and_widens_the_vectoring():
    assert REV.thrust_min == -25.0 and REV.thrust_max == 25.0
    assert REV.vectoring_min == math.radians(-120.0)
    assert REV.vectoring_max == math.radians(120.0)
    assert (REV.fin_max_deflection, REV.tail_thrust_max) == (D, 5.0)
    assert REV.with_actuator_limits("reversible") == REV  # idempotent
    assert REV.name == "AS800 (reversible actuator limits)"
    assert "reversible propellers" in REV.provenance["thrust_min"][2]
    assert "not the AS800" in actuator_limit_variants()["reversible"]["why"]
    assert P0.with_actuator_limits(None) is P0
    # -thrust_max is the airship's own maximum
    assert P0.replace(thrust_max=30.0).with_actuator_limits("reversible").thrust_min == -30.0
    assert L.pack(REV)[L.I_TMIN_RATIO] == -1.0


def test_an_unknown_variant_is_refused_listing_the_known_ones():
    with pytest.raises(ValueError, match=r"actuator_limits must be None or one of "
                                         r"\['reversible'\], got 'wide'"):
        P0.with_actuator_limits("wide")
    with pytest.raises(TypeError, match="actuator_limits"):
        P0.with_actuator_limits(3)
    with pytest.raises(ValueError, match="actuator_limits.*'wide'"):
        gym.make("airship_gym/StationKeeping-v0", actuator_limits="wide")
    with pytest.raises(TypeError, match="actuator_limits"):
        gym.make("airship_gym/StationKeeping-v1", actuator_limits=True)


# ---------------------------------------------------------------------------- action map
def test_the_reversible_map_is_signed_speed_with_zero_thrust_at_zero():
    lo, hi = L.action_bounds(REV)
    a = np.array([[0.0, 0.5, 0, 0, 0, 0, 0], [-0.5, -1.0, 1.0, 0, 0, 0, 0],
                  [1.0, 0.1, -1.0, 0, 0, 0, 0]])
    u = action_to_physical(a, lo, hi)
    np.testing.assert_allclose(u[:, 0], [0.0, -6.25, 25.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(u[:, 1], [6.25, -25.0, 0.25], rtol=0, atol=1e-15)
    np.testing.assert_allclose(u[:, 2], [0.0, math.radians(120), -math.radians(120)],
                               atol=1e-15)
    # monotonic and continuous through zero, the inverse recovers the command
    s = np.linspace(-1, 1, 401)
    A = np.zeros((401, 7))
    A[:, 0] = s
    T = action_to_physical(A, lo, hi)[:, 0]
    assert np.all(np.diff(T) > 0)
    np.testing.assert_allclose(physical_to_action(action_to_physical(A, lo, hi), lo, hi)[:, 0],
                               s, atol=1e-12)
    # beyond the range the unclipped inverse goes on: 2 x the reverse maximum is -sqrt(2)
    u2 = np.zeros(7)
    u2[0] = -50.0
    assert physical_to_action(u2, lo, hi, clip=False)[0] == pytest.approx(-math.sqrt(2))


def test_the_default_map_is_unchanged():
    u = action_to_physical([[-1, 0, 1, 0, 0, 0, 0]])
    assert u[0, :3].tolist() == [0.0, 6.25, math.pi / 2]


def test_the_compiled_map_is_the_python_map():
    from airship_gym.envs.actions import to_physical_into

    rng = np.random.default_rng(0)
    for p in (P0, REV):
        lo, hi = L.action_bounds(p)
        for _ in range(50):
            a = rng.uniform(-1.2, 1.2, 7)
            ac, u = np.empty(7), np.empty(7)
            to_physical_into(a, lo, hi, ac, u)
            np.testing.assert_array_equal(u, action_to_physical(a, lo, hi))


def test_energy_term_and_engine_rate_follow_the_signed_speed():
    x = np.zeros(12)
    zero = np.zeros(7)
    assert reward_terms(x, zero, zero, reversible=True)["energy"] == 0.0
    assert reward_terms(x, zero, zero)["energy"] == pytest.approx(-0.05 * 0.5 / 3)
    a = np.zeros(7)
    a[0], a[1] = -1.0, 0.5  # full reverse and half forward: speed fractions 1 and 0.5
    assert reward_terms(x, a, a, reversible=True)["energy"] == pytest.approx(-0.05 * 1.25 / 3)
    act = ActuatorModel.as_built()
    assert act.normalized(*L.action_bounds(P0))[1][0] == 2.0 * act.engine_rate
    assert act.normalized(*L.action_bounds(REV))[1][0] == act.engine_rate


def test_reverse_thrust_accelerates_the_airship_backwards():
    """At rest in calm air, full reverse with the vectoring at 0: F_p = (-50, 0, 0, 0,
    z_e (-50), 0) and the accelerations are Mbar_a^-1 F_p."""
    m = AirshipModel(REV)
    u = np.array([-25.0, -25.0, 0, 0, 0, 0, 0])
    d = m.derivatives(np.zeros(12), u)
    F = np.array([-50.0, 0, 0, 0, 1.3 * -50.0, 0])
    np.testing.assert_allclose(d[6:], REV.Mbar_a_inv @ F, rtol=1e-12, atol=1e-15)
    # and the AS800's own model holds the thrust at its stop
    np.testing.assert_allclose(AirshipModel(P0).derivatives(np.zeros(12), u)[6:], 0.0,
                               atol=1e-15)


# ---------------------------------------------------------------------------- environments
def test_the_env_argument_sets_the_bounds_of_every_airship_it_flies():
    env = gym.make("airship_gym/StationKeeping-v0", actuator_limits="reversible").unwrapped
    assert env.actuator_limits == "reversible"
    assert env._C[K.C_LOW] == -25.0 and env._C[K.C_HIGH + 2] == math.radians(120)
    heavy = P0.with_heaviness(0.1)
    env.reset(seed=0, options={"params": heavy})
    assert env.params.thrust_min == -25.0 and env.params.heaviness == pytest.approx(0.1)
    assert env._P[L.I_TMIN_RATIO] == -1.0
    v1 = gym.make("airship_gym/StationKeeping-v1", actuator_limits="reversible").unwrapped
    for seed in range(3):  # drawn airships: reverse thrust scales with the drawn maximum
        v1.reset(seed=seed)
        assert v1._P[L.I_TMIN_RATIO] == -1.0
        assert v1.params.thrust_min == pytest.approx(-v1.params.thrust_max)
    default = gym.make("airship_gym/StationKeeping-v0").unwrapped
    assert default.actuator_limits is None and default._C[K.C_LOW] == 0.0


def test_full_reverse_in_the_env_moves_the_airship_backwards():
    env = gym.make("airship_gym/StationKeeping-v0", actuator_limits="reversible").unwrapped
    x0 = np.zeros(12)
    env.reset(seed=0, options={"initial_state": x0, "wind_ned": np.zeros(3)})
    a = np.zeros(7)
    a[0] = a[1] = -1.0
    env.step(a)
    expected = REV.Mbar_a_inv @ np.array([-50.0, 0, 0, 0, -65.0, 0])
    assert env.state[6] == pytest.approx(0.1 * expected[0], rel=0.02)  # du/dt over one step
    assert env.state[6] < 0


def test_vector_and_sb3_envs_fly_the_variant_like_the_single_env():
    from airship_gym.envs.sb3 import make_sb3_vec_env
    from airship_gym.envs.vector import StationKeepingVectorEnv

    kw = {"actuator_limits": "reversible"}
    venv = StationKeepingVectorEnv(num_envs=2, **kw)
    single = gym.make("airship_gym/StationKeeping-v0", **kw).unwrapped
    obs, _ = venv.reset(seed=5)
    o1, _ = single.reset(seed=6)
    np.testing.assert_array_equal(obs[1], o1)
    rng = np.random.default_rng(1)
    for _ in range(20):
        A = rng.uniform(-1, 1, (2, 7))
        obs, *_ = venv.step(A)
        o1, *_ = single.step(A[1])
    np.testing.assert_array_equal(obs[1], o1)
    sb3 = make_sb3_vec_env(2, seed=0, **kw)
    assert sb3.venv.template.model.action_low[0] == -25.0
    sb3.close()


def test_run_episodes_takes_the_variant_in_env_kwargs_and_counts_reverse_thrust():
    """A constant full reverse for 10 steps: a thrust impulse of 2 x 25 N x 1 s = 50 N s."""
    from agents.evaluation.episodes import run_episodes
    from agents.evaluation.suites import EpisodeSpec

    class Reverse:
        name = "reverse"

        def act(self, obs):
            a = np.zeros((len(obs), 7))
            a[:, :2] = -1.0
            return a

    specs = [EpisodeSpec(index=0, seed=1, wind_ned=(0.0, 0.0, 0.0), wind_speed=0.0,
                         wind_bin=0, params=P0.with_heaviness(0.05))]
    ep = run_episodes(Reverse(), specs, env_kwargs={"actuator_limits": "reversible"},
                      max_episode_steps=10)["episodes"][0]
    assert ep["steps"] == 10
    assert ep["thrust_Ns"] == pytest.approx(50.0, rel=1e-12)
    assert ep["feasibility"] is None


def test_drawn_thrust_scales_the_reverse_thrust_on_both_paths():
    dist = ParameterDistribution({"thrust_max": (22.0, 27.5)}, REV)
    z = np.array([1.0])
    p = dist.draw(z)
    assert (p.thrust_max, p.thrust_min) == (27.5, -27.5)
    P = parameter_vector(dist, z)
    assert P[L.I_TMAX] == 27.5 and P[L.I_TMIN_RATIO] == -1.0
    assert ParameterDistribution({"thrust_max": (22.0, 27.5)}, P0).draw(z).thrust_min == 0.0
