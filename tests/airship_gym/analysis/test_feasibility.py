"""Trim feasibility of station keeping, and how suites and reports mark the cases.

In calm air the aerodynamics vanish, so the thrust of the two engines must carry the buoyancy
mismatch alone: ``2 T = |h| m_B g`` along the vertical, and the pitch settles where the
moments of gravity, buoyancy and thrust about the CV cancel,
``tan(theta) = -((1 + h) a_x - h x_e) / ((1 + h) a_z - h z_e)``, with the vectoring at
``sign(h) 90 deg - theta`` (:meth:`ParameterDistribution.has_calm_trim`).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from airship_gym import AirshipParams
from airship_gym.analysis.feasibility import (
    FEASIBLE,
    INFEASIBLE,
    REVERSIBLE_ONLY,
    classify,
    relaxed_limits,
    trim_feasibility,
)
from tests.helpers import ROOT

P0 = AirshipParams.as800()
CALM = (0.0, 0.0, 0.0)


def _pitch(p: AirshipParams) -> float:
    h = p.heaviness
    return math.atan(-((1 + h) * p.a_x - h * p.engine_x) / ((1 + h) * p.a_z - h * p.engine_z))


def _half_heaviness_force(p: AirshipParams) -> float:
    return abs(p.heaviness) * p.m_B * p.g / 2.0


def test_neutral_airship_in_calm_air_is_feasible_at_the_thrust_bound():
    f = trim_feasibility(P0, CALM)
    assert f.feasible and f.trim is not None
    np.testing.assert_allclose(f.trim.action, 0.0, atol=1e-12)
    assert set(f.trim.saturated) == {"thrust_starboard", "thrust_port"}
    assert f.excess["scaled"] == 0.0
    assert classify(P0, CALM) == FEASIBLE


def test_heavy_airship_in_calm_air_needs_the_heaviness_force_upwards():
    p = P0.with_heaviness(0.1)
    f = trim_feasibility(p, CALM)
    assert f.feasible
    u = f.trim.action
    assert u[0] == pytest.approx(_half_heaviness_force(p), rel=1e-9)  # 14.4158 N
    assert u[1] == pytest.approx(u[0], rel=1e-12)
    theta = _pitch(p)  # atan(0.04 / 0.53) = 4.316 deg
    assert f.trim.state[4] == pytest.approx(theta, abs=1e-9)
    assert u[2] == pytest.approx(math.pi / 2 - theta, abs=1e-9)


def test_light_airship_with_the_cg_aft_misses_by_the_pitch_angle():
    """h = -0.1, a_x = -0.05 m (the CG 5 cm aft of the CV): theta = atan(0.005 / 0.67) =
    +0.4276 deg, so the downward thrust needs the vectoring at -90.43 deg, or 14.42 N of
    reverse thrust per engine."""
    p = P0.replace(a_x=-0.05).with_heaviness(-0.1)
    f = trim_feasibility(p, CALM)
    assert not f.feasible and f.trim is None
    theta = _pitch(p)
    assert math.degrees(theta) == pytest.approx(0.42757, abs=1e-5)
    assert f.excess["vectoring_min"] == pytest.approx(theta, abs=1e-7)
    assert f.needed.action[2] == pytest.approx(-math.pi / 2 - theta, abs=1e-7)
    assert f.alone["vectoring"]["vectoring_min"] == pytest.approx(theta, abs=1e-7)
    assert f.alone["thrust"]["thrust_min"] == pytest.approx(_half_heaviness_force(p), rel=1e-7)
    assert f.alone["fins"] is None and f.alone["tail"] is None  # no airspeed: no fin force
    rev = trim_feasibility(p, CALM, "reversible")
    assert rev.feasible and rev.limits["name"] == "reversible"
    assert classify(p, CALM) == REVERSIBLE_ONLY
    # widening the vectoring to -100 deg alone is enough too
    assert trim_feasibility(p, CALM, {"vectoring_min": math.radians(-100.0)}).feasible
    d = f.as_dict()
    assert d["excess"]["vectoring_min"] == pytest.approx(0.42757, abs=1e-5)  # degrees
    assert d["needed"]["vectoring_deg"] == pytest.approx(-90.42757, abs=1e-5)


def test_too_heavy_for_the_engines_is_infeasible_with_either():
    """h = 0.2: 2 T = 0.2 m_B g = 57.66 N > 50 N; 3.83 N per engine beyond the maximum."""
    p = P0.with_heaviness(0.2)
    f = trim_feasibility(p, CALM)
    assert not f.feasible
    assert f.excess["thrust_max"] == pytest.approx(_half_heaviness_force(p) - 25.0, rel=1e-7)
    assert f.alone["thrust"]["thrust_max"] == pytest.approx(3.831551, abs=1e-6)
    assert f.needed.state[4] == pytest.approx(_pitch(p), abs=1e-8)  # atan(0.08 / 0.46)
    assert f.alone["vectoring"] is None
    assert classify(p, CALM) == INFEASIBLE


def test_headwind_makes_the_light_aft_cg_airship_feasible():
    # the Munk moment of a 2 m/s headwind pitches the nose so that -90 deg suffices
    p = P0.replace(a_x=-0.05).with_heaviness(-0.1)
    assert classify(p, (-2.0, 0.0, 0.0)) == FEASIBLE


def test_relaxed_limits_widen_only_the_named_groups():
    r = relaxed_limits(P0, ("vectoring",))
    assert (r.vectoring_min, r.vectoring_max) == (-math.pi, math.pi)
    assert (r.thrust_min, r.thrust_max, r.tail_thrust_max) == (0.0, 25.0, 5.0)
    r = relaxed_limits(P0)
    assert (r.thrust_min, r.thrust_max, r.tail_thrust_max) == (-100.0, 100.0, 20.0)
    assert r.fin_max_deflection == pytest.approx(math.radians(60.0))


def test_bad_input_is_refused_naming_it():
    with pytest.raises(TypeError, match="params must be an AirshipParams"):
        trim_feasibility("AS800", CALM)
    with pytest.raises(ValueError, match="wind_ned"):
        trim_feasibility(P0, (0.0, 0.0))
    with pytest.raises(ValueError, match=r"one of \['reversible'\]"):
        trim_feasibility(P0, CALM, "wide")
    with pytest.raises(ValueError, match="unknown actuator limits \\['thrust'\\]"):
        trim_feasibility(P0, CALM, {"thrust": 3.0})
    with pytest.raises(TypeError, match="limits must be"):
        trim_feasibility(P0, CALM, 3)


# ---------------------------------------------------------------------------- suites, reports
def test_suites_mark_each_episode_and_skip_airships_the_env_draws():
    from agents.evaluation.suites import EpisodeSpec, feasible_under, make_suite, with_feasibility

    light = P0.replace(a_x=-0.05).with_heaviness(-0.1)
    specs = [EpisodeSpec(0, 1, CALM, 0.0, 0), EpisodeSpec(1, 2, CALM, 0.0, 0, "light", light)]
    out = with_feasibility(specs)
    assert [s.feasibility for s in out] == [FEASIBLE, REVERSIBLE_ONLY]
    assert [s.feasibility for s in with_feasibility(specs, randomize=True)] == [None,
                                                                              REVERSIBLE_ONLY]
    assert with_feasibility(make_suite("smoke"))[0].feasibility == FEASIBLE
    assert feasible_under(REVERSIBLE_ONLY) is False
    assert feasible_under(REVERSIBLE_ONLY, "reversible") is True
    assert feasible_under(INFEASIBLE, "reversible") is False
    assert feasible_under(None) is None


def _episode(i, cls, twr, bin_=0, airship="nominal"):
    return {"index": i, "seed": i, "wind_speed": 0.5 + bin_, "airship": airship,
            "condition": "calm", "wind_bin": bin_, "wind_ned": [0.0, 0.0, 0.0], "steps": 10,
            "twr2": twr, "twr5": twr, "twr2_after30": twr, "twr5_after30": twr,
            "rms_horizontal": 1.0 - twr, "rms_vertical": 0.0, "p95_horizontal": 0.0,
            "p95_vertical": 0.0, "rms_horizontal_after30": 1.0 - twr, "thrust_Ns": 0.0,
            "saturated": 0.0, "action_rate": 0.0, "terminated": twr == 0.0,
            "diverged": False, "return": 0.0, "feasibility": cls}


def test_reports_score_the_feasible_cases_and_list_the_others():
    from agents.evaluation.episodes import _feasibility_report, markdown_comparison, summarize

    eps = [_episode(0, FEASIBLE, 1.0), _episode(1, FEASIBLE, 0.8, 1),
           _episode(2, REVERSIBLE_ONLY, 0.2, 0, "light_az+"), _episode(3, INFEASIBLE, 0.0, 1)]
    edges = np.array([0.0, 1.0, 2.0])
    rep = _feasibility_report(eps, None, edges)
    assert rep["feasibility"]["counts"] == {FEASIBLE: 2, REVERSIBLE_ONLY: 1, INFEASIBLE: 1,
                                            "unknown": 0}
    assert rep["feasible"]["summary"]["twr5_after30"] == pytest.approx(0.9)
    assert rep["feasible"]["summary"]["episodes"] == 2
    assert [b["episodes"] for b in rep["feasible"]["by_wind_bin"]] == [1, 1]
    assert rep["by_feasibility"][REVERSIBLE_ONLY]["twr5_after30"] == pytest.approx(0.2)
    assert [c["index"] for c in rep["infeasible_cases"]] == [2, 3]
    rev = _feasibility_report(eps, "reversible", edges)
    assert rev["feasible"]["summary"]["twr5_after30"] == pytest.approx(2.0 / 3.0)
    assert [c["index"] for c in rev["infeasible_cases"]] == [3]
    # the all-episodes summary keeps its meaning
    report = {"policy": "p", "suite": "t", "wind_max": 2.0, "envelope": 13.0,
              "summary": summarize(eps), "by_wind_bin": [
                  {"bin": b, "wind_low": float(edges[b]), "wind_high": float(edges[b + 1]),
                   "fraction_of_envelope": [0.0, 0.1],
                   **summarize([e for e in eps if e["wind_bin"] == b])} for b in range(2)],
              **rep}
    assert report["summary"]["twr5_after30"] == pytest.approx(0.5)
    md = markdown_comparison([report])
    assert "2 feasible, 1 feasible only with reversible actuators, 1 infeasible" in md
    assert "| TWR5 after 30 s | 0.900 |" in md
    assert "| 2 | light_az+ | calm | 0.50 | reversible_only |" in md
    assert "| reversible_only | 0.200 / 0.800 / 0.000 (1) |" in md
    old = {k: v for k, v in report.items() if k not in rep}  # a results file from before
    md_old = markdown_comparison([old])
    assert "feasib" not in md_old and "| TWR5 after 30 s | 0.500 |" in md_old


def test_a_trim_the_level_starts_miss_is_found_and_is_an_equilibrium():
    """A heavy airship with the CG aft in a 3.8 m/s headwind: its trim lies on a nose-up
    branch (pitch above 30 deg) that the level starts miss; the one found nulls all twelve
    derivatives with every actuator inside its limits."""
    from airship_gym import AirshipModel

    p = P0.replace(a_x=-0.05).with_heaviness(0.08)
    wind = (-3.8, 0.0, 0.0)
    f = trim_feasibility(p, wind, alone=False)
    assert f.feasible
    t = f.trim
    np.testing.assert_allclose(AirshipModel(p).derivatives(t.state, t.action, wind), 0.0,
                               atol=1e-9)
    lo, hi = AirshipModel(p).action_low, AirshipModel(p).action_high
    assert np.all(t.action >= lo - 1e-12) and np.all(t.action <= hi + 1e-12)
    assert math.degrees(t.state[4]) > 30.0


def test_the_map_script_classifies_its_cells():
    """The light airship with the CG aft: no trim in calm air within the AS800's limits
    (reversible only), one in a 2 m/s headwind (the test above)."""
    import importlib.util

    path = ROOT / "scripts" / "feasibility.py"
    spec = importlib.util.spec_from_file_location("feasibility_script", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    m = mod.feasibility_map(np.array([0.0, 2.0]), np.array([-0.1, 0.0]), -0.05, progress=False)
    assert m.tolist() == [[1, 0], [0, 0]]
