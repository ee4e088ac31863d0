"""A curriculum over the uncertainty: train on the nominal airship in steady air first.

Domain randomization over the whole uncertainty from the first update makes the early
policies fail on every airship at once; a curriculum (as in automatic domain randomization,
OpenAI et al., "Solving Rubik's Cube with a Robot Hand", 2019, here with a fixed schedule)
starts on the env's own airship in steady air and widens the draws to the full ranges over the
first ``ramp`` fraction of the run: the parameter ranges shrink about the nominal values by the
scale, the turbulence intensity and the gust amplitudes are multiplied by it
(:meth:`airship_gym.envs.StationKeepingEnv.set_uncertainty_scale`). The scale is a function of
the timestep count only, set at the start of every rollout, so an interrupted and resumed run
draws the same episodes as an uninterrupted one.
"""

from __future__ import annotations

from stable_baselines3.common.callbacks import BaseCallback

__all__ = ["UncertaintyCurriculum", "uncertainty_scale"]


def uncertainty_scale(timesteps: int, total: int, ramp: float) -> float:
    """The scale at ``timesteps`` of a run of ``total``: a linear ramp from 0 to 1 over the
    first ``ramp * total`` timesteps (``ramp`` in (0, 1]), 1 after it."""
    if not (0.0 < ramp <= 1.0):
        raise ValueError(f"uncertainty_ramp must be in (0, 1], got {ramp!r}")
    return min(1.0, max(0.0, timesteps / (ramp * total)))


class UncertaintyCurriculum(BaseCallback):
    """Sets the training env's uncertainty scale at the start of every rollout.

    Parameters
    ----------
    total_timesteps : int
        The run's total.
    ramp : float
        Fraction of the run over which the scale rises from 0 to 1.
    """

    def __init__(self, total_timesteps: int, ramp: float) -> None:
        super().__init__()
        uncertainty_scale(0, 1, ramp)  # validates ramp
        self.total = int(total_timesteps)
        self.ramp = float(ramp)
        self.scale = None

    def _on_training_start(self) -> None:
        self._apply()

    def _on_rollout_start(self) -> None:
        self._apply()

    def _on_step(self) -> bool:
        return True

    def _apply(self) -> None:
        s = uncertainty_scale(self.num_timesteps, self.total, self.ramp)
        if s != self.scale:
            self.training_env.env_method("set_uncertainty_scale", s)
            self.scale = s
            self.logger.record("train/uncertainty_scale", s)
