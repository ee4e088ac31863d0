"""Station-keeping agents for airship_gym, by what they do: ``controllers`` (the interface, the
registry, PPO, LQR/LQI/trim-hold, MPC), ``evaluation`` (suites, episodes, rollouts),
``training`` (PPO training, hyperparameters, callbacks, curriculum, warm starts, rl-zoo3),
``closed_loop`` (the pole check) and ``experiments`` (sweeps, aggregation, benchmarks);
``io`` is shared by all of them."""
