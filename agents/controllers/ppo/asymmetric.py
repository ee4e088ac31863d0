"""An asymmetric actor-critic: the critic sees the noise-free observation, the actor does not.

With the sensors as built (``sensor_noise=True``) a critic that sees what the actor sees
values noisy observations: ``V(o + n)`` moves with the position noise (0.3-0.5 m, white at
10 Hz) by about ``dV/dx n`` at every step, and that enters every temporal difference
``delta_t = r_t + gamma V(o_{t+1}) - V(o_t)`` and so every advantage. It averages out of the
policy gradient, since the noise is independent of the action's exploration, but it swamps the
small advantages of a precise policy. Measured on this task: PPO fine-tuning of the shipped
nominal policy (which holds station at 0.976 with the noise on) lost it with the noise on in
training (`small` 0.61 after 2M timesteps, the training reward 945 to 580) and kept it without
(0.99 with the actuator lags on; docs/agents.md, "Sensor noise in training").

Asymmetric actor-critic (Pinto et al., "Asymmetric Actor Critic for Image-Based Robot
Learning", RSS 2018) gives the critic, in training only, what the actor cannot have. Here the
environment's ``privileged=True`` appends the noise-free observation (21 entries) after the
actor's; :class:`AsymmetricMlpPolicy` feeds the first ``actor_dim`` entries to the policy
network and all of them to the value network. The actor stays a function of the sensors alone:
deployed (or evaluated, :class:`agents.controllers.ppo.policy.PPOPolicy`), it needs only the first
``actor_dim`` entries, so it flies in an env without the block.
"""

from __future__ import annotations

import gymnasium as gym
import torch as th
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, MlpExtractor

__all__ = ["AsymmetricMlpPolicy", "LeadingEntries"]


class LeadingEntries(BaseFeaturesExtractor):
    """The first ``n`` entries of a flat observation (the actor's), as features.

    Observations of exactly ``n`` entries pass unchanged, so the actor also runs on an
    observation without the privileged block.
    """

    def __init__(self, observation_space: gym.spaces.Box, n: int) -> None:
        super().__init__(observation_space, n)
        self.n = int(n)

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return th.flatten(observations, start_dim=1)[:, :self.n]


class _AsymmetricMlpExtractor(MlpExtractor):
    """SB3's ``MlpExtractor`` with the policy network on ``actor_dim`` inputs and the value
    network on ``critic_dim``."""

    def __init__(self, actor_dim: int, critic_dim: int, net_arch, activation_fn,
                 device="auto") -> None:
        super().__init__(actor_dim, net_arch, activation_fn, device)
        critic = MlpExtractor(critic_dim, net_arch, activation_fn, device)
        self.value_net = critic.value_net
        self.latent_dim_vf = critic.latent_dim_vf


class AsymmetricMlpPolicy(ActorCriticPolicy):
    """SB3's ``MlpPolicy`` whose actor sees the first ``actor_dim`` observation entries and whose
    critic sees all of them (features extractors not shared).

    Parameters
    ----------
    observation_space : gymnasium.spaces.Box
        The training env's observation: the actor's entries, then the privileged block.
    action_space, lr_schedule
        As for ``ActorCriticPolicy``.
    actor_dim : int
        Entries the actor sees (21 for ``v0``, 24 for ``v1``); ``1 <= actor_dim < size``.
    **kwargs
        ``ActorCriticPolicy``'s other arguments (``net_arch``, ``activation_fn``,
        ``log_std_init``, ...); ``share_features_extractor`` and ``features_extractor_class``
        are fixed here.
    """

    def __init__(self, observation_space, action_space, lr_schedule, actor_dim: int,
                 **kwargs) -> None:
        size = int(observation_space.shape[0])
        if isinstance(actor_dim, bool) or not isinstance(actor_dim, int) \
                or not 1 <= actor_dim < size:
            raise ValueError(f"actor_dim must be an int in [1, {size - 1}] (the observation "
                             f"has {size} entries), got {actor_dim!r}")
        for key in ("share_features_extractor", "features_extractor_class"):
            if key in kwargs:
                raise ValueError(f"AsymmetricMlpPolicy fixes {key}; do not give it")
        self.actor_dim = int(actor_dim)
        super().__init__(observation_space, action_space, lr_schedule,
                         share_features_extractor=False, **kwargs)

    def _build_mlp_extractor(self) -> None:
        self.pi_features_extractor = LeadingEntries(self.observation_space, self.actor_dim)
        self.features_extractor = self.pi_features_extractor
        self.mlp_extractor = _AsymmetricMlpExtractor(
            self.actor_dim, self.vf_features_extractor.features_dim, self.net_arch,
            self.activation_fn, self.device)

    def _get_constructor_parameters(self) -> dict:
        data = super()._get_constructor_parameters()
        data["actor_dim"] = self.actor_dim
        for key in ("share_features_extractor", "features_extractor_class",
                    "features_extractor_kwargs"):
            data.pop(key, None)
        return data
