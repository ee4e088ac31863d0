"""PPO with an auxiliary smoothness phase: a penalty on how fast the mean action changes with
the observation.

The closed-loop pole check asks for something the task reward cannot see: trained policies
that hold the station well can still oscillate their commands in light wind (one swung its
vectoring by +/-78 deg with a period of 1 s, rolling the airship by 0.03 deg), which the
action-rate term charges about 4e-4 per step. What such a limit cycle needs is a steep policy,
a large gain ``d pi / d o`` acting through the 0.1 s sample period. The spatial smoothness
term of CAPS (Mysore et al., "Regularizing Action Policies for Smooth Control with
Reinforcement Learning", ICRA 2021) penalises exactly that:

    L_S = coef * E_o || mean(o) - mean(o + sigma * n) ||^2,   n ~ N(0, I)

on the (``VecNormalize``-scaled) observations of the rollout, ``E ||J n||^2 = ||J||_F^2`` to
first order, so ``L_S ~ coef * sigma^2 * ||d mean / d o||_F^2``. It runs here as a separate
phase after each PPO update (``smoothness_epochs`` passes over the rollout in PPO's
minibatches, same optimizer and gradient clipping), the way phasic policy gradient runs its
auxiliary phase, so the PPO update itself is SB3's unchanged. With ``smoothness_coef = 0`` the
class is SB3's PPO exactly (nothing extra is drawn from any random generator). The phase is
:func:`smoothness_phase`; :class:`agents.training.zoo.SmoothnessCallback` runs it on SB3's PPO
(under rl-zoo3) with the same result.
"""

from __future__ import annotations

import numpy as np
import torch as th
from stable_baselines3 import PPO

__all__ = ["SmoothPPO", "check_smoothness", "smoothness_loss", "smoothness_phase"]


def check_smoothness(smoothness_coef: float = 0.0, smoothness_sigma: float = 0.05,
                     smoothness_epochs: int = 1) -> tuple[float, float, int]:
    """The smoothness arguments validated: ``(coef, sigma, epochs)`` as float, float, int.

    Raises
    ------
    ValueError
        If ``smoothness_coef`` or ``smoothness_sigma`` is not a finite number >= 0, or
        ``smoothness_epochs`` not a positive integer.
    """
    for name, v in (("smoothness_coef", smoothness_coef),
                    ("smoothness_sigma", smoothness_sigma)):
        if isinstance(v, bool) or not (isinstance(v, (int, float)) and np.isfinite(v)
                                       and v >= 0):
            raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
    if isinstance(smoothness_epochs, bool) or not isinstance(smoothness_epochs, int) \
            or smoothness_epochs < 1:
        raise ValueError(f"smoothness_epochs must be a positive integer, got "
                         f"{smoothness_epochs!r}")
    return float(smoothness_coef), float(smoothness_sigma), int(smoothness_epochs)


def smoothness_loss(policy, obs: th.Tensor, coef: float, sigma: float) -> th.Tensor:
    """``coef * mean || mean(o) - mean(o + sigma n) ||^2`` of ``policy`` for a batch of
    observations."""
    dist = policy.get_distribution
    clean = dist(obs).distribution.mean
    noisy = dist(obs + sigma * th.randn_like(obs)).distribution.mean
    return coef * ((clean - noisy) ** 2).sum(-1).mean()


def smoothness_phase(policy, rollout_buffer, batch_size: int, max_grad_norm: float,
                     coef: float, sigma: float, epochs: int) -> float:
    """The smoothness phase on a full rollout buffer: ``epochs`` passes in minibatches of
    ``batch_size``, each a step of the policy's optimizer on :func:`smoothness_loss` with the
    gradient norm clipped to ``max_grad_norm``. Returns the mean loss."""
    policy.set_training_mode(True)
    losses = []
    for _ in range(epochs):
        for data in rollout_buffer.get(batch_size):
            loss = smoothness_loss(policy, data.observations, coef, sigma)
            policy.optimizer.zero_grad()
            loss.backward()
            th.nn.utils.clip_grad_norm_(policy.parameters(), max_grad_norm)
            policy.optimizer.step()
            losses.append(loss.item())
    policy.set_training_mode(False)
    return float(np.mean(losses))


class SmoothPPO(PPO):
    """SB3 PPO plus the smoothness phase described in the module docstring.

    Parameters
    ----------
    smoothness_coef : float
        ``coef`` of the penalty (0: plain PPO).
    smoothness_sigma : float
        Standard deviation of the observation perturbation, in normalised units.
    smoothness_epochs : int
        Passes over the rollout buffer per update.
    *args, **kwargs
        SB3 ``PPO`` arguments.
    """

    def __init__(self, *args, smoothness_coef: float = 0.0, smoothness_sigma: float = 0.05,
                 smoothness_epochs: int = 1, **kwargs) -> None:
        self.smoothness_coef, self.smoothness_sigma, self.smoothness_epochs = \
            check_smoothness(smoothness_coef, smoothness_sigma, smoothness_epochs)
        super().__init__(*args, **kwargs)

    def smoothness_loss(self, obs: th.Tensor) -> th.Tensor:
        """``coef * mean || mean(o) - mean(o + sigma n) ||^2`` for a batch of observations."""
        return smoothness_loss(self.policy, obs, self.smoothness_coef, self.smoothness_sigma)

    def train(self) -> None:
        super().train()
        if self.smoothness_coef == 0.0:
            return
        loss = smoothness_phase(self.policy, self.rollout_buffer, self.batch_size,
                                self.max_grad_norm, self.smoothness_coef,
                                self.smoothness_sigma, self.smoothness_epochs)
        self.logger.record("train/smoothness_loss", loss)
