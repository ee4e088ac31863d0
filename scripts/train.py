"""Train a PPO station-keeping agent on the batched environment.

Usage::

    python scripts/train.py --run-dir runs/ppo_seed0                  # packaged defaults
    python scripts/train.py --run-dir runs/short --timesteps 200000   # a short run
    python scripts/train.py --run-dir runs/ppo_seed0 --resume         # continue after a stop
    python scripts/train.py --set learning_rate=1e-4 --set n_envs=64  # override hyperparameters

The run folder receives config.yml, command.txt, git_revision.txt, model.zip,
vecnormalize.pkl, metrics.json, evaluations.jsonl, checkpoints/ and tb/ (TensorBoard).
"""

from __future__ import annotations

import argparse
import shlex
import sys

import yaml

from agents.train_lib import load_hyperparams, train


def _override(text: str):
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected key=value, got {text!r}")
    key, value = text.split("=", 1)
    return key.strip(), yaml.safe_load(value)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run-dir", default="runs/ppo", help="run folder (created)")
    ap.add_argument("--hyperparams", default=None, help="rl-zoo3-style YAML (default: packaged)")
    ap.add_argument("--timesteps", type=float, default=None, help="total timesteps")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--resume", action="store_true", help="continue from the last checkpoint")
    ap.add_argument("--set", type=_override, action="append", default=[], metavar="KEY=VALUE",
                    help="override a hyperparameter (YAML value)")
    ap.add_argument("--checkpoint-every", type=float, default=5e5)
    ap.add_argument("--eval-every", type=float, default=2e6,
                    help="timesteps between smoke-suite evaluations (0: none)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--torch-threads", type=int, default=1)
    args = ap.parse_args(argv)
    hp = load_hyperparams(args.hyperparams, overrides=dict(args.set))
    result = train(args.run_dir, hp, seed=args.seed,
                   total_timesteps=None if args.timesteps is None else int(args.timesteps),
                   resume=args.resume, checkpoint_every=int(args.checkpoint_every),
                   eval_every=int(args.eval_every) or None, progress_bar=not args.no_progress,
                   torch_threads=args.torch_threads,
                   command=" ".join(shlex.quote(a) for a in ["scripts/train.py", *sys.argv[1:]]))
    print(f"trained {result.timesteps:,} timesteps in {result.wall_seconds:.0f} s "
          f"({result.timesteps_per_second:,.0f} timesteps/s) -> {result.run_dir}")
    if result.resumed_from is not None:
        print(f"resumed from {result.resumed_from:,} timesteps")
    return 0


if __name__ == "__main__":
    sys.exit(main())
