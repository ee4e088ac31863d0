"""The closed-loop pole check of a trained policy against the open-loop and LQR poles.

Usage::

    python scripts/closed_loop.py --policy pretrained           # sweep 0-5 m/s, 3 directions
    python scripts/closed_loop.py --policy runs/ppo --step 2.5 --out results/closed_loop
    python scripts/closed_loop.py --policy pretrained --heaviness 0.1 --a-z-scale 1.1
    python scripts/closed_loop.py --policy lqi --airship heavy_az+ --directions headwind,crosswind

The airship the loop flies is the nominal AS800 unless ``--airship`` (a named airship of the
``mismatch`` suite, e.g. ``heavy_az+``), ``--heaviness``, ``--a-z-scale`` or ``--formulation``
say otherwise (the policy and the LQR stay what they are: a policy trained
on the nominal airship is then checked on another one). The loop holds the env-side states the
policy trained with (actuator lags, delayed command, integrator: the ``env_kwargs`` of its
run), or the as-built actuators with ``--as-built``; the LQR flies the same loop. Writes
``<out>/closed_loop.json``, ``<out>/closed_loop.md`` and ``<out>/pole_map.png`` (not with
``--no-plot``); both files record the command that made them. The table's columns and the
pass rule are those of :func:`agents.closed_loop.report.summary_table`; the exit status is 0 when
every windy point passes or is saturated.
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import sys

from agents.closed_loop.check import DIRECTIONS, check_policy, default_sweep
from agents.closed_loop.loop import SETTLE_SECONDS, env_loop_class
from agents.closed_loop.report import plot_pole_maps, summary_table
from agents.controllers.registry import load_policy
from agents.io import atomic_write_json, atomic_write_text
from airship_gym.envs.plant import EnvPlant
from airship_gym.envs.sampling import Envelope
from airship_gym.util.validation import check_output_dir, check_real

#: Control period of the loop, s (``check_policy``'s default).
DT = 0.1


def model_from(args):
    """The airship of the check: the AS800 (or the named ``--airship``) with the heaviness and
    ``a_z`` factor asked for."""
    from airship_gym import AirshipModel, AirshipParams

    p = AirshipParams.as800()
    if getattr(args, "airship", "nominal") not in (None, "nominal"):
        from agents.evaluation.suites import mismatch_airships

        p = mismatch_airships(draws=0)[args.airship]
    if args.heaviness:
        p = p.with_heaviness(args.heaviness)
    if args.a_z_scale != 1.0:
        p = p.replace(a_z=p.a_z * args.a_z_scale)
    return AirshipModel(p, formulation=args.formulation)


def check_args(ap: argparse.ArgumentParser, args):
    """Validate the arguments before any work; exits naming the argument. Returns the
    airship of the check (:func:`model_from`)."""
    try:
        check_real(args.heaviness, "--heaviness", low=-1.0, low_open=True)
        check_real(args.a_z_scale, "--a-z-scale", low=0.0, low_open=True)
        try:
            model = model_from(args)
        except ValueError as exc:
            raise ValueError(f"--heaviness {args.heaviness:g} --a-z-scale {args.a_z_scale:g}: "
                             f"{exc}") from None
        top = Envelope.of(model.params).wind_horizontal
        wind_max = check_real(args.wind_max, "--wind-max", low=0.0, high=top)
        step = check_real(args.step, "--step", low=0.0, low_open=True)
        if wind_max > 0 and step > wind_max:
            raise ValueError(f"--step ({step:g} m/s) must not exceed --wind-max ({wind_max:g} "
                             "m/s): the sweep would check calm air only")
        check_real(args.settle, "--settle", low=DT)
        if args.airship != "nominal" and (args.heaviness or args.a_z_scale != 1.0):
            raise ValueError(f"--airship {args.airship} is a whole airship: give it without "
                             "--heaviness and --a-z-scale")
        directions(args.directions)
        check_output_dir(args.out)
    except (TypeError, ValueError) as exc:
        ap.error(str(exc))
    return model


def rounded(obj, digits: int = 6):
    """``obj`` with every finite float rounded to ``digits`` significant digits (``--compact``)."""
    if isinstance(obj, float):
        return float(f"{obj:.{digits}g}") if math.isfinite(obj) else obj
    if isinstance(obj, dict):
        return {k: rounded(v, digits) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [rounded(v, digits) for v in obj]
    return obj


def directions(text: str) -> dict:
    """``--directions``: comma-separated names of :data:`agents.closed_loop.check.DIRECTIONS`."""
    names = [t.strip() for t in str(text).split(",") if t.strip()]
    bad = [n for n in names if n not in DIRECTIONS]
    if not names or bad:
        raise ValueError(f"--directions must be a comma-separated list of {sorted(DIRECTIONS)}, "
                         f"got {text!r}")
    return {n: DIRECTIONS[n] for n in names}


def airship_names() -> list[str]:
    """``nominal`` and the named airships of the ``mismatch`` suite (without the draws)."""
    from agents.evaluation.suites import mismatch_airships

    return ["nominal", *mismatch_airships(draws=0)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default="pretrained")
    ap.add_argument("--wind-max", type=float, default=5.0, help="the training maximum, m/s")
    ap.add_argument("--step", type=float, default=1.0,
                    help="wind step of the sweep, m/s (> 0, at most --wind-max)")
    ap.add_argument("--settle", type=float, default=SETTLE_SECONDS,
                    help="settling time, s (>= 0.1)")
    ap.add_argument("--directions", default=",".join(DIRECTIONS),
                    help="comma-separated wind directions of the sweep (default: all three)")
    ap.add_argument("--airship", default="nominal", choices=airship_names(),
                    help="a named airship of the mismatch suite (the AS800 by default)")
    ap.add_argument("--heaviness", type=float, default=0.0, help="(m - m_B) / m_B of the airship")
    ap.add_argument("--a-z-scale", type=float, default=1.0, help="factor on the CG offset a_z")
    ap.add_argument("--formulation", default="kirchhoff", choices=["kirchhoff", "paper"])
    ap.add_argument("--no-lqr", action="store_true")
    ap.add_argument("--as-built", action="store_true",
                    help="fly the as-built actuators in the loop (the policy's own env "
                         "settings otherwise)")
    ap.add_argument("--no-plot", action="store_true", help="write no pole map")
    ap.add_argument("--compact", action="store_true",
                    help="write the JSON on one line with 6 significant digits (a third of "
                         "the size; for reports kept in the repository)")
    ap.add_argument("--out", default="results/closed_loop")
    args = ap.parse_args(argv)
    command = "python scripts/closed_loop.py " + shlex.join(
        sys.argv[1:] if argv is None else list(argv))
    model = check_args(ap, args)
    try:
        policy = load_policy(args.policy, wind_max=args.wind_max)
    except (TypeError, ValueError, FileNotFoundError) as exc:
        ap.error(f"--policy {args.policy}: {exc}")
    lqr = None if args.no_lqr else load_policy("lqr", wind_max=args.wind_max)
    env_kwargs = EnvPlant.plant_kwargs(getattr(policy, "env_kwargs", {}))
    if args.as_built:
        env_kwargs["actuators"] = True
    cases = default_sweep(args.wind_max, args.step, directions=directions(args.directions))
    report = check_policy(policy, cases, model=model,
                          lqr=lqr, settle_seconds=args.settle, progress=True,
                          loop_class=env_loop_class(env_kwargs))
    report["loop"] = {k: repr(v) if not isinstance(v, (bool, int, float, type(None))) else v
                      for k, v in env_kwargs.items()}
    report["airship"] = args.airship
    report["command"] = command
    if args.compact:
        atomic_write_text(f"{args.out}/closed_loop.json",
                          json.dumps(rounded(report), separators=(",", ":")) + "\n")
    else:
        atomic_write_json(f"{args.out}/closed_loop.json", report)
    table = summary_table(report)
    atomic_write_text(f"{args.out}/closed_loop.md",
                      f"Made by `{command}` (controller {report['policy']}, airship "
                      f"{args.airship}).\n\n" + table)
    written = ["closed_loop.json", "closed_loop.md"]
    if not args.no_plot:
        plot_pole_maps(report, f"{args.out}/pole_map.png")
        written.append("pole_map.png")
    print(table)
    print(f"written: {args.out}/" + ", ".join(written))
    return 0 if report["summary"]["all_pass"] else 1


if __name__ == "__main__":
    sys.exit(main())
