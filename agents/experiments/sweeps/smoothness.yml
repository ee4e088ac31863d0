# The committed configuration (the env id's block of agents/training/ppo.yml) with and
# without its smoothness phase (agents/controllers/ppo/smooth.py; smoothness_coef 0 is plain
# PPO), on 5 seeds each: 10 trainings of 20M timesteps, each evaluated on `small` and checked in closed
# loop at the 16 winds of scripts/closed_loop.py.
#
#   python scripts/sweep.py run agents/experiments/sweeps/smoothness.yml --out sweeps/smoothness
#   python scripts/sweep.py report sweeps/smoothness
#
# On a 2-core machine two trials train at once (one CPU each); docs/sweeps.md has the times.
space:
  smoothness_coef: {grid: [1.0, 0.0]}
seeds: [1, 2, 3, 4, 5]
resources: {cpu: 1}
checkpoint_every: 5.0e+5
eval_every: 2.0e+6
evaluation: {suite: small, wind_max: 5.0}
closed_loop: {wind_max: 5.0, step: 1.0, settle: 300.0}
max_failures: 3
