# A search for a configuration that reaches TWR5 after 30 s >= 0.95 on `small` within 8
# minutes of training on a 2-core machine (the committed one takes 16.6 minutes to 0.986; its
# first 6M timesteps give 0.903). Every trial trains 7M timesteps on seed 1 (about 6 minutes
# at the committed configuration's rate on an otherwise idle machine; the report gives each
# trial's training time, the figure to hold against 8 minutes); Optuna (TPE, through Tune)
# draws 20 configurations around the committed one and is scored on the final `small`
# evaluation.
#
#   python scripts/sweep.py run agents/experiments/sweeps/fast.yml --out sweeps/fast
#
# A candidate then counts only on more seeds: put its values in `set:` of a grid sweep over
# seeds [1, 2, 3] (docs/sweeps.md, "From a search to a claim").
space:
  n_steps: {choice: [128, 256]}
  batch_size: {choice: [2048, 4096]}
  n_epochs: {choice: [3, 5, 8]}
  learning_rate: {choice: [lin_3.0e-4, lin_6.0e-4, lin_1.0e-3]}
  gae_lambda: {uniform: [0.9, 0.98]}
  policy_kwargs.log_std_init: {uniform: [-2.0, -1.0]}
  smoothness_coef: {choice: [0.5, 1.0]}
seeds: [1]
search: optuna
num_samples: 20
metric: final_twr5_after30
timesteps: 7.0e+6
resources: {cpu: 1}
checkpoint_every: 5.0e+5
eval_every: 1.0e+6
evaluation: {suite: small, wind_max: 5.0}
closed_loop: {wind_max: 5.0, step: 1.0, settle: 300.0}
max_failures: 3
