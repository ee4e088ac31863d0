"""One pole map per controller from the committed closed-loop reports, for docs/closed-loop.md.

Usage::

    python scripts/closed_loop_pole_map.py                      # the figure of the docs
    python scripts/closed_loop_pole_map.py --airship heavy_az+ --out /tmp/poles.png

reads ``docs/results/closed_loop/<controller>/<airship>/closed_loop.json`` (the reports of
``scripts/closed_loop.py``, listed with their commands in ``docs/results/closed_loop/summary.md``)
and draws, for the shipped PPO (robust), the nominal PPO, the LQR and the LQI, the closed-loop
poles at 1 to 5 m/s of one wind direction (headwind: the loop is symmetric about the vertical,
so a crosswind gives the same poles; the script checks that and prints the largest difference
at the points with an equilibrium). Top row: the modes that matter (the upper half plane, the
conjugates left out, ``-3 <= Re s <= 0.6`` 1/s, ``Im s <= 5.6`` rad/s; the number of poles
outside, the fast actuator and command-memory modes, is in each title). Bottom row: the slow
modes near the origin. The shaded band is what the pass rule refuses (``Re s > -0.01`` or a
damping ratio below 0.04; the 0.04 line is drawn); unstable poles (``Re s > 0``) are ringed in
red. Open markers: winds where the loop has no equilibrium (it settles into a limit cycle; its
poles are those of the linearization about the cycle's mean, shown for what they hint at, not
judged). Writes ``docs/figures/closed_loop_poles_by_controller.png`` by default.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results" / "closed_loop"
OUT = ROOT / "docs" / "figures" / "closed_loop_poles_by_controller.png"

#: (folder under RESULTS, public name) per panel.
PANELS = (("robust", "shipped PPO (robust)"), ("nominal", "nominal PPO"), ("lqr", "LQR"),
          ("lqi", "LQI"))
#: The pass rule's bounds (agents/closed_loop.py: DECAY_RATE_MIN, ZETA_MIN).
DECAY_RATE_MIN, ZETA_MIN = 0.01, 0.04
#: Axes of the top row (Re s low, high; Im s high) and of the bottom row's zoom.
VIEW = (-3.0, 0.6, 5.6)
ZOOM = (-0.35, 0.05, 0.6)


def load(controller: str, airship: str) -> dict:
    return json.loads((RESULTS / controller / airship / "closed_loop.json").read_text())


def cases(report: dict, direction: str) -> list[dict]:
    """The windy cases of one direction, by speed."""
    return sorted((c for c in report["cases"] if c["direction"] == direction and c["speed"] > 0),
                  key=lambda c: c["speed"])


def poles(case: dict) -> np.ndarray:
    """The case's closed-loop poles as complex numbers (s, 1/s), all of them."""
    p = np.array(case["policy"]["poles"], dtype=float).reshape(-1, 2)
    return p[:, 0] + 1j * p[:, 1]


def direction_difference(report: dict, a: str = "headwind", b: str = "crosswind") -> float | None:
    """The largest difference (1/s) between the sorted poles of directions ``a`` and ``b`` at the
    same speed, over the speeds where both have an equilibrium (None if there are none)."""
    other = {c["speed"]: c for c in cases(report, b)}
    worst = None
    for c in cases(report, a):
        o = other.get(c["speed"])
        if o is None or "no equilibrium" in (c["policy"]["status"], o["policy"]["status"]):
            continue
        pa, pb = np.sort_complex(poles(c)), np.sort_complex(poles(o))
        if pa.shape != pb.shape:
            return float("inf")
        keep = pa.real > -1e8  # the command memory's z = 0 poles, written as -1e9
        d = float(np.max(np.abs(pa[keep] - pb[keep]))) if keep.any() else 0.0
        worst = d if worst is None else max(worst, d)
    return worst


def status_line(report_cases: list[dict]) -> str:
    """``"1-3 m/s no equilibrium, 4 fail, 5 pass"``: each run of equal verdicts once."""
    runs: list[list] = []
    for c in report_cases:
        st = c["policy"]["status"]
        if runs and runs[-1][2] == st:
            runs[-1][1] = c["speed"]
        else:
            runs.append([c["speed"], c["speed"], st])
    parts = [(f"{a:g}" if a == b else f"{a:g}-{b:g}") + f" m/s {st}" for a, b, st in runs]
    return ", ".join(parts)


def _refused_region(ax, lo, hi, top) -> None:
    """Shade what the pass rule refuses and draw its two bounds."""
    slope = ZETA_MIN / np.sqrt(1.0 - ZETA_MIN ** 2)  # zeta = 0.04: Re s = -slope * Im s
    y = np.array([0.0, top])
    ax.fill_betweenx(y, -slope * y, [hi, hi], color="tab:red", alpha=0.08, lw=0)
    ax.fill_betweenx(y, [-DECAY_RATE_MIN] * 2, [hi, hi], color="tab:red", alpha=0.08, lw=0)
    ax.plot(-slope * y, y, color="tab:red", lw=0.9, ls="--")
    ax.axvline(-DECAY_RATE_MIN, color="tab:red", lw=0.6, ls=":")
    ax.axvline(0.0, color="k", lw=0.7)
    ax.set_xlim(lo, hi)
    ax.set_ylim(-0.02 * top, top)
    ax.grid(alpha=0.3)


def _scatter(ax, report_cases, cmap, vmax, window) -> tuple[int, int]:
    """Draw the poles of ``report_cases`` inside ``window``; return (outside, unstable) counts
    over the upper half plane."""
    lo, hi, top = window
    outside = unstable = 0
    for c in report_cases:
        s = poles(c)
        s = s[s.imag >= -1e-9]
        inside = (s.real >= lo) & (s.real <= hi) & (s.imag <= top)
        outside += int(np.sum(~inside))
        colour = cmap((c["speed"] - 0.5) / vmax)
        settled = c["policy"]["status"] != "no equilibrium"
        ax.scatter(s[inside].real, s[inside].imag, s=26, marker="o", linewidths=1.2,
                   facecolors=colour if settled else "none", edgecolors=colour, zorder=3)
        for crit in c["policy"].get("criteria", []) if c["policy"]["status"] == "fail" else []:
            mode = crit.get("mode") or {}
            if crit["name"] in ("decay", "damping") and crit["passed"] is False and "s" in mode:
                re, im = mode["s"][0], abs(mode["s"][1])
                if lo <= re <= hi and im <= top:
                    ax.annotate(f"fails at {c['speed']:g} m/s:\n{mode.get('dof', '')}, "
                                f"{crit['name']} {crit['value']:.3f}", (re, im),
                                xytext=(0.55, 0.45), textcoords="axes fraction", fontsize=7,
                                color="tab:red", arrowprops={"arrowstyle": "->", "lw": 0.7,
                                                             "color": "tab:red"})
        bad = inside & (s.real > 0)
        unstable += int(np.sum(s.real > 0))
        ax.scatter(s[bad].real, s[bad].imag, s=110, marker="o", facecolors="none",
                   edgecolors="tab:red", linewidths=1.6, zorder=4)
    return outside, unstable


def plot(airship: str = "nominal", direction: str = "headwind", out: Path = OUT) -> Path:
    from matplotlib.lines import Line2D

    from airship_gym.util.plotting import atomic_savefig, pyplot

    plt = pyplot()
    reports = [(name, load(folder, airship)) for folder, name in PANELS]
    speeds = sorted({c["speed"] for _, r in reports for c in cases(r, direction)})
    vmax = max(speeds)
    cmap = plt.get_cmap("viridis")
    fig, axes = plt.subplots(2, len(reports), figsize=(3.5 * len(reports), 6.9),
                             gridspec_kw={"height_ratios": [1.35, 1.0]})
    for k, (name, rep) in enumerate(reports):
        rc = cases(rep, direction)
        top, bottom = axes[0, k], axes[1, k]
        _refused_region(top, *VIEW)
        _refused_region(bottom, *ZOOM)
        outside, unstable = _scatter(top, rc, cmap, vmax, VIEW)
        _scatter(bottom, rc, cmap, vmax, ZOOM)
        n = len(rc[0]["policy"]["poles"]) if rc else 0
        top.set_title(f"{name}\n{n} poles per wind; {outside} of {n * len(rc)} (upper half) "
                      f"outside\n{status_line(rc)}", fontsize=8)
        if unstable:
            top.text(0.02, 0.02, f"{unstable} unstable (ringed)", transform=top.transAxes,
                     fontsize=7, color="tab:red")
        bottom.set_xlabel("Re s (1/s)")
        top.add_patch(plt.Rectangle((ZOOM[0], 0.0), ZOOM[1] - ZOOM[0], ZOOM[2], fill=False,
                                    lw=0.6, ls="-", color="0.4"))
    axes[0, 0].set_ylabel("Im s (rad/s)")
    axes[1, 0].set_ylabel("Im s (rad/s), slow modes")
    handles = [Line2D([], [], ls="", marker="o", color=cmap((v - 0.5) / vmax), label=f"{v:g} m/s")
               for v in speeds]
    handles += [Line2D([], [], ls="", marker="o", mfc="none", color="0.3",
                       label="no equilibrium (limit cycle)"),
                Line2D([], [], ls="", marker="o", mfc="none", ms=10, color="tab:red",
                       label="unstable (Re s > 0)"),
                Line2D([], [], color="tab:red", ls="--", lw=0.9, label="damping ratio 0.04"),
                Line2D([], [], color="tab:red", ls=":", lw=0.6, label="Re s = -0.01")]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=7.5,
               frameon=False)
    fig.suptitle(f"Closed-loop poles, {airship} AS800, {direction} 1-{vmax:g} m/s "
                 "(shaded: refused by the pass rule; the box in the top row is the bottom row)",
                 fontsize=9)
    fig.tight_layout(rect=(0, 0.05, 1, 0.97))
    out = atomic_savefig(fig, out, dpi=110)
    plt.close(fig)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--airship", default="nominal",
                    help="nominal | heavy_az+ | heavy_az- | light_az+ | light_az-")
    ap.add_argument("--direction", default="headwind", choices=("headwind", "crosswind"))
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    for folder, _name in PANELS:
        if not (RESULTS / folder / args.airship / "closed_loop.json").is_file():
            ap.error(f"no report {RESULTS / folder / args.airship / 'closed_loop.json'}")
    for folder, name in PANELS:
        d = direction_difference(load(folder, args.airship))
        print(f"{name}: headwind vs crosswind, largest pole difference at the points with an "
              f"equilibrium: {'-' if d is None else f'{d:.1e} 1/s'}")
    print(plot(args.airship, args.direction, args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
