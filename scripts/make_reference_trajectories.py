"""Write the reference trajectories that pin every registered env id.

``tests/airship_gym/envs/test_versions.py`` replays, for each ``airship_gym/...`` id in
Gymnasium's registry, the cases stored here (a seed, optional reset options and a fixed action
sequence) through ``gym.make(env_id)`` and compares the observations, rewards, terminations,
truncations and the true state with the stored ones to 1e-10 relative. An id without a
reference fails the test.

**Regenerating this file goes with a new env id.** An env id is a promise: once registered,
its dynamics, reward, observation, action map, starting-state distribution and episode end
stay as they are. A change that can affect learning results registers a new id
(``StationKeeping-v2``, ...) with its own Version History entry and CHANGELOG line; then this
script is rerun to add the new id's reference, and the old ids' references must come out
unchanged (the script refuses to overwrite a stored case that changed unless
``--allow-changed`` is given, which is only right for a bug fix that the CHANGELOG records as
such).

Usage::

    python scripts/make_reference_trajectories.py            # tests/data/reference_trajectories.npz
    python scripts/make_reference_trajectories.py --check    # compare only, write nothing
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import airship_gym  # noqa: E402,F401  (registers the ids)
from airship_gym.util.io import atomic_write  # noqa: E402

DEFAULT_OUT = ROOT / "tests" / "data" / "reference_trajectories.npz"
#: Steps per case (3 s at the default 0.1 s control period).
STEPS = 30
#: A start 99 m north of the station, drifting north at 2 m/s in a 3 m/s northward wind: it
#: leaves the 100 m sphere within the 30 steps, so the termination and its penalty are pinned.
TERMINATING_START = {"initial_state": [99.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0,
                                       0.0],
                     "wind_ned": [3.0, 0.0, 0.0]}
#: A start 4.5 m from the station, at rest and level, in the drawn wind: inside the
#: integrator's 5 m zone from the first step.
NEAR_START = {"initial_state": [4.0, 2.0, 0.5, 0.0, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]}
#: The cases: (name, seed, reset options or None).
CASES = (("seed0", 0, None), ("seed1", 1, None), ("terminating", 2, TERMINATING_START),
         ("near", 3, NEAR_START))


def reference_actions(steps: int = STEPS) -> np.ndarray:
    """The fixed action sequence, ``(steps, 7)``: ``a_kj = 0.6 sin(0.2 k + j)`` (within [-1, 1],
    every actuator moving, the engines between 20 % and 80 % of their speed range)."""
    k = np.arange(steps)[:, None]
    j = np.arange(7)[None, :]
    return 0.6 * np.sin(0.2 * k + j)


def registered_ids() -> list[str]:
    """The ``airship_gym/`` ids of Gymnasium's registry, sorted."""
    return sorted(env_id for env_id in gym.registry if env_id.startswith("airship_gym/"))


def key(env_id: str, case: str, field: str) -> str:
    """The npz key of one array: ``StationKeeping-v0.seed0.obs``."""
    return f"{env_id.split('/', 1)[1]}.{case}.{field}"


def rollout(env_id: str, seed: int, options, actions: np.ndarray) -> dict[str, np.ndarray]:
    """Reset ``gym.make(env_id)`` with ``seed`` and ``options``, step ``actions`` until the
    episode ends, return the observations (float32, the reset's first), rewards, terminated and
    truncated flags and the true state after reset and each step (float64)."""
    env = gym.make(env_id)
    try:
        obs, _ = env.reset(seed=seed, options=options)
        O, S, R, T, U = [obs], [env.unwrapped.state], [], [], []
        for a in actions:
            obs, r, terminated, truncated, _ = env.step(a)
            O.append(obs)
            S.append(env.unwrapped.state)
            R.append(r)
            T.append(terminated)
            U.append(truncated)
            if terminated or truncated:
                break
    finally:
        env.close()
    return {"obs": np.asarray(O), "state": np.asarray(S, dtype=np.float64),
            "reward": np.asarray(R, dtype=np.float64), "terminated": np.asarray(T, dtype=bool),
            "truncated": np.asarray(U, dtype=bool)}


def build() -> dict[str, np.ndarray]:
    """Every case of every registered id, keyed by :func:`key`; ``actions`` and ``ids`` too."""
    actions = reference_actions()
    out: dict[str, np.ndarray] = {"actions": actions, "ids": np.array(registered_ids())}
    for env_id in registered_ids():
        for case, seed, options in CASES:
            for field, value in rollout(env_id, seed, options, actions).items():
                out[key(env_id, case, field)] = value
    return out


def changed_keys(new: dict[str, np.ndarray], old) -> list[str]:
    """The keys stored in ``old`` whose value ``new`` does not reproduce to 1e-10 relative."""
    bad = []
    for k in old.files:
        if k == "ids":
            continue
        a, b = np.asarray(old[k]), new.get(k)
        if b is None or a.shape != b.shape or not np.allclose(a, b, rtol=1e-10, atol=0.0):
            bad.append(k)
    return bad


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="npz file to write")
    parser.add_argument("--check", action="store_true", help="compare with --out, write nothing")
    parser.add_argument("--allow-changed", action="store_true",
                        help="overwrite stored cases that changed (a recorded bug fix only)")
    args = parser.parse_args(argv)
    new = build()
    changed: list[str] = []
    if args.out.exists():
        with np.load(args.out) as old:
            changed = changed_keys(new, old)
    for k in changed:
        print(f"changed: {k}")
    if args.check:
        print("reference unchanged" if not changed else f"{len(changed)} arrays changed")
        return 1 if changed else 0
    if changed and not args.allow_changed:
        print("refusing to overwrite a changed reference: a change that can affect results "
              "gets a new env id (see CHANGELOG.md)", file=sys.stderr)
        return 1
    atomic_write(args.out, lambda tmp: np.savez_compressed(tmp, **new))
    print(f"wrote {args.out} ({len(new['ids'])} ids, {len(CASES)} cases each)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
