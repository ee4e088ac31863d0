"""One table over many closed-loop reports: per controller and airship, the pass counts by the
pass rule and by the former rule, the least damping, the slowest decay, the gain margin every
point covers and the smallest delay margin.

Usage::

    python scripts/closed_loop_summary.py docs/results/closed_loop

reads ``<folder>/<controller>/<airship>/closed_loop.json`` (``scripts/closed_loop.py``'s
reports) and writes ``<folder>/summary.md`` (and prints it).
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

from agents.closed_loop.check import summarize
from agents.io import atomic_write_text

#: Order of the rows.
CONTROLLERS = ("ppo-robust", "ppo-nominal", "lqr", "lqi")
AIRSHIPS = ("nominal", "heavy_az+", "heavy_az-", "light_az+", "light_az-")


def _fmt(v, spec=".3f", none="-"):
    return none if v is None else format(v, spec)


def row(report: dict) -> dict:
    """The overview of one report: windy points only (calm air apart)."""
    cases = report["cases"]
    windy = [c["policy"] for c in cases if c["speed"] > 0]
    calm = [c["policy"] for c in cases if c["speed"] == 0]
    at_eq = [p for p in windy if p["status"] != "no equilibrium"]
    osc = [p["min_zeta_oscillatory"] for p in at_eq if p["min_zeta_oscillatory"] is not None]
    gms = [p["gain_margin"] for p in at_eq if p.get("gain_margin")]
    stable = [g for g in gms if g["low"] is not None]
    dms = [p["delay_margin"] for p in at_eq if p.get("delay_margin")]
    s = summarize(windy)
    return {
        "controller": report["policy"], "airship": report.get("airship", "?"),
        "winds": s["winds"], "pass": s["passed"], "fail": s["failed"],
        "saturated": s["saturated"], "no_equilibrium": s["no_equilibrium"],
        "old_pass": s["old_rule_passed"], "pass_6db": s["passed_with_6db"],
        "calm": calm[0]["status"] if calm else "-",
        "min_zeta": min(osc) if osc else None,
        "max_real": max(p["max_real"] for p in at_eq) if at_eq else None,
        "gain_low": max(g["low"] for g in stable) if stable else None,
        "gain_high": min(g["high"] for g in stable) if stable else None,
        "gain_high_at_limit": bool(stable) and all(g["high_at_scan_limit"] for g in stable),
        "unstable_at_1": len(gms) - len(stable),
        "delay_min": min((d["steps"] for d in dms if d["steps"] is not None), default=None),
        "delay_unstable": sum(d["steps"] is None for d in dms),
        "command": report.get("command"),
    }


def table(rows: list[dict]) -> str:
    head = ("| controller | airship | pass (6 dB) | fail | saturated | no equilibrium | old rule "
            "pass | calm air | least damping ratio | slowest Re s (1/s) | gain margin every "
            "point covers | smallest delay margin (steps) |")
    lines = [head, "|---|---|---:|---:|---:|---:|---:|---|---:|---:|---|---:|"]
    for r in rows:
        if r["gain_low"] is None:
            gain = "-"
        else:
            hi = f">= {r['gain_high']:g}" if r["gain_high_at_limit"] else f"{r['gain_high']:.2f}"
            gain = f"{r['gain_low']:.2f} - {hi}"
        if r["unstable_at_1"]:
            gain += f" ({r['unstable_at_1']} unstable at k = 1)"
        lines.append(
            f"| {r['controller']} | {r['airship']} | {r['pass']} ({r['pass_6db']}) of "
            f"{r['winds']} | {r['fail']} | {r['saturated']} | {r['no_equilibrium']} | "
            f"{r['old_pass']} | {r['calm']} | {_fmt(r['min_zeta'])} | {_fmt(r['max_real'])} | "
            f"{gain} | {_fmt(r['delay_min'], 'd')} |")
    return "\n".join(lines) + "\n"


def collect(folder: Path) -> list[dict]:
    rows = [row(json.loads(p.read_text())) for p in sorted(folder.glob("*/*/closed_loop.json"))]

    def key(r):
        c = CONTROLLERS.index(r["controller"]) if r["controller"] in CONTROLLERS else 99
        a = AIRSHIPS.index(r["airship"]) if r["airship"] in AIRSHIPS else 99
        return c, a, r["controller"], r["airship"]

    return sorted(rows, key=key)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path)
    args = ap.parse_args(argv)
    if not args.folder.is_dir():
        ap.error(f"folder: {args.folder} is not a directory")
    rows = collect(args.folder)
    if not rows:
        ap.error(f"folder: no */*/closed_loop.json under {args.folder}")
    command = "python scripts/closed_loop_summary.py " + shlex.join(
        sys.argv[1:] if argv is None else [str(a) for a in argv])
    text = (f"Made by `{command}` from the reports below it (each made by the command in its "
            "own files). Windy points only (headwind and crosswind, 1-5 m/s); calm air in its "
            "own column. Least damping ratio, slowest Re s, gain and delay margins over the "
            "windy points with an equilibrium.\n\n" + table(rows) + "\nCommands:\n\n"
            + "".join(f"- `{r['command']}`\n" for r in rows if r["command"]))
    atomic_write_text(args.folder / "summary.md", text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
