# PPO hyperparameters in rl-zoo3's syntax, keyed by environment id: rl-zoo3 reads this file as
# it stands (`python -m rl_zoo3.train --algo ppo --env airship_gym/StationKeeping-v0
# --gym-packages airship_gym -conf agents/training/ppo.yml`), and so does scripts/train.py
# (agents/training/train.py: load_hyperparams), which reads the Python strings as literals, never
# eval()s them, and takes rl-zoo3's spellings into its own (agents.training.hyperparams.from_zoo):
#   policy_kwargs   rl-zoo3's Python string; activation_fn one of nn.Tanh, nn.ReLU, nn.ELU,
#                   nn.LeakyReLU (rl-zoo3 needs the class; a plain YAML mapping would pass
#                   the name as a string to SB3)
#   normalize       VecNormalize's keyword arguments (rl-zoo3 adds gamma, as agents.training does)
#   callback        agents.training.zoo.SmoothnessCallback runs the smoothness phase of
#                   agents/controllers/ppo/smooth.py after each PPO update under rl-zoo3;
#                   scripts/train.py reads its arguments into SmoothPPO (the same phase, the
#                   same numbers)
#   learning_rate   lin_<x>: rl-zoo3's linear schedule from x to 0
#   env_kwargs      keyword arguments of the environment (on top of the registered ones)
#   frame_stack     rl-zoo3's key: the policy sees its last k observations (SB3's
#                   VecFrameStack outside VecNormalize, rl-zoo3's order; absent: 1)
#
# Batch sizes are chosen for a 2-core CPU: 32 airships per rollout in one compiled call,
# 8192 samples per update, minibatches of 2048, 5 epochs: 12x the timesteps/s of SB3's defaults
# on Pendulum-v1 measured in the same run (21.2k against 1.77k; the smoothness phase costs 15 %).
#
# log_std_init -1.5 (initial action noise 0.22 of the half-range, not 0.37): holding station in
# 1-2 m/s of wind takes 0.2-0.9 N of the engines' 50 N; three runs with -1.0 ended in small limit
# cycles at 1 m/s instead of an equilibrium.
# learning_rate lin_3e-4 (decays to 0) and smoothness_coef 1.0
# (agents/controllers/ppo/smooth.py: a penalty on the steepness of the mean action, run after
# each update): without the penalty, policies that keep station well can oscillate their
# commands at 1-3 m/s (vectoring +/-78 deg, period 1 s, while the airship moves by
# millimetres), which fails the closed-loop check.
# docs/agents.md, "How the configuration was chosen", has every run. The shipped policy is seed 1
# (since the engines are commanded by propeller speed, it passes the check at every windy point).
airship_gym/StationKeeping-v0: &station_keeping
  n_envs: 32
  n_timesteps: !!float 2.0e7
  policy: MlpPolicy
  n_steps: 256
  batch_size: 2048
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  normalize:
    norm_obs: true
    norm_reward: true
    clip_obs: 10.0
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), activation_fn=nn.Tanh,
    log_std_init=-1.5)"
  callback:
    - agents.training.zoo.SmoothnessCallback:
        smoothness_coef: 1.0
  env_kwargs: {}

# The robust task (integrator observed; airship drawn from its uncertainty; handbook
# turbulence, gusts, actuators and sensors as built: the env's registered defaults, merged
# into env_kwargs by scripts/train.py --env-id airship_gym/StationKeeping-v1, and applied by
# gym.make under rl-zoo3), trained without the sensor noise (sensor_noise: null; evaluate with
# it, scripts/evaluate.py --as-built): with the noise on in training PPO loses the precision
# it has (docs/agents.md, "Sensor noise in training"). Same hyperparameters as v0. To change
# one here, give the key below the merge: it replaces v0's value (whole: a new policy_kwargs
# string or callback list replaces v0's entirely).
airship_gym/StationKeeping-v1:
  <<: *station_keeping
  env_kwargs:
    sensor_noise: null
