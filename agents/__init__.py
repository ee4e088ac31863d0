"""Station-keeping agents for airship_gym: PPO training, LQR and trim-hold baselines,
evaluation suites, rollouts and the closed-loop pole check."""
