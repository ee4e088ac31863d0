"""Roll out one episode of a policy: NPZ and CSV data, PNG plots, optionally a GIF.

Usage::

    python scripts/rollout.py --policy pretrained --seed 3 --wind 0 -4 0 --gif
    python scripts/rollout.py --policy lqr --out results/rollout_lqr
    python scripts/rollout.py --wind 0 -4 0 --turbulence 1 --gust 2 --as-built

``--turbulence K`` blows the handbook Dryden turbulence of the mean wind times K, ``--gust A``
a 1-cosine gust of A m/s across the mean wind (from its right) rising over 5 s from t = 40 s,
held 20 s; ``--as-built`` flies the actuators and sensors of the data file. A policy that
observes the integrated position error gets it.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from agents.controllers.registry import load_policy
from agents.evaluation.rollouts import plot_rollout, rollout, save_gif, save_rollout
from airship_gym import AirshipParams
from airship_gym.envs.sampling import Envelope
from airship_gym.simulation.wind import Gust
from airship_gym.util.validation import check_array, check_int, check_output_dir, check_real

#: The env's control period, s (one step of the rollout).
DT = 0.1


def check_args(ap: argparse.ArgumentParser, args) -> None:
    """Validate the arguments before any work (the wind within the airship's holdable
    envelope, at least one step, a writable ``--out``); exits naming the argument."""
    try:
        check_int(args.seed, "--seed", low=0)
        if args.wind is not None:
            w = check_array(args.wind, "--wind", (3,))
            Envelope.of(AirshipParams.as800()).check_wind(w, "--wind")
        check_real(args.seconds, "--seconds", low=DT)
        check_output_dir(args.out)
    except (TypeError, ValueError) as exc:
        ap.error(str(exc))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default="pretrained")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--wind", type=float, nargs=3, default=None, metavar=("N", "E", "D"),
                    help="wind NED, m/s (default: drawn from the seed)")
    ap.add_argument("--seconds", type=float, default=120.0, help="episode length, s (>= 0.1)")
    ap.add_argument("--formulation", default="kirchhoff", choices=["kirchhoff", "paper"])
    ap.add_argument("--turbulence", type=float, default=0.0,
                    help="scale on the handbook turbulence intensities (0: none)")
    ap.add_argument("--gust", type=float, default=0.0, help="gust amplitude, m/s (0: none)")
    ap.add_argument("--as-built", action="store_true", help="actuators and sensors as built")
    ap.add_argument("--gif", action="store_true", help="also write an animated GIF")
    ap.add_argument("--out", default="results/rollout")
    args = ap.parse_args(argv)
    check_args(ap, args)
    try:
        policy = load_policy(args.policy)
    except (TypeError, ValueError, FileNotFoundError) as exc:
        ap.error(f"--policy {args.policy}: {exc}")
    kw = {"formulation": args.formulation}
    if args.turbulence:
        kw["turbulence"] = args.turbulence
    if args.as_built:
        kw.update(actuators=True, sensor_noise=True)
    if args.gust:
        w = np.array(args.wind if args.wind is not None else (0.0, 0.0, 0.0), dtype=float)
        across = np.array([-w[1], w[0], 0.0]) if np.hypot(w[0], w[1]) > 0 else np.array(
            [0.0, 1.0, 0.0])
        kw["gust"] = Gust(args.gust, 5.0, across, start_time=40.0, hold_time=20.0)
    r = rollout(policy, seed=args.seed, wind_ned=args.wind, env_kwargs=kw,
                max_episode_steps=int(round(args.seconds / DT)), frames=args.gif)
    paths = save_rollout(r, args.out)
    paths.append(plot_rollout(r, f"{args.out}/rollout.png"))
    if args.gif:
        paths.append(save_gif(r["frames"], f"{args.out}/rollout.gif"))
    d = r["distance"]
    print(f"{r['policy']}: {len(r['actions'])} steps, terminated={r['terminated']}, "
          f"final distance {d[-1]:.2f} m, time within {r['radius']:g} m: "
          f"{(d[1:] <= r['radius']).mean():.2f}, return {r['rewards'].sum():.1f}")
    for p in paths:
        print(f"written: {p}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
