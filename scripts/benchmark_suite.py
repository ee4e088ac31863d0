"""Fly one controller on one evaluation suite and write its report (the reference table's rows).

Usage::

    python scripts/benchmark_suite.py mpc-oracle small --as-built
    python scripts/benchmark_suite.py mpc small --as-built --workers 2
    python scripts/benchmark_suite.py mpc-oracle small --actuator-limits reversible

Writes ``<out>/<controller>_<suite>_<bare|as_built>[_<limits>].json`` and ``.md`` (atomically)
and prints the suite score and its wind bins. The episodes are spread over ``--workers``
processes (the same episodes as in one: each is reset with its own seed).
"""

from __future__ import annotations

import argparse
import sys
import time


def main(argv=None) -> int:
    from agents.controllers.registry import load_policy
    from agents.evaluation.episodes import evaluate_policy_on_suite, markdown_comparison
    from agents.evaluation.suites import SUITES
    from agents.io import atomic_write_json, atomic_write_text

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policy", help="mpc | mpc-oracle | lqr | lqi | pretrained | nominal | folder")
    ap.add_argument("suite", choices=sorted(SUITES))
    ap.add_argument("--as-built", action="store_true",
                    help="actuator lags and rate limits, sensor noise (data file)")
    ap.add_argument("--actuator-limits", default=None, help="a named variant, e.g. reversible")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="docs/results/benchmark")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    kw = {"actuators": True, "sensor_noise": True} if args.as_built else {}
    if args.actuator_limits:
        kw["actuator_limits"] = args.actuator_limits
    try:
        policy = load_policy(args.policy)
    except (TypeError, ValueError, FileNotFoundError) as exc:
        ap.error(f"policy {args.policy}: {exc}")
    t0 = time.perf_counter()
    rep = evaluate_policy_on_suite(policy, args.suite, env_kwargs=kw,
                                   progress=not args.no_progress, workers=args.workers)
    rep["wall_s"] = time.perf_counter() - t0
    rep["command"] = "python scripts/benchmark_suite.py " + " ".join(
        sys.argv[1:] if argv is None else argv)
    tag = f"{args.policy}_{args.suite}_{'as_built' if args.as_built else 'bare'}"
    if args.actuator_limits:
        tag += f"_{args.actuator_limits}"
    atomic_write_json(f"{args.out}/{tag}.json", rep)
    atomic_write_text(f"{args.out}/{tag}.md", markdown_comparison([rep]))
    bins = " / ".join(f"{b['twr5_after30']:.2f}" for b in rep["by_wind_bin"])
    print(f"{tag}: TWR5 after 30 s {rep['summary']['twr5_after30']:.3f} (bins {bins}), "
          f"{rep['wall_s']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
