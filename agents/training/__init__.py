"""Training of PPO agents: the run (:mod:`.train`), the hyperparameters and their YAML file
(:mod:`.hyperparams`, ``ppo.yml``), the callbacks, the uncertainty curriculum, warm starts and
the rl-zoo3 glue (:mod:`.zoo`)."""
