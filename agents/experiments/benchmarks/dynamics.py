"""Throughput measurements of the dynamics core, with Gymnasium's Pendulum-v1 as the baseline.

Every function returns a rate (per second) measured as the median of ``repeats`` timed runs,
after one warm-up run (which also triggers numba compilation). ``scripts/benchmark.py`` prints
them side by side with the baseline measured in the same process.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import numpy as np

from airship_gym.dynamics import core
from airship_gym.dynamics.model import AirshipModel
from airship_gym.simulation.simulator import Simulator, substeps_for
from airship_gym.simulation.wind import ConstantWind

__all__ = ["median_rate", "bench_pendulum", "bench_derivatives", "bench_simulator_step",
           "bench_batched_step", "typical_state"]


def median_rate(run: Callable[[], int], repeats: int = 5) -> float:
    """Median over ``repeats`` of ``items / seconds``, where ``run()`` returns its item count."""
    run()  # warm-up
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        n = run()
        rates.append(n / (time.perf_counter() - t0))
    return statistics.median(rates)


def typical_state(n: int | None = None, seed: int = 0) -> tuple[np.ndarray, np.ndarray,
                                                                 np.ndarray]:
    """A representative (state, action, wind): cruising at 3 m/s, swinging, in a 3 m/s wind."""
    rng = np.random.default_rng(seed)
    x = np.array([5.0, -3.0, -40.0, 0.1, 0.05, 0.4, 3.0, 0.2, 0.1, 0.1, 0.05, 0.1])
    u = np.array([12.0, 10.0, 0.3, 0.05, -0.05, 0.02, 1.0])
    w = np.array([2.0, -2.0, 0.2])
    if n is None:
        return x, u, w
    X = x + rng.normal(scale=0.05, size=(n, 12))
    return X, np.tile(u, (n, 1)), np.tile(w, (n, 1))


def bench_pendulum(steps: int = 20000, repeats: int = 5) -> float:
    """``gym.make("Pendulum-v1")`` steps/s (with its default wrappers)."""
    import gymnasium as gym

    env = gym.make("Pendulum-v1")
    env.reset(seed=0)
    a = np.array([0.5], dtype=np.float32)

    def run():
        for _ in range(steps):
            env.step(a)
        return steps

    return median_rate(run, repeats)


def bench_derivatives(n: int | None = None, calls: int = 20000, repeats: int = 5,
                      model: AirshipModel | None = None) -> float:
    """``AirshipModel.derivatives`` evaluations/s for one airship (``n=None``) or a batch."""
    model = model or AirshipModel()
    x, u, w = typical_state(n)
    if n is not None:
        calls = max(3, calls // max(1, n // 16))

    def run():
        for _ in range(calls):
            model.derivatives(x, u, w)
        return calls * (1 if n is None else n)

    return median_rate(run, repeats)


def bench_simulator_step(steps: int = 20000, dt: float = 0.1, repeats: int = 5,
                         model: AirshipModel | None = None) -> float:
    """:meth:`Simulator.step` calls/s (one ``dt`` step with its RK4 substeps)."""
    x, u, w = typical_state()
    sim = Simulator(model or AirshipModel(), ConstantWind(w), state=x, dt=dt)

    def run():
        sim.reset(x)
        for _ in range(steps):
            sim.step(u)
        return steps

    return median_rate(run, repeats)


def bench_batched_step(n: int, dt: float = 0.1, repeats: int = 5, target_items: int = 400000,
                       model: AirshipModel | None = None) -> float:
    """Airship-steps/s of :func:`core.rk4_batch` on ``n`` airships (one ``dt`` step each)."""
    model = model or AirshipModel()
    X0, U, W = typical_state(n)
    X = X0.copy()
    ok = np.empty(n, dtype=np.bool_)
    nsub = substeps_for(dt)
    calls = max(3, target_items // n)

    def run():
        X[:] = X0
        for _ in range(calls):
            core.rk4_batch(X, U, W, model.P, model._form, model.aero, dt, nsub, ok)
        return calls * n

    return median_rate(run, repeats)
