"""The SB3 callbacks of a training run: periodic checkpoints, evaluations and torch's thread
count."""

from __future__ import annotations

import random
from pathlib import Path
from typing import Any

import numpy as np

from agents.io import append_jsonl


# ----------------------------------------------------------------------------- callbacks
def periodic_callback(every: int, fire, doc: str):
    """An SB3 callback calling ``fire(callback)`` at the end of the first rollout past each
    multiple of ``every`` timesteps (counted from 0, so a resumed run keeps the schedule)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Periodic(BaseCallback):
        __doc__ = doc

        def _on_training_start(self) -> None:
            self._next = (self.num_timesteps // every + 1) * every

        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            if self.num_timesteps >= self._next:
                self._next = (self.num_timesteps // every + 1) * every
                fire(self)

    return Periodic()


def checkpoint_callback(progress, every: int, rng: dict | None):
    """Checkpoints after the update (at the start of the next rollout), every ``every``
    timesteps; on a resumed run it first puts back the random states saved with the
    checkpoint, at the same point of the iteration where they were taken."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Checkpoints(BaseCallback):
        def _on_training_start(self) -> None:
            self._next = (self.num_timesteps // every + 1) * every
            self._rng = rng

        def _on_step(self) -> bool:
            return True

        def _on_rollout_start(self) -> None:
            if self._rng is not None:
                set_rng_state(self._rng)
                self._rng = None
            if self.num_timesteps >= self._next:
                self._next = (self.num_timesteps // every + 1) * every
                progress.checkpoint(self.model)

    return Checkpoints()


def update_threads_callback(n: int):
    """Runs the update on ``n`` torch threads and the rollout on one: set at the rollout's end
    (after every other callback's end of rollout) and put back at the next rollout's start."""
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    class UpdateThreads(BaseCallback):
        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            torch.set_num_threads(n)

        def _on_rollout_start(self) -> None:
            torch.set_num_threads(1)

    return UpdateThreads()


def eval_callback(run_dir: Path, every: int, suite: str, env_kwargs: dict, results: list):
    from agents.controllers.ppo.policy import PPOPolicy
    from agents.evaluation.episodes import evaluate_policy_on_suite

    def fire(cb) -> None:
        policy = PPOPolicy.from_model(cb.model, cb.model.get_vec_normalize_env(), name="ppo")
        s = evaluate_policy_on_suite(policy, suite, env_kwargs=env_kwargs,
                                     progress=False)["summary"]
        row = {"timesteps": int(cb.num_timesteps), "suite": suite, **s}
        results.append(row)
        append_jsonl(run_dir / "evaluations.jsonl", row)
        for k in ("twr5_after30", "twr2_after30", "rms_horizontal", "termination_rate",
                  "mean_return"):
            cb.logger.record(f"eval/{k}", s[k])

    return periodic_callback(every, fire, "Deterministic evaluation on a named suite.")


def rng_state() -> dict[str, Any]:
    import torch

    # the legacy global generator is the one SB3 seeds and draws minibatches from
    return {"torch": torch.get_rng_state(), "numpy": np.random.get_state(),  # noqa: NPY002
            "python": random.getstate()}


def set_rng_state(state: dict[str, Any]) -> None:
    import torch

    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])  # noqa: NPY002
    random.setstate(state["python"])
