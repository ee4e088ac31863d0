# The run's training configuration (load_policy reads its env_kwargs). Its provenance: the
# training commands (command.txt), the source revision (git_revision.txt), the training
# figures (metrics.json) and its reports are in docs/studies/data/pretrained/ppo_robust/ of the
# source repository.
env_id: airship_gym/StationKeeping-v1
seed: 32
total_timesteps: 10000000
hyperparams:
  n_envs: 32
  n_timesteps: 20000000.0
  policy: MlpPolicy
  n_steps: 256
  batch_size: 2048
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_3.0e-5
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
  env_kwargs:
    integrator: true
    randomize: true
    turbulence: 1.0
    gusts:
      random:
        probability: 0.5
    actuators: true
    sensor_noise: null
    reward_weights:
      velocity: 0.25
  smoothness_coef: 1.0
  init_from: runs/robust_stage2
  freeze_normalization: true
