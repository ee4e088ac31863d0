"""scripts/closed_loop_pole_map.py: the figure of docs/closed-loop.md is drawn from the committed
closed-loop reports, and what its caption says of them holds."""

from __future__ import annotations

import importlib.util

import pytest

from tests.helpers import ROOT

_spec = importlib.util.spec_from_file_location("closed_loop_pole_map",
                                               ROOT / "scripts" / "closed_loop_pole_map.py")
pole_map = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(pole_map)


@pytest.mark.parametrize("folder", [f for f, _ in pole_map.PANELS])
def test_headwind_and_crosswind_give_the_same_poles_where_the_loop_settles(folder):
    d = pole_map.direction_difference(pole_map.load(folder, "nominal"))
    assert d is not None and d < 1e-3


def test_the_panels_verdicts_are_the_reports():
    lines = {name: pole_map.status_line(pole_map.cases(pole_map.load(f, "nominal"), "headwind"))
             for f, name in pole_map.PANELS}
    assert lines == {"shipped PPO (robust)": "1-3 m/s no equilibrium, 4 m/s fail, 5 m/s pass",
                     "nominal PPO": "1-5 m/s pass", "LQR": "1-5 m/s pass", "LQI": "1-5 m/s pass"}


def test_the_figure_is_drawn(tmp_path):
    pytest.importorskip("matplotlib")
    out = pole_map.plot(out=tmp_path / "poles.png")
    assert out.stat().st_size > 10_000
    assert (ROOT / "docs" / "figures" / "closed_loop_poles_by_controller.png").is_file()
