"""Benchmark the airship dynamics against Gymnasium's Pendulum-v1, measured in the same run.

Prints a markdown table of medians (rates per second) and ratios to the baseline.

Usage::

    python scripts/benchmark.py            # full run
    python scripts/benchmark.py --quick    # fewer repeats
    python scripts/benchmark.py --json results/benchmark.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile

import numba
import numpy as np

from agents.experiments import benchmarks as B


def _fmt(rate: float) -> str:
    return f"{rate:,.0f}"


def _fresh(fn, *args, **kwargs):
    """``fn(*args, **kwargs)`` in a new process: the thread pools the rows before it leave
    behind (numba's, the vector env's) slowed a training on two torch threads 2.5x."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        return pool.submit(fn, *args, **kwargs).result()


def bench_mpc(variant: str = "oracle", episodes: int = 20, steps: int = 100) -> dict:
    """Solve time per step of the MPC (median, p99, ms) and its whole control step, over
    ``episodes`` episodes of ``small`` (every fifth) flown for ``steps`` steps as built, beside
    the LQR's control step on the same episodes (a baseline measured in the same run)."""
    import time

    from agents.controllers.lqr.policies import LQRPolicy
    from agents.controllers.mpc import MPCController
    from agents.evaluation.episodes import run_episodes
    from agents.evaluation.suites import make_suite

    specs = make_suite("small")[::max(1, 100 // episodes)][:episodes]
    kw = {"actuators": True, "sensor_noise": True}
    run_episodes(MPCController(variant), specs[:1], env_kwargs=kw, max_episode_steps=3)  # JIT
    pol = MPCController(variant)
    t0 = time.perf_counter()
    run_episodes(pol, specs, env_kwargs=kw, max_episode_steps=steps)
    wall = time.perf_counter() - t0
    lqr = LQRPolicy.design()
    t0 = time.perf_counter()
    run_episodes(lqr, specs, env_kwargs=kw, max_episode_steps=steps)
    wall_lqr = time.perf_counter() - t0
    st = np.asarray(pol.solve_times) * 1e3
    return {"solve_median_ms": float(np.median(st)), "solve_p99_ms": float(np.percentile(st, 99)),
            "step_ms": 1e3 * wall / (episodes * steps),
            "lqr_step_ms": 1e3 * wall_lqr / (episodes * steps),
            "suite_small_s": wall / (episodes * steps) * 120_000, "failures": pol.failures}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="3 repeats instead of 7")
    ap.add_argument("--json", help="also write the figures to this JSON file")
    ap.add_argument("--no-training", action="store_true", help="skip the PPO throughput runs")
    ap.add_argument("--no-mpc", action="store_true", help="skip the MPC solve-time runs")
    args = ap.parse_args(argv)
    rep = 3 if args.quick else 7

    rows = []
    pend = B.bench_pendulum(repeats=rep)
    rows.append(("baseline", "Pendulum-v1 `gym.make` step", pend, None))
    d1 = B.bench_derivatives(None, repeats=rep)
    rows.append(("model", "derivative, 1 airship (`AirshipModel.derivatives`)", d1, d1 / pend))
    for n in (64, 1024, 8192):
        r = B.bench_derivatives(n, repeats=rep)
        rows.append(("model", f"derivative, batch N={n} (evaluations/s)", r, r / pend))
    s1 = B.bench_simulator_step(repeats=rep)
    rows.append(("simulator", "`Simulator.step` 0.1 s (2 RK4 substeps), 1 airship", s1,
                 s1 / pend))
    for n in (64, 1024, 8192):
        r = B.bench_batched_step(n, repeats=rep)
        rows.append(("simulator", f"batched 0.1 s step, N={n} (airship-steps/s)", r, r / pend))

    rows += B.benchmark_rows(pend, repeats=rep)
    bd = _fresh(B.bench_vector_breakdown, repeats=rep)
    rows.append(("env", "one core, N=1024: vector env step "
                 f"({bd['vector_over_physics']:.2f}x the RK4 alone)", bd["vector"],
                 bd["vector"] / pend))
    rows.append(("env", "one core, N=1024: its compiled step alone, no resets "
                 f"({bd['kernel_over_physics']:.2f}x the RK4; the vector env "
                 f"{bd['vector_over_kernel']:.2f}x it)", bd["kernel"], bd["kernel"] / pend))
    rows.append(("env", "one core, N=1024: the RK4 of the dynamics alone, same states",
                 bd["physics"], bd["physics"] / pend))

    train_rows = []
    if not args.no_training:
        base = _fresh(B.bench_ppo_pendulum_default)
        train_rows = [("SB3 PPO, default settings, Pendulum-v1, 1 env (baseline)", base, None)]
        layouts = [("", 1, None), (", update on 2 threads", 2, None),
                   (", 128 airships x 64 steps", 1, {"n_envs": 128, "n_steps": 64}),
                   (", 128 airships x 64 steps, update on 2 threads", 2,
                    {"n_envs": 128, "n_steps": 64})]
        for what, threads, overrides in layouts:
            ours = _fresh(B.bench_ppo_station_keeping, torch_threads=threads,
                          overrides=overrides)
            train_rows.append((f"PPO, agents/training/ppo.yml{what}, StationKeeping-v0 "
                               f"batched (env: {100 * ours['env_share']:.0f} % of wall time)",
                               ours["fps"], ours["fps"] / base))

    mpc_rows = []
    if not args.no_mpc:
        for variant in ("oracle", "deployable"):
            m = _fresh(bench_mpc, variant)
            mpc_rows.append((variant, m))

    print(f"airship_gym benchmark: Python {platform.python_version()}, numpy {np.__version__}, "
          f"numba {numba.__version__}, {os.cpu_count()} CPUs, "
          f"{numba.config.NUMBA_NUM_THREADS} numba threads; median of {rep} runs\n")
    print("| group | what | rate (/s) | vs Pendulum-v1 |")
    print("|---|---|---:|---:|")
    for group, what, rate, ratio in rows:
        ratio_s = "1.00x (baseline)" if ratio is None else f"{ratio:.2f}x"
        print(f"| {group} | {what} | {_fmt(rate)} | {ratio_s} |")
    if train_rows:
        print("\n| training | timesteps/s | vs SB3 defaults on Pendulum-v1 |")
        print("|---|---:|---:|")
        for what, rate, ratio in train_rows:
            ratio_s = "1.00x (baseline)" if ratio is None else f"{ratio:.2f}x"
            print(f"| {what} | {_fmt(rate)} | {ratio_s} |")
        rows += [("training", w, r, q) for w, r, q in train_rows]
    if mpc_rows:
        print("\n| MPC (20 `small` episodes x 100 steps, as built) | QP solve median (ms) | "
              "p99 (ms) | control step (ms/airship) | vs the LQR's step | `small` suite (s) |")
        print("|---|---:|---:|---:|---:|---:|")
        for variant, m in mpc_rows:
            print(f"| {variant} | {m['solve_median_ms']:.2f} | {m['solve_p99_ms']:.2f} | "
                  f"{m['step_ms']:.2f} | {m['step_ms'] / m['lqr_step_ms']:.0f}x | "
                  f"{m['suite_small_s']:.0f} |")
            rows += [("mpc", f"{variant} control steps per second", 1e3 / m["step_ms"], None)]
    if args.json:
        payload = [{"group": g, "what": w, "rate": r, "ratio_to_baseline": q}
                   for g, w, r, q in rows]
        d = os.path.dirname(os.path.abspath(args.json))
        os.makedirs(d, exist_ok=True)
        with tempfile.NamedTemporaryFile("w", dir=d, delete=False, suffix=".tmp") as fh:
            json.dump(payload, fh, indent=2)
        os.replace(fh.name, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
