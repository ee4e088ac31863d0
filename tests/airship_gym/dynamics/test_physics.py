"""Physics of Eq. 23 checked against numbers derivable by hand or from the paper."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from airship_gym import AirshipModel, AirshipParams, ConstantWind, Simulator
from airship_gym.analysis import hover_pendulum_frequencies, linearize
from airship_gym.dynamics import core
from airship_gym.dynamics.layout import I_MBA
from tests.helpers import (
    MIRROR_STATE,
    MIRROR_WIND,
    closest,
    integrate_reference,
    mirror_action,
)

P0 = AirshipParams.as800()
U0 = np.zeros(7)


def state(pos=(0, 0, 0), att=(0, 0, 0), V=(0, 0, 0), w=(0, 0, 0)):
    return np.array([*pos, *att, *V, *w], dtype=float)


# ----------------------------------------------------------------------------- parameters
def test_lamb_factors_match_lambs_table():
    from airship_gym import lamb_factors

    np.testing.assert_allclose(lamb_factors(4.0), (0.0816, 0.8598, 0.6079), atol=1e-4)
    np.testing.assert_allclose(lamb_factors(6.0), (0.045, 0.917, 0.762), atol=1e-3)
    assert P0.fineness == pytest.approx(4.0)
    np.testing.assert_allclose(np.diag(P0.M_v), np.array([P0.k1, P0.k2, P0.k2]) * 29.4,
                               rtol=1e-14)
    np.testing.assert_allclose(np.diag(P0.M_v), [2.40, 25.3, 25.3], atol=0.03)


def test_default_pendulum_frequencies_are_those_of_the_design_note():
    w_theta, w_phi = hover_pendulum_frequencies(P0)
    assert w_theta == pytest.approx(0.964, abs=5e-4)
    assert w_phi == pytest.approx(2.214, abs=1e-3)  # 2.2134 with g = 9.80665


# ----------------------------------------------------------------------------- equilibria
@pytest.mark.parametrize("formulation", ["kirchhoff", "paper"])
def test_neutral_level_airship_at_rest_has_exactly_zero_derivative(formulation):
    model = AirshipModel(P0, formulation=formulation, aerodynamics=True)
    xdot = model.derivatives(state(pos=(3, -2, -50), att=(0, 0, 1.2)), U0, (0, 0, 0))
    assert np.all(xdot == 0.0)


@pytest.mark.parametrize("formulation", ["kirchhoff", "paper"])
def test_pure_air_volume_is_carried_by_any_wind_at_any_attitude(formulation):
    """Eq. 32: with m = m_B and OC = 0, V = V_w, omega = 0 is an equilibrium."""
    p = P0.replace(a_z=0.0, a_x=0.0)
    model = AirshipModel(p, formulation=formulation, aerodynamics=True)
    rng = np.random.default_rng(0)
    for _ in range(10):
        att = rng.uniform(-1.2, 1.2, 3)
        wind = rng.uniform(-6, 6, 3)
        S = np.array(core.dcm_ned_to_body(*att)).reshape(3, 3)
        x = state(att=att, V=S @ wind)
        xdot = model.derivatives(x, U0, wind)
        np.testing.assert_allclose(xdot[3:], 0.0, atol=1e-12)
        np.testing.assert_allclose(xdot[:3], wind, atol=1e-12)  # drifts with the air


# ----------------------------------------------------------------------------- hover poles
def test_hover_poles_are_the_exact_pendulums_and_zeros():
    model = AirshipModel(P0, formulation="kirchhoff", aerodynamics=False)
    A, _ = linearize(model, state(), U0, (0, 0, 0))
    eig = np.linalg.eigvals(A)
    w_theta, w_phi = hover_pendulum_frequencies(P0)
    osc = eig[np.abs(eig.imag) > 1e-3]
    assert len(osc) == 4
    assert np.all(np.abs(osc.real) < 1e-9)
    freqs = np.sort(np.abs(osc.imag))
    np.testing.assert_allclose(freqs, [w_theta, w_theta, w_phi, w_phi], rtol=1e-6)
    rest = eig[np.abs(eig.imag) <= 1e-3]
    assert len(rest) == 8
    np.testing.assert_allclose(np.abs(rest), 0.0, atol=1e-6)


@pytest.mark.parametrize("w_w", [1.0, 2.0])
def test_paper_formulation_reproduces_eq55_in_vertical_wind(w_w):
    """Hover in a vertical wind: pitch roots of s^2 - n_qq m a_z w_w s + n_qq m g a_z."""
    p = P0
    model = AirshipModel(p, formulation="paper", aerodynamics=False)
    wind = np.array([0.0, 0.0, w_w])
    x0 = state(V=wind)  # airspeed zero, drifting with the wind
    A, _ = linearize(model, x0, U0, wind)
    a = p.M_v[0, 0]
    n_qq = 1.0 / (p.J_y + p.J_v[1, 1] - (p.m * p.a_z) ** 2 / (p.m + a))
    roots = np.roots([1.0, -n_qq * p.m * p.a_z * w_w, n_qq * p.m * p.g * p.a_z])
    assert roots.real.min() > 0  # the printed torque makes hover pitch unstable
    eig = np.linalg.eigvals(A)
    for s in roots:
        assert closest(eig, s) < 1e-6 * abs(s)
    # the Kirchhoff formulation keeps the still-air pendulum
    A_k, _ = linearize(AirshipModel(p, aerodynamics=False), x0, U0, wind)
    w_theta, _ = hover_pendulum_frequencies(p)
    assert closest(np.linalg.eigvals(A_k), 1j * w_theta) < 1e-6


# ----------------------------------------------------------------------------- conservation
def _tumble(model, x0, t_final, wind=(0.0, 0.0, 0.0), action=U0, tol=1e-12):
    wind = np.asarray(wind, dtype=float)
    sol = solve_ivp(lambda t, y: model.derivatives(y, action, wind), (0, t_final), x0,
                    method="DOP853", rtol=tol, atol=tol, dense_output=True)
    assert sol.success
    return sol


TUMBLE0 = state(att=(0.3, 0.2, 0.5), V=(2.0, 0.5, -0.3), w=(0.25, 0.15, 0.3))


def _relative_energy_drift(model, sol):
    p = model.params
    # Energy above the rest state (hanging straight, at rest): E - E_min > 0.
    e_min = -p.m * p.g * p.a_z
    e = np.array([model.energy(y) for y in sol.y.T])
    assert np.max(np.abs(sol.y[4])) < math.radians(80)  # away from the Euler singularity
    return np.max(np.abs(e - e[0])) / (e[0] - e_min)


@pytest.mark.parametrize("formulation", ["kirchhoff", "paper"])
def test_model_is_mirror_symmetric_about_its_xz_plane(formulation):
    # Hull, X tail, engines at +/-y_e and the tail motor on the axis: reflecting the state,
    # the wind and the action reflects the derivative, at any state (round-off only).
    m = AirshipModel(formulation=formulation)
    rng = np.random.default_rng(5)
    for _ in range(50):
        x = rng.normal(size=12)
        u = np.concatenate([rng.uniform(0, 25, 2), rng.uniform(-1.5, 1.5, 1),
                            rng.uniform(-0.4, 0.4, 3), rng.uniform(-5, 5, 1)])
        w = 3.0 * rng.normal(size=3)
        f = m.derivatives(x, u, w)
        f_m = m.derivatives(MIRROR_STATE * x, mirror_action(u), MIRROR_WIND * w)
        np.testing.assert_allclose(f_m, MIRROR_STATE * f, rtol=0, atol=1e-12 * (1 + abs(f).max()))
    # and not trivially so: without swapping the engines (differential thrust yaws and rolls
    # the other way) the reflection fails
    u_wrong = mirror_action(u)[[1, 0, 2, 3, 4, 5, 6]]
    f_m = m.derivatives(MIRROR_STATE * x, u_wrong, MIRROR_WIND * w)
    assert np.abs(f_m - MIRROR_STATE * f).max() > 1e-3


def test_kirchhoff_conserves_energy_in_free_tumbling():
    model = AirshipModel(P0, formulation="kirchhoff", aerodynamics="potential")
    sol = _tumble(model, TUMBLE0, 100.0)
    assert _relative_energy_drift(model, sol) < 1e-8


def test_kirchhoff_free_motion_keeps_kirchhoffs_integrals():
    """A neutrally buoyant body with its CG at the CV in ideal fluid (Kirchhoff's problem):
    besides the energy, the impulse ``P = M_a V`` and ``H = J_a omega`` keep ``|P|^2`` and
    ``P . H`` (Lamb, Sec. 126). The energy alone cannot see the gyroscopic torque's
    ``omega x (J_a omega)``: it is normal to ``omega`` whatever ``J_a omega`` is."""
    import dataclasses

    p = dataclasses.replace(P0, a_x=0.0, a_z=0.0)
    assert p.heaviness == 0.0
    model = AirshipModel(p, formulation="kirchhoff", aerodynamics="potential")
    sol = _tumble(model, TUMBLE0, 60.0)

    def integrals(y):
        P = p.M_a @ y[6:9]
        H = p.J_a @ y[9:12]
        return P @ P, P @ H

    i0 = np.array(integrals(TUMBLE0))
    assert abs(i0[1]) > 1.0   # not trivially zero
    drift = max(np.max(np.abs(np.array(integrals(sol.sol(t))) - i0) / np.abs(i0))
                for t in np.linspace(0.0, 60.0, 61))
    assert drift < 1e-8


def test_printed_torque_equation_does_not_conserve_energy():
    model = AirshipModel(P0, formulation="paper", aerodynamics="potential")
    sol = _tumble(model, TUMBLE0, 100.0)
    assert _relative_energy_drift(model, sol) > 0.01


def _galilean_gap(formulation):
    p = P0.with_heaviness(0.05)
    model = AirshipModel(p, formulation=formulation, aerodynamics=True)
    wind = np.array([2.5, -1.8, 0.4])
    action = np.array([6.0, 4.0, 0.6, 0.05, -0.08, 0.02, 1.0])
    S0 = np.array(core.dcm_ned_to_body(*TUMBLE0[3:6])).reshape(3, 3)
    x_wind = TUMBLE0.copy()
    x_wind[6:9] += S0 @ wind
    still = _tumble(model, TUMBLE0, 20.0, action=action, tol=1e-13)
    moving = _tumble(model, x_wind, 20.0, wind=wind, action=action, tol=1e-13)
    gap = 0.0
    for t in np.linspace(0, 20, 41):
        a, b = still.sol(t), moving.sol(t)
        S = np.array(core.dcm_ned_to_body(*b[3:6])).reshape(3, 3)
        seen_from_air = np.concatenate([b[:3] - wind * t, b[3:6], b[6:9] - S @ wind, b[9:]])
        gap = max(gap, np.max(np.abs(seen_from_air - a)))
    return gap


def test_kirchhoff_is_galilean_invariant_in_constant_wind():
    assert _galilean_gap("kirchhoff") < 1e-8


def test_printed_torque_equation_is_not_galilean_invariant():
    assert _galilean_gap("paper") > 1e-2


# ----------------------------------------------------------------------------- wind force
def test_wind_force_vanishes_for_a_sphere():
    P = AirshipModel(P0).P.copy()
    P[I_MBA:I_MBA + 3] = 40.0  # isotropic apparent buoyancy mass (a = b)
    rng = np.random.default_rng(1)
    for _ in range(5):
        f = core.F_w(P, tuple(rng.normal(size=3)), tuple(rng.normal(size=3) * 4))
        np.testing.assert_allclose(f, 0.0, atol=1e-12)


def test_wind_force_equals_eq40_for_the_spheroid():
    model = AirshipModel(P0)
    a, b = P0.M_v[0, 0], P0.M_v[1, 1]
    rng = np.random.default_rng(2)
    for _ in range(5):
        x = state(att=rng.uniform(-0.5, 0.5, 3), V=rng.normal(size=3),
                  w=rng.normal(size=3) * 0.3)
        wind = rng.normal(size=3) * 4
        S = np.array(core.dcm_ned_to_body(*x[3:6])).reshape(3, 3)
        uw, vw, ww = S @ wind
        _, q, r = x[9:]
        eq40 = (a - b) * np.array([vw * r - ww * q, uw * r, -uw * q])
        F = model.terms(x, U0, wind)["F_w"]
        np.testing.assert_allclose(F[:3], eq40, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(F[3:], 0.0)


# ----------------------------------------------------------------------------- aerodynamics
def test_aerodynamics_vanish_at_zero_airspeed_and_rates():
    model = AirshipModel(P0)
    wind = np.array([3.0, -2.0, 0.5])
    att = (0.1, -0.2, 2.0)
    S = np.array(core.dcm_ned_to_body(*att)).reshape(3, 3)
    fins = np.array([0, 0, 0, 0.3, -0.2, 0.1, 0])
    F = model.terms(state(att=att, V=S @ wind), fins, wind)["F_a"]
    np.testing.assert_allclose(F, 0.0, atol=1e-25)  # airspeed is zero up to rounding
    F = model.terms(state(att=att), fins, (0, 0, 0))["F_a"]
    np.testing.assert_array_equal(F, 0.0)


def test_drag_opposes_airspeed_from_any_direction():
    model = AirshipModel(P0)
    rng = np.random.default_rng(3)
    for _ in range(50):
        va = rng.normal(size=3) * 5
        F = model.terms(state(V=va), U0, (0, 0, 0))["F_a"]
        assert F[:3] @ va < 0


def test_munk_moment_is_nose_up_for_positive_angle_of_attack():
    u, w = 5.0, 0.5  # alpha = atan(w/u) > 0
    potential = AirshipModel(P0, aerodynamics="potential")
    F = potential.terms(state(V=(u, 0, w)), U0)["F_a"]
    b_minus_a = P0.M_v[2, 2] - P0.M_v[0, 0]
    assert F[4] == pytest.approx(b_minus_a * u * w, rel=1e-12)
    assert F[4] > 0
    # with the hull efficiency of the full model
    t = core.munk_moment(AirshipModel(P0).P, (u, 0.0, w), P0.eta_k)
    assert t[1] == pytest.approx(P0.eta_k * b_minus_a * u * w, rel=1e-12)


@pytest.mark.parametrize("index, axis", [(3, 4), (4, 5), (5, 3)])
def test_control_surface_moments_are_negative_for_positive_deflection(index, axis):
    """Positive elevator / rudder / aileron -> negative pitch / yaw / roll moment, pure."""
    model = AirshipModel(P0)
    x = state(V=(6.0, 0, 0))
    u = U0.copy()
    u[index] = math.radians(10)
    dF = model.terms(x, u)["F_a"] - model.terms(x, U0)["F_a"]
    assert dF[axis] < 0
    others = [i for i in (3, 4, 5) if i != axis]
    np.testing.assert_allclose(dF[others], 0.0, atol=1e-9 * abs(dF[axis]))
    # linear range: 0.5 rho V^2 S eta_f C_delta delta per surface, mixing weights 1
    p = P0
    per_fin = 0.5 * p.rho * 36.0 * p.fin_area * p.fin_efficiency * p.fin_control_slope * u[index]
    lever = {4: -p.fin_x * math.sqrt(0.5), 5: -p.fin_x * math.sqrt(0.5), 3: p.fin_radius}[axis]
    assert dF[axis] == pytest.approx(-4 * per_fin * lever, rel=1e-9)


def test_fins_and_hull_damp_pitch_rate():
    model = AirshipModel(P0)
    for V in [(0.0, 0, 0), (5.0, 0, 0)]:
        F = model.terms(state(V=V, w=(0, 0.2, 0)), U0)["F_a"]
        assert F[4] < 0
        F = model.terms(state(V=V, w=(0, 0, 0.2)), U0)["F_a"]
        assert F[5] < 0


# ----------------------------------------------------------------------------- propulsion
def test_thrust_direction_follows_vectoring_angle():
    model = AirshipModel(P0)
    F = model.terms(state(), np.array([10.0, 10.0, 0, 0, 0, 0, 0]))["F_p"]
    np.testing.assert_allclose(F[:3], [20.0, 0, 0], atol=1e-12)
    F = model.terms(state(), np.array([10.0, 10.0, math.pi / 2, 0, 0, 0, 0]))["F_p"]
    np.testing.assert_allclose(F[:3], [0, 0, -20.0], atol=1e-12)
    # engines below the CV: forward thrust pitches the nose up about O by z_e T
    F = model.terms(state(), np.array([10.0, 10.0, 0, 0, 0, 0, 0]))["F_p"]
    assert F[4] == pytest.approx(P0.engine_z * 20.0)


def test_differential_thrust_and_tail_motor_yaw_moments():
    model = AirshipModel(P0)
    F = model.terms(state(), np.array([15.0, 5.0, 0.3, 0, 0, 0, 0]))["F_p"]
    assert F[5] == pytest.approx(-P0.engine_y * 10.0 * math.cos(0.3))  # starboard > port
    assert F[5] < 0
    F = model.terms(state(), np.array([0, 0, 0, 0, 0, 0, 3.0]))["F_p"]
    np.testing.assert_allclose(F, [0, 3.0, 0, 0, 0, P0.tail_x * 3.0], atol=1e-12)
    assert F[5] < 0


def test_actions_saturate_at_physical_limits():
    model = AirshipModel(P0)
    big = model.terms(state(), np.array([99.0, -5.0, 3.0, 0, 0, 0, 99.0]))["F_p"]
    lim = model.terms(state(), model.clip_action([99.0, -5.0, 3.0, 0, 0, 0, 99.0]))["F_p"]
    np.testing.assert_array_equal(big, lim)
    assert big[2] == pytest.approx(-P0.thrust_max)  # mu clipped to +90 deg, port at 0


# ----------------------------------------------------------------------------- integration
def _manoeuvre():
    t = np.arange(200) * 0.1
    u = np.zeros((200, 7))
    u[:, 0] = 12 + 8 * np.sin(0.3 * t)
    u[:, 1] = 12 - 8 * np.sin(0.3 * t)
    u[:, 2] = 0.4 * np.sin(0.2 * t)
    u[:, 3] = 0.2 * np.sign(np.sin(0.5 * t))
    u[:, 4] = 0.15 * np.cos(0.4 * t)
    u[:, 6] = 3 * np.sin(0.7 * t)
    return u


def test_rk4_at_default_step_matches_dop853_over_20_s():
    model = AirshipModel(P0.with_heaviness(0.03))
    wind = np.array([2.0, 1.0, 0.2])
    x0 = state(pos=(0, 0, -30), att=(0.1, 0.05, 0.3), V=(1.0, 0.2, 0.0), w=(0.1, 0.05, 0.0))
    actions = _manoeuvre()
    sim = Simulator(model, ConstantWind(wind), state=x0, dt=0.1)
    ours = sim.rollout(actions)
    ref = integrate_reference(model, x0, actions, wind, 0.1)
    assert np.max(np.abs(ours[:, 3:] - ref[:, 3:])) < 1e-4  # attitude, velocity, rates
    assert np.max(np.abs(ours[:, :3] - ref[:, :3])) < 1e-4 * np.max(np.abs(ref[:, :3]))


def test_batched_derivative_equals_single_row_by_row():
    model = AirshipModel(P0)
    rng = np.random.default_rng(4)
    X = np.column_stack([rng.normal(size=(64, 3)) * 10, rng.uniform(-0.8, 0.8, (64, 3)),
                         rng.normal(size=(64, 3)) * 3, rng.normal(size=(64, 3)) * 0.3])
    U = rng.uniform(model.action_low, model.action_high, (64, 7))
    W = rng.normal(size=(64, 3)) * 3
    batch = model.derivatives(X, U, W)
    for i in range(64):
        np.testing.assert_array_equal(batch[i], model.derivatives(X[i], U[i], W[i]))
    # batched RK4 equals the simulator row by row
    Xb = X.copy()
    ok = np.empty(64, dtype=np.bool_)
    core.rk4_batch(Xb, U, W, model.P, model._form, model.aero, 0.1, 2, ok)
    assert ok.all()
    for i in (0, 17, 63):
        sim = Simulator(model, ConstantWind(W[i]), state=X[i])
        np.testing.assert_array_equal(sim.step(U[i]), Xb[i])


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("args, match", [
    ((np.zeros(11), U0, np.zeros(3)), "state must have shape"),
    ((np.zeros(12), np.zeros(6), np.zeros(3)), "action must have shape"),
    ((np.zeros(12), U0, np.zeros(2)), "wind_ned must have shape"),
    ((np.full(12, np.nan), U0, np.zeros(3)), "state contains NaN"),
    ((np.zeros(12), np.r_[np.inf, np.zeros(6)], np.zeros(3)), "action contains NaN or inf"),
    ((np.zeros(12), U0, [0, np.nan, 0]), "wind_ned contains NaN"),
    ((np.zeros((4, 12)), np.zeros((3, 7)), np.zeros(3)), "action has 3 rows"),
])
def test_bad_model_input_raises_value_error_naming_it(args, match):
    with pytest.raises(ValueError, match=match):
        AirshipModel().derivatives(*args)


def test_simulator_rejects_nan_action_and_keeps_state():
    sim = Simulator(state=state(V=(1, 0, 0)))
    before = sim.state.copy()
    with pytest.raises(ValueError, match="action contains NaN"):
        sim.step(np.array([np.nan, 0, 0, 0, 0, 0, 0]))
    np.testing.assert_array_equal(sim.state, before)
    assert sim.time == 0.0


def test_simulator_flags_divergence_without_leaking_nan():
    sim = Simulator(state=state(V=(1e154, 0, 0), w=(1e154, 0, 1e154)))
    out = sim.step(U0)
    assert sim.diverged
    assert np.all(np.isfinite(out))
    with pytest.raises(RuntimeError, match="diverged"):
        sim.step(U0)


def test_same_inputs_give_bit_identical_trajectories():
    a = Simulator(state=TUMBLE0, wind=ConstantWind((1, 2, 0))).rollout(_manoeuvre()[:50])
    b = Simulator(state=TUMBLE0, wind=ConstantWind((1, 2, 0))).rollout(_manoeuvre()[:50])
    np.testing.assert_array_equal(a, b)


def test_a_fin_in_axial_flow_and_a_pitch_rate_by_hand():
    """The first fin (at 45 deg, ``r_f = (x_f, R cos 45, R sin 45)``, normal ``(0, -sin 45,
    cos 45)``) in an axial airflow of 2 m/s with the hull pitching at q = 0.4 rad/s: its air
    velocity is ``V_a + omega x r_f = (2 + q z_f, 0, -q x_f)``, so the chordwise speed is
    ``2 + q z_f`` and the normal one ``-q x_f cos 45``; incidence ``atan2(v_n, |u_f|)``, normal
    force ``-0.5 rho S_f eta_f |V_p|^2 C_La alpha`` (below the stall: no cap) along the
    normal, and its moment ``r_f x f``."""
    from airship_gym.dynamics.layout import I_FIN, I_FIN_CLA, I_FIN_CNMAX, I_FIN_Q

    p = AirshipParams.as800()
    P = AirshipModel(p).P
    c = s = math.sqrt(0.5)
    x_f, y_f, z_f = p.fin_x, p.fin_radius * c, p.fin_radius * s
    np.testing.assert_allclose(P[I_FIN:I_FIN + 5], [x_f, y_f, z_f, -s, c], rtol=1e-12)
    q = 0.4
    uf, vn = 2.0 + q * z_f, -q * x_f * c
    alpha = math.atan2(vn, abs(uf))
    cn = p.fin_lift_slope * alpha
    assert abs(cn) < P[I_FIN_CNMAX]
    fn = -0.5 * p.rho * p.fin_area * p.fin_efficiency * (uf ** 2 + vn ** 2) * cn
    assert P[I_FIN_Q] == pytest.approx(0.5 * p.rho * p.fin_area * p.fin_efficiency)
    assert P[I_FIN_CLA] == p.fin_lift_slope
    f = np.array([0.0, -s * fn, c * fn])
    t = np.cross([x_f, y_f, z_f], f)
    got = core._fin_force(P, I_FIN, (2.0, 0.0, 0.0), (0.0, q, 0.0), 0.0)
    np.testing.assert_allclose(got, np.concatenate([f, t]), rtol=1e-12, atol=1e-14)
    assert abs(fn) > 0.1  # the pitch rate alone makes the incidence: a force to see
