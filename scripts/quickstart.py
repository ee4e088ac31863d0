"""The main job on its defaults: train a short PPO run, evaluate it next to the shipped policies
(the robust default and the nominal one) and the LQR, and run the closed-loop pole check of the
short run and the default.

Usage::

    python scripts/quickstart.py                       # 3M timesteps, small suite
    python scripts/quickstart.py --timesteps 6e6 --suite full

Writes into ``--out`` (default ``results/quickstart``): the run folder ``run/`` (replaced if a
previous quickstart left one), the evaluation ``evaluation.json`` / ``evaluation.md``, and
``closed_loop.json`` / ``.md`` / ``pole_map.png``.

The short run uses the committed hyperparameters except the learning-rate schedule: it keeps
the starting rate 3e-4 instead of decaying it to zero, since a decay over only 6M timesteps
slows the start of learning (0.51 TWR5 after 30 s on the `small` suite with the decay, against
0.99 on the smoke suite at 6M timesteps in the committed 20M run).

Its PPO updates run on ``--torch-threads`` threads, the rollouts on one; by default two on an
idle machine (on two cores 1.45x the timesteps/s of one thread: 12.0k against 8.3k, measured
in the same hour) and one on a busy one (:func:`update_threads`). A run is reproducible for a
given thread count; another count sums in another order. The
shipped default's and the LQR's closed-loop checks run in a second process while the suite
is flown.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import shutil
import sys
import textwrap
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from agents.closed_loop.check import check_policy, default_sweep
from agents.closed_loop.report import plot_pole_maps, summary_table
from agents.controllers.ppo.policy import PPOPolicy
from agents.controllers.registry import load_policy
from agents.evaluation.episodes import evaluate_policy_on_suite, markdown_comparison
from agents.evaluation.suites import SUITES
from agents.io import atomic_write_json, atomic_write_text
from agents.training.hyperparams import load_hyperparams
from agents.training.train import train

#: Constant learning rate of the short run (the committed schedule decays it over the run).
QUICK_LEARNING_RATE = 3.0e-4


CLOSING = (
    "What this means. The first table scores each controller on the '{suite}' suite on the bare "
    "model (constant wind, ideal actuators and sensors): TWR5 after 30 s is the fraction of the "
    "episode, from 30 s on, that the airship spends within 5 m of the station (1.0: always). "
    "{short_run} The reference table places the shipped policies, the LQR and LQI against the "
    "model-predictive controller: the oracle (told the true state, airship and wind) is what a "
    "planner on the project's own model achieves, the deployable one sees what a policy sees. "
    "The closed-loop check linearizes each policy's loop at its equilibrium in each wind: "
    "\"pass\" means every mode decays and every oscillatory mode is damped to at least the "
    "handbook minimum; \"no equilibrium\" means the loop settles into a small limit cycle "
    "instead (its amplitude is reported). Read more in docs/benchmark.md (suites, protocol, "
    "the bound) and docs/closed-loop.md (the criteria).")


def busy_cores(interval: float = 0.5) -> float:
    """Cores the rest of the machine keeps busy, measured over ``interval`` seconds from
    ``/proc/stat`` (Linux; elsewhere the 1-minute load average)."""
    def sample():
        with open("/proc/stat") as f:
            v = [float(x) for x in f.readline().split()[1:]]
        return sum(v), v[3] + v[4]  # total, idle + iowait

    try:
        t0, i0 = sample()
        time.sleep(interval)
        t1, i1 = sample()
    except OSError:
        return os.getloadavg()[0]
    return (os.cpu_count() or 1) * (1.0 - (i1 - i0) / max(t1 - t0, 1e-9))


def update_threads(busy: float | None = None, cpus: int | None = None) -> int:
    """Threads of the PPO update: 2 when the machine is idle (less than half a core busy, two
    cores or more), else 1. On two busy cores the update's two threads wait on each other:
    1,400 timesteps/s beside two MPC workers, where one thread ran at 5,000."""
    busy = busy_cores() if busy is None else busy
    cpus = (os.cpu_count() or 1) if cpus is None else cpus
    return 2 if cpus >= 2 and busy < 0.5 else 1


def short_run_sentence(score: float, timesteps: int, seconds: float) -> str:
    """What the short run's score says, in a sentence of the closing paragraph."""
    head = (f"The short run is {timesteps / 1e6:.1f}M timesteps of PPO ({seconds / 60:.1f} "
            f"minutes here); the shipped policies took 20M (nominal) and 60M (robust), about "
            "an hour each.")
    if score < 0.5:
        return (head + f" At {score:.2f} it has not learned to hold station yet: learning "
                "takes off between 3M and 6M timesteps (a 6M run, --timesteps 6e6, scored 0.93 "
                "on one seed), so read its rows as the pipeline at work, not as a result.")
    return head + f" At {score:.2f} it already holds station most of the time."


def check_named(name: str, cases) -> dict:
    """The closed-loop check of the controller ``name`` of ``load_policy`` (run in a worker
    process)."""
    return check_policy(load_policy(name), cases, settle_seconds=900.0)


def build_parser() -> argparse.ArgumentParser:
    """The main job's command line."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timesteps", type=float, default=3e6)
    ap.add_argument("--torch-threads", type=int, default=None,
                    help="threads of the PPO update (the rollouts run on one); default: two "
                         "on an idle machine, one on a busy one (update_threads)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--suite", default="small", choices=sorted(SUITES))
    ap.add_argument("--sweep-step", type=float, default=2.5, help="closed-loop wind step, m/s")
    ap.add_argument("--out", default="results/quickstart")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    out = Path(args.out)
    t0 = time.perf_counter()

    threads = update_threads() if args.torch_threads is None else args.torch_threads
    print(f"[1/3] training PPO for {args.timesteps:,.0f} timesteps (update on {threads} "
          f"thread{'s' if threads > 1 else ''}) ...")
    if (out / "run").exists():
        shutil.rmtree(out / "run")
    hp = load_hyperparams(overrides={"learning_rate": QUICK_LEARNING_RATE})
    res = train(out / "run", hp, seed=args.seed,
                total_timesteps=int(args.timesteps), eval_every=None, progress_bar=True,
                torch_threads=threads,
                command=" ".join(["scripts/quickstart.py", *sys.argv[1:]]))
    print(f"      {res.timesteps:,} timesteps in {res.wall_seconds:.0f} s "
          f"({res.timesteps_per_second:,.0f} timesteps/s)")

    print(f"[2/3] evaluating on the '{args.suite}' suite ...")
    short = PPOPolicy.load(out / "run", name="ppo-short-run")
    named = {}  # load_policy name -> controller
    for name in ("pretrained", "nominal"):
        try:
            named[name] = load_policy(name)
        except FileNotFoundError:
            print(f"      (no shipped policy {name!r} found: skipping it)")
    named["lqr"] = load_policy("lqr")
    policies = [short, *named.values()]
    cases = default_sweep(5.0, args.sweep_step)
    checked = [name for name in ("pretrained", "lqr") if name in named]
    # the shipped default's and the LQR's checks on one core, beside the suite's episodes and
    # the short run's check on the other
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        background = {name: pool.submit(check_named, name, cases) for name in checked}
        reports = [evaluate_policy_on_suite(p, args.suite, progress=True) for p in policies]
        table = markdown_comparison(reports)
        atomic_write_json(out / "evaluation.json", reports)
        atomic_write_text(out / "evaluation.md", table)
        print(table)

        print("[3/3] closed-loop pole check (the short run here; the shipped default and the "
              "LQR were checked beside the suite) ...")
        checks = [("closed_loop", short.name,
                   check_policy(short, cases, settle_seconds=900.0, progress=True))]
        checks += [(f"closed_loop_{named[n].name}", named[n].name, background[n].result())
                   for n in checked]
    for stem, label, rep in checks:
        atomic_write_json(out / f"{stem}.json", rep)
        atomic_write_text(out / f"{stem}.md", summary_table(rep))
        plot_pole_maps(rep, out / f"{stem}_pole_map.png")
        print(f"\n{label}:")
        print(summary_table(rep))
    from reference_table import table as reference_table

    print("\nThe benchmark's reference table (committed results files, actuators and sensors as "
          "built; the MPC is not rerun here):\n")
    print(reference_table())
    closing = CLOSING.format(suite=args.suite, short_run=short_run_sentence(
        reports[0]["summary"]["twr5_after30"], res.timesteps, res.wall_seconds))
    print("\n" + textwrap.fill(closing, width=95) + "\n")
    print(f"done in {time.perf_counter() - t0:.0f} s; results in {out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
