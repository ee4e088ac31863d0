"""Sweeps and seeds of the PPO agent on Ray Tune, and their results across seeds.

Usage::

    python scripts/sweep.py run agents/experiments/sweeps/smoothness.yml --out sweeps/smoothness
    python scripts/sweep.py run agents/experiments/sweeps/smoothness.yml --out sweeps/smoothness \\
        --resume
    python scripts/sweep.py run SWEEP.yml --out DIR --address ray://head:10001   # a cluster
    python scripts/sweep.py report sweeps/smoothness
    python scripts/sweep.py suites docs/studies/robust

``run`` checks the whole sweep file first (docs/sweeps.md has its format), starts a local Ray
on this machine (or joins ``--address`` / ``RAY_ADDRESS``), trains every trial into its own run
folder under ``DIR/tune/`` and writes the report; ``--resume`` restores the experiment of
``DIR`` after its driver stopped. ``report`` rebuilds ``DIR/report.json``, ``DIR/report.md``
and ``DIR/performance_profile.png`` from the trials' ``results.json`` files alone. ``suites``
aggregates evaluation reports of trained seeds (``scripts/evaluate.py``'s JSON, laid out as
``DIR/<configuration>/seed<k>/<suite>_as_built.json``) into ``DIR/report_suites.json`` and
``.md``: per configuration and suite the IQM and mean with their intervals, the wind bins (the
airships of ``mismatch``) as the tasks.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a sweep file")
    run.add_argument("sweep", help="the sweep file (YAML)")
    run.add_argument("--out", required=True, help="sweep folder (created)")
    run.add_argument("--address", default=None,
                     help="Ray cluster address (default RAY_ADDRESS, else a local Ray)")
    run.add_argument("--resume", action="store_true",
                     help="restore the experiment of --out (unfinished and errored trials)")
    run.add_argument("--cpus", type=int, default=None,
                     help="CPUs of the local Ray (default: the machine's)")
    run.add_argument("--reps", type=int, default=10_000,
                     help="bootstrap resamples of the report's intervals")
    rep = sub.add_parser("report", help="rebuild the report of a sweep folder")
    rep.add_argument("dir", help="the sweep folder")
    rep.add_argument("--reps", type=int, default=10_000,
                     help="bootstrap resamples of the intervals")
    sui = sub.add_parser("suites", help="aggregate evaluation reports across seeds: "
                         "DIR/<configuration>/seed<k>/<suite>_as_built.json")
    sui.add_argument("dir", help="the folder of configurations")
    sui.add_argument("--reps", type=int, default=10_000,
                     help="bootstrap resamples of the intervals")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")

    from agents.experiments.aggregate import write_report, write_suite_report

    if args.reps < 100:
        ap.error(f"--reps must be at least 100, got {args.reps}")
    writers = {"report": write_report, "suites": write_suite_report}
    if args.command in writers:
        if not Path(args.dir).is_dir():
            ap.error(f"{args.command}: {args.dir} is not a folder")
        try:
            report = writers[args.command](args.dir, reps=args.reps)
        except ValueError as e:
            ap.error(f"{args.command}: {e}")
        print(report["markdown"])
        return 0

    from agents.experiments.sweep import ClusterTokenError, load_sweep, run_sweep

    if args.cpus is not None and args.cpus < 1:
        ap.error(f"--cpus must be at least 1, got {args.cpus}")
    try:
        spec = load_sweep(args.sweep)
        out = Path(args.out)
        if out.exists() and not out.is_dir():
            raise ValueError(f"--out {out} is a file")
        grid = run_sweep(spec, out, address=args.address, resume=args.resume,
                         num_cpus=args.cpus)
    except ValueError as e:
        ap.error(str(e))
    except ClusterTokenError as e:  # one line: where the cluster's token goes
        print(f"{ap.prog}: --address: {e}", file=sys.stderr)
        return 2
    errors = [r for r in grid if r.error is not None]
    try:
        report = write_report(out, reps=args.reps)
    except ValueError as e:
        print(f"{ap.prog}: no report: {e} ({len(errors)} of {len(grid)} trials failed)",
              file=sys.stderr)
        return 1
    print(report["markdown"])
    print(f"written: {out}/report.json, report.md, performance_profile.png "
          f"({len(grid)} trials, {len(errors)} failed)")
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
