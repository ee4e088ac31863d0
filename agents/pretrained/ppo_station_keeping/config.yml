# The run's training configuration (load_policy reads its env_kwargs). Its provenance: the
# training commands (command.txt), the source revision (git_revision.txt), the training
# figures (metrics.json) and its reports are in docs/studies/data/pretrained/ppo_station_keeping/ of the
# source repository.
env_id: airship_gym/StationKeeping-v0
seed: 1
total_timesteps: 20000000
hyperparams:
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
  smoothness_coef: 1.0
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
