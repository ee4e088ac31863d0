# Can the committed configuration reach TWR5 after 30 s >= 0.95 on `small` within 8 minutes of
# training on a 2-core machine when its schedule is 8M timesteps long (the learning rate decays
# linearly to 0 at 8M instead of at 20M)? Its committed learning rate against twice that, on 3
# seeds each: 6 trainings of 8M timesteps, two at a time (about 7.5 minutes each at 18k
# timesteps/s), each evaluated on `small` and checked in closed loop.
#
#   python scripts/sweep.py run agents/experiments/sweeps/fast8.yml --out sweeps/fast8
#   python scripts/sweep.py report sweeps/fast8
space:
  learning_rate: {grid: [lin_3.0e-4, lin_6.0e-4]}
seeds: [1, 2, 3]
timesteps: 8.0e+6
resources: {cpu: 1}
checkpoint_every: 5.0e+5
eval_every: 2.0e+6
evaluation: {suite: small, wind_max: 5.0}
closed_loop: {wind_max: 5.0, step: 1.0, settle: 300.0}
max_failures: 3
