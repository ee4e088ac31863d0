"""A mirror-symmetric actor-critic for the station-keeping task.

The AS800 model is symmetric about its x-z plane (the right-hand side satisfies ``f(S x, M u,
S_w w) = S f(x, u, w)`` for the reflection ``y -> -y``; tested in
``tests/airship_gym/dynamics/test_physics.py``), and so is the task. The reflection acts on the
observation as a signed permutation ``o -> P_o o`` (lateral position, velocity and airspeed,
roll, roll and yaw rates, rudder, aileron and tail motor change sign; the two engines swap) and
on the action as ``a -> P_a a`` (engines swap; rudder, aileron, tail motor change sign).

:class:`MirrorMlpPolicy` is SB3's ``MlpPolicy`` evaluated on the observation and its mirror
image and averaged:

    mean(o) = (g(o) + P_a g(P_o o)) / 2,     V(o) = (h(o) + h(P_o o)) / 2

with ``g``, ``h`` the actor and critic networks, and the log standard deviations averaged over
the two engines. So ``mean(P_o o) = P_a mean(o)`` and ``V(P_o o) = V(o)`` hold exactly for the
network's input, and the action distribution is mirror-equivariant. A plain MLP learns the two
mirror images of a manoeuvre separately; trained policies have been seen to recover from
broadside starts on one side of the wind and not on the other (``docs/agents.md``).

The network sees ``VecNormalize``-scaled observations, and the reflection is applied to those:
it is the exact mirror of the raw observation when the normaliser's statistics are themselves
symmetric (zero mean of the sign-changing entries, equal statistics for the two engines), which
a symmetric task gives up to sampling noise.
"""

from __future__ import annotations

import numpy as np
import torch as th
from stable_baselines3.common.policies import ActorCriticPolicy

from airship_gym.dynamics import ACTION_NAMES
from airship_gym.envs.observation import OBS_NAMES

__all__ = ["MirrorMlpPolicy", "mirror_permutation", "OBS_MIRROR", "ACTION_MIRROR"]

#: Entries that change sign under the reflection y -> -y, and pairs that swap.
_ACTION_FLIP = {"rudder", "aileron", "tail_thrust"}
_ACTION_SWAP = {"thrust_starboard": "thrust_port", "thrust_port": "thrust_starboard"}
_OBS_FLIP = {"pos_right", "vel_right", "sin_roll", "p", "r", "airspeed_v", "prev_rudder",
             "prev_aileron", "prev_tail_thrust"}
_OBS_SWAP = {"prev_thrust_starboard": "prev_thrust_port",
             "prev_thrust_port": "prev_thrust_starboard"}


def mirror_permutation(names, flip, swap) -> tuple[np.ndarray, np.ndarray]:
    """``(index, sign)`` with ``mirror(v)[i] = sign[i] * v[index[i]]``."""
    names = list(names)
    index = np.array([names.index(swap.get(n, n)) for n in names])
    sign = np.array([-1.0 if n in flip else 1.0 for n in names])
    return index, sign


#: The reflection on the observation (21,) and on the action (7,), as ``(index, sign)``.
OBS_MIRROR = mirror_permutation(OBS_NAMES, _OBS_FLIP, _OBS_SWAP)
ACTION_MIRROR = mirror_permutation(ACTION_NAMES, _ACTION_FLIP, _ACTION_SWAP)


class MirrorMlpPolicy(ActorCriticPolicy):
    """SB3 ``MlpPolicy`` made mirror-symmetric by averaging over the reflection.

    Takes the same arguments as ``ActorCriticPolicy``; needs the station-keeping
    observation (21,) and action (7,) and a Gaussian action distribution (no gSDE).
    """

    def __init__(self, observation_space, action_space, lr_schedule, **kwargs) -> None:
        if observation_space.shape != (len(OBS_NAMES),) or \
                action_space.shape != (len(ACTION_NAMES),):
            raise ValueError("MirrorMlpPolicy needs the station-keeping spaces "
                             f"({len(OBS_NAMES)},) -> ({len(ACTION_NAMES)},), got "
                             f"{observation_space.shape} -> {action_space.shape}")
        if kwargs.get("use_sde"):
            raise ValueError("MirrorMlpPolicy does not support use_sde")
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)
        for name, (idx, sign) in (("obs", OBS_MIRROR), ("act", ACTION_MIRROR)):
            self.register_buffer(f"_{name}_index", th.as_tensor(idx, dtype=th.long),
                                 persistent=False)
            self.register_buffer(f"_{name}_sign", th.as_tensor(sign, dtype=th.float32),
                                 persistent=False)

    # ------------------------------------------------------------------ mirror images
    def mirror_obs(self, obs: th.Tensor) -> th.Tensor:
        """``P_o obs`` for a batch (N, 21)."""
        return obs[:, self._obs_index] * self._obs_sign

    def mirror_action(self, a: th.Tensor) -> th.Tensor:
        """``P_a a`` for a batch (N, 7)."""
        return a[:, self._act_index] * self._act_sign

    def _symmetric_log_std(self) -> th.Tensor:
        return 0.5 * (self.log_std + self.log_std[self._act_index])

    def _both(self, obs: th.Tensor) -> th.Tensor:
        obs = obs.float()
        return th.cat([obs, self.mirror_obs(obs)], 0)

    def _mean(self, latent_pi: th.Tensor) -> th.Tensor:
        m = self.action_net(latent_pi)
        n = m.shape[0] // 2
        return 0.5 * (m[:n] + self.mirror_action(m[n:]))

    def _value(self, latent_vf: th.Tensor) -> th.Tensor:
        v = self.value_net(latent_vf)
        n = v.shape[0] // 2
        return 0.5 * (v[:n] + v[n:])

    def _latents(self, obs: th.Tensor):
        features = self.extract_features(self._both(obs))
        if self.share_features_extractor:
            return self.mlp_extractor(features)
        pi_features, vf_features = features
        return (self.mlp_extractor.forward_actor(pi_features),
                self.mlp_extractor.forward_critic(vf_features))

    def _distribution(self, mean: th.Tensor):
        return self.action_dist.proba_distribution(mean, self._symmetric_log_std())

    # ------------------------------------------------------------------ SB3 interface
    def forward(self, obs: th.Tensor, deterministic: bool = False):
        latent_pi, latent_vf = self._latents(obs)
        distribution = self._distribution(self._mean(latent_pi))
        actions = distribution.get_actions(deterministic=deterministic)
        log_prob = distribution.log_prob(actions)
        actions = actions.reshape((-1, *self.action_space.shape))
        return actions, self._value(latent_vf), log_prob

    def evaluate_actions(self, obs: th.Tensor, actions: th.Tensor):
        latent_pi, latent_vf = self._latents(obs)
        distribution = self._distribution(self._mean(latent_pi))
        return (self._value(latent_vf), distribution.log_prob(actions),
                distribution.entropy())

    def get_distribution(self, obs: th.Tensor):
        features = super(ActorCriticPolicy, self).extract_features(self._both(obs),
                                                                   self.pi_features_extractor)
        return self._distribution(self._mean(self.mlp_extractor.forward_actor(features)))

    def predict_values(self, obs: th.Tensor) -> th.Tensor:
        features = super(ActorCriticPolicy, self).extract_features(self._both(obs),
                                                                   self.vf_features_extractor)
        return self._value(self.mlp_extractor.forward_critic(features))
