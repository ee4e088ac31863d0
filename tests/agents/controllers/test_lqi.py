"""The LQR with integral action (LQI) and the memory interface of the policies."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.controllers.base import ConstantPolicy, Memoryless
from agents.controllers.lqr.policies import (
    ERROR_LIMITS,
    LQIPolicy,
    LQRPolicy,
    TrimHoldPolicy,
    augment,
    controllable_basis,
    design_schedule,
    saturate,
    virtual_to_physical,
)
from agents.controllers.registry import load_policy
from agents.evaluation.episodes import run_episodes
from agents.evaluation.rollouts import rollout
from agents.evaluation.suites import EpisodeSpec
from airship_gym import AirshipModel
from airship_gym.dynamics import core
from airship_gym.envs.actions import action_to_physical, physical_to_action
from airship_gym.envs.observation import OBS_DIM, observe, observe64
from airship_gym.simulation.simulator import Simulator
from airship_gym.simulation.wind import ConstantWind

WIND = np.array([-3.0, 0.0, 0.0])  # 3 m/s headwind for the airship heading north
HEAVINESS = 0.05


@pytest.fixture(scope="module")
def schedule():
    return design_schedule(wind_max=3.0)  # grid 0, 0.5, .., 3.5 m/s


@pytest.fixture(scope="module")
def nominal():
    return AirshipModel()


@pytest.fixture(scope="module")
def lqr(schedule, nominal):
    return LQRPolicy(schedule, nominal)


@pytest.fixture(scope="module")
def lqi(schedule):
    return LQIPolicy.design(schedule=schedule)


def _grid(schedule, speed: float) -> int:
    i = int(np.argmin(np.abs(schedule.speeds - speed)))
    assert schedule.speeds[i] == speed
    return i


def _heaviness_disturbance(schedule, i: int, heaviness: float) -> np.ndarray:
    """``B_d d`` (12,): the state derivative the extra weight causes at the trim.

    With the mass ``m = (1 + h) m_B`` the extra weight ``dm g = h m_B g`` acts at the CG
    (Eq. 27): body force ``dm g S e_3`` (``S e_3`` the local vertical in body axes) and torque
    ``OC x dm g S e_3``. At the station-keeping trim ``V = omega = 0``, so no other term of the
    model changes with the mass, and the accelerations are ``Mbar_a^-1`` (of the heavy
    airship) times that generalized force; positions and angles are not driven directly.
    """
    p = AirshipModel().params.with_heaviness(heaviness)
    x = schedule.x_trim[i]
    S = np.array(core.dcm_ned_to_body(*x[3:6])).reshape(3, 3)
    force = (p.m - p.m_B) * p.g * S[:, 2]
    bd = np.zeros(12)
    bd[6:] = p.Mbar_a_inv @ np.concatenate([force, np.cross(p.OC, force)])
    return bd


def _simulate(policy, model_true, schedule, i, steps: int) -> np.ndarray:
    """The env's loop by hand (float32 observation, previous action, RK4 over 0.1 s), from
    the nominal trim at grid wind ``i``; states (steps + 1, 12)."""
    nominal = AirshipModel()
    low, high = nominal.action_low, nominal.action_high
    sim = Simulator(model_true, ConstantWind(WIND), state=schedule.x_trim[i], dt=0.1)
    a = physical_to_action(virtual_to_physical(schedule.v_trim[i]), low, high)
    policy.reset()
    states = [sim.state.copy()]
    for _ in range(steps):
        a = policy.act(observe(sim.state, (0.0, 0.0, 0.0), WIND, a))
        states.append(sim.step(action_to_physical(a, low, high)))
    return np.array(states)


# ----------------------------------------------------------------------------- the design
def test_augmented_design_is_stable_and_the_integrator_rows_are_the_position_rows(lqi):
    sch = lqi.schedule
    for i, speed in enumerate(sch.speeds):
        M = sch.closed_loop(i)
        # xi' = C dx, and no input enters the integrators: rows 12-14 are [I_3, 0] exactly
        expected = np.zeros((3, 15))
        expected[:, :3] = np.eye(3)
        np.testing.assert_array_equal(M[12:], expected)
        ev = np.linalg.eigvals(M)
        if speed == 0.0:
            # calm air: the sideways position cannot be moved at a fixed heading, nor its
            # integral; those directions keep their open-loop poles at 0, the rest are stable
            # (the slowest, -0.004 1/s, is the sideways integral turning with the heading)
            Aa, Ba = augment(sch.A[i], sch.B[i])
            n_unc = 15 - controllable_basis(Aa, Ba).shape[1]
            assert n_unc == 2
            neutral = np.abs(ev) < 1e-6
            assert neutral.sum() == n_unc
            assert np.max(ev[~neutral].real) < -0.003
        else:
            # the integrators are the slowest modes, about -0.04 1/s at every wind
            assert np.max(ev.real) < -0.03, speed


def test_linear_lqi_loop_holds_a_constant_force_with_zero_offset_where_the_lqr_does_not(
        lqi, schedule):
    """Equilibrium of the linear loops under the heaviness disturbance: the LQR's offset is
    ``-(A - B K)^-1 B_d d``; the LQI's position part is 0 (the integrator rows say C x = 0)."""
    i = _grid(schedule, 3.0)
    bd = _heaviness_disturbance(schedule, i, HEAVINESS)
    dx_lqr = -np.linalg.solve(schedule.A[i] - schedule.B[i] @ schedule.K[i], bd)
    assert dx_lqr[2] > 1.0  # sinks by more than a metre
    z = -np.linalg.solve(lqi.schedule.closed_loop(i), np.concatenate([bd, np.zeros(3)]))
    np.testing.assert_allclose(z[:3], 0.0, atol=1e-9 * np.abs(z).max())
    assert np.abs(z[14]) > 1.0  # the vertical integrator holds the weight


def test_heaviness_disturbance_is_the_model_right_hand_side_at_the_trim(schedule):
    i = _grid(schedule, 3.0)
    heavy = AirshipModel(AirshipModel().params.with_heaviness(HEAVINESS))
    f = heavy.derivatives(schedule.x_trim[i], virtual_to_physical(schedule.v_trim[i]), WIND)
    np.testing.assert_allclose(f, _heaviness_disturbance(schedule, i, HEAVINESS), atol=1e-12)


def test_a_new_lqi_starts_with_its_three_integrators_at_zero(schedule):
    """Built, before any ``reset()``: the memory is the three integrators, zero, and the first
    action is the one after a reset."""
    obs = np.zeros(24)
    fresh = LQIPolicy.design(schedule=schedule)
    assert fresh.memory_size == 3
    np.testing.assert_array_equal(fresh.get_memory(), np.zeros(3))
    a = fresh.act(obs)
    other = LQIPolicy.design(schedule=schedule)
    other.reset()
    np.testing.assert_array_equal(a, other.act(obs))


def test_policy_applies_the_designed_integral_gain(lqi, schedule):
    """At a grid wind the law is linear in the memory: ``dv/dxi = -K_i`` exactly, and one
    step advances ``xi`` by ``dt e`` (inside the linear region)."""
    i = _grid(schedule, 3.0)
    x = schedule.x_trim[i].copy()
    x[:3] += [0.8, -0.5, 0.3]
    o = observe64(x, (0.0, 0.0, 0.0), WIND)
    m0 = np.array([4.0, -2.0, 10.0])
    v0 = lqi.virtual_action(o, m0)[0]
    for j in range(3):
        m = m0.copy()
        m[j] += 1.0
        dv = lqi.virtual_action(o, m)[0] - v0
        np.testing.assert_allclose(dv, -lqi.schedule.K_i[i][:, j], atol=1e-9)
    np.testing.assert_allclose(lqi.next_memory(o, m0), m0 + 0.1 * np.array([0.8, -0.5, 0.3]),
                               atol=1e-9)


@pytest.mark.parametrize("dof, value, inside", [
    (None, 0.0, True),                  # at the trim, offset (0.8, -0.5, 0.3) m
    ("north", 6.2, False), ("north", 5.8, True),   # horizontal offset 6 m
    ("psi", 0.55, False), ("psi", 0.45, True),     # heading error 0.5 rad
    ("u", 1.6, False), ("u", 1.4, True),           # velocity deviation 1.5 m/s, each axis
    ("v", 1.6, False), ("w", 1.6, False), ("w", 1.4, True),
])
def test_horizontal_integrators_run_only_inside_the_linear_region(lqi, schedule, dof, value,
                                                                    inside):
    """``z_h = 1`` only with the horizontal offset below 6 m, the heading error below
    0.5 rad and every velocity deviation below 1.5 m/s (:data:`ERROR_LIMITS`); the vertical
    integrator always runs. One step from ``xi_0`` advances by ``dt e`` where it runs."""
    i = _grid(schedule, 3.0)
    x = schedule.x_trim[i].copy()
    e = np.array([0.8, -0.5, 0.3])
    if dof == "north":
        e[:2] = (value, 0.0)
    x[:3] += e
    if dof is not None and dof != "north":
        x[{"psi": 5, "u": 6, "v": 7, "w": 8}[dof]] += value
    o = observe64(x, (0.0, 0.0, 0.0), WIND)
    m0 = np.array([4.0, -2.0, 10.0])
    step = 0.1 * e
    expect = m0 + (step if inside else [0.0, 0.0, step[2]])
    np.testing.assert_allclose(lqi.next_memory(o, m0), expect, atol=1e-9)


# ----------------------------------------------------------------------------- simulated loop
def test_lqi_settles_on_a_heavy_airship_where_the_lqr_keeps_its_predicted_offset(
        lqi, lqr, schedule):
    """5 % heavy airship (14.4 N), constant 3 m/s headwind, from the nominal trim.

    The LQR settles where the linear prediction ``-(A - B K)^-1 B_d d`` puts it: we compare
    the 3-D distance from the station and its vertical part (1.49 m), each within 10 %. The
    along-wind part is not compared: it is second order in the heaviness (0.14 m linear
    against 0.47 m simulated at 5 %, 0.037 against 0.058 m at 1.25 %: the gap grows with the
    square). The LQI ends within 0.05 m of the station.
    """
    i = _grid(schedule, 3.0)
    heavy = AirshipModel(AirshipModel().params.with_heaviness(HEAVINESS))
    bd = _heaviness_disturbance(schedule, i, HEAVINESS)
    pred = -np.linalg.solve(schedule.A[i] - schedule.B[i] @ schedule.K[i], bd)[:3]
    X = _simulate(lqr, heavy, schedule, i, 1200)
    assert np.max(np.abs(X[-1] - X[-101])) < 1e-6  # settled
    off = X[-1, :3] - schedule.x_trim[i][:3]
    assert off[2] == pytest.approx(pred[2], rel=0.1)
    assert np.linalg.norm(off) == pytest.approx(np.linalg.norm(pred), rel=0.1)
    X = _simulate(lqi, heavy, schedule, i, 1200)
    assert np.linalg.norm(X[-1, :3]) < 0.05
    assert np.max(np.abs(X[:, 2])) < 1.5  # never sinks as far as the LQR settles


# ----------------------------------------------------------------------------- memory
def _obs(schedule, i, offset=(0.8, -0.5, 0.3)) -> np.ndarray:
    x = schedule.x_trim[i].copy()
    x[:3] += offset
    return observe(x, (0.0, 0.0, 0.0), WIND)


def test_reset_zeroes_the_memory(lqi, schedule):
    o = _obs(schedule, _grid(schedule, 3.0))
    lqi.reset()
    for _ in range(5):
        lqi.act(o)
    assert np.all(lqi.get_memory() != 0.0)
    lqi.reset()
    np.testing.assert_array_equal(lqi.get_memory(), np.zeros(3))
    assert lqi.get_memory().dtype == np.float64 and lqi.memory_size == 3


def test_memory_round_trip_and_act_is_a_function_of_obs_and_memory(lqi, schedule):
    o = _obs(schedule, _grid(schedule, 3.0))
    m = np.array([3.0, -1.0, 7.5])
    lqi.set_memory(m)
    got = lqi.get_memory()
    np.testing.assert_array_equal(got, m)
    got[0] = 99.0  # a copy: the policy's memory does not change
    np.testing.assert_array_equal(lqi.get_memory(), m)
    lqi.set_memory(m)
    a1, m1 = lqi.act(o), lqi.get_memory()
    for _ in range(3):
        lqi.act(o)  # move the memory on, then back
    lqi.set_memory(m)
    a2, m2 = lqi.act(o), lqi.get_memory()
    np.testing.assert_array_equal(a1, a2)
    np.testing.assert_array_equal(m1, m2)
    np.testing.assert_allclose(m1, m + 0.1 * np.array([0.8, -0.5, 0.3]), atol=1e-6)
    # the action depends on the memory, and act_unclipped evaluates without advancing
    lqi.set_memory(m)
    np.testing.assert_array_equal(np.clip(lqi.act_unclipped(o), -1, 1), a1)
    np.testing.assert_array_equal(lqi.get_memory(), m)
    lqi.set_memory(m + [0.0, 0.0, 5.0])
    assert not np.allclose(lqi.act(o), a1)


def test_batched_memory_has_one_row_per_observation(lqi, schedule):
    i = _grid(schedule, 3.0)
    obs = np.stack([_obs(schedule, i, (1.0, 0.0, 0.5)), _obs(schedule, i, (-2.0, 1.0, -1.0))])
    lqi.reset()
    for _ in range(3):
        a = lqi.act(obs)
    mem = lqi.get_memory()
    assert mem.shape == (2, 3) and a.shape == (2, 7)
    for r in range(2):
        lqi.reset()
        for _ in range(3):
            a_r = lqi.act(obs[r])
        np.testing.assert_allclose(a_r, a[r], atol=1e-12)
        np.testing.assert_allclose(lqi.get_memory(), mem[r], atol=1e-12)
    lqi.set_memory(mem)
    with pytest.raises(ValueError, match="memory"):
        lqi.act(obs[0])  # a (2, 3) memory for a single observation


def test_anti_windup_clamp_holds_at_xi_max(lqi, schedule):
    i = _grid(schedule, 3.0)
    lim = lqi.integral_limit
    # the clamp is where each integrator alone commands its force budget (10, 2.5, 35 N)
    gains = [np.abs(lqi.schedule.K_i[:, r, j]).max() for j, r in enumerate((0, 5, 1))]
    np.testing.assert_allclose(lim * gains, [10.0, 2.5, 35.0], rtol=1e-12)
    # 3 m below (error saturated at 3 m): +0.3 m s per step, up to xi_max and not beyond
    o = _obs(schedule, i, (0.0, 0.0, 4.0))
    lqi.set_memory([0.0, 0.0, lim[2] - 1.0])
    lqi.act(o)
    assert lqi.get_memory()[2] == pytest.approx(lim[2] - 0.7)
    for _ in range(5):
        lqi.act(o)
    np.testing.assert_array_equal(lqi.get_memory(), [0.0, 0.0, lim[2]])
    lqi.set_memory([-lim[0] - 5.0, 0.0, 0.0])  # beyond the clamp: the next step clamps
    lqi.act(_obs(schedule, i, (-1.0, 0.0, 0.0)))
    assert lqi.get_memory()[0] == -lim[0]
    # 8 m upwind is outside the linear region: the horizontal integrators stand still there
    lqi.set_memory([1.0, 2.0, 3.0])
    lqi.act(_obs(schedule, i, (8.0, 0.0, 1.0)))
    np.testing.assert_allclose(lqi.get_memory(), [1.0, 2.0, 3.1], atol=1e-6)


def test_the_clamp_is_the_force_budget_over_the_largest_gain_for_any_positive_budget(lqi):
    """``xi_max_j = f_j / max_k |K_i[k, r_j, j]|``: one budget for all three or one each,
    below a newton too (0.5 N on the tail motor is a valid budget); zero, negative, non-finite
    or wrongly shaped budgets are refused."""
    s = lqi.schedule
    gains = np.array([np.abs(s.K_i[:, r, j]).max() for j, r in enumerate((0, 5, 1))])
    np.testing.assert_allclose(s.integral_limit(0.5), 0.5 / gains, rtol=1e-12)
    np.testing.assert_allclose(s.integral_limit([0.25, 0.5, 8.0]),
                               np.array([0.25, 0.5, 8.0]) / gains, rtol=1e-12)
    np.testing.assert_allclose(s.integral_limit(), np.array([10.0, 2.5, 35.0]) / gains,
                               rtol=1e-12)
    for bad in (0.0, -1.0, [1.0, 0.0, 1.0], np.nan, np.inf, [1.0, 2.0], [[1.0, 2.0, 3.0]]):
        with pytest.raises(ValueError, match="force must be a positive number"):
            s.integral_limit(bad)


def test_the_error_limits_scale_the_horizontal_offset_and_clip_the_rest_by_hand():
    """``ERROR_LIMITS`` (6 m, 3 m, 0.5 rad, 1.5 m/s): a (6, 8) m horizontal offset (10 m) is
    scaled to norm 6, (3.6, 4.8), whatever the vertical error (here 5 m, clipped to 3); one
    inside 6 m is left alone; heading and velocities are clipped entry by entry, attitude
    and rates never."""
    assert ERROR_LIMITS == (6.0, 3.0, 0.5, 1.5)
    dx = np.array([[6.0, 8.0, 5.0, 0.3, -0.4, 0.9, 2.0, -0.5, -3.0, 1.0, -2.0, 4.0],
                   [3.0, -4.0, -1.0, 0.0, 0.0, -0.7, 0.0, 1.5, 1.2, 0.0, 0.0, 0.0]])
    out = saturate(dx, *ERROR_LIMITS)
    np.testing.assert_allclose(out[0], [3.6, 4.8, 3.0, 0.3, -0.4, 0.5, 1.5, -0.5, -1.5,
                                        1.0, -2.0, 4.0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(out[1], [3.0, -4.0, -1.0, 0.0, 0.0, -0.5, 0.0, 1.5, 1.2,
                                        0.0, 0.0, 0.0], rtol=0, atol=1e-12)
    assert np.hypot(out[0, 0], out[0, 1]) == pytest.approx(6.0, rel=1e-12)
    assert dx[0, 0] == 6.0  # the input is not changed


def test_the_lqi_gain_is_the_riccati_gain_of_bryson_s_weights(lqi):
    """At the 3 m/s grid point (stabilizable): ``K = R^-1 B_a' P`` with ``P`` the solution of
    the continuous Riccati equation for ``Q = diag(1 / [state scales, integral scales]^2)``
    and ``R = diag(1 / input scales^2)``, the scales written out here; the schedule stores
    exactly that gain, split into ``K`` and ``K_i``."""
    from scipy.linalg import solve_continuous_are

    from agents.controllers.lqr.policies import lqi_gain

    s = lqi.schedule
    i = _grid(s, 3.0)
    state = np.array([2.0, 2.0, 1.0, 0.15, 0.15, 0.3, 0.5, 0.5, 0.5, 0.2, 0.2, 0.2])
    integral = np.array([50.0, 50.0, 20.0])
    inputs = np.array([8.0, 8.0, 0.3, 0.3, 0.3, 3.0])
    Aa, Ba = augment(s.A[i], s.B[i])
    Q, R = np.diag(1.0 / np.concatenate([state, integral]) ** 2), np.diag(1.0 / inputs ** 2)
    P = solve_continuous_are(Aa, Ba, Q, R)
    K = np.linalg.solve(R, Ba.T @ P)
    np.testing.assert_allclose(lqi_gain(s.A[i], s.B[i]), K, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(np.concatenate([s.K[i], s.K_i[i]], axis=1), K, rtol=1e-8,
                               atol=1e-10)


def test_bad_memory_raises_value_error_naming_the_argument(lqi, lqr):
    for bad in ([1.0, 2.0], np.zeros((3, 2)), [1.0, np.nan, 0.0], [np.inf, 0, 0], "abc",
                [[1.0, 2.0, 3.0, 4.0]]):
        with pytest.raises(ValueError, match="memory"):
            lqi.set_memory(bad)
    for bad in ([0.0], np.zeros(3), [np.nan]):
        with pytest.raises(ValueError, match="memory"):
            lqr.set_memory(bad)
    with pytest.raises(ValueError, match="dt"):
        LQIPolicy(lqi.schedule, lqi.model, dt=0.0)
    with pytest.raises(ValueError, match="integral_limit"):
        LQIPolicy(lqi.schedule, lqi.model, integral_limit=[1.0, -1.0, 1.0])
    for bad in (0.0, [0.5, 0.0, 0.5], np.inf):
        with pytest.raises(ValueError, match="integral_limit"):
            LQIPolicy(lqi.schedule, lqi.model, integral_limit=bad)
    # any positive clamp is a clamp, however small
    small = LQIPolicy(lqi.schedule, lqi.model, integral_limit=0.25)
    np.testing.assert_array_equal(small.integral_limit, [0.25, 0.25, 0.25])
    np.testing.assert_array_equal(
        LQIPolicy(lqi.schedule, lqi.model, integral_limit=[0.5, 0.01, 2.0]).integral_limit,
        [0.5, 0.01, 2.0])


def test_the_wind_frame_turns_into_any_wind_above_calm_and_stays_north_below():
    """The LQR's deviation is taken in the frame of the wind: the x axis points into it
    (``beta = atan2(-w_E, -w_N)``) whenever the horizontal speed exceeds ``CALM`` (0.3 m/s),
    and north below. A point 1 m north of the station in 0.45 m/s from the east (blowing
    west) is 1 m to the left of the wind axis (0, -1) with the heading state -pi/2; in
    0.25 m/s it stays (1, 0) with heading 0; a 2 m/s wind from the north-east turns it by
    pi/4."""
    from agents.controllers.lqr.policies import CALM, _wind_frame_state

    assert CALM == 0.3

    def frame(w):
        d = {"wind_h": np.array([w]), "pos_h": np.array([[1.0, 0.0, 0.5]]),
             "R_hb": np.eye(3)[None], "vel_h": np.zeros((1, 3)), "phi": np.zeros(1),
             "theta": np.zeros(1), "rates": np.zeros((1, 3))}
        dx, speed = _wind_frame_state(d, np.zeros(12))
        return dx[0], speed[0]

    dx, speed = frame([0.0, -0.45, 0.0])
    assert speed == pytest.approx(0.45, rel=1e-15)
    np.testing.assert_allclose(dx[:3], [0.0, -1.0, 0.5], atol=1e-15)
    assert dx[5] == pytest.approx(-math.pi / 2, abs=1e-15)
    for w in ([0.0, -0.25, 0.0], [0.2, 0.2, 0.4], [0.0, 0.0, 0.0]):
        dx, _ = frame(w)
        np.testing.assert_array_equal(dx[:3], [1.0, 0.0, 0.5])
        assert dx[5] == 0.0
    dx, _ = frame([-math.sqrt(2.0), -math.sqrt(2.0), 0.0])
    np.testing.assert_allclose(dx[:3], [math.sqrt(0.5), -math.sqrt(0.5), 0.5], atol=1e-15)
    assert dx[5] == pytest.approx(-math.pi / 4, abs=1e-15)


def test_memoryless_policies_have_no_memory_and_reset_does_nothing(lqr, schedule, nominal):
    o = _obs(schedule, _grid(schedule, 3.0))
    policies = [lqr, TrimHoldPolicy(schedule, nominal),
                ConstantPolicy([-1, -1, 0, 0, 0, 0, 0]), load_policy("nominal")]
    for p in policies:
        assert isinstance(p, Memoryless) and p.memory_size == 0
        a = p.act(o)
        assert p.reset() is None
        np.testing.assert_array_equal(p.act(o), a)
        m = p.get_memory()
        assert m.shape == (0,) and m.dtype == np.float64
        p.set_memory(np.zeros(0))


def test_observation_entries_after_the_first_21_are_ignored(lqi, lqr, schedule):
    o = _obs(schedule, _grid(schedule, 3.0))
    longer = np.concatenate([o, [5.0, -7.0, 0.3]]).astype(np.float32)
    assert o.shape == (OBS_DIM,)
    np.testing.assert_array_equal(lqr.act(longer), lqr.act(o))
    m = np.array([1.0, 2.0, 3.0])
    lqi.set_memory(m)
    a, m1 = lqi.act(o), lqi.get_memory()
    lqi.set_memory(m)
    np.testing.assert_array_equal(lqi.act(longer), a)
    np.testing.assert_array_equal(lqi.get_memory(), m1)
    with pytest.raises(ValueError, match="obs"):
        lqr.act(o[:20])


# ----------------------------------------------------------------------------- episodes
class _Counting:
    """Wraps a policy and records how often ``reset`` and ``act`` are called, in order."""

    def __init__(self, policy) -> None:
        self.policy, self.name, self.calls = policy, "counting", []

    def reset(self) -> None:
        self.calls.append("reset")
        self.policy.reset()

    def act(self, obs):
        self.calls.append("act")
        return self.policy.act(obs)


class _ActOnly:
    name = "act-only"

    def act(self, obs):
        return np.zeros(np.shape(obs)[:-1] + (7,))


def test_evaluation_and_rollout_reset_the_policy_before_the_first_action(lqi):
    specs = [EpisodeSpec(0, 5, (-2.0, 0.0, 0.0), 2.0, 0), EpisodeSpec(1, 6, (0.0, 1.0, 0.0),
                                                                        1.0, 0)]
    lqi.set_memory([50.0, 30.0, 80.0])  # left over from an earlier episode
    p = _Counting(lqi)
    run_episodes(p, specs, max_episode_steps=20)
    assert p.calls[0] == "reset" and p.calls.count("reset") == 1 and len(p.calls) == 21
    lqi.set_memory([50.0, 30.0, 80.0])
    p.calls.clear()
    r = rollout(p, seed=5, wind_ned=(-2.0, 0.0, 0.0), max_episode_steps=20)
    assert p.calls[0] == "reset" and p.calls.count("reset") == 1
    # the same episode, with the memory zeroed by hand, flies the same actions
    lqi.reset()
    r2 = rollout(lqi, seed=5, wind_ned=(-2.0, 0.0, 0.0), max_episode_steps=20)
    np.testing.assert_array_equal(r["actions"], r2["actions"])
    # a policy without reset still runs
    assert len(run_episodes(_ActOnly(), specs, max_episode_steps=5)["episodes"]) == 2
    assert len(rollout(_ActOnly(), seed=5, max_episode_steps=5)["actions"]) == 5


def test_load_policy_builds_the_lqi():
    p = load_policy("lqi", wind_max=1.0)
    assert isinstance(p, LQIPolicy) and p.name == "lqi" and p.memory_size == 3


def test_the_default_designs_cover_the_env_s_default_winds(monkeypatch):
    """``LQRPolicy.design()``, ``LQIPolicy.design()`` and ``design_schedule()`` trim up to the
    default env's ``wind_max`` (5 m/s) on 0.5 m/s steps: the baselines are designed for the
    winds the default episodes draw."""
    import inspect

    import agents.controllers.lqr.policies as lqr_module
    from airship_gym.envs import StationKeepingEnv

    class Asked(Exception):
        pass

    asked = []

    def spy(model=None, wind_max=None, step=None):
        asked.append((wind_max, step))
        raise Asked

    want = (StationKeepingEnv().config.wind_max, 0.5)
    sig = inspect.signature(lqr_module.design_schedule).parameters
    assert (sig["wind_max"].default, sig["step"].default) == want
    monkeypatch.setattr(lqr_module, "design_schedule", spy)
    for cls in (LQRPolicy, LQIPolicy):
        with pytest.raises(Asked):
            cls.design()
    assert asked == [want, want]
    # and load_policy's names, by default
    for spec in ("lqr", "lqi", "trim-hold"):
        with pytest.raises(Asked):
            load_policy(spec)
    assert asked == [want] * 5


def test_the_schedules_are_looked_up_at_the_horizontal_wind_speed_whatever_the_heading(
        lqr, lqi, schedule, nominal):
    """The LQR, the LQI and trim-hold look their gains up at the estimated horizontal wind
    speed: 2.5 m/s whether it blows from ahead, abeam or the quarter, and a vertical wind
    (0.4 m/s, on the heading frame's down axis) does not enter it."""
    from agents.controllers.lqr.policies import TrimHoldPolicy

    hold = TrimHoldPolicy(schedule, nominal)
    for psi in (0.0, 1.0, math.pi / 2, -2.5):
        x = np.zeros(12)
        x[5] = psi  # the nose psi off north; the wind from the north-east
        wind = np.array([-2.5 * math.cos(0.7), -2.5 * math.sin(0.7), 0.4])
        o = observe64(x, wind_ned=wind)
        for policy in (lqr, lqi, hold):
            seen = []
            at = policy.schedule.at

            def spy(speed, at=at, seen=seen):
                seen.append(np.array(speed, dtype=float))
                return at(speed)

            policy.schedule.at = spy
            try:
                if policy is lqi:
                    policy.reset()
                policy.act(o)
            finally:
                del policy.schedule.at
            assert len(seen) == 1
            np.testing.assert_allclose(seen[0], [2.5], rtol=1e-12)


def test_augment_by_hand_on_the_smallest_plant_and_refuses_a_smaller_one():
    """The smallest plant the integrators fit: three states, the positions themselves
    (``n = 3``): ``A_a = [[A, 0], [I, 0]]``, ``B_a = [[B], [0]]``; two states are refused, as are
    a non-square ``A`` and a ``B`` with other rows."""
    A = np.arange(9.0).reshape(3, 3)
    B = np.arange(6.0).reshape(3, 2) + 1.0
    Aa, Ba = augment(A, B)
    np.testing.assert_array_equal(Aa, np.block([[A, np.zeros((3, 3))],
                                                [np.eye(3), np.zeros((3, 3))]]))
    np.testing.assert_array_equal(Ba, np.vstack([B, np.zeros((3, 2))]))
    for bad_A, bad_B in ((np.eye(2), np.ones((2, 1))), (np.ones((3, 4)), np.ones((3, 1))),
                         (np.eye(3), np.ones((4, 1))), (np.eye(3), np.ones(3))):
        with pytest.raises(ValueError, match="A must be square"):
            augment(bad_A, bad_B)


def test_schedule_tables_are_interpolated_linearly_and_held_beyond_the_grid():
    """``_interpolate``: linear between grid speeds, the end values held outside the grid
    (a wind above the last design speed flies its gains), for tables of any rank."""
    from agents.controllers.lqr.policies import _interpolate

    speeds = np.array([0.0, 1.0, 2.0, 4.0])
    vec = 10.0 * speeds
    mat = np.stack([np.full((2, 3), s) for s in speeds])
    s = np.array([-1.0, 0.0, 0.25, 1.5, 2.0, 3.0, 4.0, 9.0])
    v, m = _interpolate(speeds, s, vec, mat)
    np.testing.assert_allclose(v, [0.0, 0.0, 2.5, 15.0, 20.0, 30.0, 40.0, 40.0], rtol=1e-15)
    assert m.shape == (8, 2, 3)
    np.testing.assert_allclose(m[:, 1, 2], v / 10.0, rtol=1e-15)
