"""Train a PPO station-keeping agent on the batched environment.

Usage::

    python scripts/train.py --run-dir runs/ppo_seed0                  # packaged defaults
    python scripts/train.py --run-dir runs/short --timesteps 200000   # a short run
    python scripts/train.py --run-dir runs/ppo_seed0 --resume         # continue after a stop
    python scripts/train.py --run-dir runs/ppo_seed0 --resume --timesteps 3e7  # extend it
    python scripts/train.py --set learning_rate=1e-4 --set n_envs=64  # override hyperparameters
    python scripts/train.py --env-id airship_gym/StationKeeping-v1 --run-dir runs/robust

The run folder receives config.yml, command.txt, git_revision.txt, model.zip,
vecnormalize.pkl, metrics.json, evaluations.jsonl, checkpoints/ and tb/ (TensorBoard).
``--resume`` continues exactly from the newest complete checkpoint with the run's config.yml;
``--seed``, ``--set`` and ``--hyperparams`` given with it must agree with that configuration.
"""

from __future__ import annotations

import argparse
import logging
import math
import shlex
import sys

import yaml

from agents.training.hyperparams import load_hyperparams
from agents.training.train import train


def _override(text: str):
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected key=value, got {text!r}")
    key, value = text.split("=", 1)
    return key.strip(), yaml.safe_load(value)


def _count(text: str) -> int:
    """A positive whole number of timesteps, also written with an exponent (2e7)."""
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (value > 0 and math.isfinite(value) and value == int(value)):
        raise argparse.ArgumentTypeError(f"must be a positive whole number of timesteps, "
                                         f"got {text!r}")
    return int(value)


def _count_or_zero(text: str) -> int:
    try:
        if float(text) == 0:
            return 0
    except ValueError:
        pass
    return _count(text)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run-dir", default="runs/ppo", help="run folder (created)")
    ap.add_argument("--hyperparams", default=None, help="rl-zoo3-style YAML (default: packaged)")
    ap.add_argument("--env-id", default=None,
                    help="registered env id (default airship_gym/StationKeeping-v0; "
                         "airship_gym/StationKeeping-v1 is the robust task)")
    ap.add_argument("--timesteps", type=_count, default=None,
                    help="total timesteps (with --resume: a larger total extends the run)")
    ap.add_argument("--seed", type=int, default=None, help="seed (default 0)")
    ap.add_argument("--resume", action="store_true",
                    help="continue from the newest complete checkpoint")
    ap.add_argument("--set", type=_override, action="append", default=[], metavar="KEY=VALUE",
                    help="override a hyperparameter (YAML value)")
    ap.add_argument("--checkpoint-every", type=_count, default=500_000)
    ap.add_argument("--eval-every", type=_count_or_zero, default=2_000_000,
                    help="timesteps between smoke-suite evaluations (0: none)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--torch-threads", type=int, default=1,
                    help="torch threads of the update (the rollout runs on one); more than one "
                         "only with the machine to itself")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        hp = None if args.hyperparams is None else load_hyperparams(
            args.hyperparams, **({} if args.env_id is None else {"env_id": args.env_id}))
        result = train(args.run_dir, hp, seed=args.seed, total_timesteps=args.timesteps,
                       resume=args.resume, checkpoint_every=args.checkpoint_every,
                       eval_every=args.eval_every or None, progress_bar=not args.no_progress,
                       torch_threads=args.torch_threads, overrides=dict(args.set),
                       env_id=args.env_id,
                       command=" ".join(shlex.quote(a)
                                        for a in ["scripts/train.py", *sys.argv[1:]]))
    except ValueError as e:
        print(f"{ap.prog}: error: {e}", file=sys.stderr)
        return 2
    print(f"trained {result.timesteps:,} timesteps in {result.wall_seconds:.0f} s "
          f"({result.timesteps_per_second:,.0f} timesteps/s over all segments) -> "
          f"{result.run_dir}")
    if result.resumed_from is not None:
        print(f"resumed from {result.checkpoint} ({result.resumed_from:,} timesteps)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
