"""The closed-loop check's pass rule and margins on loops whose answers are known by hand.

Pass rule: every mode but the calm-air symmetry has ``Re s <= -0.01`` 1/s and every oscillatory
mode ``zeta >= 0.04`` (both inclusive). Gain margin: the feedback scaled by ``k``; on the
scalar loop ``x+ = a x + b k K x`` it is stable exactly for ``|a + b k K| < 1``. Delay margin:
``d`` extra steps between the controller and the plant; on the integrator loop
``x+ = x - g a_{k-d}``, ``a = x`` the characteristic polynomial is ``z^(d+1) - z^d + g``, whose
roots the tests take from ``np.roots``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.closed_loop.check import (
    DECAY_RATE_MIN,
    GAIN_MARGIN_REQUIRED,
    ZETA_MIN,
    _mode_rows,
    _radius,
    delay_margin,
    gain_margin,
    modal_criteria,
)
from agents.closed_loop.loop import ClosedLoop, LoopBlocks, loop_matrix
from airship_gym import AirshipModel
from tests.helpers import ROOT

EDGE_TOL = 1e-5  # the bisection stops at 1e-6


def scalar_blocks(a, b, K, n_m=0, G_o=None, G_m=None, Pi_m=None, K_obs=None):
    """One plant state, one action, ``o = x`` (the action memory not observed)."""
    return LoopBlocks(P_x=[[a]], P_a=[[b]], O_x=[[1.0]], O_a=[[0.0]],
                      Pi_o=[[K if K_obs is None else K_obs]],
                      Pi_m=np.zeros((1, n_m)) if Pi_m is None else Pi_m,
                      G_o=np.zeros((n_m, 1)) if G_o is None else G_o,
                      G_m=np.zeros((n_m, n_m)) if G_m is None else G_m)


def max_stable_delay(poly_of_d, d_max=20):
    """Largest d such that every delay 0..d has all roots inside the unit circle."""
    last = None
    for d in range(d_max + 1):
        if np.max(np.abs(np.roots(poly_of_d(d)))) < 1.0:
            last = d
        else:
            break
    return last


# ----------------------------------------------------------------------------- pass rule
def rows(s_list):
    s = np.array(s_list, dtype=complex)
    return _mode_rows(s, np.ones((1, len(s))), ["pitch"])


def pair(zeta, wn=1.0):
    re, im = -zeta * wn, wn * math.sqrt(1 - zeta ** 2)
    return [complex(re, im), complex(re, -im)]


@pytest.mark.parametrize("zeta, passed", [(0.039, False), (0.04, True), (0.041, True)])
def test_an_oscillation_passes_from_a_damping_ratio_of_0_04(zeta, passed):
    """A pair at 1 rad/s (Re s = -zeta, so it decays fast enough in each case)."""
    assert ZETA_MIN == 0.04
    decay, damping = modal_criteria(rows(pair(zeta) + [-2.0]))
    assert decay["passed"] is True
    assert damping["value"] == pytest.approx(zeta, rel=1e-12)
    assert damping["passed"] is passed
    assert (damping["reason"] is None) is passed
    if not passed:
        assert damping["reason"] == ("least damped oscillation (pitch, 1.00 rad/s) has damping "
                                     "ratio 0.039, not >= 0.04")


@pytest.mark.parametrize("re, passed", [(-0.009, False), (-0.01, True), (-0.011, True)])
def test_a_mode_passes_from_a_decay_rate_of_0_01_per_second(re, passed):
    """A real mode decaying at Re s = -0.009 1/s (time constant 111 s) fails; the 100 s of
    -0.01 passes; a real mode is not judged by its damping ratio (1 here)."""
    assert DECAY_RATE_MIN == 0.01
    decay, damping = modal_criteria(rows([re, -1.0]))
    assert decay["value"] == re and decay["passed"] is passed
    assert damping["value"] is None and damping["passed"] is True  # no oscillation
    if not passed:
        assert decay["reason"] == ("slowest mode (pitch) has Re s = -0.0090 1/s, not <= -0.01 "
                                   "(time constant 111 s)")


def test_a_well_damped_slow_oscillation_fails_on_its_decay_alone():
    """zeta 0.5 at 0.015 rad/s: Re s = -0.0075, too slow; the damping passes."""
    decay, damping = modal_criteria(rows(pair(0.5, wn=0.015)))
    assert decay["passed"] is False and decay["value"] == pytest.approx(-0.0075, rel=1e-12)
    assert damping["passed"] is True and damping["value"] == pytest.approx(0.5, rel=1e-12)


def test_modal_criteria_reject_bad_arguments():
    with pytest.raises(ValueError, match="modes must hold"):
        modal_criteria([])
    with pytest.raises(ValueError, match="zeta_min must be"):
        modal_criteria(rows([-1.0]), zeta_min=float("nan"))


# ----------------------------------------------------------------------------- loop matrix
def test_the_loop_matrix_is_the_block_formula_and_the_register_a_shift():
    """Random blocks (plant 3, action 2, observation 4, memory 1): gain 1 and no delay give
    the module's block matrix; gain k scales the controller's rows only; a delay of 3 adds two
    action-sized blocks, a_{k-2}' = a_{k-1} and a_{k-3}' = a_{k-2}, and the plant steps on
    a_{k-3}."""
    rng = np.random.default_rng(5)
    B = LoopBlocks(*(rng.normal(size=sh) for sh in
                     [(3, 3), (3, 2), (4, 3), (4, 2), (2, 4), (2, 1), (1, 4), (1, 1)]))
    P_x, P_a, O_x, O_a, Pi_o, Pi_m, G_o, G_m = (B.P_x, B.P_a, B.O_x, B.O_a, B.Pi_o, B.Pi_m,
                                                 B.G_o, B.G_m)
    for k in (1.0, 0.3):
        ref = np.block([[P_x + k * P_a @ Pi_o @ O_x, k * P_a @ Pi_o @ O_a, k * P_a @ Pi_m],
                        [k * Pi_o @ O_x, k * Pi_o @ O_a, k * Pi_m],
                        [G_o @ O_x, G_o @ O_a, G_m]])
        np.testing.assert_allclose(loop_matrix(B, gain=k), ref, rtol=1e-14, atol=1e-14)
    M3 = loop_matrix(B, delay=3)
    assert M3.shape == (10, 10)
    ctrl = np.hstack([Pi_o @ O_x, Pi_o @ O_a, Pi_m])
    np.testing.assert_allclose(M3[3:5, :6], ctrl, rtol=1e-14)
    np.testing.assert_array_equal(M3[3:5, 6:], 0.0)
    np.testing.assert_array_equal(M3[:3, :3], P_x)
    np.testing.assert_array_equal(M3[:3, 3:6], 0.0)  # the plant no longer sees a_k
    np.testing.assert_array_equal(M3[:3, 8:10], P_a)  # but a_{k-3}
    np.testing.assert_array_equal(M3[6:8, 3:5], np.eye(2))
    np.testing.assert_array_equal(M3[8:10, 6:8], np.eye(2))
    M1 = loop_matrix(B, delay=1)
    assert M1.shape == (6, 6)
    np.testing.assert_array_equal(M1[:3, 3:5], P_a)  # a_prev is a_{k-1}


def test_loop_matrix_and_blocks_reject_bad_arguments():
    B = scalar_blocks(0.5, 1.0, 0.1)
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match="delay must be"):
            loop_matrix(B, delay=bad)
    with pytest.raises(ValueError, match="gain must be finite"):
        loop_matrix(B, gain=math.inf)
    with pytest.raises(TypeError, match="blocks must be LoopBlocks"):
        loop_matrix(np.eye(2))
    with pytest.raises(ValueError, match=r"LoopBlocks.Pi_o must have shape \(1, 1\)"):
        LoopBlocks([[1.0]], [[1.0]], [[1.0]], [[0.0]], [[1.0, 2.0]], np.zeros((1, 0)),
                   np.zeros((0, 1)), np.zeros((0, 0)))
    with pytest.raises(ValueError, match="scan must be"):
        gain_margin(B, scan=(1.5, 4.0))
    with pytest.raises(ValueError, match="max_steps must be"):
        delay_margin(B, max_steps=-1)


# ----------------------------------------------------------------------------- gain margin
@pytest.mark.parametrize("a, bK, low, high, covers", [
    (1.2, -0.8, 0.25, 2.75, True),      # |1.2 - 0.8 k| < 1: an unstable plant
    (1.2, -1.6, 0.125, 1.375, False),   # twice the gain: the interval halves
    (0.5, -0.25, 0.0, 4.0, True),       # stable at k = 0, up to k = 6: the scan's end
])
def test_the_gain_margin_of_a_scalar_loop_is_where_a_plus_bkK_is_inside_the_unit_circle(
        a, bK, low, high, covers):
    gm = gain_margin(scalar_blocks(a, 1.0, bK))
    assert gm["low"] == pytest.approx(low, abs=EDGE_TOL)
    assert gm["high"] == pytest.approx(high, abs=EDGE_TOL)
    assert gm["covers_required"] is covers
    assert gm["required"] == list(GAIN_MARGIN_REQUIRED) == [0.5, 2.0]
    assert gm["low_at_scan_limit"] is (low == 0.0)
    assert gm["high_at_scan_limit"] is (high == 4.0)
    if low > 0:
        assert gm["low_db"] == pytest.approx(20 * math.log10(low), abs=1e-3)


def test_an_unstable_loop_has_no_gain_margin():
    gm = gain_margin(scalar_blocks(1.2, 1.0, 0.5))  # 1.7 at k = 1
    assert gm["low"] is None and gm["high"] is None and gm["covers_required"] is False
    assert delay_margin(scalar_blocks(1.2, 1.0, 0.5))["steps"] is None


class _ScalarLoop(ClosedLoop):
    """The scalar loop inside the check's own machinery: the plant's first state is
    ``x0+ = 1.2 x0 + 0.5 a_0``, the other eleven halve each step, the observation is ``x0``;
    the controller is found by central differences of ``act`` like any other policy."""

    A0, B0 = 1.2, 0.5

    def phi(self, x, a):
        y = 0.5 * np.asarray(x, dtype=float)
        y[0] = self.A0 * x[0] + self.B0 * a[0]
        return y

    def obs(self, x, a_prev):
        return np.array([x[0]])


class _Proportional:
    name = "proportional"

    def __init__(self, K):
        self.K = K

    def act(self, o):
        a = np.zeros(7)
        a[0] = self.K * o[0]
        return a


class _Integral:
    """``a_0 = -K m``, ``m+ = m + o``: a controller with memory (the memory interface)."""

    name = "integral"
    memory_size = 1

    def __init__(self, K):
        self.K, self.m = K, np.zeros(1)

    def reset(self):
        self.m = np.zeros(1)

    def get_memory(self):
        return self.m.copy()

    def set_memory(self, m):
        self.m = np.array(m, dtype=float)

    def act(self, o):
        a = np.zeros(7)
        a[0] = -self.K * self.m[0]
        self.m = self.m + o[0]
        return a


def test_the_loop_s_own_blocks_give_the_scalar_margins():
    """1.2 x + 0.5 (-1.6) k x: stable for k in (0.25, 2.75); delay d: the roots of
    z^(d+1) - 1.2 z^d + 0.8, all eleven other plant poles at 0.5 and the command memory at 0."""
    loop = _ScalarLoop(_Proportional(-1.6), AirshipModel(), (0.0, 0.0, 0.0))
    B = loop.jacobian_blocks(np.zeros(loop.n))
    gm = gain_margin(B)
    assert gm["low"] == pytest.approx(0.25, abs=EDGE_TOL)
    assert gm["high"] == pytest.approx(2.75, abs=EDGE_TOL)
    want = max_stable_delay(lambda d: np.r_[1.0, -1.2, np.zeros(d - 1), 0.8] if d else
                            [1.0, -0.4])
    assert want == 1  # z^2 - 1.2 z + 0.8: |z|^2 = 0.8; d = 2 has a root outside
    assert delay_margin(B)["steps"] == want


def test_a_controller_with_memory_gets_its_margins_through_the_memory_interface():
    """Integral control of x+ = 0.5 x + b a (b K = 0.25): (z - 0.5)(z - 1) + b K k, stable
    for 0 < k < 2 (Jury: k b K > 0 and 0.5 + k b K < 1); with d steps of delay the
    polynomial is z^d (z - 0.5)(z - 1) + b K."""

    class Loop(_ScalarLoop):
        A0, B0 = 0.5, 1.0

    loop = Loop(_Integral(0.25), AirshipModel(), (0.0, 0.0, 0.0))
    assert loop.n_mem == 1
    B = loop.jacobian_blocks(np.zeros(loop.n))
    gm = gain_margin(B)
    assert 0.0 < gm["low"] < EDGE_TOL and not gm["low_at_scan_limit"]  # k = 0: mu = 1
    assert gm["high"] == pytest.approx(2.0, abs=EDGE_TOL)
    want = max_stable_delay(lambda d: np.polyadd(np.r_[np.polymul([1, -0.5], [1, -1]),
                                                       np.zeros(d)], [0.25]))
    assert want is not None and want >= 1
    dm = delay_margin(B)
    assert dm["steps"] == want and dm["first_unstable"] == want + 1
    assert dm["seconds"] == pytest.approx(0.1 * want)


@pytest.mark.parametrize("g", [0.5, 0.3, 0.1])
def test_the_delay_margin_of_an_integrator_loop_is_that_of_its_characteristic_polynomial(g):
    """x+ = x - g a_{k-d}, a = x: z^(d+1) - z^d + g; the loop's nonzero poles are its roots
    and the largest stable d is the check's margin: 2, 4 and 15 steps for g = 0.5, 0.3 and
    0.1 (near pi / (2 g) - 1 for small g: the integrator's 90 deg of phase at its crossover
    g / dt, lost to the delay)."""
    B = scalar_blocks(1.0, -g, 1.0)

    def poly(d):
        return np.r_[1.0, -1.0, np.zeros(d - 1), g] if d else [1.0, g - 1.0]

    want = max_stable_delay(poly)
    assert want == {0.5: 2, 0.3: 4, 0.1: 15}[g]
    for d in (0, 2, want + 1):
        mu = np.linalg.eigvals(loop_matrix(B, delay=d))
        roots = np.roots(poly(d))
        nonzero = np.sort_complex(mu[np.abs(mu) > 1e-9])
        np.testing.assert_allclose(nonzero, np.sort_complex(roots), atol=1e-7)
    dm = delay_margin(B)
    assert dm["steps"] == want and dm["first_unstable"] == want + 1 and not dm["at_limit"]


def test_a_loop_stable_with_every_delay_reports_the_scan_limit():
    dm = delay_margin(scalar_blocks(0.5, 1.0, 0.1), max_steps=20)  # |roots| < 1 for any d
    assert dm["steps"] == 20 and dm["at_limit"] and dm["first_unstable"] is None
    assert dm["seconds"] == 2.0


def test_the_symmetry_is_left_out_of_the_margins():
    """Two plant states: x0 neutral and unobserved (an exact unit pole along e0, at every
    gain and delay), x1 the scalar loop of 1.2 - 0.8 k. Without the symmetry the loop is never
    stable; with it the margins are x1's: (0.25, 2.75)."""
    B = LoopBlocks(P_x=np.diag([1.0, 1.2]), P_a=[[0.0], [1.0]], O_x=[[0.0, 1.0]], O_a=[[0.0]],
                   Pi_o=[[-0.8]], Pi_m=np.zeros((1, 0)), G_o=np.zeros((0, 1)),
                   G_m=np.zeros((0, 0)))
    e0 = np.array([1.0, 0.0, 0.0])
    assert gain_margin(B)["low"] is None
    assert _radius(loop_matrix(B), e0) == pytest.approx(0.4, abs=1e-12)
    gm = gain_margin(B, sym=e0)
    assert gm["low"] == pytest.approx(0.25, abs=EDGE_TOL)
    assert gm["high"] == pytest.approx(2.75, abs=EDGE_TOL)
    want = max_stable_delay(lambda d: np.r_[1.0, -1.2, np.zeros(d - 1), 0.8] if d else
                            [1.0, -0.4])
    assert delay_margin(B, sym=e0)["steps"] == want


# ----------------------------------------------------------------------------- scripts
def _script(name):
    import importlib.util

    path = ROOT / "scripts" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"{name}_script", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_script_checks_directions_and_named_airships(capsys, tmp_path):
    """``--directions`` takes names of DIRECTIONS only; ``--airship`` is a whole airship of
    the mismatch suite (10 % heavy, a_z x 1.1 for ``heavy_az+``) and refuses a second
    heaviness on top."""
    script = _script("closed_loop")
    assert list(script.directions("headwind, crosswind")) == ["headwind", "crosswind"]
    assert script.directions("crosswind") == {"crosswind": 90.0}
    for bad in ("north", "", ","):
        with pytest.raises(ValueError, match="--directions must be"):
            script.directions(bad)
    for argv, msg in ((["--directions", "north"], "--directions must be"),
                      (["--airship", "heavy_az+", "--heaviness", "0.1"], "is a whole airship")):
        with pytest.raises(SystemExit):
            script.main([*argv, "--out", str(tmp_path / "o")])
        assert msg in capsys.readouterr().err
    import argparse

    args = argparse.Namespace(airship="heavy_az+", heaviness=0.0, a_z_scale=1.0,
                              formulation="kirchhoff")
    p, base = script.model_from(args).params, AirshipModel().params
    assert p.heaviness == pytest.approx(0.10, abs=1e-12)
    assert p.a_z == pytest.approx(1.1 * base.a_z, rel=1e-12)
    assert script.rounded({"a": [1.23456789, 2], "b": -math.inf}) == {"a": [1.23457, 2],
                                                                      "b": -math.inf}


def test_the_summary_counts_windy_points_and_takes_the_narrowest_margins(tmp_path):
    """Three windy points and calm air: two pass (gain intervals (0.3, 4+) and (0.6, 1.5),
    delay margins 5 and 2), one fails without margins; the summary counts the windy ones, takes
    the interval every point covers, (0.6, 1.5), and the smallest delay, 2."""
    import json

    def entry(status, zeta, real, gm, dm, old="pass"):
        return {"status": status, "min_zeta_oscillatory": zeta, "max_real": real,
                "gain_margin": gm, "delay_margin": dm, "old_rule": {"status": old}}

    def gmr(lo, hi, at=False):
        return {"low": lo, "high": hi, "high_at_scan_limit": at,
                "covers_required": lo < 0.5 and hi > 2.0}

    cases = [{"speed": 0.0, "policy": entry("saturated", None, 0.0, None, None, "saturated")},
             {"speed": 1.0, "policy": entry("pass", 0.05, -0.02, gmr(0.3, 4.0, True),
                                            {"steps": 5})},
             {"speed": 2.0, "policy": entry("pass", 0.2, -0.05, gmr(0.6, 1.5), {"steps": 2},
                                            old="fail")},
             {"speed": 3.0, "policy": entry("no equilibrium", 0.01, 0.3, None, None,
                                            "no equilibrium")}]
    report = {"policy": "lqi", "airship": "nominal", "cases": cases, "command": "c"}
    (tmp_path / "lqi" / "nominal").mkdir(parents=True)
    (tmp_path / "lqi" / "nominal" / "closed_loop.json").write_text(json.dumps(report))
    mod = _script("closed_loop_summary")
    r = mod.row(report)
    assert (r["winds"], r["pass"], r["no_equilibrium"], r["pass_6db"], r["old_pass"]) \
        == (3, 2, 1, 1, 1)
    assert r["calm"] == "saturated" and r["min_zeta"] == 0.05 and r["max_real"] == -0.02
    assert (r["gain_low"], r["gain_high"], r["delay_min"]) == (0.6, 1.5, 2)
    assert mod.main([str(tmp_path)]) == 0
    text = (tmp_path / "summary.md").read_text()
    assert "| lqi | nominal | 2 (1) of 3 | 0 | 0 | 1 | 1 | saturated | 0.050 | -0.020 | " \
        "0.60 - 1.50 | 2 |" in text


def test_the_meaning_line_says_the_verdict_and_the_margins_in_words():
    """A pass at Re s = -0.02 (time constant 50 s), the least damped oscillation 0.12, gain
    interval (0.45, 1.04) and no extra step of delay; a fail on a heave oscillation damped
    0.028 at 1.09 rad/s."""
    from agents.closed_loop.check import meaning

    def verdict(status, modes, gm, dm):
        return {"status": status, "criteria": modal_criteria(rows_named(modes)),
                "gain_margin": gm, "delay_margin": dm}

    def rows_named(modes):
        out = []
        for dof, s in modes:
            out += _mode_rows(np.array(s, dtype=complex), np.ones((1, len(s))), [dof])
        return out

    gm = {"low": 0.45, "high": 1.04, "high_at_scan_limit": False, "covers_required": False}
    dm = {"steps": 0, "seconds": 0.0, "at_limit": False, "dt": 0.1}
    z = 0.12
    v = verdict("pass", [("roll", pair(z, 3.84)), ("sway", [-0.02])], gm, dm)
    assert meaning(v) == ("stable and damped: every disturbance dies out within 50 s (time "
                          "constant), the least damped oscillation has damping ratio 0.12; "
                          "stays stable with its feedback scaled from 0.45 to 1.04 (less than "
                          "6 dB), but not with one extra step (0.1 s) of command delay")
    v = verdict("fail", [("heave", pair(0.028, 1.09)), ("sway", [-0.02])],
                dict(gm, low=0.3, high=4.0, high_at_scan_limit=True, covers_required=True),
                dict(dm, steps=7, seconds=0.7))
    assert meaning(v) == ("too lightly damped: the heave oscillation at 1.09 rad/s has damping "
                          "ratio 0.028 (< 0.04); stays stable with its feedback scaled from "
                          "0.30 to >= 4 (covers 6 dB) and with up to 7 extra steps (0.7 s) of "
                          "command delay")
    v["status"] = "no equilibrium"
    assert meaning(v).startswith("the loop never comes to rest here")


@pytest.mark.slow
def test_the_shipped_default_s_margins_are_what_its_nonlinear_loop_does():
    """The shipped default at its 5 m/s equilibrium (its own loop: actuator lags and
    integrator): the linear margins end at k = 1.04 and at d = 0; flown on the nonlinear loop
    for 300 s from 0.5 deg of pitch, it returns with its own gain (5e-7 of state deviation) and
    with 0.9 of it, but keeps swinging with 1.1 of it (0.28) and with one extra step of command
    delay (0.06) (docs/closed-loop.md)."""
    from agents.closed_loop.check import _open_loop, analyse_loop
    from agents.closed_loop.loop import env_loop_class
    from agents.controllers.registry import load_policy

    pol = load_policy("robust")
    model = AirshipModel()
    wind = np.array([-5.0, 0.0, 0.0])
    ol = _open_loop(model, wind)
    loop = env_loop_class(pol.env_kwargs)(pol, model, wind)
    cl = analyse_loop(loop, loop.initial_state(ol["trim_state"], ol["trim_action"]), 900.0)
    gm, dm = gain_margin(cl["blocks"]), delay_margin(cl["blocks"])
    assert gm["high"] == pytest.approx(1.038, abs=0.002) and dm["steps"] == 0
    z = cl["z"]
    nx = loop.n_plant
    a_star = loop.split(z)[1]

    def final_deviation(k, d, steps=3000):
        x, prev, reg = z[:nx].copy(), a_star.copy(), [a_star.copy()] * d
        x[4] += math.radians(0.5)
        dev = []
        for _ in range(steps):
            a = np.clip(a_star + k * (loop.controller(loop.obs(x, prev))[0] - a_star), -1, 1)
            reg.append(a)
            x, prev = loop.phi(x, reg.pop(0)), a
            dev.append(np.linalg.norm(x[:12] - z[:12]))
        return max(dev[-500:])

    assert final_deviation(1.0, 0) < 1e-5
    assert final_deviation(0.9, 0) < 1e-3
    assert final_deviation(1.1, 0) > 0.05
    assert final_deviation(1.0, 1) > 0.01
