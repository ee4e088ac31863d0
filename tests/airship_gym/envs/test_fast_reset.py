"""The packed reset path (the drawn airship's parameter vector, the turbulence coefficients
and the gust packed without building their objects) against the objects it stands for, to the
bit; the episode's lazily built objects; the ziggurat normals of the airships' generators."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from scipy import stats

from airship_gym import AirshipModel, AirshipParams
from airship_gym.dynamics.draws import parameter_vector, positive_definite_with_margin
from airship_gym.envs import ROBUST_DEFAULTS, rng
from airship_gym.envs import kernels as K
from airship_gym.envs.sampling import EpisodeConfig, sample_episode
from airship_gym.envs.station_keeping import StationKeepingEnv
from airship_gym.envs.vector import StationKeepingVectorEnv
from airship_gym.parameters.uncertainty import PACKED_FIELDS, ParameterDistribution
from airship_gym.simulation.wind import (
    GustDistribution,
    _handbook_coefficients,
    turbulence_from_spec,
)


# ----------------------------------------------------------------------------- the airship
@pytest.mark.parametrize("scale", [1.0, 0.5, 0.0])
def test_parameter_vector_is_the_drawn_airships_model_vector_to_the_bit(scale):
    dist = ParameterDistribution.from_file()
    assert set(dist.names) <= PACKED_FIELDS
    z = np.random.default_rng(1).random((150, dist.n_uniforms))
    z[0], z[1] = 0.0, np.nextafter(1.0, 0.0)  # the corners of every range
    for zi in z:
        P = parameter_vector(dist, zi, scale)
        ref = AirshipModel(dist.draw(zi, scale)).P
        assert P.tobytes() == ref.tobytes()
        assert not P.flags.writeable


def test_parameter_vector_of_every_packed_field_alone():
    base = AirshipParams.as800()
    for name in sorted(PACKED_FIELDS):
        nominal = base.heaviness if name == "heaviness" else getattr(base, name)
        lo, hi = (nominal - 0.05, nominal + 0.05) if nominal == 0.0 else \
            sorted((0.9 * nominal, 1.1 * nominal))
        dist = ParameterDistribution({name: (lo, hi)})
        for z in (0.0, 0.37, 0.999):
            P = parameter_vector(dist, [z])
            assert P.tobytes() == AirshipModel(dist.draw([z])).P.tobytes(), name


def test_a_scaled_draw_moves_each_value_that_share_of_the_way_from_nominal():
    """``draw(z, s)``: ``nominal + s (v - nominal)`` for each drawn field (heaviness from the
    nominal 0), the full draw at s = 1 and the nominal airship at 0; a share outside [0, 1]
    (twice the range too) is refused."""
    base = AirshipParams.as800()
    dist = ParameterDistribution({"heaviness": (-0.1, 0.1), "J_y": (0.8 * base.J_y,
                                                                     1.2 * base.J_y)})
    z = [0.75, 0.25]  # heaviness +0.05, J_y 0.9 J_y
    full, half, none = (dist.draw(z, s) for s in (1.0, 0.5, 0.0))
    assert full.heaviness == pytest.approx(0.05) and full.J_y == pytest.approx(0.9 * base.J_y)
    assert half.heaviness == pytest.approx(0.025) and half.J_y == pytest.approx(0.95 * base.J_y)
    assert none.heaviness == pytest.approx(0.0, abs=1e-15) and none.J_y == base.J_y
    for bad in (2.0, 1.5, -0.5, math.nan):
        with pytest.raises(ValueError, match=r"scale must be in \[0, 1\]"):
            dist.draw(z, bad)


def test_parameter_vector_declines_fields_it_does_not_pack():
    dist = ParameterDistribution({"fin_area": (0.7, 0.9), "a_z": (0.5, 0.7)})
    assert parameter_vector(dist, [0.5, 0.5]) is None


def test_parameter_vector_leaves_an_airship_without_a_positive_mass_matrix_to_draw():
    # each end alone is a valid airship (J_x = 20 at a_z = 0.6: smallest eigenvalue of Mbar_a
    # 12.6; a_z = 1.5 at J_x = 41: 3.2); together the roll mode has no positive inertia
    dist = ParameterDistribution({"J_x": (20.0, 41.0), "a_z": (0.6, 1.5)})
    z = [0.0, np.nextafter(1.0, 0.0)]
    assert parameter_vector(dist, z) is None
    with pytest.raises(ValueError, match="positive definite"):
        dist.draw(z)
    # J_x = 25, a_z = 1.2: positive definite (smallest eigenvalue 1.6) but inside the margin
    # of the compiled check, so numpy's eigvalsh decides, and the vector is still exact
    z = [5.0 / 21.0, 0.6 / 0.9]
    p = dist.draw(z)
    assert p.J_x == pytest.approx(25.0) and p.a_z == pytest.approx(1.2)
    assert np.linalg.eigvalsh(p.Mbar_a).min() == pytest.approx(1.565, abs=1e-3)
    assert parameter_vector(dist, z).tobytes() == AirshipModel(p).P.tobytes()


def _with_pivots(d, seed=0):
    """``L L^T`` for a unit lower-triangular times ``sqrt(d)``: its Cholesky pivots are ``d``
    exactly, whatever the off-diagonal entries."""
    rng = np.random.default_rng(seed)
    L = np.tril(rng.uniform(-1.0, 1.0, (6, 6)), -1) + np.eye(6)
    L = L * np.sqrt(np.asarray(d, dtype=float))
    return L @ L.T


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_mass_matrix_margin_is_the_smallest_cholesky_pivot_against_the_norm(seed):
    # the draw's fast check passes a matrix when every pivot is above 1 % of its Frobenius norm;
    # pivots set by construction, the last one just above and just below that margin
    for last in range(6):
        d = np.full(6, 4.0)
        M = _with_pivots(d, seed)
        fro = np.linalg.norm(M)
        for factor, expect in ((1.02, True), (0.98, False)):
            d[last] = 0.0
            # the norm moves with d[last]; solve d = 0.01 fro(d) by a few fixed-point steps
            target = 0.01 * fro
            for _ in range(50):
                d[last] = factor * target
                target = 0.01 * np.linalg.norm(_with_pivots(d, seed))
            M = _with_pivots(d, seed)
            assert np.allclose(np.diag(np.linalg.cholesky(M)) ** 2, d)
            assert positive_definite_with_margin(M) is expect, (last, factor)
            # the margin is relative: the same answer for the matrix in any units
            for scale in (1e-3, 1e3):
                assert positive_definite_with_margin(scale * M) is expect, (last, scale)
    assert positive_definite_with_margin(-np.eye(6)) is False


def test_a_valid_airship_below_the_fast_margin_is_drawn_by_the_eigenvalue_check():
    """The CG far below the CV (``a_z`` near 1.6 m instead of 0.6) couples roll and sway until
    the mass matrix is barely positive definite: smallest eigenvalue 0.3 kg (kg m^2), under
    the fast check's 1 % pivot margin. The eigenvalue fallback must still take it (a valid
    airship, > 0 its only bound), and the vector is the built airship's. 5 cm lower the
    airship is invalid, and a range reaching there is refused when it is built."""
    base = AirshipParams.as800()

    def smallest(a_z):
        try:
            return np.linalg.eigvalsh(base.replace(a_z=a_z).Mbar_a).min()
        except ValueError:  # not positive definite: not an airship
            return -1.0

    lo, hi = 0.6, 1.7  # smallest(lo) > 0.3 > smallest(hi)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if smallest(mid) > 0.3 else (lo, mid)
    p = base.replace(a_z=lo)
    assert smallest(lo) == pytest.approx(0.3, abs=1e-9)
    assert not positive_definite_with_margin(np.ascontiguousarray(p.Mbar_a))
    P = parameter_vector(ParameterDistribution({"a_z": (lo, lo)}), np.zeros(1))
    assert P is not None
    np.testing.assert_array_equal(P, AirshipModel(p).P)
    # a range reaching past the positive-definite end is refused when it is built
    with pytest.raises(ValueError, match="makes the airship invalid"):
        ParameterDistribution({"a_z": (lo, lo + 0.05)})


def test_parameter_vector_checks_its_arguments():
    dist = ParameterDistribution.from_file()
    with pytest.raises(ValueError, match="z must have shape"):
        parameter_vector(dist, np.zeros(3))
    with pytest.raises(ValueError, match="scale"):
        parameter_vector(dist, np.zeros(dist.n_uniforms), 1.5)


# ----------------------------------------------------------------------------- wind
def test_handbook_coefficients_are_the_turbulence_objects_to_the_bit():
    rng_ = np.random.default_rng(2)
    for k in range(300):
        w = rng_.uniform(-9.0, 9.0, 3) * (1.0, 1.0, 0.05)
        if k % 7 == 0:
            w[:2] = 0.0  # calm: the carrying speed's floor, u axis north
        scale = (1.0, 0.5, 2.0, True)[k % 4]
        c = _handbook_coefficients(w, float(scale), 0.1)
        ref = turbulence_from_spec(scale, w).coefficients(0.1)
        assert c.tobytes() == ref.tobytes()
    assert _handbook_coefficients(np.array([3.0, 0.0, 0.0]), 0.0, 0.1) is None


def test_packed_gust_is_the_drawn_gusts_to_the_bit():
    dist = GustDistribution(probability=0.5, hold_time=(0.0, 10.0))
    z = np.random.default_rng(3).random((400, GustDistribution.N_UNIFORMS))
    seen = 0
    for zi in z:
        g = dist.draw(zi)
        packed = dist._draw_packed(zi)
        if g is None:
            assert packed is None
            continue
        seen += 1
        assert packed.tobytes() == g.pack().tobytes()
    assert 150 < seen < 250  # half of the episodes have a gust


# ----------------------------------------------------------------------------- episodes
def test_env_flies_the_episode_its_objects_describe():
    """With everything on, the compiled row holds exactly the parameter vector, turbulence
    coefficients and gust of the objects the episode builds when they are read."""
    env = StationKeepingEnv(**ROBUST_DEFAULTS)
    gusts = 0
    for seed in range(12):
        env.reset(seed=seed)
        ep = env.episode
        assert np.array_equal(env._P, AirshipModel(env.params).P)
        assert env.episode_model.params is env.params
        np.testing.assert_array_equal(env._E[K.E_TC:K.E_TC + 30],
                                      ep.turbulence.coefficients(env.dt))
        np.testing.assert_array_equal(ep.turbulence.mean_wind_ned, env.wind_ned)
        if ep.gust is not None:
            gusts += 1
            np.testing.assert_array_equal(env._E[K.E_GUST:K.E_GUST + 6], ep.gust.pack())
        np.testing.assert_allclose(ep.gains, [env.params.thrust_max / 25.0,
                                              env.params.tail_thrust_max / 5.0], rtol=1e-15)
    assert 0 < gusts < 12


def test_episode_objects_are_built_once_and_survive_pickling():
    config = EpisodeConfig(randomize=True, parameters=ParameterDistribution.from_file(),
                           turbulence=1.0, gusts={"random": {"probability": 1.0}})
    ep = sample_episode(np.random.default_rng(4), config)
    assert ep.parameter_vector is not None
    again = pickle.loads(pickle.dumps(ep))
    p = ep.params
    assert ep.params is p  # built once
    assert again.params == p and again.heaviness == ep.heaviness
    assert again.gust == ep.gust
    np.testing.assert_array_equal(again.turbulence.sigma, ep.turbulence.sigma)
    np.testing.assert_array_equal(again.parameter_vector, ep.parameter_vector)
    with pytest.raises(AttributeError, match="read-only"):
        ep.noise_seed = 3


def test_vector_rows_fly_the_drawn_airships_vector():
    vec = StationKeepingVectorEnv(num_envs=4, randomize=True, turbulence=1.0)
    vec.reset(seed=3)
    for i, p in enumerate(vec.sub_env_values("params")):
        np.testing.assert_array_equal(vec._P[i], AirshipModel(p).P)
    vec.reset(seed=3, options={"params": [AirshipParams.as800()] * 4})
    np.testing.assert_array_equal(vec._P, np.tile(AirshipModel().P, (4, 1)))


# ----------------------------------------------------------------------------- normals
def _normals(seed: int, n: int) -> np.ndarray:
    state = np.zeros(1, dtype=np.uint64)
    rng.seed_state(state, seed)
    out = np.empty(n)
    rng.normals_into(state, out, 0, n)
    return out


def test_normals_into_fills_its_slice_in_draw_order_and_nothing_else():
    """Five normals from index 3: the generator's next five draws, in order, in out[3:8]."""
    a, b = np.zeros(1, dtype=np.uint64), np.zeros(1, dtype=np.uint64)
    rng.seed_state(a, 11)
    rng.seed_state(b, 11)
    out = np.full(10, np.nan)
    rng.normals_into(a, out, 3, 5)
    np.testing.assert_array_equal(out[3:8], [rng.normal(b) for _ in range(5)])
    assert np.isnan(out[:3]).all() and np.isnan(out[8:]).all()
    assert a[0] == b[0]  # the same number of draws taken


def test_ziggurat_layers_have_the_common_area():
    k, w, f = rng._ziggurat_tables()
    m = 2.0 ** 52
    x = w * m  # right edges; x[0] is the base strip's virtual width v / f(r)
    r = rng.ZIGGURAT_R
    v = r * math.exp(-r * r / 2) + math.sqrt(math.pi / 2) * math.erfc(r / math.sqrt(2))
    assert x[255] == r and x[0] * f[255] == pytest.approx(v, rel=1e-15)
    # every layer i >= 1 spans [f(x_i), f(x_{i-1})] and is x_i wide: area v (top: f(x_0) = 1)
    areas = x[1:] * (f[:-1] - f[1:])
    np.testing.assert_allclose(areas, v, rtol=1e-11)
    assert f[0] == 1.0
    np.testing.assert_allclose(f[1:], np.exp(-x[1:] ** 2 / 2), rtol=1e-15)
    # k[i] / 2^52 is the share of layer i inside the curve: x_{i-1} / x_i (base: r / x_0)
    np.testing.assert_allclose(k[2:].astype(float) / m, x[1:-1] / x[2:], rtol=1e-15)
    assert k[1] == 0 and k[0] == np.uint64(r / x[0] * m)


def test_ziggurat_normals_are_standard_normal():
    n = 400_000
    x = _normals(7, n)
    assert abs(x.mean()) < 4.0 / math.sqrt(n)
    assert x.var() == pytest.approx(1.0, abs=4.0 * math.sqrt(2.0 / n))
    assert stats.kurtosis(x) == pytest.approx(0.0, abs=4.0 * math.sqrt(24.0 / n))
    assert stats.skew(x) == pytest.approx(0.0, abs=4.0 * math.sqrt(6.0 / n))
    # Kolmogorov-Smirnov distance: below its 0.1 % critical value 1.95 / sqrt(n)
    assert stats.kstest(x, "norm").statistic < 1.95 / math.sqrt(n)
    # the tail beyond the base layer's edge r (drawn by the exponential method) and the
    # wedges: counts per band against the normal probabilities, chi-square on 11 bins
    edges = np.array([-np.inf, -rng.ZIGGURAT_R, -3.0, -2.0, -1.0, -0.3, 0.0, 0.3, 1.0, 2.0,
                      3.0, rng.ZIGGURAT_R, np.inf])
    counts = np.histogram(x, edges)[0]
    expect = n * np.diff(stats.norm.cdf(edges))
    chi2 = float(((counts - expect) ** 2 / expect).sum())
    assert chi2 < stats.chi2.ppf(0.999, len(counts) - 1)
    tail = float((np.abs(x) > rng.ZIGGURAT_R).mean())
    p = math.erfc(rng.ZIGGURAT_R / math.sqrt(2.0))  # 2.58e-4
    assert tail == pytest.approx(p, abs=4.0 * math.sqrt(p / n))


@pytest.mark.parametrize("i", [1, 2, 64, 128, 200, 254, 255])
def test_ziggurat_wedge_keeps_the_share_of_its_box_under_the_curve(i):
    # layer i's wedge spans x_{i-1} <= x < x_i (x_i = 2^52 w_i, f_i = exp(-x_i^2 / 2); the top
    # layer's from x_0 = 0, f_0 = 1); for u uniform the test keeps the fraction
    # (exp(-x^2/2) - f_i) / (f_{i-1} - f_i) of the box
    x_lo, x_hi = (0.0 if i == 1 else 2.0 ** 52 * rng._ZW[i - 1]), 2.0 ** 52 * rng._ZW[i]
    assert math.exp(-0.5 * x_hi * x_hi) == pytest.approx(rng._ZF[i], rel=1e-12)
    u = (np.arange(20_000) + 0.5) / 20_000
    for x in x_lo + (x_hi - x_lo) * np.array([0.1, 0.5, 0.9]):
        kept = np.mean([rng.wedge_accepts(i, x, uk) for uk in u])
        share = (math.exp(-0.5 * x * x) - rng._ZF[i]) / (rng._ZF[i - 1] - rng._ZF[i])
        assert 0.0 < share < 1.0
        assert kept == pytest.approx(share, abs=1e-4)


def test_ziggurat_streams_are_deterministic_and_independent_per_seed():
    a, b = _normals(11, 20_000), _normals(12, 20_000)
    np.testing.assert_array_equal(a, _normals(11, 20_000))
    assert abs(np.corrcoef(a, b)[0, 1]) < 4.0 / math.sqrt(20_000)
    assert abs(np.corrcoef(a[1:], a[:-1])[0, 1]) < 4.0 / math.sqrt(20_000)


def test_benchmark_clock_is_checked_before_any_work():
    from agents.experiments.benchmarks.envs import CLOCKS, bench_vector_env

    assert set(CLOCKS) == {"wall", "cpu"}
    with pytest.raises(ValueError, match="clock must be one of"):
        bench_vector_env(4, 1, clock="gpu")


def test_uniform_is_centred_on_its_53_bit_grid_and_never_zero():
    """``uniform`` maps the top 53 bits ``k`` of the next output to ``(k + 1/2) 2^-53``: the
    state just before SplitMix64's zero output (its finalizer maps 0 to 0, so the state is
    ``-golden`` mod 2^64) gives the smallest draw, ``2^-54``, not 0."""
    golden = int(rng._GOLDEN)
    state = np.array([(2 ** 64 - golden) % 2 ** 64], dtype=np.uint64)
    assert rng.uniform(state) == 2.0 ** -54
    assert int(state[0]) == 0   # advanced by the golden gamma


def test_the_generator_is_splitmix64_to_its_published_outputs():
    """The compiled generator is SplitMix64: seeded with 1234567, its first five outputs are
    the test vector published for that seed (reproduced by the integer recursion written out
    here too), and its uniforms are the next outputs' top 53 bits, centred."""
    want = [6457827717110365317, 3203168211198807973, 9817491932198370423,
            4593380528125082431, 16408922859458223821]
    mask, s, ref = 2 ** 64 - 1, 1234567, []
    for _ in range(8):
        s = (s + 0x9E3779B97F4A7C15) & mask
        z = ((s ^ (s >> 30)) * 0xBF58476D1CE4E5B9) & mask
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & mask
        ref.append(z ^ (z >> 31))
    assert ref[:5] == want
    state = np.zeros(1, dtype=np.uint64)
    rng.seed_state(state, 1234567)
    assert [int(rng._next(state)) for _ in range(5)] == want
    assert [rng.uniform(state) for _ in range(3)] == [((r >> 11) + 0.5) / 2.0 ** 53
                                                       for r in ref[5:]]
