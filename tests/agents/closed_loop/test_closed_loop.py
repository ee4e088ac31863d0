"""The closed-loop pole check: its poles against ones computed another way, controllers with
memory, plant-side states, mode names, criteria, and the reports of the edge cases.

The reference loops are linear state-feedback policies on the trim linearization, with the
sampled loop built independently: the zero-order-hold discretization of ``(A, B)`` by the
matrix exponential (Van Loan's block form) and the closed-loop block matrix written down from
it. The check integrates the airship by RK4 (two 0.05 s substeps); against ``expm`` that
differs by ``z^5 / 120`` per substep (``z = h s``), below 1e-7 at the airship's open-loop rates
(``|s| <= 2.3`` 1/s), and the check's central differences add 1e-9: its poles agree to 3.5e-6
1/s. The tolerance, :data:`POLE_TOL` = 1e-4 1/s, is 30 times that and still far below any
slip of the pole formula (``log(mu) * dt`` instead of ``log(mu) / dt`` moves every pole by
its own size).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import linear_sum_assignment

from agents.closed_loop.check import (
    WindCase,
    check_policy,
    damping_criterion,
    default_sweep,
    discrete_poles_to_s,
    participation,
)
from agents.closed_loop.loop import ClosedLoop
from agents.controllers.base import ConstantPolicy
from agents.controllers.lqr.policies import STATE_SCALE, LQRPolicy, decode_observation
from airship_gym import AirshipModel
from airship_gym.analysis.linearize import linearize
from airship_gym.analysis.trim import trim_station_keeping
from airship_gym.envs.actions import action_to_physical, physical_to_action
from airship_gym.envs.observation import I_PREV, observe64
from tests.helpers import load_script

DT = 0.1
POLE_TOL = 1e-4
#: 4 m/s from the north-east: the trim heads 45 deg, so the decoder's heading is exercised.
SPEED = 4.0
WIND = (-SPEED * math.cos(math.radians(45.0)), -SPEED * math.sin(math.radians(45.0)), 0.0)
CASE = WindCase(SPEED, "quartering", WIND)
#: Bryson scales of the physical inputs: thrust per engine (N), vectoring, elevator, rudder,
#: aileron (rad), tail thrust (N).
INPUT_SCALE = np.array([8.0, 8.0, 0.3, 0.3, 0.3, 0.3, 3.0])
#: Weight on the previous command: ``u_k = u* + LAG (u_{k-1} - u*) - ...``.
LAG = 0.25


@pytest.fixture(scope="module")
def lqr():
    return LQRPolicy.design(wind_max=5.0)


# ----------------------------------------------------------------------------- references
def decode_state(obs, wind, station=(0.0, 0.0, 0.0)) -> np.ndarray:
    """The airship state from its observation, given the wind (exact: the air data give the
    wind in heading axes, ``R3(psi) V_w``, and with it the heading)."""
    d = decode_observation(obs)
    wh = d["wind_h"][0]
    psi = math.atan2(wind[1], wind[0]) - math.atan2(wh[1], wh[0])
    c, s = math.cos(psi), math.sin(psi)
    pf, pr, pd = d["pos_h"][0]
    V = d["R_hb"][0].T @ d["vel_h"][0]
    return np.array([c * pf - s * pr + station[0], s * pf + c * pr + station[1],
                     pd + station[2], d["phi"][0], d["theta"][0], psi, *V, *d["rates"][0]])


class LinearPolicy:
    """State feedback on the decoded state, in physical units, with an optional integrator:

        u_k = u* + lag (u_{k-1} - u*) - K (x_k - x*) - K_i m_k
        m_{k+1} = clip(leak m_k + dt C (x_k - x*), -bounds, bounds)

    mapped to the normalized action by the inverse of the env's action map (so the loop is
    linear in the physical command). Follows the memory interface of the policies."""

    def __init__(self, d, lag=LAG, integrator=True, bounds=None, leak=1.0, name="linear"):
        self.d, self.lag, self.leak, self.name = d, lag, leak, name
        self.memory_size = 3 if integrator else 0
        self.memory_names = ["int_N", "int_E", "int_D"][:self.memory_size]
        if bounds is not None:
            self.memory_bounds = np.asarray(bounds, dtype=float)
        self.reset()

    def reset(self):
        self.m = np.zeros(self.memory_size)

    def get_memory(self):
        return self.m.copy()

    def set_memory(self, m):
        self.m = np.array(m, dtype=float)

    def act(self, obs):
        d = self.d
        obs = np.asarray(obs, dtype=float)
        dx = decode_state(obs, d.wind) - d.x
        dx[5] = (dx[5] + math.pi) % (2 * math.pi) - math.pi
        u_prev = action_to_physical(obs[I_PREV:], d.lo, d.hi)
        K = d.K_int if self.memory_size else d.K
        u = d.u + self.lag * (u_prev - d.u) - K @ dx
        if self.memory_size:
            u = u - d.K_i @ self.m
            self.m = self.leak * self.m + DT * d.C @ dx
            if hasattr(self, "memory_bounds"):
                self.m = np.clip(self.m, -self.memory_bounds, self.memory_bounds)
        return np.clip(physical_to_action(u, d.lo, d.hi, clip=False), -1.0, 1.0)


class Design:
    """Trim, ZOH model, gains and action-map slope at the test wind, built with scipy only."""

    def __init__(self, model, wind):
        self.model, self.wind = model, np.asarray(wind, dtype=float)
        self.lo, self.hi = model.action_low, model.action_high
        tr = trim_station_keeping(model, self.wind)
        self.x, self.u = tr.state, tr.action
        self.a = physical_to_action(self.u, self.lo, self.hi)
        self.A, self.B = linearize(model, self.x, self.u, self.wind)
        E = scipy.linalg.expm(np.block([[self.A, self.B], [np.zeros((7, 19))]]) * DT)
        self.Ad, self.Bd = E[:12, :12], E[:12, 12:]
        R = np.diag(1.0 / INPUT_SCALE ** 2)
        self.K = dlqr(self.Ad, self.Bd, np.diag(1.0 / STATE_SCALE ** 2), R)
        # integral of the position error: LQR on the augmented sampled model
        self.C = np.hstack([np.eye(3), np.zeros((3, 9))])
        Aa = np.block([[self.Ad, np.zeros((12, 3))], [DT * self.C, np.eye(3)]])
        Ba = np.vstack([self.Bd, np.zeros((3, 7))])
        Qa = np.diag(np.r_[1.0 / STATE_SCALE ** 2, 1.0 / np.array([5.0, 5.0, 2.0]) ** 2])
        Ka = dlqr(Aa, Ba, Qa, R)
        self.K_int, self.K_i = Ka[:, :12], Ka[:, 12:]
        # slope of the action map at a*: du/da (the engines' thrust goes with the square)
        s = (self.a + 1.0) / 2.0
        self.D = (self.hi - self.lo) / 2.0
        self.D[:2] = (self.hi - self.lo)[:2] * s[:2]

    def block(self, K, K_i=None, lag=LAG, leak=1.0):
        """The sampled closed loop on ``z = (x, a_prev[, m])`` written down from Ad, Bd."""
        Ad, Bd, D = self.Ad, self.Bd, self.D
        M = np.block([[Ad - Bd @ K, lag * Bd * D[None, :]], [-K / D[:, None], lag * np.eye(7)]])
        if K_i is None:
            return M
        return np.block([[M, np.vstack([-Bd @ K_i, -K_i / D[:, None]])],
                         [DT * self.C, np.zeros((3, 7)), leak * np.eye(3)]])


def dlqr(Ad, Bd, Q, R):
    P = scipy.linalg.solve_discrete_are(Ad, Bd, Q, R)
    return np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)


def log_poles(M):
    """``log(eig(M)) / dt``, computed here (not with the check's function)."""
    return np.log(np.linalg.eigvals(M).astype(complex)) / DT


def pole_errors(s_check, s_ref):
    """Distances of the best one-to-one pairing (imaginary parts modulo 2 pi / dt)."""
    d = np.asarray(s_check)[:, None] - np.asarray(s_ref)[None, :]
    band = 2 * math.pi / DT
    D = np.hypot(d.real, (d.imag + band / 2) % band - band / 2)
    r, c = linear_sum_assignment(D)
    return D[r, c]


def report_poles(entry):
    return np.array([complex(*p) for p in entry["poles"]])


@pytest.fixture(scope="module")
def design():
    return Design(AirshipModel(), WIND)


def heavy(h):
    return AirshipModel(AirshipModel().params.with_heaviness(h))


def linear_offset(d, model, K):
    """Steady offset of ``u = u* - K dx / (1 - lag)`` on ``model`` to first order:
    ``0 = f(x*, u*) + (A - B K / (1 - lag)) dx``."""
    A, B = linearize(model, d.x, d.u, d.wind)
    dx = -np.linalg.solve(A - B @ K / (1 - LAG), model.derivatives(d.x, d.u, d.wind))
    return dx[:3]


# ----------------------------------------------------------------------------- pole formula
@pytest.mark.parametrize("dt", [0.1, 0.05])
def test_discrete_poles_to_s_inverts_mu_equals_exp_s_dt(dt):
    nyq = math.pi / dt
    s = np.array([-0.3 + 2.0j, -0.3 - 2.0j, -1.5, -0.004 + 0.47j, -0.004 - 0.47j,
                  -2.0 + (nyq - 0.2) * 1j, -2.0 - (nyq - 0.2) * 1j, -25.0, -0.05 + 0.0j])
    np.testing.assert_allclose(discrete_poles_to_s(np.exp(s * dt), dt), s, rtol=1e-12,
                               atol=1e-12)
    # a negative real mu is on the band's edge, mu = 0 is a deadbeat pole
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no log(0) taken on the way
        out = discrete_poles_to_s(np.array([-0.5, 0.0]), dt)
    np.testing.assert_allclose(out[0], math.log(0.5) / dt + 1j * nyq, rtol=1e-12)
    assert out[1].real == -np.inf
    with pytest.raises(ValueError, match="dt must be"):
        discrete_poles_to_s([0.5], 0.0)


def test_the_reference_decoder_recovers_the_state_exactly(design):
    x = design.x + np.array([1.0, -2.0, 0.5, 0.05, -0.03, 0.1, 0.2, -0.1, 0.05, 0.01, 0.02,
                             -0.03])
    got = decode_state(observe64(x, (0, 0, 0), WIND, design.a), WIND)
    got[5] = (got[5] - x[5] + math.pi) % (2 * math.pi) - math.pi + x[5]
    np.testing.assert_allclose(got, x, rtol=0, atol=1e-12)


# ----------------------------------------------------------------------------- sampled loops
def test_sampled_loop_poles_are_those_of_the_zoh_block_matrix(design):
    """A linear policy (with a first-order lag on the command) at the trim: the check's 19
    poles are log(eig) of [[Ad - Bd K, lag Bd D], [-D^-1 K, lag I]]; the equilibrium is the
    trim, so both open loops are the trim's."""
    ref = log_poles(design.block(design.K))
    assert ref.real.max() < -0.2  # the reference loop is stable
    rep = check_policy(LinearPolicy(design, integrator=False), [CASE], settle_seconds=5)
    e = rep["cases"][0]["policy"]
    assert len(e["poles"]) == 19
    assert pole_errors(report_poles(e), ref).max() < POLE_TOL
    assert e["offset"] < 1e-9 and e["residual"] < 1e-10
    assert e["status"] == "pass", e["reasons"]
    held = report_poles(e["open_loop_held"])
    trim = report_poles(rep["cases"][0]["open_loop"])
    assert pole_errors(held, trim).max() < 1e-8
    np.testing.assert_allclose(sorted(trim, key=lambda c: (c.real, c.imag)),
                               sorted(np.linalg.eigvals(design.A),
                                      key=lambda c: (c.real, c.imag)), atol=1e-9)


@pytest.mark.parametrize("leak", [1.0, 0.9])
def test_integrator_poles_are_those_of_the_augmented_block_matrix(design, leak):
    """m_{k+1} = leak m_k + dt C (x_k - x*), u_k = ... - K_i m_k: 22 poles, the block matrix
    with the integrator rows [dt C, 0, leak I]; the memory is read and written through the
    policy's memory interface only. (The leaky one pins dg/dm, which is I for the pure one.)"""
    ref = log_poles(design.block(design.K_int, design.K_i, leak=leak))
    assert ref.real.max() < -0.15
    rep = check_policy(LinearPolicy(design, leak=leak), [CASE], settle_seconds=5)
    e = rep["cases"][0]["policy"]
    assert e["memory_size"] == 3 and len(e["poles"]) == 22
    assert pole_errors(report_poles(e), ref).max() < POLE_TOL
    assert e["status"] == "pass", e["reasons"]


def test_integral_action_removes_the_offset_of_a_heavy_airship(design):
    """3 % heavy (9 N): the integrator brings the airship back to the station; the same gains
    without it leave the offset the linearization predicts on that airship."""
    model = heavy(0.03)
    e = check_policy(LinearPolicy(design), [CASE], model=model,
                     settle_seconds=60)["cases"][0]["policy"]
    assert e["status"] == "pass", e["reasons"]
    assert e["residual"] < 1e-8
    assert e["offset"] < 1e-6
    assert e["equilibrium_memory"][2] > 1.0  # the integral holds the weight
    e0 = check_policy(LinearPolicy(design, integrator=False), [CASE], model=model,
                      settle_seconds=60)["cases"][0]["policy"]
    pred = linear_offset(design, model, design.K)
    assert e0["offset"] > 1.0  # 1.18 m, 1.08 m predicted
    # the pitch moves 10 deg here: the rest is the airship's curvature (next test)
    assert np.linalg.norm(np.array(e0["offset_ned"]) - pred) < 0.15 * np.linalg.norm(pred)


def test_memoryless_offset_matches_the_linear_prediction_to_first_order(design):
    """The error of the linear prediction is second order in the force error: 1 % of the
    offset at 0.1 % heaviness, three times that (3.2x) at 0.3 %."""
    err = []
    for h in (0.001, 0.003):
        model = heavy(h)
        e = check_policy(LinearPolicy(design, integrator=False), [CASE], model=model,
                         settle_seconds=60)["cases"][0]["policy"]
        pred = linear_offset(design, model, design.K)
        err.append(np.linalg.norm(np.array(e["offset_ned"]) - pred) / np.linalg.norm(pred))
    assert err[0] < 0.02
    assert 2.5 < err[1] / err[0] < 3.7


@pytest.mark.parametrize("heaviness, sign", [(0.03, 1.0), (-0.03, -1.0)])
def test_an_integrator_on_its_clamp_is_reported_saturated(design, heaviness, sign):
    """Anti-windup at +/-1.5 on the vertical integral (+/-3.0 needed on the 3 % heavy or light
    airship): the wind is reported saturated on either clamp, the horizontal integrals still
    remove their offsets."""
    pol = LinearPolicy(design, bounds=[10.0, 10.0, 1.5])
    e = check_policy(pol, [CASE], model=heavy(heaviness),
                     settle_seconds=60)["cases"][0]["policy"]
    assert e["status"] == "saturated"
    assert e["memory_saturated"] == ["int_D"]
    assert e["equilibrium_memory"][2] == pytest.approx(sign * 1.5, abs=1e-12)
    assert any("controller memory on its clamp" in r and "int_D" in r for r in e["reasons"])
    off = np.array(e["offset_ned"])
    assert np.hypot(off[0], off[1]) < 1e-6
    assert sign * off[2] > 0.1  # the heavy one sinks, the light one rises


class _FilteredLoop(ClosedLoop):
    """One plant-side state past the airship's: ``y_{k+1} = 0.5 y_k + 0.1 a_k[3]``, not
    observed. The loop stays block triangular: the check must add exactly ``log(0.5) / dt``."""

    def __init__(self, policy, model, wind_ned, dt=0.1, station=(0.0, 0.0, 0.0)):
        super().__init__(policy, model, wind_ned, dt, station, n_plant=13)

    def phi(self, x, a):
        return np.r_[super().phi(x[:12], a), 0.5 * x[12] + 0.1 * a[3]]

    def obs(self, x, a_prev):
        return super().obs(x[:12], a_prev)

    def plant_state(self, x_airship, u):
        a3 = physical_to_action(u, self.low, self.high)[3]
        return np.r_[x_airship, 0.2 * a3]


def test_a_plant_side_state_joins_the_plant_block(design):
    rep = check_policy(LinearPolicy(design, integrator=False), [CASE], settle_seconds=5,
                       loop_class=_FilteredLoop)
    e = rep["cases"][0]["policy"]
    ref = np.r_[log_poles(design.block(design.K)), math.log(0.5) / DT]
    assert len(e["poles"]) == 20
    assert pole_errors(report_poles(e), ref).max() < POLE_TOL
    assert len(e["equilibrium_state"]) == 13
    assert e["equilibrium_state"][12] == pytest.approx(0.2 * design.a[3], abs=1e-12)
    assert "plant" in [r["dof"] for r in e["modes"]]


def test_loop_arguments_are_checked(design):
    model = AirshipModel()
    with pytest.raises(ValueError, match="n_plant = 13 needs phi"):
        ClosedLoop(LinearPolicy(design), model, WIND, n_plant=13)
    with pytest.raises(ValueError, match="n_plant must be"):
        ClosedLoop(LinearPolicy(design), model, WIND, n_plant=5)
    bad = LinearPolicy(design)
    bad.memory_size = -1
    with pytest.raises(ValueError, match="memory_size must be"):
        ClosedLoop(bad, model, WIND)
    bad = LinearPolicy(design)
    bad.memory_bounds = np.ones(2)
    with pytest.raises(ValueError, match="memory_bounds must have shape"):
        ClosedLoop(bad, model, WIND)
    with pytest.raises(ValueError, match="model must be an AirshipModel"):
        check_policy(LinearPolicy(design), [CASE], model="heavy")
    with pytest.raises(ValueError, match="z must have shape"):
        ClosedLoop(LinearPolicy(design), model, WIND).step(np.zeros(19))


# ----------------------------------------------------------------------------- mode names
def test_participation_falls_back_to_the_right_vector_only_below_an_overlap_of_1e_14():
    """``[[0, 1], [e, 0]]`` has the poles ``+/-sqrt(e)``, right vectors ``(1, +/-sqrt(e))``
    and left ones ``(+/-sqrt(e), 1)``: each state takes half of each mode for every ``e > 0``,
    and the products of the unit vectors sum to ``2 sqrt(e) / (1 + e)``. Where that overlap
    is below 1e-14 (``e = 1e-29``: 6.3e-15; the Jordan block ``e = 0``), left and right are
    numerically orthogonal and the shares are the right vector's squares (the first state's
    alone); at ``e = 4e-29`` (1.26e-14) the products still count."""
    for e, share in ((1e-20, 0.5), (4e-29, 0.5), (1e-29, 1.0), (0.0, 1.0)):
        mu, V, P = participation(np.array([[0.0, 1.0], [e, 0.0]]))
        np.testing.assert_allclose(np.sort(mu.real), [-math.sqrt(e), math.sqrt(e)], atol=1e-20)
        np.testing.assert_allclose(P, [[share, share], [1.0 - share, 1.0 - share]],
                                   atol=1e-12, err_msg=str(e))


def test_participation_factors_of_a_triangular_matrix_are_its_diagonal():
    """Upper triangular: mode i lives in state i alone (its left eigenvector has no entry
    before i, its right one none after), however strong the coupling. A strong coupling of
    the pitch angle into the north position makes the right eigenvector of the pitch pole
    mostly position; the participation factors still name it pitch."""
    rng = np.random.default_rng(0)
    n = 19
    M = np.triu(rng.normal(size=(n, n)), 1) + np.diag(np.linspace(-3.0, -0.1, n))
    M[0, 4] = 200.0
    mu, V, P = participation(M)
    order = np.argsort(mu.real)
    np.testing.assert_allclose(P[:, order], np.eye(n), atol=1e-9)
    k = int(np.argmin(np.abs(mu - M[4, 4])))
    assert np.argmax(np.abs(V[:, k])) == 0  # the right eigenvector points along N
    from agents.closed_loop.check import _mode_rows

    loop_groups = ClosedLoop(ConstantPolicy(np.zeros(7)), AirshipModel(), WIND).state_groups()
    rows = _mode_rows(mu, P, loop_groups)
    assert rows[k]["dof"] == "pitch"
    assert [rows[int(np.argmin(np.abs(mu - M[i, i])))]["dof"] for i in (12, 18)] \
        == ["actuator memory", "actuator memory"]
    # symmetric: left = right, p_ki = v_ki^2
    S = M + M.T
    mu, V, P = participation(S)
    np.testing.assert_allclose(P, V.real ** 2, atol=1e-12)


def test_the_loop_flies_the_policy_s_action_clipped_to_the_action_space():
    """``controller``: whatever the policy asks, the loop applies it clipped to [-1, 1], as
    the env does (SB3's policies can ask for more)."""
    asked = np.array([-1.5, 2.0, -0.3, 1.0, -1.0, 0.7, -3.0])

    class Unclipped:  # a policy that does not clip its own output
        name = "unclipped"

        def act(self, obs):
            return asked.copy()

    loop = ClosedLoop(Unclipped(), AirshipModel(), WIND)
    a, m = loop.controller(np.zeros(21))
    np.testing.assert_array_equal(a, [-1.0, 1.0, -0.3, 1.0, -1.0, 0.7, -1.0])
    assert m.shape == (0,)


def test_a_mode_is_named_after_the_airship_from_a_tenth_of_its_participation():
    """``MIN_AIRSHIP_SHARE`` = 0.1: a mode carried 12 % (or exactly 10 %) by the pitch and the
    rest by an actuator's memory is a pitch mode; at 8 % it is the actuator's."""
    from agents.closed_loop.check import MIN_AIRSHIP_SHARE, _mode_rows

    assert MIN_AIRSHIP_SHARE == 0.1
    s = np.array([-1.0 + 1.0j, -2.0, -3.0])
    share = np.array([0.12, 0.08, 0.1])
    P = np.vstack([share, 1.0 - share])
    rows = _mode_rows(s, P, ["pitch", "actuator memory"])
    assert [r["dof"] for r in rows] == ["pitch", "actuator memory", "pitch"]
    assert rows[0]["participation"] == {"pitch": 0.12, "actuator memory": 0.88}
    assert rows[0]["zeta"] == pytest.approx(math.sqrt(0.5), rel=1e-12)
    assert rows[0]["oscillatory"] and not rows[1]["oscillatory"]
    # a pair counts as oscillatory from an imaginary part of 1e-6 rad/s: below it, a real
    # pole with rounding in it
    rows = _mode_rows(np.array([-1.0 + 1.5e-6j, -1.0 + 0.5e-6j]), np.ones((1, 2)), ["pitch"])
    assert [r["oscillatory"] for r in rows] == [True, False]


def test_a_clipped_observation_entry_has_no_say_in_the_policy_jacobian():
    """The normalizer clips at ``clip_obs``: an entry beyond it does not move the network's
    input, so its column of ``dpi/do`` is exactly zero; every other column is the network's
    autograd Jacobian times the normalizer's scale ``1 / sqrt(var + eps)``."""
    import torch
    from stable_baselines3 import PPO

    from agents.controllers.ppo.policy import PPOPolicy
    from airship_gym.envs.station_keeping import StationKeepingEnv

    model = PPO("MlpPolicy", StationKeepingEnv(), n_steps=64, batch_size=64, device="cpu",
                seed=0)
    var = np.full(21, 4.0)
    pol = PPOPolicy(model, np.zeros(21), var, clip_obs=5.0, epsilon=0.0)
    o = np.full(21, 0.3)
    o[0], o[4] = 12.0, -11.0  # 6 and 5.5 in normalized units: beyond the clip
    J = pol.jacobians(o)[0]
    assert J.shape == (7, 21) and np.isfinite(J).all()
    np.testing.assert_array_equal(J[:, [0, 4]], 0.0)
    zt = torch.as_tensor(pol.normalize(o)).reshape(1, -1)
    Jm = torch.autograd.functional.jacobian(lambda t: pol.torch_mean(t)[0], zt)
    Jm = Jm.reshape(7, 21).double().numpy()
    keep = [j for j in range(21) if j not in (0, 4)]
    np.testing.assert_allclose(J[:, keep], 0.5 * Jm[:, keep], rtol=1e-12, atol=0)
    assert np.abs(J[:, keep]).max() > 1e-3


def test_an_output_beyond_its_bound_has_no_row_in_the_policy_jacobian():
    """The loop clips the action to [-1, 1]: an output the network puts at 1.5 or -1.5 (its
    bias; the initial weights are 0.01 of a unit gain, so it stays beyond) does not move,
    so its row of ``dpi/do`` is exactly zero; the other rows are the autograd Jacobian."""
    import torch
    from stable_baselines3 import PPO

    from agents.controllers.ppo.policy import PPOPolicy
    from airship_gym.envs.station_keeping import StationKeepingEnv

    model = PPO("MlpPolicy", StationKeepingEnv(), n_steps=64, batch_size=64, device="cpu",
                seed=0)
    with torch.no_grad():
        model.policy.action_net.bias[2] = 1.5
        model.policy.action_net.bias[5] = -1.5
    pol = PPOPolicy(model, np.zeros(21), np.ones(21), clip_obs=10.0, epsilon=0.0)
    o = np.full(21, 0.3)
    raw = pol.torch_mean(torch.as_tensor(pol.normalize(o)).reshape(1, -1))[0].detach()
    assert 1.0 < raw[2] < 2.0 and -2.0 < raw[5] < -1.0
    J = pol.jacobians(o)[0]
    np.testing.assert_array_equal(J[[2, 5], :], 0.0)
    zt = torch.as_tensor(pol.normalize(o)).reshape(1, -1)
    Jm = torch.autograd.functional.jacobian(lambda t: pol.torch_mean(t)[0], zt)
    Jm = Jm.reshape(7, 21).double().numpy()
    keep = [0, 1, 3, 4, 6]
    np.testing.assert_allclose(J[keep], Jm[keep], rtol=1e-12, atol=0)
    assert np.abs(J[keep]).max() > 1e-4


def test_participation_factors_of_any_matrix_are_each_mode_s_shares():
    """A dense non-normal matrix: ``p_ki = |w_ki v_ki| / sum_k |w_ki v_ki|``, each mode's
    column sums to 1 (its rows do not), from scipy's left and right eigenvectors."""
    M = np.random.default_rng(3).normal(size=(6, 6)) + np.diag([0.0, 3.0, 0.0, -2.0, 5.0, 1.0])
    mu, V, P = participation(M)
    _, W, Vr = scipy.linalg.eig(M, left=True, right=True)
    raw = np.abs(W) * np.abs(Vr)
    np.testing.assert_allclose(P, raw / raw.sum(axis=0), rtol=1e-12)
    np.testing.assert_allclose(P.sum(axis=0), 1.0, rtol=1e-12)
    assert np.abs(P.sum(axis=1) - 1.0).max() > 0.05


def _row(dof, zeta, s=(-0.1, 1.0)):
    return {"dof": dof, "zeta": zeta, "s": list(s), "participation": {dof: 1.0}}


def test_a_criterion_that_cannot_be_evaluated_fails_with_its_reason():
    held = [_row("pitch", 0.2), _row("roll", 0.1)]
    trim = [_row("pitch", 0.4), _row("roll", 0.1)]
    c = damping_criterion("pitch", [_row("roll", 0.5), _row("heave", 0.9)], held, trim)
    assert c["passed"] is False
    assert "pitch damping cannot be evaluated: no closed-loop mode" in c["reason"]
    c = damping_criterion("pitch", [_row("pitch", 0.3)], [_row("roll", 0.1)], trim)
    assert c["passed"] is False and "no open-loop (equilibrium, command held)" in c["reason"]
    # judged against the open loop held at the equilibrium; the trim's is reported beside it
    c = damping_criterion("pitch", [_row("pitch", 0.3), _row("pitch", 0.9)], held, trim)
    assert c["passed"] is True and c["passed_against_trim"] is False
    assert c["closed_loop_mode"]["zeta"] == 0.3 and c["open_loop_mode"]["zeta"] == 0.2
    c = damping_criterion("pitch", [_row("pitch", 0.15)], held, trim)
    assert c["passed"] is False and "0.150 not above open loop 0.200" in c["reason"]


# ----------------------------------------------------------------------------- LQR, edge cases
@pytest.fixture(scope="module")
def lqr_3ms(lqr):
    return check_policy(lqr, [WindCase(3.0, "headwind", (-3.0, 0.0, 0.0))], settle_seconds=100)


def test_closed_loop_linearization_predicts_the_nonlinear_loop(lqr_3ms):
    rep = lqr_3ms
    e = rep["cases"][0]["policy"]
    assert e["status"] == "pass"
    assert e["residual"] < 1e-8
    assert e["linearization_rms_error"] < 0.05
    # the error is the nonlinearity's: a tenth of the perturbation, about a tenth of the error
    assert e["linearization_rms_error_tenth"] < 0.2 * e["linearization_rms_error"]
    assert e["max_real"] < 0
    assert rep["cases"][0]["open_loop"]["trim_saturated"] == []
    # settled after 100 s: the state moved by less than a micro-unit over the last second, at
    # an equilibrium that is not the zero state (pitched 2.4 deg at the station)
    assert e["drift_last_second"] < 1e-6
    assert np.asarray(e["equilibrium_state"])[4] == pytest.approx(0.0419, abs=1e-3)


def test_the_summary_table_gives_the_criteria_margins_and_the_former_rule(lqr_3ms):
    """The row of the LQR at 3 m/s: the status by the pass rule, the slowest mode's real part
    and the least damped oscillation (the values its two criteria judged), the gain and delay
    margins, and the former rule's verdict with its pitch and roll comparisons (closed-loop
    mode against the open loop held at the equilibrium; the two differ: pitch 0.84 rad/s,
    roll 2.2 rad/s), then the offset, residual and linearization error. (The former rule was
    the pass rule until the modal minima replaced it; its cells are information now.)"""
    from agents.closed_loop.report import TABLE_COLUMNS, summary_table

    p = lqr_3ms["cases"][0]["policy"]
    crit = {c["name"]: c for c in p["criteria"]}
    old = {c["name"]: c for c in p["old_rule"]["criteria"]}

    def cell(c):
        cm, om = c["closed_loop_mode"], c["open_loop_mode"]
        return (f"{cm['zeta']:.3f} ({cm['s'][0]:.2f}{cm['s'][1]:+.2f}j) vs {om['zeta']:.3f}"
                + ("" if c["passed"] else " FAIL"))

    pitch, roll = old["pitch damping"], old["roll damping"]
    assert abs(pitch["closed_loop_mode"]["s"][1]) == pytest.approx(0.84, abs=0.05)
    assert abs(roll["closed_loop_mode"]["s"][1]) == pytest.approx(2.23, abs=0.05)
    # the criteria's values are the slowest pole and the least damped oscillation
    osc = [r for r in p["modes"] if r["oscillatory"]]
    assert crit["decay"]["value"] == p["max_real"] < -0.01
    assert crit["damping"]["value"] == min(r["zeta"] for r in osc) == p["min_zeta_oscillatory"]
    dm = crit["delay margin"]["margin"]
    gm = crit["gain margin"]["margin"]
    assert gm is p["gain_margin"] and dm is p["delay_margin"]
    lines = summary_table(lqr_3ms).splitlines()
    cells = [c.strip() for c in lines[2].strip("|").split("|")]
    assert len(cells) == len(TABLE_COLUMNS) == len(lines[0].strip("|").split("|")) == 16
    assert cells[:2] == ["headwind 3 m/s", "pass"]
    assert cells[2] == f"{p['max_real']:.3f} ({crit['decay']['mode']['dof']})"
    m = crit["damping"]["mode"]
    assert cells[3] == f"{m['zeta']:.3f} ({m['dof']}, {abs(m['s'][1]):.2f} rad/s)"
    assert cells[4] == f"{gm['low']:.2f} - " + (f">= {gm['high']:g}" if gm["high_at_scan_limit"]
                                                 else f"{gm['high']:.2f}")
    assert cells[5] == ("yes" if gm["covers_required"] else "no")
    assert cells[6] == f"{dm['steps']} ({dm['seconds']:.1f} s)"
    assert cells[7] == p["old_rule"]["status"] == "pass"
    assert cells[8] == cell(pitch) and cells[9] == cell(roll) and cells[8] != cells[9]
    assert cells[10] == f"{p['offset']:.2f}" and cells[11] == f"{p['residual']:.1e}"
    assert cells[14] == p["meaning"] and p["meaning"].startswith("stable and damped")
    assert lines[-3] == ("1 pass (1 of them with 6 dB of gain margin), 0 fail, 0 saturated, 0 "
                         "without equilibrium, of 1 winds; the old rule passed 1.")


def test_closed_loop_is_the_same_for_every_wind_direction(lqr):
    """The observation is yaw-symmetric: rotating the wind rotates the equilibrium only."""
    cases = [c for c in default_sweep(4.0, 4.0) if c.speed > 0]
    assert len(cases) == 3  # 4 m/s from each direction (an empty sweep would pass below)
    rep = check_policy(lqr, cases, settle_seconds=100)
    poles = [np.sort_complex(np.array([complex(*p) for p in e["policy"]["poles"]]))
             for e in rep["cases"]]
    for p in poles[1:]:
        np.testing.assert_allclose(p, poles[0], atol=1e-5)


class _ChatteringVectoring:
    """Engines off, surfaces centred, and the vectoring flipping: +0.5 after a negative
    command, -0.5 after a non-negative one. ``a = -0.5 sign(a)`` has no solution, so the loop
    has no equilibrium, the vectoring swings by exactly +/-0.5 and nothing else moves."""

    def __init__(self):
        self.base = ConstantPolicy([-1, -1, 0, 0, 0, 0, 0])

    def act(self, obs):
        a = np.array(self.base.act(obs), dtype=np.float64)
        a[..., 2] = np.where(np.asarray(obs)[..., I_PREV + 2] < 0, 0.5, -0.5)
        return a


def test_a_loop_that_keeps_moving_is_reported_with_its_command_swing():
    rep = check_policy(_ChatteringVectoring(), [WindCase(3.0, "headwind", (-3.0, 0.0, 0.0))],
                       settle_seconds=120)  # the swing is measured over the last 100 s
    e = rep["cases"][0]["policy"]
    assert e["status"] == "no equilibrium"
    assert e["residual"] > 0.1
    np.testing.assert_allclose(e["settle_action_amplitude"][2], 0.5, rtol=0, atol=1e-9)
    assert [e["settle_action_amplitude"][k] for k in (0, 1, 3, 4, 5, 6)] == [0.0] * 6
    # the command flips every step: one upward crossing of its mean every 0.2 s
    assert e["settle_period"] == pytest.approx(0.2, abs=1e-12)
    assert any("swinging by up to +/-0.500 (vectoring), period 0.2 s" in r for r in e["reasons"])
    assert e["gain_margin"] is None and e["delay_margin"] is None  # no equilibrium to scale


class _RawCommand:
    """A constant command that can be beyond the bounds; ``act`` clips it, ``act_unclipped``
    tells the check how far beyond it is."""

    name = "raw"

    def __init__(self, raw):
        self.raw = np.array(raw, dtype=np.float64)

    def act_unclipped(self, obs):
        obs = np.asarray(obs)
        return self.raw.copy() if obs.ndim == 1 else np.tile(self.raw, (obs.shape[0], 1))

    def act(self, obs):
        return np.clip(self.act_unclipped(obs), -1.0, 1.0)


def test_a_bound_held_with_margin_is_told_from_one_at_its_edge():
    """Engines commanded off in calm air (the nominal airship hovers on its buoyancy): the
    port engine 0.5 beyond its bound is held with margin (the clip is locally constant); the
    starboard one 0.005 beyond is within EDGE (0.01) of it, where the loop is not
    differentiable, and so is a command of unknown size (a policy without act_unclipped)."""
    calm = [WindCase(0.0, "calm", (0.0, 0.0, 0.0))]
    both = ["thrust_starboard", "thrust_port"]
    e = check_policy(_RawCommand([-1.005, -1.5, 0, 0, 0, 0, 0]), calm,
                     settle_seconds=20)["cases"][0]["policy"]
    assert e["residual"] == 0.0 and e["saturated"] == both
    assert e["saturated_at_edge"] == ["thrust_starboard"] and e["status"] == "saturated"
    assert "held on a bound with margin (locally constant, the linearization holds): " \
        "thrust_port" in e["reasons"]
    assert "actuator(s) at the edge of a bound at the equilibrium: thrust_starboard (the " \
        "linearization says nothing)" in e["reasons"]
    e = check_policy(_RawCommand([-1.5, -1.5, 0, 0, 0, 0, 0]), calm,
                     settle_seconds=20)["cases"][0]["policy"]
    assert e["saturated"] == both and e["saturated_at_edge"] == [] and e["status"] == "fail"
    e = check_policy(ConstantPolicy([-1, -1, 0, 0, 0, 0, 0]), calm,
                     settle_seconds=20)["cases"][0]["policy"]
    assert e["saturated"] == both and e["saturated_at_edge"] == both


def test_a_wind_without_a_trim_is_reported_not_raised():
    """20 m/s is beyond the AS800's envelope (14.8 m/s head-on): no open-loop trim, the loop
    is flown from the station and found blown away."""
    rep = check_policy(ConstantPolicy([-1, -1, 0, 0, 0, 0, 0]),
                       [WindCase(20.0, "headwind", (-20.0, 0.0, 0.0))], settle_seconds=5)
    e = rep["cases"][0]
    assert "beyond the envelope" in e["open_loop"]["trim_error"]
    assert e["open_loop"]["poles"] == [] and e["open_loop"]["controllable_rank"] is None
    assert e["policy"]["status"] == "no equilibrium"
    assert any(r.startswith("no open-loop station-keeping trim") for r in e["policy"]["reasons"])
    # the loop starts nose into the wind: heading 0 for a wind from the north, 90 deg for
    # one from the east, at the station, level, at rest
    for wind, psi in (((-20.0, 0.0, 0.0), 0.0), ((0.0, -20.0, 0.0), math.pi / 2),
                      ((0.0, 20.0, 1.0), -math.pi / 2)):
        e = check_policy(ConstantPolicy([-1, -1, 0, 0, 0, 0, 0]), [WindCase(20.0, "x", wind)],
                         settle_seconds=1)["cases"][0]["open_loop"]
        assert "trim_error" in e and e["trim_state"] == [0.0] * 5 + [psi] + [0.0] * 6


def test_calm_air_reports_saturation_and_the_heading_symmetry(lqr):
    rep = check_policy(lqr, [WindCase(0.0, "calm", (0.0, 0.0, 0.0))], settle_seconds=50)
    e = rep["cases"][0]["policy"]
    assert e["status"] == "saturated"
    assert "thrust_starboard" in e["saturated"]
    assert e["symmetry_poles"] == 1
    assert rep["cases"][0]["open_loop"]["controllable_rank"] == 10
    assert any("controllable rank 10 of 12" in r for r in e["reasons"])


def test_torch_runs_on_one_thread_during_the_check_and_is_restored():
    torch = pytest.importorskip("torch")

    class Recorder(ConstantPolicy):
        def act(self, obs):
            seen.add(torch.get_num_threads())
            return super().act(obs)

    seen: set = set()
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        check_policy(Recorder([-1, -1, 0, 0, 0, 0, 0]), [CASE], settle_seconds=1)
        assert seen == {1}
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)


def test_the_heading_symmetry_direction_turns_the_scene_about_the_station():
    """The calm-air symmetry direction is the tangent of turning the whole scene about the
    vertical through the station: a small finite turn by ``d`` (the position about the
    station by the rotation matrix, the heading by ``+d``) divided by its norm, with the
    station away from the origin so that the station's coordinates count."""
    from agents.closed_loop.check import _rotation_generator

    rng = np.random.default_rng(3)
    station = np.array([3.0, -2.0, 1.0])
    z = rng.normal(size=30)
    z[:3] = (5.0, 1.0, -4.0)
    d = 1e-6
    turned = z.copy()
    dn, de = z[0] - station[0], z[1] - station[1]
    turned[0] = station[0] + math.cos(d) * dn - math.sin(d) * de
    turned[1] = station[1] + math.sin(d) * dn + math.cos(d) * de
    turned[5] += d
    t = (turned - z) / np.linalg.norm(turned - z)
    np.testing.assert_allclose(_rotation_generator(z, station), t, atol=1e-6)
    # (dN, dE) = (2, 3): the tangent (-3, 2, heading 1) / sqrt(14)
    np.testing.assert_allclose(_rotation_generator(z, station)[[0, 1, 5]],
                               np.array([-3.0, 2.0, 1.0]) / math.sqrt(14.0), atol=1e-12)


def test_pole_map_draws_the_window_and_counts_the_poles_outside(tmp_path, monkeypatch):
    """Window Re s in [-2, 0.8], 0 <= Im s <= 3.2: of the upper-half-plane poles -0.5 + 1j
    (drawn), -3 + 0.5j (left of it) and 0.2 + 4j (above it), two are counted off view; the
    lower half plane is neither drawn nor counted."""
    import matplotlib.pyplot as plt

    from agents.closed_loop.report import plot_pole_maps

    poles = [[-0.5, 1.0], [-3.0, 0.5], [0.2, 4.0], [-0.1, -1.0]]
    slow = [[-0.4, 2.0]]  # a second wind, half the speed: drawn in the middle of the colormap
    report = {"policy": "pi", "cases": [{"direction": "headwind", "speed": 2.0,
                                          "open_loop": {"poles": poles},
                                          "policy": {"poles": poles}},
                                         {"direction": "headwind", "speed": 1.0,
                                          "open_loop": {"poles": slow},
                                          "policy": {"poles": slow}}]}
    figs = []
    monkeypatch.setattr(plt, "close", lambda fig=None: figs.append(fig))
    plot_pole_maps(report, tmp_path / "map.png")
    assert (tmp_path / "map.png").stat().st_size > 0
    axes = [a for a in figs[0].axes if a.get_title()]
    assert [a.get_title() for a in axes] == ["open loop (trim), headwind [2 off view]",
                                              "pi, headwind [2 off view]"]
    viridis = plt.get_cmap("viridis")
    for a in axes:
        drawn = np.concatenate([c.get_offsets() for c in a.collections])
        np.testing.assert_array_equal(drawn, [[-0.5, 1.0], [-0.4, 2.0]])
        # each wind's poles in the colour of its speed over the fastest (2 m/s)
        colours = [c.get_facecolor()[0] if len(c.get_facecolor()) else c.get_edgecolor()[0]
                   for c in a.collections]
        np.testing.assert_allclose(colours[0], viridis(1.0), atol=1e-12)
        np.testing.assert_allclose(colours[1], viridis(0.5), atol=1e-12)
        # the stability boundary Re s = 0: one thin black line, under the markers' strokes
        # (1.2), so that a pole on it stays visible; the window as documented
        assert len(a.lines) == 1
        line = a.lines[0]
        np.testing.assert_array_equal(line.get_xdata(), [0, 0])
        assert line.get_color() == "k" and line.get_linewidth() == 0.7
        assert a.get_xlim() == (-2.0, 0.8) and a.get_ylim() == (-0.1, 3.2)


def test_the_check_settles_for_300_s_by_default_in_the_library_and_the_script(design, monkeypatch,
                                                                              tmp_path):
    """The loop is simulated 300 s from the trim before its equilibrium is polished (the
    documented settling time): ``check_policy``'s default, in its report, and the default of
    ``scripts/closed_loop.py --settle``."""

    from agents.closed_loop.loop import SETTLE_SECONDS

    rep = check_policy(LinearPolicy(design, integrator=False), [CASE])
    assert rep["settle_seconds"] == SETTLE_SECONDS == 300.0
    assert rep["cases"][0]["policy"]["status"] == "pass"

    script = load_script("closed_loop")
    asked = {}

    class Asked(Exception):
        pass

    def spy(policy, cases, **kwargs):
        asked.update(kwargs)
        raise Asked

    monkeypatch.setattr(script, "load_policy", lambda name, **kw: LinearPolicy(design))
    monkeypatch.setattr(script, "check_policy", spy)
    with pytest.raises(Asked):
        script.main(["--policy", "linear", "--no-lqr", "--out", str(tmp_path / "out")])
    assert asked["settle_seconds"] == 300.0


def test_the_linearization_is_checked_with_1_deg_of_pitch_and_0_1_m_s_of_sway():
    """The reported check of the Jacobian: the loop's nonlinear response to 1 deg of pitch
    with 0.1 m/s of sway (and to a tenth of that) against ``M^k dz``, RMS over the plant
    states relative to the linear prediction, recomputed here from the report's equilibrium
    and Jacobian (a loop held at its trim by a constant command)."""
    from agents.closed_loop.check import analyse_loop

    model = AirshipModel()
    tr = trim_station_keeping(model, WIND)
    pol = ConstantPolicy(physical_to_action(tr.action, model.action_low, model.action_high))
    loop = ClosedLoop(pol, model, WIND)
    rep = analyse_loop(loop, loop.initial_state(tr.state, tr.action), settle_seconds=10.0,
                       verify_seconds=20.0)
    z, M = rep["z"], rep["M"]
    errs = []
    for pitch, sway in ((math.radians(1.0), 0.1), (math.radians(0.1), 0.01)):
        dz = np.zeros(loop.n)
        dz[4], dz[7] = pitch, sway
        nonlin = loop.simulate(z + dz, 200) - z
        lin = [dz]
        for _ in range(200):
            lin.append(M @ lin[-1])
        lin = np.array(lin)[:, :12]
        errs.append(np.sqrt(np.mean((nonlin[:, :12] - lin) ** 2)) / np.sqrt(np.mean(lin ** 2)))
    assert rep["linearization_rms_error"] == pytest.approx(errs[0], rel=1e-9)
    assert rep["linearization_rms_error_tenth"] == pytest.approx(errs[1], rel=1e-9)
