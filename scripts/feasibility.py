"""Trim feasibility of station keeping: a map over headwind and heaviness, and the suites' cases.

For each cell of a grid of headwind speed (0-6 m/s) and heaviness (-0.15..+0.15), and for
three CG positions along the keel (``a_x`` = -0.05, 0, +0.05 m: the ends of the data file's
range and the AS800's), whether the station-keeping trim exists within the AS800's actuator
limits, only with the ``"reversible"`` variant, or with neither
(:func:`airship_gym.analysis.feasibility.classify`). Then the same for every episode of the
``small``, ``mismatch`` and ``turbulence`` suites (the episode's airship in its mean wind),
with the needed actuator values of each case without a trim.

Usage::

    python scripts/feasibility.py             # docs/figures/feasibility_map.png and
                                              # docs/results/feasibility/{map,suites}.json
    python scripts/feasibility.py --quick     # a coarse grid (for a look)
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from airship_gym import AirshipParams
from airship_gym.analysis.feasibility import CLASSES, classify, trim_feasibility
from airship_gym.util.io import atomic_write, atomic_write_text

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from agents.evaluation.suites import make_suite, with_feasibility  # noqa: E402

#: CG positions along the keel of the map's panels, m (the data file's range ends and 0).
A_X = (-0.05, 0.0, 0.05)
_CODE = {c: i for i, c in enumerate(CLASSES)}


def feasibility_map(winds, heaviness, a_x: float, progress: bool = True) -> np.ndarray:
    """Class codes (0 feasible, 1 reversible only, 2 infeasible), shape (heaviness, winds),
    of the AS800 with CG offset ``a_x`` in a headwind (heading north, wind from the nose)."""
    p0 = AirshipParams.as800().replace(a_x=a_x)
    out = np.zeros((len(heaviness), len(winds)), dtype=int)
    cells = [(i, j) for i in range(len(heaviness)) for j in range(len(winds))]
    for i, j in tqdm(cells, desc=f"map a_x = {a_x:+.2f} m", disable=not progress, leave=False):
        p = p0.with_heaviness(float(heaviness[i]))
        out[i, j] = _CODE[classify(p, (-float(winds[j]), 0.0, 0.0))]
    return out


def suite_counts(progress: bool = True) -> dict:
    """Per suite: episodes of each class, and the cases without a trim with what they need."""
    out = {}
    for name in ("small", "mismatch", "turbulence"):
        specs = with_feasibility(make_suite(name), progress=progress)
        counts = {c: sum(s.feasibility == c for s in specs) for c in CLASSES}
        cases = []
        for s in specs:
            if s.feasibility == "feasible":
                continue
            p = s.params if s.params is not None else AirshipParams.as800()
            f = trim_feasibility(p, s.wind_ned).as_dict()
            cases.append({"index": s.index, "airship": s.airship, "condition": s.condition,
                          "wind_speed": s.wind_speed, "wind_ned": list(s.wind_ned),
                          "class": s.feasibility, "heaviness": p.heaviness, "a_x": p.a_x,
                          "needed": f["needed"], "excess": f["excess"], "alone": f["alone"]})
        out[name] = {"episodes": len(specs), "counts": counts,
                     "infeasible_default": counts["reversible_only"] + counts["infeasible"],
                     "infeasible_reversible": counts["infeasible"], "cases": cases}
    return out


def plot(winds, heaviness, maps: dict, path: Path, dpi: int = 120) -> None:
    """The map figure: one panel per ``a_x``, nominal classes as colours, the reversible
    variant's boundary as a line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    cmap = ListedColormap(["#cfe8cf", "#f6d28b", "#e58f8f"])
    fig, axes = plt.subplots(1, len(maps), figsize=(4.2 * len(maps), 4.0), sharey=True,
                             constrained_layout=True)
    dw = (winds[1] - winds[0]) / 2 if len(winds) > 1 else 0.5
    dh = (heaviness[1] - heaviness[0]) / 2 if len(heaviness) > 1 else 0.005
    extent = [winds[0] - dw, winds[-1] + dw, heaviness[0] - dh, heaviness[-1] + dh]
    for ax, (a_x, m) in zip(np.atleast_1d(axes), maps.items(), strict=True):
        ax.imshow(m, origin="lower", aspect="auto", extent=extent, cmap=cmap, vmin=0, vmax=2,
                  interpolation="nearest")
        nominal = (m == 0).astype(float)
        reversible = (m <= 1).astype(float)
        if 0 < nominal.sum() < nominal.size:
            ax.contour(winds, heaviness, nominal, levels=[0.5], colors="k", linewidths=1.0)
        if 0 < reversible.sum() < reversible.size:
            ax.contour(winds, heaviness, reversible, levels=[0.5], colors="k",
                       linewidths=1.2, linestyles="--")
        n_bad = int((m > 0).sum())
        ax.set_title(f"a_x = {a_x:+.2f} m: {n_bad} of {m.size} cells without a trim",
                     fontsize=9)
        ax.set_xlabel("headwind (m/s)")
    np.atleast_1d(axes)[0].set_ylabel("heaviness (m - m_B) / m_B")
    handles = [Patch(color=cmap(0), label="trim within the AS800 limits"),
               Patch(color=cmap(1), label="only with reversible, +/-120 deg"),
               Patch(color=cmap(2), label="no trim with either"),
               plt.Line2D([], [], color="k", lw=1.0, label="AS800 limits: boundary"),
               plt.Line2D([], [], color="k", lw=1.2, ls="--", label="reversible: boundary")]
    fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=8,
               bbox_to_anchor=(0.5, -0.12))
    fig.suptitle("Station-keeping trim feasibility (AS800, nose into the wind)", fontsize=10)
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi, bbox_inches="tight",
                                               format="png"))
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--figure", type=Path, default=ROOT / "docs/figures/feasibility_map.png",
                    help="the map PNG (default docs/figures/feasibility_map.png)")
    ap.add_argument("--out", type=Path, default=ROOT / "docs/results/feasibility",
                    help="folder of map.json and suites.json (default docs/results/feasibility)")
    ap.add_argument("--quick", action="store_true", help="a coarse grid (7 x 7 per panel)")
    ap.add_argument("--no-suites", action="store_true", help="skip the suites' counts")
    args = ap.parse_args(argv)
    n_w, n_h = (7, 7) if args.quick else (31, 31)
    winds = np.linspace(0.0, 6.0, n_w)
    heaviness = np.linspace(-0.15, 0.15, n_h)
    t0 = time.time()
    maps = {a: feasibility_map(winds, heaviness, a) for a in A_X}
    args.out.mkdir(parents=True, exist_ok=True)
    data = {"winds": winds.tolist(), "heaviness": heaviness.tolist(),
            "classes": list(CLASSES), "note": "codes index classes; rows heaviness, "
            "columns headwind; AS800 with a_x replaced, nose into the wind",
            "maps": {f"{a:+.2f}": m.tolist() for a, m in maps.items()},
            "counts": {f"{a:+.2f}": {c: int((m == k).sum()) for k, c in enumerate(CLASSES)}
                       for a, m in maps.items()},
            "seconds": round(time.time() - t0, 1)}
    atomic_write_text(args.out / "map.json", json.dumps(data, indent=1) + "\n")
    plot(winds, heaviness, maps, args.figure)
    print(f"map: {data['counts']} ({data['seconds']} s) -> {args.figure}")
    if not args.no_suites:
        t1 = time.time()
        suites = suite_counts()
        suites["seconds"] = round(time.time() - t1, 1)
        atomic_write_text(args.out / "suites.json", json.dumps(_clean(suites), indent=1) + "\n")
        for name, s in suites.items():
            if name == "seconds":
                continue
            print(f"{name}: {s['episodes']} episodes, {s['counts']}")
            for c in s["cases"]:
                if name == "mismatch":
                    print(f"  {c['airship']:>10s} wind {c['wind_speed']:.2f} m/s: {c['class']}")
    return 0


def _clean(v):
    """``v`` with non-finite floats as None (strict JSON)."""
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


if __name__ == "__main__":
    raise SystemExit(main())
