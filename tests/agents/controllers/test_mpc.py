"""The model-predictive controller: prediction, QP, constraints, observer (derivable numbers)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import airship_gym  # noqa: F401
from agents.controllers import make_controller
from agents.controllers.mpc import MPCConfig, MPCController, riccati_terminal
from agents.controllers.mpc import prediction as pred
from agents.controllers.mpc.qp import StageQP, Weights
from airship_gym import AirshipModel, AirshipParams
from airship_gym.analysis.trim import trim_station_keeping
from airship_gym.envs.actions import action_to_physical

pytest.importorskip("piqp")


def _limits(model):
    lo, hi = model.action_low, model.action_high
    return np.array([lo[0], hi[0], lo[2], hi[2], hi[3], hi[6]])


def test_prediction_is_the_simulator_over_the_horizon():
    """Stages of 0.5 s with 0.05 s substeps are the env's 0.1 s steps (two 0.05 s RK4
    substeps each, the same compiled RK4): five env steps per stage, 3 s in all."""
    env = gym.make("airship_gym/StationKeeping-v0").unwrapped
    env.reset(seed=3, options={"wind_ned": np.array([-2.0, 1.0, 0.2])})
    model = env.model
    rng = np.random.default_rng(0)
    A = rng.uniform(-0.6, 0.6, size=(6, 7))  # one normalized action per stage
    x0 = env.state.copy()
    states = [x0]
    for k in range(6):
        for _ in range(5):
            env.step(A[k])
        states.append(env.state.copy())
    U = action_to_physical(A, model.action_low, model.action_high)
    V = pred.physical_to_virtual(U)
    X = np.zeros((7, 12))
    ok = pred.rollout(x0, V, np.full(6, 0.5), np.full(6, 10), np.array([-2.0, 1.0, 0.2]),
                      np.zeros(3), model.P, model._form, model.aero, _limits(model), X)
    assert ok
    np.testing.assert_allclose(X, np.array(states), rtol=0, atol=1e-9)


def test_virtual_inputs_round_trip_and_hold():
    m = AirshipModel()
    lim = _limits(m)
    u = np.array([6.0, 4.0, 0.3, 0.1, -0.2, 0.05, 1.5])
    back, mu = pred.virtual_to_physical(pred.physical_to_virtual(u), lim)
    np.testing.assert_allclose(back, u, atol=1e-12)
    assert mu == pytest.approx(0.3)
    # below the hold thrust the servo stays where it was; the projection is the thrust
    tiny = pred.physical_to_virtual(np.array([0.01, 0.01, 1.2, 0, 0, 0, 0]))
    back, mu = pred.virtual_to_physical(tiny, lim, mu_hold=-0.4)
    assert mu == -0.4
    assert back[0] + back[1] == pytest.approx(max(0.0, 0.02 * math.cos(1.2 + 0.4)), abs=1e-12)
    # a backward force with engines that do not reverse: clipped to the nearest angle, no thrust
    back, mu = pred.virtual_to_physical(np.array([-3.0, 0.0, 0, 0, 0, 0, 0]), lim)
    assert back[0] == back[1] == 0.0


def test_reversible_limits_turn_a_backward_force_into_reverse_thrust():
    lim = np.array([-25.0, 25.0, -math.pi / 2, math.pi / 2, 0.44, 5.0])
    back, mu = pred.virtual_to_physical(np.array([-3.0, -1.0, 0, 0, 0, 0, 0]), lim)
    T = back[0] + back[1]
    np.testing.assert_allclose([T * math.cos(mu), -T * math.sin(mu)], [-3.0, -1.0], atol=1e-12)
    assert T < 0


@pytest.mark.parametrize("h, nsub", [(0.1, 1), (0.5, 1), (1.5, 3)])
def test_stage_jacobians(h, nsub):
    """At the linearization point ``A x + B v + c`` is the RK4 stage itself (to rounding);
    ``A``, ``B`` (the RK4 map of the linear part, frozen at the stage's start) are within a
    few per cent of the stage's own Jacobian, the closer the shorter the substep."""
    m = AirshipModel()
    w = np.array([-3.0, 0.0, 0.0])
    tr = trim_station_keeping(m, wind_ned=w)
    x = tr.state.copy()
    x[6] += 0.5  # off the trim: surging, rolled
    x[3] += 0.1
    v = pred.physical_to_virtual(tr.action)
    H, ns, lim = np.array([h]), np.array([nsub]), _limits(m)

    def step(xx, vv):
        X = np.zeros((2, 12))
        pred.rollout(xx, vv[None], H, ns, w, np.zeros(3), m.P, m._form, m.aero, lim, X)
        return X[1]

    A, B, c = pred.linearize_stages(np.stack([x, x]), v[None], H, ns, w, m.P, m._form,
                                    m.aero, lim)
    np.testing.assert_allclose(A[0] @ x + B[0] @ v + c[0], step(x, v), rtol=0, atol=1e-12)
    Jx = np.array([(step(x + e, v) - step(x - e, v)) / 2e-6 for e in np.eye(12) * 1e-6]).T
    Ju = np.array([(step(x, v + e) - step(x, v - e)) / 2e-6 for e in np.eye(7) * 1e-6]).T
    assert np.linalg.norm(A[0] - Jx) <= 0.05 * np.linalg.norm(Jx - np.eye(12))
    assert np.linalg.norm(B[0] - Ju) <= 0.05 * np.linalg.norm(Ju)


def _lqr_first_gain(A, B, Qh, Rh, Pn, n):
    P = Pn
    for _ in range(n):
        K = np.linalg.solve(Rh + B.T @ P @ B, B.T @ P @ A)
        P = Qh + A.T @ P @ (A - B @ K)
    return K


def test_unconstrained_qp_returns_the_lqr_feedback():
    """With no active constraint and no rate cost, the QP's first input on a linear model is
    ``-K_0 x_0``, K_0 of the backward Riccati recursion over the horizon."""
    rng = np.random.default_rng(2)
    n, h = 8, 0.5
    A = np.eye(12) + 0.05 * rng.normal(size=(12, 12))
    B = 0.1 * rng.normal(size=(12, 7))
    w = Weights(state=rng.uniform(0.5, 2.0, 12), input=rng.uniform(0.5, 2.0, 7),
                rate=np.full(7, 1e8))
    Qh, Rh = np.diag(w.state ** -2.0) * h, np.diag(w.input ** -2.0) * h
    Pn = riccati_terminal(A, B, Qh, Rh, 10)
    lim = np.array([-1e4, 1e4, -math.pi / 2, math.pi / 2, 1e3, 1e3])  # nothing binds
    qp = StageQP(np.full(n, h), lim, fin_rate=1e6, max_angle=1e3,
                 settings={"eps_abs": 1e-9, "eps_rel": 1e-10, "max_iter": 100})
    qp.set_cost(np.zeros(12), np.zeros(7), w, Pn)
    x0 = 0.1 * rng.normal(size=12)
    qp.update(x0, np.tile(A, (n, 1, 1)), np.tile(B, (n, 1, 1)), np.zeros((n, 12)),
              np.zeros((n, 7)), np.zeros(7))
    z, ok, _ = qp.solve()
    assert ok
    X, V, S = qp.split(z)
    K0 = _lqr_first_gain(A, B, Qh, Rh, Pn, n)
    np.testing.assert_allclose(V[0], -K0 @ x0, rtol=1e-5, atol=1e-8)
    np.testing.assert_allclose(X[1], A @ x0 + B @ V[0], atol=1e-7)
    assert np.all(S < 1e-7)


def _linear_qp(rng, n=8, h=0.5, **weights):
    A = np.eye(12) + 0.05 * rng.normal(size=(12, 12))
    B = 0.1 * rng.normal(size=(12, 7))
    w = Weights(state=rng.uniform(0.5, 2.0, 12), input=rng.uniform(0.5, 2.0, 7),
                rate=np.full(7, 1e8), **weights)
    Pn = riccati_terminal(A, B, np.diag(w.state ** -2.0) * h, np.diag(w.input ** -2.0) * h, 10)
    lim = np.array([-1e4, 1e4, -math.pi / 2, math.pi / 2, 1e3, 1e3])  # nothing binds
    qp = StageQP(np.full(n, h), lim, fin_rate=1e6, max_angle=1e3,
                 settings={"eps_abs": 1e-10, "eps_rel": 1e-11, "max_iter": 100})
    qp.set_cost(np.zeros(12), np.zeros(7), w, Pn)
    return qp, np.tile(A, (n, 1, 1)), np.tile(B, (n, 1, 1)), w, Pn


def test_proximal_term_vanishes_at_its_centre_and_shortens_the_step_elsewhere():
    """The proximal term ``|z - z_lin|^2`` (weights ``prox_*``) adds nothing to the optimality
    conditions when ``z_lin`` is the solution: centred there, the QP returns the same solution
    (it changes the iteration's path, not its fixed point); centred at zero, the first input
    lies strictly between zero and the unregularized one in the QP's metric."""
    rng = np.random.default_rng(3)
    plain, A, B, _, _ = _linear_qp(rng)
    rng = np.random.default_rng(3)
    prox, _, _, _, _ = _linear_qp(rng, prox_state=np.full(12, 0.3), prox_input=np.full(7, 0.2))
    x0 = 0.1 * np.random.default_rng(4).normal(size=12)
    c, v_prev = np.zeros((8, 12)), np.zeros(7)
    plain.update(x0, A, B, c, np.zeros((8, 7)), v_prev)
    z, ok, _ = plain.solve()
    assert ok
    X, V, _ = plain.split(z)
    prox.update(x0, A, B, c, V, v_prev, X)
    zp, ok, _ = prox.solve()
    assert ok
    np.testing.assert_allclose(zp, z, atol=1e-7)
    prox.update(x0, A, B, c, np.zeros((8, 7)), v_prev, np.zeros((9, 12)))
    z0, ok, _ = prox.solve()
    _, V0, _ = prox.split(z0)
    assert 0.0 < np.linalg.norm(V0) < np.linalg.norm(V)


def test_state_reference_moves_only_the_linear_term_and_keeps_the_solver():
    """``set_state_reference`` gives the cost ``set_cost`` would give with that reference,
    without a new solver set-up (same solver object, same quadratic term), and the same
    solution as a QP built with that reference from the start."""
    rng = np.random.default_rng(5)
    qp, A, B, w, Pn = _linear_qp(rng)
    x0 = 0.1 * rng.normal(size=12)
    c, v_prev = np.zeros((8, 12)), np.zeros(7)
    qp.update(x0, A, B, c, np.zeros((8, 7)), v_prev)
    assert qp.solve()[1]
    solver, P = qp.solver, qp._P.copy()
    ref = rng.normal(size=12)
    qp.set_state_reference(ref)
    qp.update(x0, A, B, c, np.zeros((8, 7)), v_prev)
    assert qp.solver is solver and (qp._P != P).nnz == 0
    q_moved = qp.q.copy()
    rng = np.random.default_rng(5)
    fresh, _, _, _, _ = _linear_qp(rng)
    fresh.set_cost(ref, np.zeros(7), w, Pn)
    fresh.update(x0, A, B, c, np.zeros((8, 7)), v_prev)
    np.testing.assert_allclose(q_moved, fresh.q, rtol=1e-12, atol=1e-12)
    z1, ok1, _ = qp.solve()
    z2, ok2, _ = fresh.solve()
    assert ok1 and ok2
    np.testing.assert_allclose(z1, z2, atol=1e-7)


def test_oracle_holds_constraints_in_closed_loop():
    """Every command the oracle asks for lies within the actuator ranges (before the env's
    clip), and the surfaces never move faster than their rate limit."""
    from agents.evaluation.episodes import run_episodes
    from agents.evaluation.suites import make_suite

    specs = [make_suite("small")[i] for i in (5, 95)]  # a light and a strong wind
    pol = MPCController("oracle")
    pol.record = True
    run_episodes(pol, specs, max_episode_steps=150)
    U = np.array(pol.commands)
    m = AirshipModel()
    assert np.all(U >= m.action_low - 1e-6) and np.all(U <= m.action_high + 1e-6)
    dfin = np.abs(np.diff(U[:, :, 3:6], axis=0))
    assert dfin.max() <= math.radians(100.0) * 0.1 + 1e-6
    assert pol.failures == 0


def test_deployable_is_offset_free_and_its_observer_converges():
    """A heavy airship (+3 %) in a constant 2 m/s wind, no noise: the deployable MPC plans
    with the nominal airship; its air-data wind estimate converges to the true wind speed, its
    disturbance to the heavy airship's extra vertical acceleration, and it holds the station
    within 0.15 m (0.09 m measured; 0.34 m before the disturbance moved the predicted
    position as well as the velocity)."""
    heavy = AirshipParams.as800().with_heaviness(0.03)
    env = gym.make("airship_gym/StationKeeping-v0", params=heavy,
                   max_episode_steps=900).unwrapped
    obs, _ = env.reset(seed=1, options={"wind_ned": np.array([-2.0, 0.0, 0.0])})
    pol = make_controller("mpc")
    for _ in range(900):
        obs, _, term, _, _ = env.step(pol.act(obs[None])[0])
        assert not term
    ep = pol._episodes[0]
    assert np.linalg.norm(ep.wind) == pytest.approx(2.0, abs=1e-3)
    # the disturbance the nominal model misses at the final state and command
    true_m, nom = env.model, AirshipModel()
    x, u = env.state, ep.u_last
    S = np.asarray(pred.core.dcm_ned_to_body(*x[3:6])).reshape(3, 3)
    w = np.array([-2.0, 0.0, 0.0])
    gap = S.T @ (true_m.derivatives(x, u, w)[6:9] - nom.derivatives(x, u, w)[6:9])
    assert np.linalg.norm(gap) > 0.05  # the heaviness is felt
    np.testing.assert_allclose(np.linalg.norm(ep.dist), np.linalg.norm(gap), rtol=0.05)
    assert np.linalg.norm(env.state[:3] - env.station) < 0.15


def test_registry_and_load_policy():
    from agents.controllers.registry import load_policy

    assert load_policy("mpc").variant == "deployable"
    assert load_policy("mpc-oracle").privileged
    with pytest.raises(ValueError, match="unknown controller 'nope'"):
        make_controller("nope")
    with pytest.raises(ValueError, match="variant must be one of"):
        MPCController("clairvoyant")
    with pytest.raises(ValueError, match="needs truth"):
        MPCController("oracle").act(np.zeros((1, 21)))


def test_config_horizon():
    cfg = MPCConfig()
    assert cfg.stage_lengths().sum() == pytest.approx(14.1)
    assert list(cfg.substeps()) == [1] + [2] * 4 + [6] * 8  # substeps of at most 0.25 s


def test_episodes_spread_over_processes_are_the_same_episodes():
    from agents.controllers.registry import load_policy
    from agents.evaluation.episodes import evaluate_policy_on_suite

    lqr = load_policy("lqr")
    one = evaluate_policy_on_suite(lqr, "smoke", progress=False, feasibility=False)
    two = evaluate_policy_on_suite(lqr, "smoke", progress=False, feasibility=False, workers=2)
    assert one["episodes"] == two["episodes"]
    with pytest.raises((TypeError, ValueError), match="workers"):
        evaluate_policy_on_suite(lqr, "smoke", progress=False, feasibility=False, workers=0)


def test_rollouts_tell_the_oracle_the_truth_and_its_plan_starts_there():
    """The rollout loop gives the oracle the true state: its plan's first state is the env's
    state before each step (checked on the last step)."""
    from agents.evaluation.rollouts import rollout

    pol = make_controller("mpc-oracle")
    r = rollout(pol, seed=4, wind_ned=(-3.0, 0.0, 0.0), max_episode_steps=30)
    assert len(r["actions"]) == 30 and not r["terminated"]
    np.testing.assert_allclose(pol._episodes[0].X[0], r["states"][-2], atol=1e-12)


def _truth(env, params=None):
    base = env.unwrapped
    return {"state": base.state[None], "wind_ned": base.wind_ned[None],
            "current_wind_ned": base.current_wind_ned[None],
            "params": [base.model.params if params is None else params],
            "station": np.asarray(base.station), "low": base.model.action_low,
            "high": base.model.action_high}


def test_oracle_observer_sees_nothing_on_its_own_airship():
    """Ideal actuators, no noise, a constant wind, the oracle told the true airship: the
    one-step prediction from the last state and command is the simulator's step (the same
    RK4; one 0.1 s substep against the env's own), so the disturbance estimate stays at the
    RK4 truncation, orders below the heaviness of the next test (0.05 m/s^2 and more)."""
    env = gym.make("airship_gym/StationKeeping-v0", max_episode_steps=300).unwrapped
    obs, _ = env.reset(seed=2, options={"wind_ned": np.array([-3.0, 1.0, 0.0])})
    pol = make_controller("mpc-oracle")
    worst = 0.0
    for _ in range(300):
        obs, _, term, _, _ = env.step(pol.act(obs[None], truth=_truth(env))[0])
        assert not term
        worst = max(worst, float(np.linalg.norm(pol._episodes[0].dist)))
    assert worst < 1e-4


def test_oracle_observer_takes_up_what_its_airship_misses():
    """The oracle told the nominal airship while the env flies a heavy one (+3 %), in a
    constant 2 m/s wind without noise: its observer converges to the acceleration the nominal
    model misses (within 5 %) and the offset-free target holds the station within 0.15 m.
    Without the observer the same oracle settles further off (its plan is balanced for the
    wrong airship)."""
    heavy = AirshipParams.as800().with_heaviness(0.03)
    nominal = AirshipParams.as800()
    w = np.array([-2.0, 0.0, 0.0])
    offsets = {}
    for observer in (True, False):
        env = gym.make("airship_gym/StationKeeping-v0", params=heavy,
                       max_episode_steps=900).unwrapped
        obs, _ = env.reset(seed=1, options={"wind_ned": w})
        pol = MPCController("oracle", config=MPCConfig(oracle_observer=observer))
        for _ in range(900):
            obs, _, term, _, _ = env.step(pol.act(obs[None], truth=_truth(env, nominal))[0])
            assert not term
        offsets[observer] = float(np.linalg.norm(env.state[:3] - env.station))
        if observer:
            ep = pol._episodes[0]
            x, u = env.state, ep.u_last
            S = np.asarray(pred.core.dcm_ned_to_body(*x[3:6])).reshape(3, 3)
            gap = S.T @ (env.model.derivatives(x, u, w)[6:9]
                         - AirshipModel(nominal).derivatives(x, u, w)[6:9])
            assert np.linalg.norm(gap) > 0.05
            np.testing.assert_allclose(np.linalg.norm(ep.dist), np.linalg.norm(gap),
                                       rtol=0.05)
    assert offsets[True] < 0.15
    assert offsets[False] > 2 * offsets[True]


def test_oracle_predicts_with_the_low_passed_wind_at_the_airship():
    """``oracle_wind="now"``: the first step takes the wind at the airship, every later one
    moves it by ``dt / wind_tau`` of the way to the new wind, so after ``k`` steps of a
    constant ``b`` from ``a`` it is ``b + (a - b) (1 - dt / tau)^k``; ``"mean"`` predicts with
    the mean wind whatever the wind at the airship."""
    env = gym.make("airship_gym/StationKeeping-v0", max_episode_steps=50).unwrapped
    obs, _ = env.reset(seed=3, options={"wind_ned": np.array([-2.0, 0.0, 0.0])})
    a, b = np.array([-2.5, 0.3, 0.0]), np.array([-1.5, -0.2, 0.1])
    pol = make_controller("mpc-oracle")
    plain = MPCController("oracle", config=MPCConfig(oracle_wind="mean",
                                                     oracle_observer=False))
    k = 12
    for j in range(k + 1):
        truth = _truth(env)
        truth["current_wind_ned"] = (a if j == 0 else b)[None]
        pol.act(obs[None], truth=truth)
        plain.act(obs[None], truth=truth)
    tau, dt = pol.config.wind_tau, pol.dt
    np.testing.assert_allclose(pol._episodes[0].wind, b + (a - b) * (1 - dt / tau) ** k,
                               rtol=0, atol=1e-12)
    assert plain._episodes[0].wind is None  # the mean wind, never filtered
    with pytest.raises(ValueError, match="oracle_wind must be one of"):
        MPCController("oracle", config=MPCConfig(oracle_wind="gusts"))
