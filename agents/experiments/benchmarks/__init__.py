"""Throughput measurements (numbers, not pass/fail tests), run by ``scripts/benchmark.py``.

Every rate is measured beside Gymnasium's Pendulum-v1 (or SB3's PPO on it) in the same
process. :mod:`~agents.experiments.benchmarks.dynamics`: the model and the simulator;
:mod:`~agents.experiments.benchmarks.envs`: the env, the vector env and the SB3 adapter;
:mod:`~agents.experiments.benchmarks.training`: PPO with the packaged hyperparameters (needs the
``train`` extra; imports ``agents`` when run).
"""

from .dynamics import (
    bench_batched_step,
    bench_derivatives,
    bench_pendulum,
    bench_simulator_step,
    median_rate,
    typical_state,
)
from .envs import (
    bench_env_step,
    bench_env_vs_pendulum,
    bench_gym_step,
    bench_ppo_env_share,
    bench_vector_breakdown,
    bench_vector_env,
    bench_vector_robust,
    benchmark_rows,
)
from .training import bench_ppo_pendulum_default, bench_ppo_station_keeping

__all__ = ["bench_batched_step", "bench_derivatives", "bench_env_step", "bench_env_vs_pendulum",
           "bench_gym_step", "bench_pendulum", "bench_ppo_env_share", "bench_ppo_pendulum_default",
           "bench_ppo_station_keeping", "bench_simulator_step", "bench_vector_breakdown",
           "bench_vector_env", "bench_vector_robust", "benchmark_rows", "median_rate",
           "typical_state"]
