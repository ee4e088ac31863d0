"""Trim, linearization, poles and the seed paper's closed-form hover analysis.

Every expected number is derived here from the parameters (Eqs. 44-56 of Azinheira, de Paiva
& Bueno 2002, the drag balance, Galilean invariance), not copied from a run.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import linear_sum_assignment

import airship_gym as ag
from airship_gym.analysis import (
    LATERAL_STATES,
    LONGITUDINAL_STATES,
    controllable_rank,
    coupling,
    envelope_trim,
    hover_coupled,
    hover_inverse_approx,
    hover_lateral_approx,
    hover_lateral_exact,
    hover_longitudinal_approx,
    hover_longitudinal_exact,
    hover_mass_matrices,
    hover_pendulum_frequencies,
    lateral,
    linearize,
    longitudinal,
    max_holdable_wind,
    mode_table,
    modes,
    pitch_polynomial_eq55,
    poles,
    roll_polynomial_eq56,
    trim_hover,
    trim_level_flight,
    trim_station_keeping,
)

P0 = ag.AirshipParams.as800()
VERTICAL_PLANE_WINDS = [(0.0, 0.0, 0.0), (3.0, 0.0, 0.0), (-2.0, 0.0, 1.5), (4.0, 0.0, -1.0)]


def _hover_state(wind_body):
    """Level hover at heading 0 drifting with the wind: V = V_w (airspeed 0)."""
    x = np.zeros(12)
    x[6:9] = wind_body
    return x


def _pole_distance(a, b) -> float:
    """Largest distance between two pole sets after optimal pairing."""
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape
    C = np.abs(a[:, None] - b[None, :])
    r, c = linear_sum_assignment(C)
    return float(C[r, c].max())


def _n_qq_n_pp(p):
    """Exact-inverse entries of Eq. 55/56 with a_x = J_xz = 0, written out."""
    m, a, b, az = p.m, p.M_v[0, 0], p.M_v[1, 1], p.a_z
    n_qq = 1.0 / (p.J_y + p.J_v[1, 1] - (m * az) ** 2 / (m + a))
    n_pp = 1.0 / (p.J_x + p.L_pdot - (m * az) ** 2 / (m + b))
    return n_qq, n_pp


# ----------------------------------------------------------------------------- closed forms
@pytest.mark.parametrize("params", [P0, P0.replace(a_x=0.1, J_xz=9.0)],
                         ids=["default", "a_x=0.1,J_xz=9"])
@pytest.mark.parametrize("wind", VERTICAL_PLANE_WINDS)
def test_hover_subsystems_equal_exact_eqs_47_to_50(params, wind):
    # Formulation "paper", no aerodynamics, level attitude (with a_x != 0 that attitude is
    # not an equilibrium, but Eqs. 47-50 are the Jacobian there all the same).
    m = ag.AirshipModel(params, "paper", aerodynamics=False)
    A, _ = linearize(m, _hover_state(wind), np.zeros(7), wind)
    np.testing.assert_allclose(longitudinal(A), hover_longitudinal_exact(params, wind),
                               rtol=0, atol=1e-6)
    np.testing.assert_allclose(lateral(A), hover_lateral_exact(params, wind), rtol=0,
                               atol=1e-6)
    # With the wind in the vertical plane the two subsystems are decoupled (Sec. III.E).
    assert coupling(A) < 1e-9


@pytest.mark.parametrize("formulation", ["paper", "kirchhoff"])
def test_eq44_with_corrected_row_6_matches_model_in_any_wind(formulation):
    p = P0.replace(a_x=0.1, J_xz=9.0)
    wind = (1.0, -2.5, 0.7)
    m = ag.AirshipModel(p, formulation, aerodynamics=False)
    A, _ = linearize(m, _hover_state(wind), np.zeros(7), wind)
    idx = [6, 8, 10, 4, 7, 9, 11, 3]  # u, w, q, theta, v, p, r, phi
    np.testing.assert_allclose(A[np.ix_(idx, idx)], hover_coupled(p, wind, formulation),
                               rtol=0, atol=1e-6)
    # Row 6 as printed would give the yaw acceleration a roll stiffness from m g a_z; the
    # model has m g a_x (Eqs. 43, 48): with a_x = 0 the entry vanishes.
    m0 = ag.AirshipModel(P0, formulation, aerodynamics=False)
    A0, _ = linearize(m0, _hover_state(wind), np.zeros(7), wind)
    assert abs(A0[11, 3]) < 1e-9


@pytest.mark.parametrize("wind", VERTICAL_PLANE_WINDS)
def test_hover_poles_are_the_roots_of_eq55_and_eq56(wind):
    m = ag.AirshipModel(P0, "paper", aerodynamics=False)
    A, _ = linearize(m, _hover_state(wind), np.zeros(7), wind)
    # det(sI - A_v) = s^2 * Eq. 55 and det(sI - A_h) = s * Eq. 56 (zero u, w, v columns).
    expect_v = np.concatenate([[0, 0], np.roots(pitch_polynomial_eq55(P0, wind))])
    expect_h = np.concatenate([[0], np.roots(roll_polynomial_eq56(P0, wind))])
    assert _pole_distance(poles(longitudinal(A)), expect_v) < 1e-8
    assert _pole_distance(poles(lateral(A)), expect_h) < 1e-8
    # Exact inverses: s^2 - n_qq m a_z w_w s + n_qq m g a_z for pitch and the same with n_pp
    # for roll (n_uq (m + a') = -m a_z n_qq; the u_w terms of Eq. 56 cancel).
    n_qq, n_pp = _n_qq_n_pp(P0)
    mz, w_w = P0.m * P0.a_z, wind[2]
    np.testing.assert_allclose(pitch_polynomial_eq55(P0, wind),
                               [1, -n_qq * mz * w_w, n_qq * mz * P0.g], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(roll_polynomial_eq56(P0, wind),
                               [1, -n_pp * mz * w_w, n_pp * mz * P0.g, 0.0], rtol=1e-12,
                               atol=1e-12)


def test_pendulum_frequencies_from_the_parameter_sheet():
    # a_z = 0.6 m, J_x = 41, J_y = 119 kg m^2: omega_theta = 0.964, omega_phi = 2.214 rad/s on
    # the parameter sheet (which rounds with g = 9.81; g = 9.80665 gives 2.2134).
    n_qq, n_pp = _n_qq_n_pp(P0)
    w_theta, w_phi = hover_pendulum_frequencies(P0)
    assert w_theta == pytest.approx(math.sqrt(n_qq * P0.m * P0.g * P0.a_z), rel=1e-12)
    assert w_phi == pytest.approx(math.sqrt(n_pp * P0.m * P0.g * P0.a_z), rel=1e-12)
    assert abs(w_theta - 0.964) < 5e-4 and abs(w_phi - 2.214) < 1e-3
    m = ag.AirshipModel(P0, "paper", aerodynamics=False)
    A, _ = linearize(m, np.zeros(12), np.zeros(7))
    named = {md.name: md for md in modes(A)}
    assert named["pitch pendulum"].wn == pytest.approx(w_theta, rel=1e-9)
    assert named["roll pendulum"].wn == pytest.approx(w_phi, rel=1e-9)
    assert sum(md.neutral for md in modes(A)) == 8  # position, heading, velocities, yaw rate
    assert "pitch pendulum" in mode_table(modes(A))


@pytest.mark.parametrize("w_w", [1.0, -0.5])
def test_paper_formulation_vertical_wind_changes_pendulum_damping(w_w):
    # Eq. 55 with exact inverses: Re(lambda) = n_qq m a_z w_w / 2, and n_pp m a_z w_w / 2 for
    # roll; a downward wind (w_w > 0) destabilizes both.
    wind = (0.0, 0.0, w_w)
    m = ag.AirshipModel(P0, "paper", aerodynamics=False)
    A, _ = linearize(m, _hover_state(wind), np.zeros(7), wind)
    n_qq, n_pp = _n_qq_n_pp(P0)
    named = {md.name: md for md in modes(A, state=_hover_state(wind))}
    mz = P0.m * P0.a_z
    assert named["pitch pendulum"].eigenvalue.real == pytest.approx(n_qq * mz * w_w / 2,
                                                                    rel=1e-7)
    assert named["roll pendulum"].eigenvalue.real == pytest.approx(n_pp * mz * w_w / 2,
                                                                   rel=1e-7)


def test_eq56_as_printed_swaps_two_terms():
    # With a_x != 0 the approximate n_ij leave K = n_pp m a_z - n_vp (m+b) != 0; the corrected
    # Eq. 56 is then the characteristic polynomial of Eq. 54's (p, r, phi) block, the printed
    # one is not (its s and constant terms have the wrong units).
    p = P0.replace(a_x=0.2)
    wind = (3.0, 0.0, 0.5)
    block = hover_lateral_approx(p, wind)[1:, 1:]
    np.testing.assert_allclose(roll_polynomial_eq56(p, wind), np.poly(block), rtol=1e-10,
                               atol=1e-12)
    printed = roll_polynomial_eq56(p, wind, as_printed=True)
    assert not np.allclose(printed, np.poly(block), rtol=1e-6, atol=1e-9)
    # With a_x = 0 the two agree (the swapped terms vanish).
    np.testing.assert_allclose(roll_polynomial_eq56(P0, wind, as_printed=True),
                               roll_polynomial_eq56(P0, wind), rtol=0, atol=1e-14)


@pytest.mark.parametrize("wind", VERTICAL_PLANE_WINDS[1:])
def test_approximations_differ_only_by_the_neglected_terms(wind):
    # a_x = J_xz = 0: Eqs. 51-54 are exact.
    np.testing.assert_allclose(hover_longitudinal_approx(P0, wind),
                               hover_longitudinal_exact(P0, wind), rtol=0, atol=1e-13)
    np.testing.assert_allclose(hover_lateral_approx(P0, wind), hover_lateral_exact(P0, wind),
                               rtol=0, atol=1e-13)
    # Otherwise exact - approx = D R + N dR, with D the inverse entries Eqs. 51-52 drop and dR
    # the a_x w_w terms Eq. 54 drops; elementwise |exact - approx| <= |D||R| + |N||dR|.
    for kw in [dict(a_x=0.05), dict(J_xz=5.0), dict(a_x=0.1, J_xz=9.0)]:
        p = P0.replace(**kw)
        m, a, b, ax, az, g = p.m, p.M_v[0, 0], p.M_v[1, 1], p.a_x, p.a_z, p.g
        u_w, _, w_w = wind
        M_av, M_ah = hover_mass_matrices(p)
        n = hover_inverse_approx(p)
        for (M, keep, R, dR, exact, approx) in [
            (M_av, np.array([[1, 0, 1], [0, 1, 0], [1, 0, 1]]),
             np.array([[0, 0, -(m + a) * w_w, 0], [0, 0, (m + b) * u_w, 0],
                       [0, 0, 0, -m * g * az]]), np.zeros((3, 4)),
             hover_longitudinal_exact(p, wind), hover_longitudinal_approx(p, wind)),
            (M_ah, np.array([[1, 1, 0], [1, 1, 0], [0, 0, 1]]),
             np.array([[0, (m + b) * w_w, -(m + b) * u_w, 0],
                       [0, 0, m * (az * u_w - ax * w_w), -m * g * az],
                       [0, -m * (az * u_w - ax * w_w), 0, m * g * ax]]),
             np.array([[0, 0, 0, 0], [0, 0, -m * ax * w_w, 0], [0, m * ax * w_w, 0, 0]]),
             hover_lateral_exact(p, wind), hover_lateral_approx(p, wind)),
        ]:
            Minv = np.linalg.inv(M)
            D, N = Minv * (1 - keep), Minv * keep
            bound = np.abs(D) @ np.abs(R) + np.abs(N) @ np.abs(dR)
            diff = np.abs(exact[:3] - approx[:3])
            assert np.all(diff <= bound + 1e-12), (kw, diff - bound)
            assert np.all(exact[3] == approx[3])
        assert n["n_uq"] == pytest.approx(np.linalg.inv(M_av)[0, 2], rel=1e-14)


def test_the_hover_trim_is_in_still_air_by_default():
    """``trim_hover(model)`` is the hover in still air: no wind, at rest, the same trim as
    with the calm wind given."""
    m = ag.AirshipModel()
    t, still = trim_hover(m), trim_hover(m, (0.0, 0.0, 0.0))
    assert not t.wind_ned.any() and not t.state[6:12].any()
    assert not np.asarray(t.info["ground_velocity_ned"]).any()
    np.testing.assert_array_equal(t.state, still.state)
    np.testing.assert_array_equal(t.action, still.action)


# ----------------------------------------------------------------------------- formulations
@pytest.mark.parametrize("aero", [False, True], ids=["no aero", "full aero"])
def test_kirchhoff_hover_poles_do_not_move_with_any_constant_wind(aero):
    m = ag.AirshipModel(P0, "kirchhoff", aerodynamics=aero)
    still = trim_hover(m, (0.0, 0.0, 0.0))
    A0, _ = linearize(m, still.state, still.action, still.wind_ned)
    ref = poles(A0)
    for wind in [(3.0, 0.0, 0.0), (0.0, -4.0, 0.0), (0.0, 0.0, 1.5), (2.0, -3.0, 1.0),
                 (-5.0, 5.0, -2.0)]:
        t = trim_hover(m, wind)
        A, _ = linearize(m, t.state, t.action, t.wind_ned)
        assert _pole_distance(poles(A), ref) < 1e-8, wind


def test_formulations_share_the_linearization_at_station_keeping():
    # At V = 0, omega = 0 the two torque equations differ only at second order.
    for wind in [(-3.0, 0.0, 0.0), (-6.0, 2.0, 0.0)]:
        tk = trim_station_keeping(ag.AirshipModel(P0, "kirchhoff"), wind)
        tp = trim_station_keeping(ag.AirshipModel(P0, "paper"), wind)
        np.testing.assert_array_equal(tk.state, tp.state)
        Ak, _ = linearize(ag.AirshipModel(P0, "kirchhoff"), tk.state, tk.action, wind)
        Ap, _ = linearize(ag.AirshipModel(P0, "paper"), tk.state, tk.action, wind)
        np.testing.assert_allclose(Ak, Ap, rtol=0, atol=1e-8)
    # They do differ when the airship moves: hover drifting in a vertical wind (Eq. 55).
    hk = linearize(ag.AirshipModel(P0, "kirchhoff"), _hover_state((0, 0, 1.0)), np.zeros(7),
                   (0, 0, 1.0))[0]
    hp = linearize(ag.AirshipModel(P0, "paper"), _hover_state((0, 0, 1.0)), np.zeros(7),
                   (0, 0, 1.0))[0]
    assert np.abs(hk - hp).max() > 1e-2


# ----------------------------------------------------------------------------- trims
def test_trim_residuals_are_below_1e_9_for_all_three_kinds():
    m = ag.AirshipModel(P0)
    heavy = ag.AirshipModel(P0.with_heaviness(0.02))
    cases = [(m, trim_hover(m, (2.0, -1.0, 0.5))), (heavy, trim_hover(heavy, (1.0, 1.0, 0.0))),
             (m, trim_level_flight(m, 2.0, 0.3, (0.0, -3.0, 0.0))),
             (heavy, trim_level_flight(heavy, 6.0, -1.0, (1.0, 2.0, 0.0))),
             (m, trim_station_keeping(m, (-3.0, 0.0, 0.0))),
             (heavy, trim_station_keeping(heavy, (2.0, -4.0, 0.0)))]
    for model, t in cases:
        assert t.residual < 1e-9, (t.kind, t.residual)
        d = model.derivatives(t.state, t.action, t.wind_ned)
        assert np.linalg.norm(d[3:]) == pytest.approx(t.residual, abs=1e-15)
        if t.kind == "station_keeping":
            assert np.linalg.norm(d) == pytest.approx(t.residual, abs=1e-15)
    trims = [t for _, t in cases]
    # Station keeping: no ground velocity; hover: airspeed zero; level flight: the airspeed.
    sk = trims[4]
    assert np.allclose(sk.info["ground_velocity_ned"], 0)
    assert np.allclose(m.airspeed(trims[0].state, trims[0].wind_ned), 0, atol=1e-12)
    lf = trims[2]
    assert np.linalg.norm(m.airspeed(lf.state, lf.wind_ned)) == pytest.approx(2.0, rel=1e-12)
    assert lf.state[5] == 0.3


def test_the_trim_jacobian_differences_inward_at_a_bound():
    """The constraint Jacobian of the station-keeping trim with four unknowns on their bounds
    (the two engines, one at each end, the vectoring and the rudder): each of those columns is the
    second-order one-sided difference into the box, equal to a small first-order step inward
    to 1e-5 (the model clips at the bounds, so a central difference across one would differ
    by up to 0.57 here)."""
    from airship_gym.analysis import trim as trim_mod

    m = ag.AirshipModel(P0)
    prob = trim_mod._station_problem(m, np.array([-3.0, 0.0, 0.0]), 0.0, np.zeros(3))
    y = np.clip(prob.guess(), prob.lo, prob.hi)
    y[2], y[3], y[4], y[6] = prob.hi[2], prob.lo[3], prob.hi[4], prob.lo[6]
    J = prob.jac(prob.g, y)
    for j, inward in ((2, -1.0), (3, 1.0), (4, -1.0), (6, 1.0)):
        step = np.zeros(y.size)
        step[j] = inward * 1e-5
        ref = inward * (prob.g(y + step) - prob.g(y)) / 1e-5
        assert np.abs(ref).max() > 0.05, j
        np.testing.assert_allclose(J[:, j], ref, rtol=0, atol=1e-5)


def test_the_polish_moves_a_single_free_unknown_back_onto_the_trim():
    """The 3 m/s headwind trim with its tail thrust nudged by 2 % of its scale: Newton
    steps on that unknown alone (every other one held) bring the residual back below 1e-10,
    and the unknown back to the trim's value."""
    from airship_gym.analysis import trim as trim_mod

    m = ag.AirshipModel(P0)
    prob = trim_mod._station_problem(m, np.array([-3.0, 0.0, 0.0]), 0.0, np.zeros(3))
    y, _ = trim_mod._solve(prob, [prob.guess()])
    j = prob.n_att + 6  # the tail motor's thrust, zero at this trim, inside its bounds
    assert prob.lo[j] + 0.05 < y[j] < prob.hi[j] - 0.05
    bumped = y.copy()
    bumped[j] += 0.02
    assert np.linalg.norm(prob.g(bumped)) > 1e-3
    free = np.zeros(y.size, dtype=bool)
    free[j] = True
    out = prob.polish(bumped, free=free)
    assert np.linalg.norm(prob.g(out)) < 1e-10
    np.testing.assert_allclose(out, y, rtol=0, atol=1e-9)


def test_the_envelope_search_starts_from_its_best_feasible_trim(monkeypatch):
    """The headwind envelope: the trims at 0.5 x 1.5^k m/s hold up to 12.81 m/s (k = 8);
    the search for the largest holdable wind starts there (its wind unknown scaled by 1/10)
    and climbs to the limit, 14.77 m/s."""
    from airship_gym.analysis import trim as trim_mod

    calls = []
    real = trim_mod.minimize

    def spy(fun, x0, **kw):
        calls.append((np.array(x0, dtype=float), kw.get("bounds")))
        return real(fun, x0, **kw)

    monkeypatch.setattr(trim_mod, "minimize", spy)
    m = ag.AirshipModel(P0)
    U_max, _ = trim_mod._envelope_cached.__wrapped__(m.params, m.formulation, m.aerodynamics,
                                                      0.0)
    search = [x0 for x0, b in calls if b is not None and tuple(b[-1]) == (0.0, 20.0)]
    assert len(search) == 1
    assert search[0][-1] * 10.0 == pytest.approx(0.5 * 1.5 ** 8, rel=1e-12)
    assert U_max == pytest.approx(14.7678, abs=1e-3)


def test_every_trim_sits_at_the_origin_by_default_and_translates_with_its_position():
    """The dynamics do not depend on where the airship is: a trim at (40, -25, -60) m is the
    trim at the origin (the default) moved there, attitude, velocities and action alike."""
    m = ag.AirshipModel(P0)
    at = np.array([40.0, -25.0, -60.0])
    for solve in (lambda **kw: trim_hover(m, (1.0, 0.5, 0.0), **kw),
                  lambda **kw: trim_level_flight(m, 2.0, 0.3, (0.0, -1.0, 0.0), **kw),
                  lambda **kw: trim_station_keeping(m, (-3.0, 0.0, 0.0), **kw)):
        here, there = solve(), solve(position=at)
        assert here.state[:3].tolist() == [0.0, 0.0, 0.0], here.kind
        np.testing.assert_array_equal(there.state[:3], at)
        np.testing.assert_allclose(there.state[3:], here.state[3:], rtol=0, atol=1e-9)
        np.testing.assert_allclose(there.action, here.action, rtol=0, atol=1e-9)


def test_hover_attitude_balances_the_cg_offset_without_actuators():
    # Neutral buoyancy: the only torque at rest is the CG's, OC x (S m a_g); its pitch part
    # -m g (a_z sin theta + a_x cos theta) vanishes at theta = -atan(a_x / a_z).
    for p in (P0, P0.replace(a_x=0.1)):
        t = trim_hover(ag.AirshipModel(p), (2.0, -1.0, 0.5))
        np.testing.assert_allclose(t.action, 0.0, atol=1e-12)
        assert t.state[3] == pytest.approx(0.0, abs=1e-12)
        assert t.state[4] == pytest.approx(-math.atan2(p.a_x, p.a_z), abs=1e-10)
    # Held at level attitude instead, a_x != 0 is not an equilibrium.
    t = trim_hover(ag.AirshipModel(P0.replace(a_x=0.1)), (0.0, 0.0, 0.0),
                   attitude=(0.0, 0.0, 0.0))
    assert t.residual > 1e-3 and not t.info["equilibrium"]


def test_heavy_airship_hovers_on_vectored_thrust_equal_to_its_weight_excess():
    # Airspeed zero: no aerodynamics, so the thrust vector must cancel (m - m_B) g, upwards.
    heavy = ag.AirshipModel(P0.with_heaviness(0.02))
    t = trim_hover(heavy, (1.0, 0.0, 0.0))
    Ts, Tp, mu = t.action[:3]
    S = np.array(ag.dynamics.core.dcm_ned_to_body(*t.state[3:6])).reshape(3, 3)
    thrust_ned = S.T @ ((Ts + Tp) * np.array([math.cos(mu), 0.0, -math.sin(mu)]))
    excess = (heavy.params.m - heavy.params.m_B) * heavy.params.g
    np.testing.assert_allclose(thrust_ned, [0.0, 0.0, -excess], atol=1e-9)


def test_station_keeping_in_calm_air_at_neutral_buoyancy_needs_no_thrust():
    m = ag.AirshipModel(P0)
    t = trim_station_keeping(m, (0.0, 0.0, 0.0), position=(5.0, -2.0, -30.0))
    np.testing.assert_array_equal(t.action, np.zeros(7))
    np.testing.assert_array_equal(t.state[3:], np.zeros(9))
    np.testing.assert_array_equal(t.state[:3], [5.0, -2.0, -30.0])
    assert t.residual == 0.0
    assert t.saturated == ("thrust_starboard", "thrust_port")
    # There the thrust derivative is one-sided (thrust cannot go negative).
    _, B, info = linearize(m, t.state, t.action, t.wind_ned, return_info=True)
    assert info["one_sided"] == {"thrust_starboard": "forward", "thrust_port": "forward"}
    # the one-sided slope is the inward one: the thrust enters the forces linearly, so a
    # forward difference of any step gives it to rounding
    h = 0.1
    for j in (0, 1):
        u = t.action.copy()
        u[j] += h
        fd = (m.derivatives(t.state, u, t.wind_ned)
              - m.derivatives(t.state, t.action, t.wind_ned)) / h
        np.testing.assert_allclose(B[:, j], fd, rtol=1e-6, atol=1e-12)
        assert np.abs(B[:, j]).max() > 1e-3


@pytest.mark.parametrize("mu_deg, rank", [(0.0, 10), (45.0, 10), (90.0, 8)])
def test_calm_hover_at_neutral_buoyancy_leaves_modes_no_feedback_can_move(mu_deg, rank):
    """At zero thrust the vectoring angle acts on nothing and both engines push along the
    one direction mu: surge and heave are two double integrators (zero airspeed, so no fin
    or hull force) sharing a single input direction, so two of the twelve directions are
    uncontrollable, with eigenvalue 0. With the thrust vertical (90 deg) the differential
    thrust rolls instead of yawing, so sway and yaw share the tail motor too: two more.
    Reversible engines would not change this (the derivative at zero thrust is the same).
    Every gain K leaves A + B K those zero poles, so no policy that is smooth at the calm
    station makes it asymptotically stable."""
    m = ag.AirshipModel(P0)
    x = np.zeros(12)
    u = np.zeros(7)
    u[2] = math.radians(mu_deg)
    np.testing.assert_allclose(m.derivatives(x, u, np.zeros(3)), 0.0, atol=1e-14)
    A, B = linearize(m, x, u, np.zeros(3))
    assert controllable_rank(A, B) == rank
    rng = np.random.default_rng(1)
    for _ in range(5):
        ev = np.linalg.eigvals(A + B @ rng.normal(size=(7, 12)))
        assert np.sum(np.abs(ev) < 1e-6) >= 12 - rank


@pytest.mark.parametrize("speed", [1.0, 3.0, 5.0])
def test_station_keeping_trims_in_wind_are_fully_controllable(speed):
    # With airspeed, the fins and the thrust (both engines pushing, vectoring effective)
    # reach every direction: nothing of the open-loop trim is beyond feedback.
    m = ag.AirshipModel(P0)
    t = trim_station_keeping(m, (-speed, 0.0, 0.0))
    A, B = linearize(m, t.state, t.action, t.wind_ned)
    assert controllable_rank(A, B) == 12
    # Dropping every actuator but the tail motor leaves the longitudinal plane unreachable.
    assert controllable_rank(A, B[:, 6:]) < 12


def test_controllable_rank_rejects_bad_matrices():
    with pytest.raises(ValueError, match="rows"):
        controllable_rank(np.eye(3), np.ones((2, 1)))
    with pytest.raises(ValueError, match="NaN"):
        controllable_rank(np.eye(2), np.array([[np.nan], [0.0]]))
    assert controllable_rank(np.eye(2), np.zeros((2, 1))) == 0


def test_slightly_heavy_airship_hovers_on_interior_thrust_and_is_fully_controllable():
    """1 % heavy: the engines carry (m - m_B) g = 0.01 rho Vol g upwards, 1.44 N each, with
    thrust vector vertical (vectoring plus pitch = 90 deg) inside the actuator range, and
    (A, B) has full rank: calm air becomes an interior, stabilisable equilibrium."""
    heavy = ag.AirshipModel(P0.replace(vectoring_max=math.radians(120.0)).with_heaviness(0.01))
    t = trim_station_keeping(heavy, (0.0, 0.0, 0.0))
    excess = (heavy.params.m - heavy.params.m_B) * heavy.params.g
    assert excess == pytest.approx(0.01 * P0.rho * P0.volume * P0.g, rel=1e-12)
    np.testing.assert_allclose(t.action[:2], excess / 2, rtol=1e-6)
    assert t.action[2] + t.state[4] == pytest.approx(math.pi / 2, abs=1e-6)
    assert t.saturated == ()
    A, B = linearize(heavy, t.state, t.action, t.wind_ned)
    assert controllable_rank(A, B) == 12


def test_envelope_limit_is_where_the_thrust_saturates():
    m = ag.AirshipModel(P0)
    U = max_holdable_wind(m, 0.0)
    # Axial drag only, 2 T_max = 1/2 rho Vol^(2/3) C_D0 (U cos theta)^2: within the small
    # trim pitch (|theta| < 2 deg) of that.
    q = 0.5 * P0.rho * P0.volume ** (2 / 3) * P0.C_D0
    U_drag = math.sqrt(2 * P0.thrust_max / q)
    assert U_drag <= U <= U_drag / math.cos(math.radians(2.0))
    env = envelope_trim(m, 0.0)
    assert {"thrust_starboard", "thrust_port"} <= set(env.saturated)
    np.testing.assert_allclose(env.action[:2], P0.thrust_max, rtol=1e-9)
    assert env.residual < 1e-9
    just_inside = trim_station_keeping(m, (-0.999 * U, 0.0, 0.0))
    # Thrust scales with U^2: 0.999^2 of the maximum.
    assert just_inside.action[:2].sum() == pytest.approx(2 * P0.thrust_max * 0.999**2,
                                                         rel=2e-3)
    assert not just_inside.saturated


@pytest.mark.parametrize("fraction", [0.999, 0.9998, 0.9999, 0.99995])
def test_the_trim_just_inside_the_envelope_is_the_symmetric_one(fraction):
    """A symmetric airship in a headwind trims symmetrically: no roll, no tail thrust, the
    two engines alike. Just inside the limit the effort's local minima include an
    asymmetric trim (at 99.99 %: rolled 3.9 deg, the tail motor at 5 N, one engine on its
    bound, effort 1.51); the least-effort trim over every start is the symmetric one, of
    effort about ``f^4`` for a wind ``f`` of the limit (``0.5 (y_s^2 + y_p^2)``, each
    engine's thrust fraction ``~ f^2``; the fins add a little)."""
    m = ag.AirshipModel(P0)
    U = max_holdable_wind(m, 0.0)
    t = trim_station_keeping(m, (-fraction * U, 0.0, 0.0))
    assert abs(t.state[3]) < 1e-9 and abs(t.action[6]) < 1e-9
    assert t.action[0] == pytest.approx(t.action[1], rel=1e-9)
    assert t.info["effort"] == pytest.approx(fraction ** 4, abs=3e-3)
    assert t.action[0] == pytest.approx(P0.thrust_max * fraction ** 2, rel=2e-3)
    assert not t.saturated


def test_wind_beyond_the_envelope_raises_naming_the_largest_wind():
    m = ag.AirshipModel(P0)
    U = max_holdable_wind(m, 0.0)
    with pytest.raises(ValueError, match=f"largest holdable wind .* is {U:.4f} m/s"):
        trim_station_keeping(m, (-1.01 * U, 0.0, 0.0))
    # Heading into a wind from the east: same limit.
    with pytest.raises(ValueError, match=f"{U:.4f} m/s"):
        trim_station_keeping(m, (0.0, -1.01 * U, 0.0))
    # A wind from the side at fixed heading cannot be held at all: with no axial airspeed
    # the engines (thrust in the x-z plane only) must be idle, and the tail motor alone
    # cannot balance both the side force and its own yaw moment.
    assert max_holdable_wind(m, 90.0) == 0.0
    with pytest.raises(ValueError, match=r"0\.0000 m/s"):
        trim_station_keeping(m, (0.0, -1.0, 0.0), heading=0.0)


def test_a_crosswind_at_a_fixed_heading_has_no_trim_and_the_message_gives_its_speed():
    """A 2 m/s wind from starboard with the nose held north is beyond the envelope from that
    direction (the vectored thrust has no side force), and the message names the wind's
    horizontal speed, not a component of it."""
    m = ag.AirshipModel(P0)
    with pytest.raises(ValueError, match=r"no station-keeping trim: a 2 m/s wind from 90\.0 "
                                         r"deg off the nose is beyond the envelope"):
        trim_station_keeping(m, (0.0, -2.0, 0.0), heading=0.0)


@pytest.mark.parametrize("speed", [0.5, 5.0])
def test_off_the_nose_a_failed_direct_trim_falls_back_to_the_direction_continuation(
        speed, monkeypatch):
    """A wind 1 deg off the nose at a fixed heading, light and moderate: with the direct
    solve made to fail once, the trim is reached by continuation in direction from the
    headwind trim of the same speed, and it is the same least-effort trim (the problem has
    one), with its residual below 1e-9."""
    from airship_gym.analysis import trim as trim_mod

    m = ag.AirshipModel(P0)
    w = trim_mod.wind_from_relative_direction(speed, 1.0, 0.0)
    direct = trim_station_keeping(m, w, heading=0.0)
    assert "continuation" not in direct.info["solver"]
    real, calls = trim_mod._solve, []

    def first_fails(prob, starts):
        calls.append(len(calls))
        return (None, "made to fail") if len(calls) == 1 else real(prob, starts)

    monkeypatch.setattr(trim_mod, "_solve", first_fails)
    cont = trim_station_keeping(m, w, heading=0.0)
    assert "made to fail; continuation in wind direction from the headwind trim: converged" \
        in cont.info["solver"]
    assert len(calls) > 4  # 1 deg in steps of at most 0.25 deg, from 0, then the polish
    assert np.max(np.abs(cont.residual)) < 1e-9
    np.testing.assert_allclose(cont.state, direct.state, atol=1e-6)
    np.testing.assert_allclose(cont.action, direct.action, atol=1e-6)


def test_station_keeping_poles_do_not_depend_on_the_wind_direction():
    # Heading into the wind, the problem is symmetric under a rotation about the vertical.
    m = ag.AirshipModel(P0)
    a = trim_station_keeping(m, (-4.0, 0.0, 0.0))
    b = trim_station_keeping(m, (0.0, -4.0, 0.0))
    assert b.state[5] == pytest.approx(math.pi / 2)
    pa = poles(linearize(m, a.state, a.action, a.wind_ned)[0])
    pb = poles(linearize(m, b.state, b.action, b.wind_ned)[0])
    assert _pole_distance(pa, pb) < 1e-6


# ----------------------------------------------------------------------------- linear vs nonlinear
def _linear_vs_nonlinear(m, trim, dx, t_end=20.0, dt=0.1):
    A, _ = linearize(m, trim.state, trim.action, trim.wind_ned)
    sim = ag.Simulator(m, wind=ag.ConstantWind(trim.wind_ned), state=trim.state + dx, dt=dt)
    n = int(round(t_end / dt))
    X = sim.rollout(np.tile(trim.action, (n, 1))) - trim.state
    Phi = expm(A * dt)
    L = [dx]
    for _ in range(n):
        L.append(Phi @ L[-1])
    return A, X, np.array(L)


def _rms_ratio(X, L, idx) -> float:
    err = X[:, idx] - L[:, idx]
    return float(np.sqrt((err**2).sum() / (L[:, idx] ** 2).sum()))


def test_linear_model_predicts_the_pitch_response_at_station_keeping():
    # 1 deg pitch about the station-keeping trim in a 3 m/s headwind: the longitudinal modes
    # there are stable, and 20 s of the nonlinear response follow the linear one.
    m = ag.AirshipModel(P0)
    t = trim_station_keeping(m, (-3.0, 0.0, 0.0))
    dx = np.zeros(12)
    dx[4] = math.radians(1.0)
    _, X, L = _linear_vs_nonlinear(m, t, dx)
    lon = [6, 8, 10, 4]
    assert _rms_ratio(X, L, lon) < 0.05
    assert np.abs(X[:, [7, 9, 11, 3, 5]]).max() < 1e-9  # a symmetric trim: no lateral motion


def test_linear_model_predicts_the_sway_divergence_at_station_keeping():
    # The trim in a 3 m/s headwind has a yaw-sway divergence: the hull's Munk yaw moment
    # (b' - a') eta_k V^2 beats the fins' weathercock stiffness. A 0.1 m/s sway perturbation
    # grows by exp(lambda 20 s) ~ 1e3 in 20 s and leaves the linear range, so the check is
    # made (a) on the perturbation that the linear model predicts to reach 0.1 m/s at 20 s,
    # and (b) on the growth rate of the nonlinear response.
    m = ag.AirshipModel(P0)
    t = trim_station_keeping(m, (-3.0, 0.0, 0.0))
    A, _ = linearize(m, t.state, t.action, t.wind_ned)
    lam = poles(A).real.max()
    assert lam > 0.1
    dx = np.zeros(12)
    dx[7] = 0.1 * math.exp(-lam * 20.0)
    _, X, L = _linear_vs_nonlinear(m, t, dx)
    lat = [7, 9, 11, 3, 5]
    assert np.abs(L[:, 7]).max() == pytest.approx(0.1, rel=0.5)
    assert _rms_ratio(X, L, lat) < 0.05
    # Growth of the nonlinear heading error over the last 10 s matches the unstable pole.
    k = np.arange(100, 201)
    rate = np.polyfit(k * 0.1, np.log(np.abs(X[k, 5])), 1)[0]
    assert rate == pytest.approx(lam, rel=0.03)


# ----------------------------------------------------------------------------- linearize, modes
def test_input_matrix_of_the_tail_motor_is_the_inverse_mass_matrix_column():
    # Tail thrust T_t gives force (0, T_t, 0) and yaw torque x_t T_t (Eq. 23: F_p), so
    # dxdot/dT_t = Mbar_a^-1 [0, 1, 0, 0, 0, x_t] in the acceleration rows.
    m = ag.AirshipModel(P0)
    t = trim_station_keeping(m, (-3.0, 0.0, 0.0))
    _, B, info = linearize(m, t.state, t.action, t.wind_ned, return_info=True)
    expect = P0.Mbar_a_inv @ np.array([0.0, 1.0, 0.0, 0.0, 0.0, P0.tail_x])
    np.testing.assert_allclose(B[6:, 6], expect, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(B[:6, 6], 0.0, atol=1e-12)
    assert info["one_sided"] == {}


def test_modes_named_from_eigenvectors_at_station_keeping():
    m = ag.AirshipModel(P0)
    t = trim_station_keeping(m, (-3.0, 0.0, 0.0))
    A, _ = linearize(m, t.state, t.action, t.wind_ned)
    md = modes(A, params=P0, state=t.state)
    names = [x.name for x in md]
    assert "roll pendulum" in names and "surge" in names
    surge = next(x for x in md if x.name == "surge")
    # Surge: d(drag)/du = -2 q_a Vol^(2/3) C_D0 U over the surge mass m + a' (the thrust is
    # fixed), nearly decoupled from the rest.
    q = 0.5 * P0.rho * P0.volume ** (2 / 3) * P0.C_D0
    assert surge.eigenvalue.real == pytest.approx(-2 * q * 3.0 / P0.M_a[0, 0], rel=0.05)
    # Three position poles are exactly neutral; the heading is neutral relative to the air.
    assert sum(x.neutral for x in md) == 4
    # 4x4 subsystems take their state names.
    sub = modes(lateral(A), state_names=LATERAL_STATES, params=P0)
    assert any(x.name == "roll pendulum" for x in sub)
    assert len(modes(longitudinal(A), state_names=LONGITUDINAL_STATES)) >= 3


def test_mode_damping_and_frequency_of_known_poles_by_hand():
    """A 4x4 longitudinal system with the poles -0.3 +/- 2j (damped) and 0.1 +/- 1j
    (divergent oscillation): wn = |lambda|, zeta = -Re(lambda) / |lambda|, period 2 pi / Im,
    positive for the damped pair and negative for the growing one."""
    A = np.zeros((4, 4))
    A[:2, :2] = [[-0.3, 2.0], [-2.0, -0.3]]
    A[2:, 2:] = [[0.1, 1.0], [-1.0, 0.1]]
    md = sorted(modes(A, state_names=LONGITUDINAL_STATES, params=P0), key=lambda x: x.wn)
    assert len(md) == 2 and all(x.oscillatory and not x.neutral for x in md)
    grow, damped = md
    assert damped.eigenvalue == pytest.approx(complex(-0.3, 2.0), abs=1e-12)
    assert damped.wn == pytest.approx(math.sqrt(4.09), rel=1e-12)
    assert damped.zeta == pytest.approx(0.3 / math.sqrt(4.09), rel=1e-12)
    assert damped.period == pytest.approx(math.pi, rel=1e-12)
    assert grow.wn == pytest.approx(math.sqrt(1.01), rel=1e-12)
    assert grow.zeta == pytest.approx(-0.1 / math.sqrt(1.01), rel=1e-12)
    table = mode_table(md)
    assert "0.148" in table and "-0.100" in table


def test_bad_input_raises_value_error_naming_the_problem():
    m = ag.AirshipModel(P0)
    with pytest.raises(ValueError, match="wind_ned"):
        trim_station_keeping(m, (np.nan, 0.0, 0.0))
    with pytest.raises(ValueError, match="wind_ned"):
        trim_hover(m, (1.0, 2.0))
    with pytest.raises(ValueError, match="airspeed"):
        trim_level_flight(m, -1.0)
    with pytest.raises(ValueError, match="heading"):
        trim_station_keeping(m, (1.0, 0.0, 0.0), heading=float("nan"))
    with pytest.raises(ValueError, match="state"):
        linearize(m, np.zeros(11), np.zeros(7))
    with pytest.raises(ValueError, match="action"):
        linearize(m, np.zeros(12), np.full(7, np.inf))
    with pytest.raises(ValueError, match="model"):
        linearize("not a model", np.zeros(12), np.zeros(7))
    with pytest.raises(ValueError, match="square"):
        poles(np.zeros((3, 4)))
    with pytest.raises(ValueError, match="NaN"):
        modes(np.full((12, 12), np.nan))
    with pytest.raises(ValueError, match="state_names"):
        modes(np.eye(4))
    with pytest.raises(ValueError, match="12x12"):
        longitudinal(np.eye(4))
    with pytest.raises(ValueError, match="v_w = 0"):
        hover_longitudinal_exact(P0, (0.0, 1.0, 0.0))
    with pytest.raises(ValueError, match="neutral buoyancy"):
        hover_lateral_exact(P0.with_heaviness(0.05), (1.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="wind_body"):
        pitch_polynomial_eq55(P0, (1.0, np.nan, 0.0))
    with pytest.raises(ValueError, match="relative_direction_deg"):
        max_holdable_wind(m, float("nan"))


# ----------------------------------------------------------------------------- loci, claims
def test_claim_verdicts_for_kirchhoff_follow_from_galilean_invariance():
    # Kirchhoff formulation: at a fixed airspeed no pole moves with a constant wind, so every
    # claim of a change is "not reproduced" and every claim of insensitivity "reproduced".
    from airship_gym.analysis.loci import sweep
    from airship_gym.analysis.report import evaluate_claims

    m = ag.AirshipModel(P0, "kirchhoff")
    loci = {k: sweep(m, k, [0.0, 2.5, 5.0]) for k in
            ("fig2", "fig3", "fig4", "fig4_headwind", "fig5")}
    for L in loci.values():
        for t in L.tracks:
            assert np.abs(t.eigenvalues - t.eigenvalues[0]).max() < 1e-7, (L.case.key, t.label)
    rows = {r["key"]: r["results"]["kirchhoff"] for r in evaluate_claims({"kirchhoff": loci})}
    for key in ("2a", "3a", "5a"):
        assert rows[key]["status"] == "reproduced", key
    for key in ("2b", "3b", "3c", "4b", "4d", "5b", "5c"):
        assert rows[key]["status"] == "not reproduced", key
    # Fig. 4a: the pendulums are damped at 2 m/s, but the Munk yaw moment beats the fins'
    # weathercock stiffness, so a divergence appears: "partly".
    munk = (P0.M_v[1, 1] - P0.M_v[0, 0]) * P0.eta_k
    fins = (abs(P0.fin_x) * 0.5 * P0.rho * P0.fin_area * P0.fin_efficiency
            * P0.fin_lift_slope * sum(math.sin(g) ** 2 for g in P0.fin_angles))
    assert munk > fins
    assert rows["4a"]["status"] == "partly"
    assert max(t.eigenvalues.real.max() for t in loci["fig4"].tracks) > 0


def test_pole_script_writes_figures_json_and_report(tmp_path, script):
    pytest.importorskip("matplotlib")
    import json

    mod = script("poles")
    assert mod.main(["--out", str(tmp_path), "--n-paper", "2", "--n-station", "2",
                     "--envelope-directions", "0"]) == 0
    data = json.loads((tmp_path / "poles.json").read_text())
    assert {c["key"] for c in data["claims"]} >= {"2a", "2b", "3a", "3b", "3c", "4a", "4b",
                                                  "4c", "4d", "5a", "5b", "5c"}
    report = (tmp_path / "poles-report.md").read_text()
    for stem in ("poles_fig2", "poles_fig3", "poles_fig4", "poles_fig5",
                 "poles_station_headwind"):
        assert (tmp_path / f"{stem}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"{stem}.png" in report
    assert not list(tmp_path.glob(".*tmp"))  # atomic writes leave no temporaries


def test_linearize_takes_one_step_per_entry_from_an_eps_vector():
    """``eps`` of shape (12 + n_u,): state entries first, then the action's; column ``j`` of
    ``[A B]`` is the one the scalar ``eps[j]`` gives, and a wrong shape is refused."""
    from airship_gym.analysis import linearize, trim_station_keeping

    model = ag.AirshipModel(ag.AirshipParams.as800())
    trim = trim_station_keeping(model, wind_ned=(-3.0, 1.0, 0.0))
    eps = np.geomspace(1e-7, 1e-4, 19)
    A, B = linearize(model, trim.state, trim.action, trim.wind_ned, eps=eps)
    AB = np.hstack([A, B])
    for j in range(19):
        Aj, Bj = linearize(model, trim.state, trim.action, trim.wind_ned, eps=float(eps[j]))
        np.testing.assert_array_equal(AB[:, j], np.hstack([Aj, Bj])[:, j])
    for bad in (np.full(18, 1e-6), np.full(20, 1e-6), np.full((19, 1), 1e-6)):
        with pytest.raises(ValueError, match="eps"):
            linearize(model, trim.state, trim.action, trim.wind_ned, eps=bad)


@pytest.mark.parametrize("h", [-0.10, -0.05, 0.05, 0.10])
def test_the_calm_hover_trim_of_an_off_neutral_airship_and_where_it_ends(h):
    """In calm air nothing but the engines holds a heavy or light airship: their thrust must be
    vertical and carry the buoyancy mismatch ``|h| rho Vol g``. With the thrust vertical at the
    engines ``(x_e, z_e)`` and the weight ``(1 + h) m_B g`` at the CG ``(a_x, a_z)``, the pitch
    moments about the CV balance where

        tan(theta) = -((1 + h) a_x - h x_e) / ((1 + h) a_z - h z_e),

    and the vectoring turns the thrust to the vertical: ``mu = sign(h) pi / 2 - theta``. That is
    inside the +/-90 deg limits only while ``theta`` has the sign of ``h`` (a light airship pitched
    nose down, a heavy one nose up), that is on one side of ``a_x* = x_e h / (1 + h)``; on the
    other side no trim exists (the drawn airships light with the CG aft, or heavy with it
    forward, docs/agents.md)."""
    base = P0
    xe, ze = base.engine_x, base.engine_z
    a_star = xe * h / (1.0 + h)
    inside = -np.sign(h)  # the side of a_x* where the trim exists
    for d in (0.001, 0.004, 0.02):
        p = base.with_heaviness(h).replace(a_x=a_star + inside * d)
        t = trim_station_keeping(ag.AirshipModel(p), (0.0, 0.0, 0.0))
        theta = t.state[4]
        want = math.atan(-((1 + h) * p.a_x - h * xe) / ((1 + h) * p.a_z - h * ze))
        assert theta == pytest.approx(want, rel=1e-6, abs=1e-9)
        assert np.sign(theta) == np.sign(h)
        assert t.action[2] + theta == pytest.approx(np.sign(h) * math.pi / 2, abs=1e-8)
        assert t.action[0] + t.action[1] == pytest.approx(abs(h) * base.rho * base.volume
                                                          * base.g, rel=1e-8)
        assert t.state[3] == pytest.approx(0.0, abs=1e-9) and not t.saturated
        p = base.with_heaviness(h).replace(a_x=a_star - inside * d)
        with pytest.raises(ValueError, match="no station-keeping trim"):
            trim_station_keeping(ag.AirshipModel(p), (0.0, 0.0, 0.0))


def test_the_trim_unknowns_are_scaled_to_their_ranges_and_the_effort_weighs_them_there():
    """The trim solves for ``y = z / scale``: the attitude in radians, each engine's thrust
    over its full 25 N (it cannot reverse), the vectoring, fins and tail motor over their half
    ranges (90 deg, 25 deg, 5 N), so every action spans [0, 1] or [-1, 1]. The effort it
    minimizes is ``0.5 sum w y^2`` with the weights (1e-6, 1e-6 on the attitude; 1, 1, 1e-4,
    1, 1, 1, 1): a hand-made ``z`` by hand."""
    from airship_gym.analysis.trim import _Problem

    prob = _Problem(ag.AirshipModel(), np.zeros(3), 0.0, np.zeros(3), lambda w: np.zeros(3))
    d = math.radians(25.0)
    np.testing.assert_allclose(prob.scale, [1, 1, 25, 25, math.pi / 2, d, d, d, 5],
                               rtol=1e-15)
    lim = math.radians(45.0)
    np.testing.assert_allclose(prob.lo, [-lim, -lim, 0, 0, -1, -1, -1, -1, -1], rtol=1e-15)
    np.testing.assert_allclose(prob.hi, [lim, lim, 1, 1, 1, 1, 1, 1, 1], rtol=1e-15)
    z = np.array([0.1, -0.2, 10.0, 5.0, math.pi / 4, 0.1, 0.0, -0.2, -2.0])
    want = 0.5 * (1e-6 * (0.01 + 0.04) + 0.4 ** 2 + 0.2 ** 2 + 1e-4 * 0.5 ** 2
                  + (0.1 / d) ** 2 + (0.2 / d) ** 2 + 0.4 ** 2)
    assert prob.effort(z / prob.scale) == pytest.approx(want, rel=1e-12)
    att, u = prob.split(z / prob.scale)
    np.testing.assert_allclose(np.concatenate([att, u]), z, rtol=1e-15)


def test_a_trim_facing_north_east_is_not_on_the_attitude_limit():
    """The attitude limit (+/-45 deg) bounds roll and pitch, not the heading: a trim in a
    wind from the north-east faces it at exactly 45 deg (``atan2`` of equal components) and
    is reported off every limit, like the same wind from the north. ``trim_hover``'s heading
    defaults to north."""
    model = ag.AirshipModel()
    w = 3.0 / math.sqrt(2.0)
    ne = trim_station_keeping(model, (-w, -w, 0.0))
    assert ne.state[5] == math.radians(45.0)
    assert not ne.info["attitude_at_limit"] and not ne.saturated
    north = trim_station_keeping(model, (-3.0, 0.0, 0.0))
    assert not north.info["attitude_at_limit"]
    np.testing.assert_allclose(ne.state[3:5], north.state[3:5], atol=1e-9)
    assert trim_hover(model).state[5] == 0.0
    assert trim_hover(model, heading=0.3).state[5] == 0.3
