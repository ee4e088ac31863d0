"""Dryden turbulence and discrete gusts checked against the handbook relations and their
spectra, variances and correlations, derived by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.signal import welch

from airship_gym import ConstantWind, Simulator
from airship_gym.simulation import wind as W
from airship_gym.simulation.wind import (
    FT,
    GUST_SIZE,
    TURB_COEF_SIZE,
    TURB_NOISE,
    TURB_STATES,
    DrydenTurbulence,
    Gust,
    GustDistribution,
    dryden_low_altitude,
    gust_velocity,
    gusts_from_spec,
    turbulence_from_spec,
    turbulence_init,
    turbulence_step,
    turbulence_velocity,
    w20_from_mean_wind,
)

# A field with a short time constant, so long series stay cheap: V = 5 m/s, L = 5 m on every
# axis, tau = L / V = 1 s, sigma = 1 m/s.
V, L, SIGMA = 5.0, 5.0, 1.0


def _short(seed=0, **kw):
    return DrydenTurbulence((V, 0.0, 0.0), sigma=SIGMA, scale_lengths=(L, L, L), seed=seed, **kw)


@pytest.fixture(scope="module")
def long_series():
    """Turbulence (mean removed) of the short field, axes u = N, v = E, w = D, at two steps."""
    out = {}
    for dt, n in ((0.1, 1 << 19), (0.025, 1 << 20)):
        out[dt] = _short(seed=11).series(n, dt) - np.array([V, 0.0, 0.0])
    return out


def _unpack_block(c, b):
    phi = c[b:b + 4].reshape(2, 2)
    q = c[b + W.B_LQ:b + W.B_LQ + 3]
    p = c[b + W.B_LP:b + W.B_LP + 3]
    Lq = np.array([[q[0], 0.0], [q[1], q[2]]])
    Lp = np.array([[p[0], 0.0], [p[1], p[2]]])
    return phi, Lq @ Lq.T, Lp @ Lp.T, c[b + W.B_C:b + W.B_C + 2]


# --- handbook relations ------------------------------------------------------------------------

def test_handbook_values_at_50_m_for_w20_of_5_m_s():
    # h = 50 / 0.3048 = 164.042 ft; 0.177 + 0.000823 * 164.042 = 0.312007
    # 0.312007^0.4 = 0.627575, 0.312007^1.2 = 0.247170
    # sigma_w = 0.1 * 5 = 0.5 m/s; sigma_u = 0.5 / 0.627575 = 0.796718 m/s
    # L_u = 164.042 / 0.247170 = 663.680 ft = 202.290 m; L_w = h = 50 m
    sigma, scale = dryden_low_altitude(5.0, 50.0)
    assert sigma == pytest.approx([0.796718, 0.796718, 0.5], rel=1e-5)
    assert scale == pytest.approx([202.290, 202.290, 50.0], rel=1e-5)


def test_log_profile_gives_w20_from_the_wind_at_altitude():
    # ln(20 / 0.15) = 4.892852, ln(164.042 / 0.15) = 6.997242: W20 = 3 * 0.699254 = 2.097763
    assert w20_from_mean_wind(3.0, 50.0) == pytest.approx(2.097763, rel=1e-6)
    assert w20_from_mean_wind(3.0, 20 * FT) == pytest.approx(3.0, rel=1e-12)
    t = DrydenTurbulence((0.0, 3.0, 0.0), altitude=50.0, seed=0)
    assert t.w20 == pytest.approx(2.097763, rel=1e-6)
    assert t.sigma[2] == pytest.approx(0.2097763, rel=1e-6)
    assert t.time_constants[0] == pytest.approx(202.290 / 3.0, rel=1e-5)


def test_altitude_outside_the_low_altitude_range_is_clamped():
    assert np.array_equal(dryden_low_altitude(4.0, 1.0)[1], dryden_low_altitude(4.0, 10 * FT)[1])
    assert np.array_equal(dryden_low_altitude(4.0, 900.0)[0],
                          dryden_low_altitude(4.0, 1000 * FT)[0])
    # at 1000 ft: 0.177 + 0.823 = 1, so sigma_u = sigma_w and L_u = L_w = 1000 ft
    sigma, scale = dryden_low_altitude(4.0, 1000 * FT)
    assert sigma == pytest.approx([0.4, 0.4, 0.4], rel=1e-12)
    assert scale == pytest.approx([304.8] * 3, rel=1e-12)


def test_psd_integrates_to_sigma_squared():
    t = DrydenTurbulence((2.0, 1.0, 0.0), sigma=(0.7, 0.5, 0.3), scale_lengths=(30, 20, 10))
    for axis in range(3):
        area = quad(lambda w: t.psd([w])[0, axis], 0, np.inf, limit=200)[0]
        assert area == pytest.approx(t.sigma[axis] ** 2, rel=1e-8)
    # at omega = 0: sigma_u^2 2 tau / pi and sigma_v^2 tau / pi, tau = L / |(2, 1)|
    tau = np.array([30, 20, 10]) / math.sqrt(5.0)
    assert t.psd(0.0)[0] == pytest.approx([0.49 * 2 * tau[0] / np.pi, 0.25 * tau[1] / np.pi,
                                           0.09 * tau[2] / np.pi], rel=1e-12)


# --- exact discretization ----------------------------------------------------------------------

@pytest.mark.parametrize("dt", [0.1, 0.025, 3.0])
def test_one_step_from_the_stationary_distribution_keeps_its_covariance(dt):
    t = DrydenTurbulence((3.0, -1.0, 0.0), altitude=40.0, seed=0)
    c = t.coefficients(dt)
    assert c.shape == (TURB_COEF_SIZE,) and c[W.C_DT] == dt
    # u: a^2 sigma^2 + b^2 = sigma^2 with a = e^{-dt V / L_u}
    a = math.exp(-dt * t.carrying_speed / t.scale_lengths[0])
    assert c[W.C_U_PHI] == pytest.approx(a, rel=1e-14)
    assert c[W.C_U_PHI] ** 2 * c[W.C_U_P] ** 2 + c[W.C_U_Q] ** 2 == pytest.approx(
        t.sigma[0] ** 2, rel=1e-12)
    for b, axis in ((W.C_V, 1), (W.C_W, 2)):
        phi, Q, P, C = _unpack_block(c, b)
        assert np.max(np.abs(phi @ P @ phi.T + Q - P)) < 1e-12
        assert C @ P @ C == pytest.approx(t.sigma[axis] ** 2, rel=1e-12)
        # the cascade of two lags: Phi = e^{-dt/tau} [[1, 0], [dt/tau, 1]]
        e, r = math.exp(-dt / t.time_constants[axis]), dt / t.time_constants[axis]
        assert phi == pytest.approx(np.array([[e, 0.0], [r * e, e]]), abs=1e-13)


def test_the_stationary_draw_has_the_stationary_covariance():
    """``turbulence_init`` is linear in its five normals, ``s = M n``: its covariance is
    ``M M^T`` exactly, and must be the stationary one, block-diagonal (u, v, w independent):
    ``sigma_u^2`` for u and each block's ``P`` (the fixed point of ``Phi P Phi^T + Q``), whose
    output variance ``C P C^T`` is that axis's ``sigma^2``."""
    t = DrydenTurbulence((3.0, -1.0, 0.0), altitude=40.0, seed=0)
    c = t.coefficients(0.1)
    M = np.empty((TURB_STATES, TURB_NOISE))
    for k in range(TURB_NOISE):
        s, e = np.zeros(TURB_STATES), np.zeros(TURB_NOISE)
        e[k] = 1.0
        W.turbulence_init(s, c, e)
        M[:, k] = s
    expected = np.zeros((TURB_STATES, TURB_STATES))
    expected[0, 0] = t.sigma[0] ** 2
    for b, rows, axis in ((W.C_V, slice(1, 3), 1), (W.C_W, slice(3, 5), 2)):
        phi, Q, P, C = _unpack_block(c, b)
        assert np.max(np.abs(phi @ P @ phi.T + Q - P)) < 1e-12
        assert C @ P @ C == pytest.approx(t.sigma[axis] ** 2, rel=1e-12)
        expected[rows, rows] = P
    np.testing.assert_allclose(M @ M.T, expected, rtol=1e-12, atol=1e-14)


def test_welch_spectrum_matches_the_dryden_psd_at_two_steps(long_series):
    # Band: from 5 / (segment length) up to 0.2 of Nyquist, where the aliased tail of the
    # omega^-2 spectra adds at most about 3 %; 10 log-spaced bands, each averaging many bins.
    t = _short()
    for dt, x in long_series.items():
        nperseg = int(round(204.8 / dt))
        f, pxx = welch(x, fs=1 / dt, nperseg=nperseg, axis=0)
        omega, phi_est = 2 * np.pi * f, pxx / (2 * np.pi)     # per Hz -> per rad/s
        lo, hi = 2 * np.pi * 5 / (nperseg * dt), 0.2 * np.pi / dt
        edges = np.geomspace(lo, hi, 11)
        model = t.psd(omega)
        for k in range(10):
            sel = (omega >= edges[k]) & (omega < edges[k + 1])
            assert sel.sum() >= 2
            ratio = phi_est[sel].mean(0) / model[sel].mean(0)
            assert np.all(np.abs(ratio - 1) < 0.15), (dt, edges[k], ratio)


def test_variance_equals_sigma_squared(long_series):
    # Standard error of the sample variance of a process with correlation rho over a record T:
    # sigma^2 sqrt(2 int rho^2 dtau / T). u: int e^{-2|t|/tau} = tau; v, w: int (1 - |t|/(2 tau))^2
    # e^{-2|t|/tau} = 0.625 tau. tau = 1 s, T = 52 429 s (dt 0.1) or 26 214 s (dt 0.025): at
    # most 0.9 % (u at dt 0.025); 5 % is more than 5 standard errors.
    for x in long_series.values():
        assert x.var(0) == pytest.approx([SIGMA ** 2] * 3, rel=0.05)
        assert np.all(np.abs(x.mean(0)) < 0.05)


def test_autocorrelation_at_small_lags_follows_dryden(long_series):
    x = long_series[0.1]
    for lag in (1, 3):
        tau = lag * 0.1
        r = [np.mean(x[:-lag, i] * x[lag:, i]) / np.mean(x[:, i] ** 2) for i in range(3)]
        assert r[0] == pytest.approx(math.exp(-V * tau / L), abs=0.01)
        dryden = (1 - tau * V / (2 * L)) * math.exp(-tau * V / L)   # e.g. 0.8596 at lag 1
        assert r[1] == pytest.approx(dryden, abs=0.01)
        assert r[2] == pytest.approx(dryden, abs=0.01)


def test_kernels_init_step_and_velocity_agree_with_the_series():
    t = _short(seed=5)
    c = t.coefficients(0.1)
    noise = np.random.default_rng(5).standard_normal((4, TURB_NOISE))
    s, out, vel = np.empty(TURB_STATES), np.empty(3), np.empty(3)
    turbulence_init(s, c, noise[0])
    assert s[0] == pytest.approx(SIGMA * noise[0, 0])        # chol(P)_11 sigma_u n_0
    turbulence_velocity(s, c, vel)
    rows = [vel.copy()]
    for k in range(1, 4):
        s_before = s.copy()
        turbulence_step(s, c, noise[k], out)
        assert s[0] == pytest.approx(c[0] * s_before[0] + c[1] * noise[k, 0], rel=1e-14)
        turbulence_velocity(s, c, vel)
        assert np.array_equal(out, vel)
        rows.append(out.copy())
    assert np.allclose(np.array(rows) + [V, 0, 0], t.series(4, 0.1), rtol=0, atol=1e-15)


# --- determinism, axes, calm air ---------------------------------------------------------------

def test_series_is_deterministic_per_seed_and_differs_across_seeds():
    a, b, c = _short(seed=3).series(500, 0.1), _short(seed=3).series(500, 0.1), \
        _short(seed=4).series(500, 0.1)
    assert np.array_equal(a, b)
    assert np.max(np.abs(a - c)) > 0.5
    assert np.array_equal(_short(seed=3).series(200, 0.1), a[:200])   # prefix
    assert _short(seed=3).series(0, 0.1).shape == (0, 3)                # the empty prefix
    t = DrydenTurbulence((1.0, 0.0, 0.0))                               # seed drawn once
    assert np.array_equal(t.series(50, 0.1), t.series(50, 0.1))


def test_velocity_ned_is_the_series_held_over_sample_dt():
    t = _short(seed=8, sample_dt=0.1)
    s = _short(seed=8).series(3000, 0.1)
    for time, k in ((0.0, 0), (0.05, 0), (0.3, 3), (0.35, 3), (0.0999999, 0), (299.9, 2999)):
        assert np.array_equal(t.velocity_ned(time), s[k]), time
    # generated lazily in chunks: the samples still follow one stream of normals
    assert np.array_equal(t.velocity_ned(150.0), s[1500])


def test_axes_turn_with_the_mean_wind():
    # a wind from the east blows west: the u variance (sigma_u = 2) lands on the east axis
    t = DrydenTurbulence((0.0, -V, 0.0), sigma=(2.0, 0.5, 0.3), scale_lengths=(L, L, L), seed=2)
    x = t.series(100_000, 0.1) - t.mean_wind_ned
    assert x.var(0) == pytest.approx([0.25, 4.0, 0.09], rel=0.05)
    # wind towards the east: u is east, v (to the right of the wind) is south, w is down
    c = DrydenTurbulence((V, 0.0, 0.0), sigma=1.0, scale_lengths=(L, L, L)).coefficients(0.1)
    c2 = DrydenTurbulence((0.0, V, 0.0), sigma=1.0, scale_lengths=(L, L, L)).coefficients(0.1)
    out = np.empty(3)
    turbulence_velocity(np.array([1.0, 0, 0, 0, 0]), c2, out)
    assert out == pytest.approx([0.0, 1.0, 0.0], abs=1e-15)
    sv = np.array([0.0, 1.0, 0.0, 0.0, 0.0])                 # v = C_v[0] = sqrt(3/2)
    turbulence_velocity(sv, c2, out)
    assert out == pytest.approx([-math.sqrt(1.5), 0.0, 0.0], abs=1e-15)
    turbulence_velocity(sv, c, out)                          # wind towards north: v is east
    assert out == pytest.approx([0.0, math.sqrt(1.5), 0.0], abs=1e-15)
    sw = np.array([0.0, 0.0, 0.0, 1.0, 0.0])
    turbulence_velocity(sw, c2, out)
    assert out == pytest.approx([0.0, 0.0, math.sqrt(1.5)], abs=1e-15)


def test_calm_air_has_no_handbook_turbulence_and_floors_the_carrying_speed():
    t = DrydenTurbulence((0.0, 0.0, 0.3), seed=0)            # vertical mean only: calm
    assert t.azimuth == 0.0 and t.carrying_speed == 0.5
    assert np.array_equal(t.sigma, np.zeros(3))
    assert np.array_equal(t.series(20, 0.1), np.tile([0.0, 0.0, 0.3], (20, 1)))
    t = DrydenTurbulence((0.0, 0.0, 0.0), sigma=(1.0, 0.0, 0.0), scale_lengths=(1, 1, 1),
                         min_speed=2.0, seed=0)
    c = t.coefficients(0.1)
    assert c[W.C_U_PHI] == pytest.approx(math.exp(-0.2))     # tau = L / min_speed = 0.5 s
    x = t.series(20_000, 0.1)
    assert np.all(x[:, 1:] == 0.0) and x[:, 0].var() == pytest.approx(1.0, rel=0.05)


# --- gusts -------------------------------------------------------------------------------------

def test_gust_shape_at_hand_picked_times():
    g = Gust(2.0, 4.0, (3.0, 4.0, 0.0), start_time=10.0, hold_time=5.0)   # direction (.6, .8)
    # before, start, quarter rise, mid-rise (A/2), peak, hold, mid-fall (A/2), quarter fall,
    # after; the quarter rise, t = 11 s, is 1 s into the rise: f = (1 - cos(pi/4)) / 2
    times = [5.0, 10.0, 11.0, 12.0, 14.0, 16.0, 21.0, 20.0, 23.0, 30.0]
    f = [0.0, 0.0, 0.5 * (1 - math.cos(math.pi / 4)), 0.5, 1.0, 1.0, 0.5,
         0.5 * (1 - math.cos(math.pi * 3 / 4)), 0.0, 0.0]
    # fall: t = 20 is 1 s into the fall, f = (1 + cos(pi/4)) / 2 = (1 - cos(3 pi / 4)) / 2
    v = g.velocity(np.array(times))
    assert v == pytest.approx(2.0 * np.outer(f, [0.6, 0.8, 0.0]), abs=1e-14)
    assert g.velocity(12.0) == pytest.approx([0.6, 0.8, 0.0], abs=1e-14)
    assert g.end_time == 23.0
    forever = Gust(1.0, 2.0, (0, 0, -1), start_time=0.0)
    assert forever.velocity(1e6) == pytest.approx([0.0, 0.0, -1.0])
    # as a wind object it blows the same, from t = 0 by default (still zero there)
    assert g.velocity_ned(12.0) == pytest.approx([0.6, 0.8, 0.0], abs=1e-14)
    np.testing.assert_array_equal(forever.velocity_ned(), [0.0, 0.0, 0.0])
    assert forever.velocity_ned(1.0) == pytest.approx([0.0, 0.0, -0.5], abs=1e-14)


def test_gust_velocity_adds_into_out_and_zero_amplitude_adds_nothing():
    g = Gust(3.0, 2.0, (0.0, 1.0, 0.0), start_time=1.0).pack()
    assert g.shape == (GUST_SIZE,) and np.array_equal(g, [0, 3, 0, 1, 2, np.inf])
    out = np.array([1.0, 2.0, 3.0])
    gust_velocity(g, 2.0, out)                     # mid-rise: + (0, 1.5, 0)
    assert out == pytest.approx([1.0, 3.5, 3.0], abs=1e-15)
    out = np.array([1.0, 2.0, 3.0])
    gust_velocity(Gust(0.0, 2.0, (1, 0, 0)).pack(), 5.0, out)
    assert np.array_equal(out, [1.0, 2.0, 3.0])


def test_gust_from_bearing_blows_from_the_bearing():
    g = Gust.from_bearing(3.0, 2.0, from_deg=90.0, vertical=4.0, hold_time=1.0)
    assert g.amplitude == pytest.approx(5.0)       # hypot(3, 4)
    assert g.pack()[:3] == pytest.approx([0.0, -3.0, 4.0], abs=1e-12)


def test_gust_distribution_maps_uniforms_to_the_ranges():
    d = GustDistribution(amplitude=(1.0, 3.0), rise_time=(2.0, 6.0), start_time=(10.0, 20.0),
                         hold_time=(0.0, 10.0), vertical_fraction=0.5, probability=0.5)
    assert d.draw([0.5, 0.1, 0.2, 0.3, 0.4, 0.6]) is None          # z0 >= probability
    g = d.draw([0.125, 0.5, 0.25, 0.75, 0.1, 1.0 - 1e-12])
    assert (g.amplitude, g.rise_time, g.start_time, g.hold_time) == pytest.approx(
        (2.0, 3.0, 17.5, 1.0))
    # azimuth = 2 pi z0 / p = pi / 2 (east); vertical fraction = 0.5 (2 z5 - 1) ~ 0.5
    assert g.direction_ned == pytest.approx([0.0, math.sqrt(0.75), 0.5], abs=1e-9)
    g = GustDistribution(hold_time=(math.inf, math.inf), vertical_fraction=0.0).draw([0.0] * 6)
    assert g.hold_time == math.inf and g.direction_ned == pytest.approx([1.0, 0.0, 0.0])
    assert g.amplitude == 0.5 and g.rise_time == 2.0 and g.start_time == 20.0
    # the defaults' other ends: 2 m/s, 10 s rise, start by 80 s (in time to be measured in a
    # 120 s episode), held up to 30 s
    g = GustDistribution().draw([1.0 - 1e-12] * 6)
    assert (g.amplitude, g.rise_time, g.start_time, g.hold_time) == pytest.approx(
        (2.0, 10.0, 80.0, 30.0), rel=1e-9)
    # ... and the default vertical fraction, 0.2 of the gust's speed at most: up at z5 -> 0
    # (f = -0.2, NED down positive) and down at z5 -> 1, level in the middle
    d = GustDistribution()
    assert d.vertical_fraction == 0.2
    for z5, f in ((0.0, -0.2), (0.5, 0.0), (1.0 - 1e-12, 0.2)):
        g = d.draw([0.0, 0.5, 0.5, 0.5, 0.5, z5])
        assert g.direction_ned[2] == pytest.approx(f, abs=1e-9)
        assert g.direction_ned[0] == pytest.approx(math.sqrt(1.0 - f * f), abs=1e-9)


# --- the environment's keywords ----------------------------------------------------------------

def test_turbulence_spec():
    mean = (3.0, 0.0, 0.0)
    assert turbulence_from_spec(None, mean) is None and turbulence_from_spec(0, mean) is None
    base = turbulence_from_spec(1, mean)
    assert base.sigma == pytest.approx(DrydenTurbulence(mean).sigma)
    t = turbulence_from_spec(2.5, mean)
    assert t.sigma == pytest.approx(2.5 * base.sigma, rel=1e-12)
    t = turbulence_from_spec({"sigma": 0.4, "scale_lengths": (1, 2, 3), "seed": 7, "scale": 2},
                             mean)
    assert t.sigma == pytest.approx([0.8] * 3) and t.seed == 7
    assert np.array_equal(t.scale_lengths, [1, 2, 3])
    assert turbulence_from_spec({"scale": 0}, mean) is None


def test_gusts_spec():
    g = Gust(1.0, 2.0, (1, 0, 0))
    d = GustDistribution()
    assert gusts_from_spec(None) is None and gusts_from_spec(g) is g and gusts_from_spec(d) is d
    assert isinstance(gusts_from_spec(True), GustDistribution)
    fixed = gusts_from_spec({"amplitude": 2.0, "rise_time": 3.0, "direction_ned": (0, 1, 0)})
    assert isinstance(fixed, Gust) and fixed.amplitude == 2.0
    rand = gusts_from_spec({"random": {"amplitude": (1.0, 1.5), "probability": 0.3}})
    assert rand.amplitude == (1.0, 1.5) and rand.probability == 0.3


# --- bad input ---------------------------------------------------------------------------------

MEAN = (2.0, 0.0, 0.0)
BAD = [
    (ValueError, "w20", lambda: dryden_low_altitude(-1.0, 50.0)),
    (ValueError, "altitude", lambda: dryden_low_altitude(5.0, 0.0)),
    (ValueError, "altitude", lambda: dryden_low_altitude(5.0, math.nan)),
    (TypeError, "w20", lambda: dryden_low_altitude("5", 50.0)),
    (ValueError, "mean_wind_ned", lambda: DrydenTurbulence((1.0, 2.0))),
    (ValueError, "mean_wind_ned", lambda: DrydenTurbulence((math.nan, 0.0, 0.0))),
    (TypeError, "mean_wind_ned", lambda: DrydenTurbulence("north")),
    (ValueError, "sigma", lambda: DrydenTurbulence(MEAN, sigma=-1.0)),
    (ValueError, "sigma", lambda: DrydenTurbulence(MEAN, sigma=(1.0, -1.0, 1.0))),
    (ValueError, "sigma", lambda: DrydenTurbulence(MEAN, sigma=(1.0, 1.0))),
    (ValueError, "sigma", lambda: DrydenTurbulence(MEAN, sigma=math.inf)),
    (ValueError, "scale_lengths", lambda: DrydenTurbulence(MEAN, scale_lengths=(0, 1, 1))),
    (ValueError, "altitude", lambda: DrydenTurbulence(MEAN, altitude=-5.0)),
    (ValueError, "altitude", lambda: DrydenTurbulence(MEAN, altitude=math.inf)),
    (ValueError, "min_speed", lambda: DrydenTurbulence(MEAN, min_speed=0.0)),
    (ValueError, "sample_dt", lambda: DrydenTurbulence(MEAN, sample_dt=0.0)),
    (ValueError, "w20", lambda: DrydenTurbulence(MEAN, w20=-1.0)),
    (ValueError, "seed", lambda: DrydenTurbulence(MEAN, seed=-1)),
    (TypeError, "seed", lambda: DrydenTurbulence(MEAN, seed=1.5)),
    (ValueError, "dt", lambda: DrydenTurbulence(MEAN).coefficients(0.0)),
    (ValueError, "dt", lambda: DrydenTurbulence(MEAN).coefficients(math.nan)),
    (ValueError, "n", lambda: DrydenTurbulence(MEAN).series(-1, 0.1)),
    (ValueError, "t", lambda: DrydenTurbulence(MEAN).velocity_ned(-1.0)),
    (ValueError, "omega", lambda: DrydenTurbulence(MEAN).psd([-1.0])),
    (ValueError, "amplitude", lambda: Gust(-1.0, 2.0, (1, 0, 0))),
    (ValueError, "amplitude", lambda: Gust(math.nan, 2.0, (1, 0, 0))),
    (ValueError, "rise_time", lambda: Gust(1.0, 0.0, (1, 0, 0))),
    (ValueError, "direction_ned", lambda: Gust(1.0, 2.0, (0, 0, 0))),
    (ValueError, "direction_ned", lambda: Gust(1.0, 2.0, (math.nan, 0, 0))),
    (ValueError, "hold_time", lambda: Gust(1.0, 2.0, (1, 0, 0), hold_time=-1.0)),
    (ValueError, "start_time", lambda: Gust(1.0, 2.0, (1, 0, 0), start_time=math.inf)),
    (ValueError, "amplitude", lambda: GustDistribution(amplitude=(2.0, 1.0))),
    (ValueError, "rise_time", lambda: GustDistribution(rise_time=(0.0, 1.0))),
    (ValueError, "hold_time", lambda: GustDistribution(hold_time=(1.0, math.inf))),
    (ValueError, "probability", lambda: GustDistribution(probability=1.5)),
    (ValueError, "vertical_fraction", lambda: GustDistribution(vertical_fraction=2.0)),
    (TypeError, "amplitude", lambda: GustDistribution(amplitude="big")),
    (ValueError, "z", lambda: GustDistribution().draw([0.5] * 5 + [1.0])),
    (ValueError, "z", lambda: GustDistribution().draw([0.5] * 5)),
    (TypeError, "turbulence", lambda: turbulence_from_spec("strong", MEAN)),
    (ValueError, "turbulence", lambda: turbulence_from_spec(-1.0, MEAN)),
    (ValueError, "turbulence", lambda: turbulence_from_spec({"bogus": 1}, MEAN)),
    (ValueError, "turbulence.*sigma", lambda: turbulence_from_spec({"sigma": -1.0}, MEAN)),
    (TypeError, "gusts", lambda: gusts_from_spec(3)),
    (ValueError, "gusts.*amplitude", lambda: gusts_from_spec(
        {"amplitude": -1.0, "rise_time": 1.0, "direction_ned": (1, 0, 0)})),
    (ValueError, "gusts", lambda: gusts_from_spec({"random": {"bogus": 1}})),
]


@pytest.mark.parametrize("exc, name, call", BAD, ids=[f"{i}-{b[1]}" for i, b in enumerate(BAD)])
def test_bad_input_raises_naming_the_argument(exc, name, call):
    with pytest.raises(exc, match=name):
        call()


# --- as the simulator's wind -------------------------------------------------------------------

def test_turbulence_moves_the_simulated_airship_and_is_deterministic_per_seed():
    mean = np.array([3.0, 1.0, 0.0])
    x0 = np.zeros(12)
    x0[2] = -50.0
    actions = np.zeros((200, 7))

    def run(wind):
        return Simulator(wind=wind, state=x0, dt=0.1).rollout(actions)

    base = run(ConstantWind(mean))
    a = run(DrydenTurbulence(mean, seed=1))
    b = run(DrydenTurbulence(mean, seed=1))
    c = run(DrydenTurbulence(mean, seed=2))
    assert np.array_equal(a, b)
    assert np.max(np.abs(a[:, :3] - base[:, :3])) > 0.5
    assert np.max(np.abs(a[:, :3] - c[:, :3])) > 0.5
    # zero intensity is the mean wind alone, to the last bit
    assert np.array_equal(run(DrydenTurbulence(mean, sigma=0.0, seed=1)), base)


@pytest.mark.parametrize("T, dt", [(0.5, 0.025), (2.0, 0.1), (10.0, 3.0), (200.0, 0.1),
                                   (5000.0, 0.025)])
def test_second_order_closed_forms_equal_van_loan_and_lyapunov(T, dt):
    """The closed-form Phi, Qd and P of the v/w filter against scipy's block exponential
    (Van Loan) and Lyapunov solver, for steps short and long against the time constant."""
    from scipy.linalg import cholesky, expm, solve_continuous_lyapunov

    from airship_gym.simulation.wind import B_LP, B_LQ, B_PHI, _second_order_block

    A = np.array([[-1.0 / T, 0.0], [1.0 / T, -1.0 / T]])
    Qc = np.array([[2.0 / T, 0.0], [0.0, 0.0]])  # pi * B B^T with B = (sqrt(2 / (pi T)), 0)
    M = np.zeros((4, 4))
    M[:2, :2], M[:2, 2:], M[2:, 2:] = -A, Qc, A.T
    F = expm(M * dt)
    Phi = F[2:, 2:].T
    Qd = Phi @ F[:2, 2:]
    P = solve_continuous_lyapunov(A, -Qc)
    b = _second_order_block(1.0, T, dt)
    np.testing.assert_allclose(b[B_PHI:B_PHI + 4], Phi.ravel(), rtol=0, atol=1e-14)
    l11, l21, l22 = b[B_LQ:B_LQ + 3]
    Lq = np.array([[l11, 0.0], [l21, l22]])
    np.testing.assert_allclose(Lq @ Lq.T, Qd, rtol=1e-9, atol=1e-16)
    l11, l21, l22 = b[B_LP:B_LP + 3]
    np.testing.assert_allclose([l11, l21, l22], cholesky(P, lower=True)[[0, 1, 1], [0, 0, 1]],
                               rtol=1e-12, atol=1e-14)


def test_gusts_compare_by_the_wind_they_blow():
    a = Gust(1.5, 3.0, (1.0, 1.0, 0.0), start_time=10.0, hold_time=5.0)
    b = Gust(1.5, 3.0, (2.0, 2.0, 0.0), start_time=10.0, hold_time=5.0)  # same unit direction
    assert a == b and hash(a) == hash(b)
    assert a != Gust(1.5, 3.0, (1.0, 1.0, 0.0), start_time=11.0, hold_time=5.0)


def test_the_compiled_filter_step_is_a_semigroup_in_dt():
    """The exact discretization: without noise, two steps of ``dt`` are one step of ``2 dt``
    (``Phi(2 dt) = Phi(dt)^2``), on every block of the filter (u alone; v and w, 2 x 2 each)."""
    from airship_gym.simulation import wind as W

    turb = DrydenTurbulence((3.0, -1.0, 0.0))
    c1, c2 = turb.coefficients(0.1), turb.coefficients(0.2)
    s0 = np.array([0.4, -0.3, 0.7, 0.2, -0.5])
    for b, i in ((W.C_V, 1), (W.C_W, 3)):
        twice = s0.copy()
        W._block_step(twice, i, c1, b, 0.0, 0.0)
        W._block_step(twice, i, c1, b, 0.0, 0.0)
        once = s0.copy()
        W._block_step(once, i, c2, b, 0.0, 0.0)
        np.testing.assert_allclose(twice, once, rtol=1e-12, atol=1e-15)
        assert abs(once[i + 1] - s0[i + 1]) > 1e-3   # the step moves the block
    assert c2[W.C_U_PHI] == pytest.approx(c1[W.C_U_PHI] ** 2, rel=1e-12)


def test_a_gust_from_a_bearing_takes_any_amplitude_from_zero():
    """``Gust.from_bearing``: a horizontal peak of 0.5 m/s from the east (bearing 90 deg)
    blows west, with 0.2 m/s down it is their hypotenuse; 0 is a gust that never blows (its
    direction still from the bearing); a negative amplitude is refused, naming it."""
    g = Gust.from_bearing(0.5, 4.0, 90.0)
    assert g.amplitude == pytest.approx(0.5, rel=1e-15)
    np.testing.assert_allclose(g.direction_ned, [0.0, -1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(g.velocity(10.0), [0.0, -0.5, 0.0], atol=1e-15)
    g = Gust.from_bearing(0.5, 4.0, 90.0, vertical=0.2)
    assert g.amplitude == pytest.approx(math.hypot(0.5, 0.2), rel=1e-15)
    calm = Gust.from_bearing(0.0, 4.0, 180.0)
    assert calm.amplitude == 0.0
    np.testing.assert_allclose(calm.direction_ned, [1.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_array_equal(calm.velocity(10.0), [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="amplitude"):
        Gust.from_bearing(-0.1, 4.0, 90.0)


def test_no_wind_is_still_air_everywhere():
    from airship_gym.simulation.wind import NoWind

    w = NoWind()
    for t, pos in ((0.0, None), (12.5, (30.0, -4.0, -50.0))):
        np.testing.assert_array_equal(w.velocity_ned(t, pos), [0.0, 0.0, 0.0])
    assert repr(w) == "NoWind()"


def test_a_mean_wind_at_the_calm_speed_is_calm_air_with_its_axes_north():
    """At or below ``CALM_SPEED`` the turbulence's u axis points north whatever the wind's
    direction, in the class and in the env's packed coefficients; just above, along it."""
    from airship_gym.simulation.wind import C_COS, C_SIN, CALM_SPEED, _handbook_coefficients

    east = np.array([0.0, CALM_SPEED, 0.0])
    assert DrydenTurbulence(east).azimuth == 0.0
    c = _handbook_coefficients(east, 1.0, 0.1)
    assert (c[C_COS], c[C_SIN]) == (1.0, 0.0)
    above = np.array([0.0, 2.0 * CALM_SPEED, 0.0])
    assert DrydenTurbulence(above).azimuth == pytest.approx(math.pi / 2, abs=1e-15)
    c = _handbook_coefficients(above, 1.0, 0.1)
    assert c[C_SIN] == pytest.approx(1.0, abs=1e-15)
