"""The closed-loop pole check of a trained policy against the open-loop and LQR poles.

Usage::

    python scripts/closed_loop.py --policy pretrained           # sweep 0-5 m/s, 3 directions
    python scripts/closed_loop.py --policy runs/ppo --step 2.5 --out results/closed_loop
    python scripts/closed_loop.py --policy pretrained --heaviness 0.1 --a-z-scale 1.1

The airship the loop flies is the nominal AS800 unless ``--heaviness``, ``--a-z-scale`` or
``--formulation`` say otherwise (the policy and the LQR stay what they are: a policy trained
on the nominal airship is then checked on another one). The loop holds the env-side states the
policy trained with (actuator lags, delayed command, integrator: the ``env_kwargs`` of its
run), or the as-built actuators with ``--as-built``; the LQR flies the same loop. Writes
``<out>/closed_loop.json``, ``<out>/closed_loop.md`` and ``<out>/pole_map.png``.
"""

from __future__ import annotations

import argparse
import sys

from agents.closed_loop import (
    SETTLE_SECONDS,
    check_policy,
    default_sweep,
    plot_pole_maps,
    summary_table,
)
from agents.env_loop import env_loop_class, loop_kwargs
from agents.io import atomic_write_json, atomic_write_text
from agents.policies import load_policy
from airship_gym.envs.sampling import Envelope
from airship_gym.util.validation import check_output_dir, check_real

#: Control period of the loop, s (``check_policy``'s default).
DT = 0.1


def model_from(args):
    """The airship of the check: the AS800 with the heaviness and ``a_z`` factor asked for."""
    from airship_gym import AirshipModel, AirshipParams

    p = AirshipParams.as800()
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
        check_output_dir(args.out)
    except (TypeError, ValueError) as exc:
        ap.error(str(exc))
    return model


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default="pretrained")
    ap.add_argument("--wind-max", type=float, default=5.0, help="the training maximum, m/s")
    ap.add_argument("--step", type=float, default=1.0,
                    help="wind step of the sweep, m/s (> 0, at most --wind-max)")
    ap.add_argument("--settle", type=float, default=SETTLE_SECONDS,
                    help="settling time, s (>= 0.1)")
    ap.add_argument("--heaviness", type=float, default=0.0, help="(m - m_B) / m_B of the airship")
    ap.add_argument("--a-z-scale", type=float, default=1.0, help="factor on the CG offset a_z")
    ap.add_argument("--formulation", default="kirchhoff", choices=["kirchhoff", "paper"])
    ap.add_argument("--no-lqr", action="store_true")
    ap.add_argument("--as-built", action="store_true",
                    help="fly the as-built actuators in the loop (the policy's own env "
                         "settings otherwise)")
    ap.add_argument("--out", default="results/closed_loop")
    args = ap.parse_args(argv)
    model = check_args(ap, args)
    try:
        policy = load_policy(args.policy, wind_max=args.wind_max)
    except (TypeError, ValueError, FileNotFoundError) as exc:
        ap.error(f"--policy {args.policy}: {exc}")
    lqr = None if args.no_lqr else load_policy("lqr", wind_max=args.wind_max)
    env_kwargs = loop_kwargs(getattr(policy, "env_kwargs", {}))
    if args.as_built:
        env_kwargs["actuators"] = True
    report = check_policy(policy, default_sweep(args.wind_max, args.step), model=model,
                          lqr=lqr, settle_seconds=args.settle, progress=True,
                          loop_class=env_loop_class(env_kwargs))
    report["loop"] = {k: repr(v) if not isinstance(v, (bool, int, float, type(None))) else v
                      for k, v in env_kwargs.items()}
    atomic_write_json(f"{args.out}/closed_loop.json", report)
    table = summary_table(report)
    atomic_write_text(f"{args.out}/closed_loop.md", table)
    plot_pole_maps(report, f"{args.out}/pole_map.png")
    print(table)
    print(f"written: {args.out}/closed_loop.json, closed_loop.md, pole_map.png")
    return 0 if report["summary"]["all_pass"] else 1


if __name__ == "__main__":
    sys.exit(main())
