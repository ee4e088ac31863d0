"""Imitate the oracle MPC (DAgger) into a PPO run folder.

Usage::

    python scripts/imitate.py --out runs/imitation                 # packaged defaults
    python scripts/imitate.py --out runs/imitation --iterations 5 --resume   # continue, extend
    python scripts/imitate.py --out runs/small --iterations 2 --steps-per-iteration 800 \\
        --num-envs 8 --workers 2 --epochs 10

The defaults are agents/training/imitation.yml (``--settings`` for another file). The run
folder loads as a policy (``load_policy(RUN_DIR)``) and warm-starts a PPO run
(``--set init_from=RUN_DIR`` of scripts/train.py). ``--resume`` continues after the last
complete iteration with the run's settings (``--iterations`` may grow, ``--workers`` may
change).
"""

from __future__ import annotations

import argparse
import sys

from agents.training.imitation import TEACHERS, imitate


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, metavar="RUN_DIR", help="run folder (created)")
    ap.add_argument("--settings", default=None,
                    help="YAML of settings (default: agents/training/imitation.yml)")
    ap.add_argument("--iterations", type=int, default=None, help="DAgger iterations")
    ap.add_argument("--steps-per-iteration", type=int, default=None,
                    help="airship-steps labelled per iteration (a multiple of --num-envs)")
    ap.add_argument("--num-envs", type=int, default=None, help="airships flown side by side")
    ap.add_argument("--workers", type=int, default=None,
                    help="processes that fly and label the airships")
    ap.add_argument("--epochs", type=int, default=None,
                    help="passes over the aggregate per iteration")
    ap.add_argument("--seed", type=int, default=None, help="seed")
    ap.add_argument("--teacher", default=None, choices=TEACHERS,
                    help="the MPC that labels (default: the settings', mpc-oracle)")
    ap.add_argument("--resume", action="store_true",
                    help="continue after the last complete iteration")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    try:
        manifest = imitate(args.out, iterations=args.iterations,
                           steps_per_iteration=args.steps_per_iteration,
                           num_envs=args.num_envs, workers=args.workers, epochs=args.epochs,
                           seed=args.seed, resume=args.resume, settings=args.settings,
                           overrides={"teacher": args.teacher},
                           progress=not args.no_progress)
    except (ValueError, FileExistsError) as e:
        print(f"{ap.prog}: error: {e}", file=sys.stderr)
        return 2
    for e in manifest["iterations"]:
        print(f"iteration {e['iteration']}: {e['rows']:,} steps labelled "
              f"(aggregate {e['aggregate_rows']:,}), beta {e['beta']:.3g}, labels "
              f"{e['label_seconds']:.0f} s, training {e['train_seconds']:.0f} s, loss on the "
              f"new steps {e['loss_new_before']:.4f}, on the aggregate {e['loss_after']:.4f}")
    t = manifest.get("totals", {})
    print(f"{t.get('labelled_steps', 0):,} steps labelled in {t.get('label_seconds', 0):.0f} s, "
          f"student trained in {t.get('train_seconds', 0):.0f} s -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
