"""The robustness suites: named mismatched airships and turbulent, gusty episodes."""

from __future__ import annotations

import numpy as np
import pytest

from agents.controllers.base import ConstantPolicy
from agents.evaluation.episodes import run_episodes
from agents.evaluation.suites import make_suite, mismatch_airships
from airship_gym import AirshipParams
from airship_gym.envs.vector import StationKeepingVectorEnv
from airship_gym.parameters.uncertainty import ParameterDistribution


def test_mismatch_airships_are_the_named_corners_and_draws():
    p = AirshipParams.as800()
    a = mismatch_airships()
    assert len(a) == 12 + 20
    h = a["heavy_az+"]
    assert h.heaviness == pytest.approx(0.10) and h.a_z == pytest.approx(0.66)
    assert a["light_az-"].heaviness == pytest.approx(-0.10)
    assert a["light_az-"].a_z == pytest.approx(0.54)
    assert a["inertia-20"].J_y == pytest.approx(0.8 * p.J_y)
    assert a["drag+30"].eta_Cdc == pytest.approx(1.3 * p.eta_Cdc)
    assert a["munk+20"].eta_k == pytest.approx(0.96)
    assert a["fins-20"].fin_efficiency == pytest.approx(0.56)
    dist = ParameterDistribution.from_file()
    for k in range(1, 21):
        d = a[f"draw{k:02d}"]
        lo, hi = dist.ranges["heaviness"]
        assert lo <= d.heaviness <= hi
    assert mismatch_airships()["draw07"] == a["draw07"]  # fixed seed


def test_mismatch_suite_flies_each_airship_on_the_small_episodes():
    specs = make_suite("mismatch")
    small = make_suite("small")
    assert len(specs) == 640
    heavy = [s for s in specs if s.airship == "heavy_az+"]
    assert len(heavy) == 20 and [s.wind_bin for s in heavy].count(0) == 4
    assert {(s.seed, s.wind_ned) for s in heavy} <= {(s.seed, s.wind_ned) for s in small}


def test_turbulence_suite_is_small_with_turbulence_then_gusts():
    specs = make_suite("turbulence")
    assert len(specs) == 200
    assert all(s.turbulence == 1.0 for s in specs)
    assert all(s.gust is None for s in specs[:100])
    assert all(s.gust is not None and 30.0 <= s.gust.start_time <= 80.0 for s in specs[100:])


def test_suite_airships_and_gusts_reach_the_episodes():
    specs = [s for s in make_suite("mismatch") if s.wind_bin == 4][:3]
    venv_params = []
    out = run_episodes(ConstantPolicy(np.zeros(7)), specs, max_episode_steps=5)
    assert [e["airship"] for e in out["episodes"]] == [s.airship for s in specs]
    v = StationKeepingVectorEnv(num_envs=3)
    v.reset(seed=[s.seed for s in specs],
            options={"wind_ned": [s.wind_ned for s in specs],
                     "params": [s.params for s in specs]})
    venv_params = v.sub_env_values("params")
    assert venv_params == [s.params for s in specs]
    with pytest.raises(ValueError, match="one value per sub-environment"):
        v.reset(seed=0, options={"params": [specs[0].params]})
