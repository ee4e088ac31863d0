"""rl-zoo3 with airship_gym: the smoothness phase as an rl-zoo3 callback, rl-zoo3's run folders,
and its scripts with the environments registered.

rl-zoo3 (https://github.com/DLR-RM/rl-baselines3-zoo) trains, tunes (``-optimize``, Optuna),
replays (``enjoy``) and films (``record_video``) SB3 agents from a YAML file of
hyperparameters; ``agents/training/ppo.yml`` is one, read by rl-zoo3 as it stands::

    python -m rl_zoo3.train --algo ppo --env airship_gym/StationKeeping-v0 \\
        --gym-packages airship_gym -conf agents/training/ppo.yml -f logs
    python -m rl_zoo3.enjoy --algo ppo --env airship_gym/StationKeeping-v0 \\
        --gym-packages airship_gym -f logs --no-render -n 1200 --deterministic
    python -m agents.training.zoo record_video --algo ppo --env airship_gym/StationKeeping-v0 \\
        -f logs -n 300 --deterministic

``ppo.yml``'s ``callback`` names :class:`SmoothnessCallback`, which runs the smoothness phase
of :class:`agents.controllers.ppo.smooth.SmoothPPO` (the same code,
:func:`agents.controllers.ppo.smooth.smoothness_phase`) after each update of rl-zoo3's plain PPO.
:func:`zoo_run` finds the files of an rl-zoo3 run folder, so
``agents.controllers.registry.load_policy`` loads its policy. ``rl_zoo3.record_video`` has no
``--gym-packages`` (rl-baselines3-zoo issue 396): ``python -m agents.training.zoo SCRIPT ...`` runs
``rl_zoo3.SCRIPT`` with the environments registered.
"""

from __future__ import annotations

import copy
import runpy
import sys

from stable_baselines3.common.callbacks import BaseCallback

from agents.controllers.ppo.smooth import check_smoothness, smoothness_phase


class SmoothnessCallback(BaseCallback):
    """The smoothness phase of :class:`agents.controllers.ppo.smooth.SmoothPPO` for an SB3 PPO
    model, as a callback (rl-zoo3's ``callback`` hyperparameter).

    The phase has to follow each PPO update, and no callback hook sits between ``train()``
    and the next rollout's ``on_rollout_start``; so the rollout buffer is kept at
    ``on_rollout_end`` (its observations copied) and the phase runs on it at the next
    ``on_rollout_start`` and, for the last update, at ``on_training_end``. Nothing draws from a
    random generator between the update and those hooks, so ``PPO`` with this callback trains
    exactly as ``SmoothPPO`` with the same arguments; with ``smoothness_coef`` 0 the callback
    does nothing at all (plain PPO).

    Parameters
    ----------
    smoothness_coef, smoothness_sigma, smoothness_epochs
        As :class:`agents.controllers.ppo.smooth.SmoothPPO` (``ValueError`` for bad values).
    verbose : int
        SB3's callback verbosity.
    """

    def __init__(self, smoothness_coef: float = 0.0, smoothness_sigma: float = 0.05,
                 smoothness_epochs: int = 1, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.smoothness_coef, self.smoothness_sigma, self.smoothness_epochs = \
            check_smoothness(smoothness_coef, smoothness_sigma, smoothness_epochs)
        self._pending = None

    def _on_training_start(self) -> None:
        from stable_baselines3.common.buffers import RolloutBuffer

        buffer = getattr(self.model, "rollout_buffer", None)
        if not isinstance(buffer, RolloutBuffer) or not hasattr(self.model, "batch_size"):
            raise TypeError(f"SmoothnessCallback needs an on-policy model with a rollout "
                            f"buffer and minibatches (PPO), got {type(self.model).__name__}")
        if getattr(self.model, "smoothness_coef", 0.0):
            raise ValueError("the model is a SmoothPPO with smoothness_coef "
                             f"{self.model.smoothness_coef}: the phase would run twice")
        self._pending = None

    def _on_rollout_end(self) -> None:
        if self.smoothness_coef == 0.0:
            return
        buffer = self.model.rollout_buffer
        self._pending = copy.copy(buffer)
        # the next rollout's reset refills the arrays (those of a dict buffer in place)
        self._pending.observations = copy.deepcopy(buffer.observations)

    def _run_pending(self) -> None:
        if self._pending is None:
            return
        buffer, self._pending = self._pending, None
        m = self.model
        loss = smoothness_phase(m.policy, buffer, m.batch_size, m.max_grad_norm,
                                self.smoothness_coef, self.smoothness_sigma,
                                self.smoothness_epochs)
        m.logger.record("train/smoothness_loss", loss)

    def _on_rollout_start(self) -> None:
        self._run_pending()

    def _on_training_end(self) -> None:
        self._run_pending()

    def _on_step(self) -> bool:
        return True


# ----------------------------------------------------------------------------- scripts
#: rl-zoo3's scripts that ``python -m agents.training.zoo`` runs.
SCRIPTS = ("train", "enjoy", "record_video")


def main(argv: list[str] | None = None) -> None:
    """``python -m agents.training.zoo SCRIPT [ARGS]``: rl-zoo3's ``SCRIPT`` (one of
    :data:`SCRIPTS`) with airship_gym's environments registered, as ``python -m rl_zoo3.SCRIPT
    ARGS``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in SCRIPTS:
        raise SystemExit("usage: python -m agents.training.zoo "
                         f"{{{','.join(SCRIPTS)}}} [ARGS]; got "
                         f"{argv[:1] or 'nothing'}")
    import airship_gym  # noqa: F401 (registers the ids)

    script = argv.pop(0)
    old = sys.argv
    sys.argv = [f"rl_zoo3.{script}", *argv]
    try:
        runpy.run_module(f"rl_zoo3.{script}", run_name="__main__", alter_sys=True)
    finally:
        sys.argv = old


if __name__ == "__main__":
    main()
