"""Speed benchmarks of the station-keeping environments (numbers, not pass/fail tests).

Each function returns its figures; ``scripts/benchmark.py`` prints them. Timings exclude the
first calls (numba loads or compiles its kernels then).
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

from airship_gym.envs import ENV_ID

__all__ = ["CLOCKS", "bench_env_step", "bench_env_vs_pendulum", "bench_gym_step",
           "bench_ppo_env_share", "bench_vector_breakdown", "bench_vector_env",
           "bench_vector_robust", "benchmark_rows"]


def bench_gym_step(env_id: str, n_steps: int = 50_000, seed: int = 0, **kwargs) -> float:
    """Steps per second of ``gym.make(env_id, **kwargs).step`` (with Gymnasium's default
    wrappers: TimeLimit, OrderEnforcing, PassiveEnvChecker) under random actions, resets
    included."""
    env = gym.make(env_id, **kwargs)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(1024)]
    for a in actions[:100]:  # warm-up
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    t0 = time.perf_counter()
    for i in range(n_steps):
        _, _, term, trunc, _ = env.step(actions[i & 1023])
        if term or trunc:
            env.reset()
    rate = n_steps / (time.perf_counter() - t0)
    env.close()
    return rate


def bench_env_step(n_steps: int = 50_000, **env_kwargs) -> float:
    """Steps per second of ``gym.make("airship_gym/StationKeeping-v0")``."""
    return bench_gym_step(ENV_ID, n_steps, **env_kwargs)


def bench_env_vs_pendulum(n_steps: int = 50_000, repeats: int = 3) -> dict[str, float]:
    """The airship env's step rate against ``Pendulum-v1`` in the same run (best of
    ``repeats`` each, interleaved). Returns ``airship``, ``pendulum`` (steps/s) and
    ``ratio``."""
    air, pen = [], []
    for _ in range(repeats):
        pen.append(bench_gym_step("Pendulum-v1", n_steps))
        air.append(bench_env_step(n_steps))
    a, p = max(air), max(pen)
    return {"airship": a, "pendulum": p, "ratio": a / p}


#: Clocks of the benchmarks: wall time, or the CPU time of the whole process (all its
#: threads), which a machine busy with other work does not inflate.
CLOCKS = {"wall": time.perf_counter, "cpu": time.process_time}


def _clock(clock: str):
    if clock not in CLOCKS:
        raise ValueError(f"clock must be one of {sorted(CLOCKS)}, got {clock!r}")
    return CLOCKS[clock]


def bench_vector_env(num_envs: int = 1024, n_steps: int = 300, seed: int = 0,
                     clock: str = "wall", **env_kwargs) -> float:
    """Airship-steps per second of :class:`~airship_gym.envs.vector.StationKeepingVectorEnv`
    (``gym.make_vec`` with the vector entry point, next-step autoreset, random actions).

    ``clock``: ``"wall"`` (default) or ``"cpu"`` (airship-steps per second of the process's
    CPU time: with ``num_threads=1`` in ``env_kwargs``, the cost of a step on one core
    whatever else the machine runs).
    """
    timer = _clock(clock)
    envs = gym.make_vec(ENV_ID, num_envs=num_envs, vectorization_mode="vector_entry_point",
                        **env_kwargs)
    envs.reset(seed=seed)
    rng = np.random.default_rng(seed)
    actions = [rng.uniform(-1, 1, (num_envs, 7)).astype(np.float32) for _ in range(16)]
    for a in actions[:5]:
        envs.step(a)
    t0 = timer()
    for i in range(n_steps):
        envs.step(actions[i & 15])
    rate = num_envs * n_steps / (timer() - t0)
    envs.close()
    return rate


def bench_ppo_env_share(timesteps: int = 32_768, num_envs: int = 16, seed: int = 0,
                        torch_threads: int | None = 1) -> dict[str, float]:
    """Share of SB3 PPO's wall time spent in the environment.

    Trains PPO (``MlpPolicy``, ``n_steps=256`` per env, defaults otherwise, CPU) for
    ``timesteps`` on :func:`~airship_gym.envs.sb3.make_sb3_vec_env` under ``VecMonitor`` and
    ``VecNormalize``, timing the adapter's ``reset`` and ``step_wait``. ``torch_threads``
    (1 by default: fastest for this small MLP; None keeps torch's setting). Returns
    ``total_s``, ``env_s``, ``share`` (env_s / total_s) and ``fps`` (timesteps per second).
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from airship_gym.envs.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env(num_envs, seed=seed)
    spent = [0.0]
    step_wait, reset = venv.step_wait, venv.reset

    def timed_step_wait():
        t = time.perf_counter()
        out = step_wait()
        spent[0] += time.perf_counter() - t
        return out

    def timed_reset():
        t = time.perf_counter()
        out = reset()
        spent[0] += time.perf_counter() - t
        return out

    venv.step_wait, venv.reset = timed_step_wait, timed_reset
    if torch_threads is not None:
        torch.set_num_threads(int(torch_threads))
    model = PPO("MlpPolicy", VecNormalize(VecMonitor(venv)), n_steps=256, seed=seed,
                device="cpu", verbose=0)
    spent[0] = 0.0
    t0 = time.perf_counter()
    model.learn(total_timesteps=timesteps)
    total = time.perf_counter() - t0
    return {"total_s": total, "env_s": spent[0], "share": spent[0] / total,
            "fps": timesteps / total}


def benchmark_rows(pendulum_rate: float, repeats: int = 3, n_steps: int = 50_000
                   ) -> list[tuple[str, str, float, float]]:
    """Rows ``(group, what, rate, rate / pendulum_rate)`` for ``scripts/benchmark.py``: the
    ``gym.make`` step rate and the vector environment at N = 64 and 1024 (median of
    ``repeats`` runs each)."""
    def median(f):
        return float(np.median([f() for _ in range(repeats)]))

    rows = []
    r = median(lambda: bench_env_step(n_steps))
    rows.append(("env", "`gym.make` StationKeeping-v0 step (random actions, resets)", r,
                 r / pendulum_rate))
    for n, steps in ((64, 2000), (1024, 200)):
        r = median(lambda n=n, steps=steps: bench_vector_env(n, steps))
        rows.append(("env", f"vector env, N={n} (airship-steps/s)", r, r / pendulum_rate))
    rob = bench_vector_robust(repeats=repeats)
    rows.append(("env", "vector env, N=1024, calm, 1300 steps (every airship resets once)",
                 rob["calm"], rob["calm"] / pendulum_rate))
    rows.append(("env", "same, turbulence and randomization on "
                 f"({rob['turbulence_randomized_ratio']:.2f}x calm)",
                 rob["turbulence_randomized"], rob["turbulence_randomized"] / pendulum_rate))
    rows.append(("env", f"same, StationKeeping-v1 defaults ({rob['v1_ratio']:.2f}x calm)",
                 rob["v1"], rob["v1"] / pendulum_rate))
    return rows


def bench_vector_robust(num_envs: int = 1024, n_steps: int = 1300, repeats: int = 3,
                        clock: str = "wall", num_threads: int | None = None
                        ) -> dict[str, float]:
    """Airship-steps/s of the vector env in calm air, with turbulence and randomization, and
    on the ``v1`` defaults (turbulence, gusts, randomization, actuators, sensors, integrator),
    interleaved, medians of ``repeats``, and ``<case>_ratio``: the median over the repeats of
    each case's rate over calm's in the same repeat. 1300 steps: every airship truncates at
    1200 and resets once, so the per-episode costs (drawing the airship, discretizing its
    turbulence) are counted as often as in training (under these random actions many
    airships also terminate before: about 2.2 resets an airship in calm air, 2.6 in the
    others, every one counted). ``clock`` and ``num_threads`` as in :func:`bench_vector_env`
    (None: the env's default, one thread per CPU at this N).

    Measured on the 2-core development machine while other jobs ran on it (N = 1024, 1300
    steps, the ratios as above), before and after the reset path packed the drawn airship,
    turbulence and gust without building their objects and the normals came from the
    ziggurat (the calm rates come from separate runs; the ratios are what compares):

    ======================================  ========  ============  =====
    clock, threads (repeats)                calm      turb., rand.  v1
    ======================================  ========  ============  =====
    CPU, one thread, before (5)             278k/s    0.81x         0.70x
    CPU, one thread, after (7)              302k/s    0.94x         0.89x
    wall, the env's default (2), after (5)  301k/s    0.93x         0.88x
    ======================================  ========  ============  =====

    (Before, on the wall clock with two threads: 0.68x and 0.65x.) A reset cost 267 us with
    turbulence and randomization and 460 us on the v1 defaults, 33 and 40-44 us after (13 us
    calm), timed in a loop; inside the stepping loop, with cold caches, about three times
    that. The compiled step alone (one core, best of 21) costs 2.8 us an airship in calm
    air, 0.15 us more with turbulence and randomization (0.27 before) and 0.33 us more on
    the v1 defaults (0.62 before).
    """
    from airship_gym.envs import ROBUST_DEFAULTS

    cases = {"calm": {}, "turbulence_randomized": {"turbulence": 1.0, "randomize": True},
             "v1": dict(ROBUST_DEFAULTS)}
    extra = {} if num_threads is None else {"num_threads": num_threads}
    rates: dict[str, list[float]] = {k: [] for k in cases}
    for _ in range(repeats):
        for k, kw in cases.items():
            rates[k].append(bench_vector_env(num_envs, n_steps, clock=clock, **kw, **extra))
    out = {k: float(np.median(v)) for k, v in rates.items()}
    calm = np.array(rates["calm"])
    for k in ("turbulence_randomized", "v1"):  # against calm in the same repeat
        out[k + "_ratio"] = float(np.median(np.array(rates[k]) / calm))
    return out


def bench_vector_breakdown(num_envs: int = 1024, n_steps: int = 200, repeats: int = 5,
                           seed: int = 0) -> dict[str, float]:
    """Where a vector-env step goes, on one core (CPU clock, interleaved, medians of
    ``repeats``): airship-steps/s of

    - ``vector``: :meth:`StationKeepingVectorEnv.step` (random actions, next-step autoreset:
      the compiled step, the resets, the info dicts);
    - ``kernel``: the compiled step alone (``kernels.vec_step``: actions, actuators, RK4,
      termination, wind, reward, observation) on the same rows, no resets;
    - ``physics``: the RK4 of the dynamics alone (``core.rk4_batch`` on one numba thread) from
      the same airship states and winds under the same (physical) actions;

    and the ratios ``vector_over_kernel``, ``kernel_over_physics`` and
    ``vector_over_physics`` (each median over the repeats of the ratio in the same repeat).
    Sets numba's thread count to 1 for the process: run it in a process of its own.
    """
    import numba

    from airship_gym.dynamics import core
    from airship_gym.envs import kernels as K
    from airship_gym.envs.actions import action_to_physical
    from airship_gym.simulation.simulator import substeps_for

    numba.set_num_threads(1)
    envs = gym.make_vec(ENV_ID, num_envs=num_envs, vectorization_mode="vector_entry_point",
                        num_threads=1)
    envs.reset(seed=seed)
    v = envs.unwrapped
    rng = np.random.default_rng(seed)
    actions = [rng.uniform(-1, 1, (num_envs, 7)).astype(np.float32) for _ in range(16)]
    for a in actions[:5]:
        envs.step(a)
    model, dt = v.template.model, v.template.dt
    nsub = substeps_for(dt)
    stepped = np.ones(num_envs, dtype=bool)
    ok = np.empty(num_envs, dtype=np.bool_)
    rates: dict[str, list[float]] = {"vector": [], "kernel": [], "physics": []}

    timer = _clock("cpu")

    def timed(f) -> float:
        t0 = timer()
        f()
        return num_envs * n_steps / (timer() - t0)

    def run_vector():
        for i in range(n_steps):
            envs.step(actions[i & 15])

    def run_kernel():
        E, C, P, R = v._E.copy(), v._C, v._P.copy(), v._R.copy()
        obs, codes = v._obs.copy(), v._codes.copy()
        for i in range(n_steps):
            K.vec_step(actions[i & 15], E, C, P, R, obs, stepped, codes)

    physical = [np.ascontiguousarray(action_to_physical(a, model.action_low, model.action_high))
                for a in actions]  # the env's own action map

    def run_physics():
        X0, W = v.states, v.winds_ned  # calm air: the mean wind is the wind of the step
        for i in range(n_steps):
            X = X0.copy()
            core.rk4_batch(X, physical[i & 15], W, model.P, model._form, model.aero, dt,
                           nsub, ok)

    run_kernel()
    run_physics()
    for _ in range(repeats):
        for k, f in (("vector", run_vector), ("kernel", run_kernel), ("physics", run_physics)):
            rates[k].append(timed(f))
    envs.close()
    r = {k: np.array(x) for k, x in rates.items()}
    out = {k: float(np.median(x)) for k, x in r.items()}
    out["vector_over_kernel"] = float(np.median(r["vector"] / r["kernel"]))
    out["kernel_over_physics"] = float(np.median(r["kernel"] / r["physics"]))
    out["vector_over_physics"] = float(np.median(r["vector"] / r["physics"]))
    return out
