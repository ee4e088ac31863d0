"""The AS800 released in a wind with no thrust: it drifts with the air and swings in pitch and roll.

Prints the drift and the measured pendulum periods next to the exact ones, and writes a PNG.

Usage::

    python scripts/demo.py [--wind-north -2 --wind-east -2] [--seconds 120] [--out results/demo.png]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from airship_gym.analysis.demo import drift_and_swing, plot_drift


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--wind-north", type=float, default=-2.0, help="m/s, NED (towards north +)")
    ap.add_argument("--wind-east", type=float, default=-2.0, help="m/s, NED (towards east +)")
    ap.add_argument("--seconds", type=float, default=120.0)
    ap.add_argument("--out", default="results/demo.png")
    args = ap.parse_args(argv)
    r = drift_and_swing((args.wind_north, args.wind_east, 0.0), args.seconds)
    s = r.states
    v_ned = (s[-1, :3] - s[-11, :3]) / (r.t[-1] - r.t[-11])
    print(f"wind (NED)                 : {np.round(r.wind_ned, 2)} m/s")
    print(f"ground velocity at the end : {np.round(v_ned, 2)} m/s (drifting with the air)")
    print(f"airspeed at the end        : {r.airspeed[-1]:.3f} m/s (from {r.airspeed[0]:.2f})")
    print(f"drift after {args.seconds:.0f} s          : {np.hypot(*s[-1, :2]):.1f} m")
    print(f"pitch pendulum period      : {r.pitch_period:.3f} s (exact hover: "
          f"{r.pitch_period_exact:.3f} s)")
    print(f"roll pendulum period       : {r.roll_period:.3f} s (exact hover: "
          f"{r.roll_period_exact:.3f} s)")
    plot_drift(r, args.out)
    print(f"plot                       : {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
