"""Training of PPO agents: the run (:mod:`.train`), the hyperparameters and their YAML file
(:mod:`.hyperparams`, ``ppo.yml``), the callbacks, the uncertainty curriculum, warm starts,
the rl-zoo3 glue (:mod:`.zoo`) and the imitation of the oracle MPC (:mod:`.imitation`, DAgger,
``imitation.yml``)."""
