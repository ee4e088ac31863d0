env_id: airship_gym/StationKeeping-v0
base:
  n_envs: 32
  n_timesteps: 20000000.0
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
  policy_kwargs:
    net_arch:
      pi:
      - 128
      - 128
      vf:
      - 128
      - 128
    activation_fn: tanh
    log_std_init: -1.5
  env_kwargs: {}
  smoothness_coef: 1.0
space:
  learning_rate:
    grid:
    - lin_3.0e-4
    - lin_6.0e-4
seeds:
- 1
- 2
- 3
timesteps: 8000000
resources:
  cpu: 1.0
scheduler: null
search: null
num_samples: 1
metric: twr5_after30
mode: max
checkpoint_every: 500000
eval_every: 2000000
eval_suite: smoke
evaluation:
  suite: small
  wind_max: 5.0
  as_built: false
closed_loop:
  wind_max: 5.0
  step: 1.0
  settle: 300.0
  directions: null
  lqr: false
max_failures: 3
max_concurrent: null
name: fast8
