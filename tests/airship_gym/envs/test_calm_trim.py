"""Drawing only airships that have a station-keeping trim in calm air (``calm_trim_only``).

In calm air the engines' thrust must be vertical and carry the buoyancy mismatch. With the
heaviness ``h`` and the CG offset ``a_x``, a trim exists only where
``h ((1 + h) a_x - h x_e) <= 0`` (tests/airship_gym/analysis/test_analysis.py pins that
boundary against the trim solver). The option mirrors a draw on the other side to ``-a_x``.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

import airship_gym  # noqa: F401  (registers the ids)
from airship_gym import AirshipModel, AirshipParams
from airship_gym.analysis.trim import trim_station_keeping
from airship_gym.dynamics.draws import parameter_vector
from airship_gym.envs import ROBUST_DEFAULTS
from airship_gym.envs.station_keeping import StationKeepingEnv
from airship_gym.envs.vector import StationKeepingVectorEnv
from airship_gym.parameters.uncertainty import ParameterDistribution
from tests.helpers import assert_row_flies_as_the_single_env

FILE = ParameterDistribution.from_file()
CALM = FILE.with_ranges(calm_trim_only=True)
I_AX = FILE.names.index("a_x")
I_H = FILE.names.index("heaviness")


def _margin(h, a_x, x_e=0.4):
    """``h ((1 + h) a_x - h x_e)``: <= 0 where a calm-air trim exists."""
    return h * ((1.0 + h) * a_x - h * x_e)


def test_the_share_without_a_calm_trim_is_its_integral_and_the_option_leaves_none():
    """Heaviness ~ U(-0.12, 0.12) and a_x ~ U(-0.05, 0.05) independent: for each h the
    airships without a trim are those with a_x beyond a_x* = x_e h / (1 + h), a share
    max(0, 0.05 - |a_x*|) / 0.1 (none for h below -0.1111, where |a_x*| > 0.05). Its mean over
    h is 0.2591; 40,000 draws agree within four binomial standard deviations (0.0088)."""
    (hl, hh), (al, ah) = FILE.ranges["heaviness"], FILE.ranges["a_x"]
    assert (hl, hh, al, ah) == (-0.12, 0.12, -0.05, 0.05)
    want = quad(lambda h: max(0.0, ah - abs(0.4 * h / (1 + h))) / (ah - al), hl, hh,
                points=[0.0, -0.4 / 3.6])[0] / (hh - hl)
    assert want == pytest.approx(0.2591, abs=5e-5)
    z = np.random.default_rng(7).random((40_000, FILE.n_uniforms))
    h = hl + (hh - hl) * z[:, I_H]
    a_x = al + (ah - al) * z[:, I_AX]
    share = np.mean(_margin(h, a_x) > 0.0)
    assert abs(share - want) < 4.0 * np.sqrt(want * (1 - want) / len(z))
    for zi in z[:400]:
        v = FILE.values(zi)
        assert FILE.has_calm_trim(v["heaviness"], v["a_x"]) == (_margin(v["heaviness"],
                                                                       v["a_x"]) <= 0.0)
        c = CALM.values(zi)
        assert _margin(c["heaviness"], c["a_x"]) <= 0.0
        assert CALM.has_calm_trim(c["heaviness"], c["a_x"])


def test_a_draw_without_a_trim_is_mirrored_and_the_rest_are_left_alone():
    z = np.random.default_rng(3).random((300, FILE.n_uniforms))
    mirrored = 0
    for zi in z:
        raw, calm = FILE.values(zi), CALM.values(zi)
        if _margin(raw["heaviness"], raw["a_x"]) <= 0.0:
            assert calm == raw
            np.testing.assert_array_equal(CALM.uniforms(zi), zi)
            continue
        mirrored += 1
        assert calm["a_x"] == pytest.approx(-raw["a_x"], rel=0, abs=1e-16)  # 1 - z rounds
        assert {k: v for k, v in calm.items() if k != "a_x"} == \
            {k: v for k, v in raw.items() if k != "a_x"}
        u = CALM.uniforms(zi)
        assert u[I_AX] == 1.0 - zi[I_AX] and np.array_equal(np.delete(u, I_AX),
                                                            np.delete(zi, I_AX))
        assert CALM.draw(zi) == FILE.draw(u)
    assert 55 <= mirrored <= 100  # 26 % of 300


def test_the_mirror_is_decided_on_the_scaled_airship():
    """Scaled by s about the nominal airship (h = 0, a_x = 0), an airship keeps its side of
    a_x*: a_x* = x_e h / (1 + h) shrinks less than linearly in h, so a draw with no trim at
    full scale may have one at s = 0.3, and the mirror follows the scaled airship."""
    z = np.random.default_rng(5).random((500, FILE.n_uniforms))
    differ = 0
    for zi in z:
        for s in (0.3, 1.0):
            c = CALM._scaled_values(zi, s)
            assert _margin(c["heaviness"], c["a_x"]) <= 0.0
        full, small = FILE.values(zi), FILE._scaled_values(zi, 0.3)
        differ += (_margin(full["heaviness"], full["a_x"]) > 0) != (
            _margin(small["heaviness"], small["a_x"]) > 0)
    assert differ > 0


@pytest.mark.parametrize("scale", [1.0, 0.5])
def test_the_compiled_draw_mirrors_as_the_airship_does(scale):
    z = np.random.default_rng(11).random((40, FILE.n_uniforms))
    mirrored = 0
    for zi in z:
        P = parameter_vector(CALM, zi, scale)
        np.testing.assert_array_equal(P, AirshipModel(CALM.draw(zi, scale)).P)
        mirrored += not np.array_equal(P, parameter_vector(FILE, zi, scale))
    assert mirrored >= 4


def test_the_trim_solver_agrees_with_the_mirror_on_drawn_airships():
    """Whole drawn airships (every range of the file), well away from the boundary: the raw
    draws without a trim have none from the solver, their mirrors have one."""
    z = np.random.default_rng(2).random((400, FILE.n_uniforms))
    checked = 0
    for zi in z:
        raw = FILE.values(zi)
        m = _margin(raw["heaviness"], raw["a_x"])
        if m <= 2e-4:
            continue
        with pytest.raises(ValueError, match="no station-keeping trim"):
            trim_station_keeping(AirshipModel(FILE.draw(zi)), (0.0, 0.0, 0.0))
        t = trim_station_keeping(AirshipModel(CALM.draw(zi)), (0.0, 0.0, 0.0))
        assert not t.saturated
        checked += 1
        if checked == 3:
            break
    assert checked == 3


def test_the_env_and_the_vector_env_draw_the_same_trimmable_airships():
    kw = {**ROBUST_DEFAULTS, "calm_trim_only": True}
    single = StationKeepingEnv(**kw)
    vec = StationKeepingVectorEnv(num_envs=2, **kw)
    plain = StationKeepingEnv(**ROBUST_DEFAULTS)
    assert single.parameters.calm_trim_only and not plain.parameters.calm_trim_only
    mirrored = 0
    for seed in range(40):
        single.reset(seed=seed)
        plain.reset(seed=seed)
        p, q = single.params, plain.params
        assert single.parameters.has_calm_trim(p.heaviness, p.a_x)
        assert p.heaviness == q.heaviness and p.a_z == q.a_z
        mirrored += p.a_x != q.a_x
        assert p.a_x == (pytest.approx(-q.a_x, rel=0, abs=1e-16) if p.a_x != q.a_x else q.a_x)
        np.testing.assert_array_equal(single._P, AirshipModel(p).P)
    assert mirrored >= 4
    assert_row_flies_as_the_single_env(single, vec, seed=20, n_steps=50)


@pytest.mark.parametrize("kwargs, exc, match", [
    ({"randomize": True, "calm_trim_only": "yes"}, TypeError, "calm_trim_only"),
    ({"randomize": True, "calm_trim_only": 1}, TypeError, "calm_trim_only"),
    ({"calm_trim_only": True}, ValueError, "calm_trim_only.*needs randomize=True"),
    ({"randomize": True, "calm_trim_only": True, "parameter_ranges": {"a_x": (-0.05, 0.03)}},
     ValueError, r"calm_trim_only.*centred on 0.*\(-0.05, 0.03\)"),
    ({"randomize": True, "calm_trim_only": True,
      "params": AirshipParams.as800().replace(a_x=0.01)}, ValueError,
     "calm_trim_only.*a_x = 0.01"),
])
def test_bad_calm_trim_arguments_raise_naming_them(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        StationKeepingEnv(**kwargs)


def test_the_distribution_refuses_a_flag_that_is_not_a_bool_and_keeps_it_in_copies():
    with pytest.raises(TypeError, match="calm_trim_only must be True or False"):
        ParameterDistribution(FILE.ranges, calm_trim_only="no")
    assert CALM.with_ranges(J_x=(40.0, 42.0)).calm_trim_only
    assert not CALM.with_ranges(calm_trim_only=False).calm_trim_only
    # without a drawn a_x nothing is mirrored
    no_ax = CALM.with_ranges(a_x=None)
    zi = np.full(no_ax.n_uniforms, 0.9)
    np.testing.assert_array_equal(no_ax.uniforms(zi), zi)
