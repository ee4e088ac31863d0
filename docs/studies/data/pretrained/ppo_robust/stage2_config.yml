env_id: airship_gym/StationKeeping-v1
seed: 1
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
  smoothness_coef: 1.0
  init_from: runs/robust_stage1
  freeze_normalization: true
