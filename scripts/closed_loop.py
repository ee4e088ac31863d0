"""The closed-loop pole check of a trained policy against the open-loop and LQR poles.

Usage::

    python scripts/closed_loop.py --policy pretrained           # sweep 0-5 m/s, 3 directions
    python scripts/closed_loop.py --policy runs/ppo --step 2.5 --out results/closed_loop

Writes ``<out>/closed_loop.json``, ``<out>/closed_loop.md`` and ``<out>/pole_map.png``.
"""

from __future__ import annotations

import argparse
import sys

from agents.closed_loop import check_policy, default_sweep, plot_pole_maps, summary_table
from agents.io import atomic_write_json, atomic_write_text
from agents.policies import load_policy


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default="pretrained")
    ap.add_argument("--wind-max", type=float, default=5.0, help="the training maximum, m/s")
    ap.add_argument("--step", type=float, default=1.0, help="wind step of the sweep, m/s")
    ap.add_argument("--settle", type=float, default=300.0, help="settling time, s")
    ap.add_argument("--no-lqr", action="store_true")
    ap.add_argument("--out", default="results/closed_loop")
    args = ap.parse_args(argv)
    policy = load_policy(args.policy, wind_max=args.wind_max)
    lqr = None if args.no_lqr else load_policy("lqr", wind_max=args.wind_max)
    report = check_policy(policy, default_sweep(args.wind_max, args.step), lqr=lqr,
                          settle_seconds=args.settle, progress=True)
    atomic_write_json(f"{args.out}/closed_loop.json", report)
    table = summary_table(report)
    atomic_write_text(f"{args.out}/closed_loop.md", table)
    plot_pole_maps(report, f"{args.out}/pole_map.png")
    print(table)
    print(f"written: {args.out}/closed_loop.json, closed_loop.md, pole_map.png")
    return 0 if report["summary"]["all_pass"] else 1


if __name__ == "__main__":
    sys.exit(main())
