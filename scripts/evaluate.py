"""Evaluate station-keeping policies side by side on a named suite of fixed seeds.

Usage::

    python scripts/evaluate.py --policy pretrained --policy lqr --policy trim-hold
    python scripts/evaluate.py --policy runs/ppo --suite full --out results/eval_full
    python scripts/evaluate.py --policy pretrained --formulation paper       # model mismatch
    python scripts/evaluate.py --policy pretrained --heaviness 0.1 --a-z-scale 1.1
    python scripts/evaluate.py --policy pretrained --policy nominal --suite mismatch --as-built
    python scripts/evaluate.py --suite turbulence --as-built

A policy is ``pretrained`` (the shipped PPO agent, the robust one; also ``robust``),
``nominal`` (the shipped nominal one), ``lqr``, ``lqi``, ``trim-hold`` or a run folder.
``--as-built`` flies the actuators (lags, rate limits) and sensors (noise) of the data file.
Policies that observe the integrated position error get it (the env's ``integrator``, with the
``integrator_zone`` of their training run), each policy in its own env. Writes
``<out>/<tag>.json`` and ``<out>/<tag>.md`` and prints the markdown table.
"""

from __future__ import annotations

import argparse
import sys

from agents.controllers.registry import load_policy
from agents.evaluation.episodes import evaluate_policy_on_suite, markdown_comparison
from agents.evaluation.suites import SUITES
from agents.io import atomic_write_json, atomic_write_text
from airship_gym.envs.sampling import Envelope
from airship_gym.util.validation import check_output_dir, check_real


def env_kwargs_from(args) -> dict:
    from airship_gym import AirshipParams

    kw = {"formulation": args.formulation, "wind_max": args.wind_max}
    if args.heaviness or args.a_z_scale != 1.0:
        p = AirshipParams.as800()
        p = p.with_heaviness(args.heaviness) if args.heaviness else p
        kw["params"] = p.replace(a_z=p.a_z * args.a_z_scale)
    return kw


def check_args(ap: argparse.ArgumentParser, args) -> dict:
    """Validate the arguments before any work: the airship they build, the wind range within
    its holdable envelope, a writable ``--out``; exits with the argument named (argparse's
    exit code 2). Returns the env's keyword arguments."""
    try:
        check_real(args.heaviness, "--heaviness", low=-1.0, low_open=True)
        check_real(args.a_z_scale, "--a-z-scale", low=0.0, low_open=True)
        try:
            kw = env_kwargs_from(args)
        except ValueError as exc:
            raise ValueError(f"--heaviness {args.heaviness:g} --a-z-scale {args.a_z_scale:g}: "
                             f"{exc}") from None
        if "params" in kw:
            top = Envelope.of(kw["params"]).wind_horizontal
        else:
            from airship_gym import AirshipParams

            top = Envelope.of(AirshipParams.as800()).wind_horizontal
        check_real(args.wind_max, "--wind-max", low=0.0, high=top)
        check_output_dir(args.out)
    except (TypeError, ValueError) as exc:
        ap.error(str(exc))
    return kw


def load_policies(ap: argparse.ArgumentParser, specs, wind_max: float) -> list:
    """The policies of ``specs``; a policy that does not load whole exits naming it."""
    out = []
    for spec in specs:
        try:
            out.append(load_policy(spec, wind_max=wind_max))
        except (TypeError, ValueError, FileNotFoundError) as exc:
            ap.error(f"--policy {spec}: {exc}")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", action="append", default=None,
                    help="pretrained (= robust) | nominal | lqr | lqi | trim-hold | run folder "
                         "(repeatable)")
    ap.add_argument("--suite", default="small", choices=sorted(SUITES))
    ap.add_argument("--formulation", default="kirchhoff", choices=["kirchhoff", "paper"])
    ap.add_argument("--heaviness", type=float, default=0.0, help="(m - m_B) / m_B of the airship")
    ap.add_argument("--a-z-scale", type=float, default=1.0, help="factor on the CG offset a_z")
    ap.add_argument("--wind-max", type=float, default=5.0)
    ap.add_argument("--as-built", action="store_true",
                    help="actuator lags and rate limits, sensor noise (data file)")
    ap.add_argument("--out", default="results/eval")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    specs = args.policy or ["pretrained", "nominal", "lqr", "trim-hold"]
    kw = check_args(ap, args)
    if args.as_built:
        kw.update(actuators=True, sensor_noise=True)
    policies = load_policies(ap, specs, args.wind_max)
    reports = [evaluate_policy_on_suite(p, args.suite, env_kwargs=kw,
                                        progress=not args.no_progress) for p in policies]
    table = markdown_comparison(reports)
    tag = args.suite if args.formulation == "kirchhoff" and "params" not in kw else (
        f"{args.suite}_{args.formulation}_h{args.heaviness:g}_az{args.a_z_scale:g}")
    if args.as_built:
        tag += "_as_built"
    atomic_write_json(f"{args.out}/{tag}.json", reports)
    atomic_write_text(f"{args.out}/{tag}.md", table)
    print(table)
    print(f"written: {args.out}/{tag}.json, {args.out}/{tag}.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
