# Defaults of the imitation of the oracle MPC (DAgger, agents/training/imitation.py), read by
# scripts/imitate.py; its command-line arguments override them.

# DAgger iterations: iteration 0 flies the teacher, iteration k >= 1 the student, each step
# the teacher's action with probability beta ** k instead (beta 0: the student alone from
# iteration 1 on).
iterations: 3
# Airship-steps labelled per iteration (a multiple of num_envs): each of the num_envs
# airships flies steps_per_iteration / num_envs steps from a fresh reset.
steps_per_iteration: 4000
num_envs: 8
beta: 0.5
# Processes that fly and label the airships (each a share of the num_envs and its own
# teacher); 1: in this process.
workers: 2
# Episode length in steps (120 s at 10 Hz); an episode that ends is reset in place.
max_episode_steps: 1200
seed: 0
# The student's regression of the policy's action mean onto the teacher's action (MSE, Adam),
# on the whole aggregate after each iteration, from the previous iteration's weights.
epochs: 30
batch_size: 256
learning_rate: 1.0e-3
# The teacher: mpc-oracle (told the true state, airship and wind) or mpc (the deployable MPC,
# which sees what the student sees and estimates the wind and the disturbance).
teacher: mpc-oracle
# The shipped policy whose config.yml gives the student's network (policy_kwargs) and PPO
# hyperparameters, so that the result loads and warm-starts as a PPO run folder.
student: robust
# The task the airships fly and the student observes: the robust task, StationKeeping-v1's
# defaults (drawn airship, turbulence, gusts, actuators and sensors as built), with the
# shipped robust policy's reward weights (for a PPO fine-tune).
env_kwargs:
  integrator: true
  randomize: true
  turbulence: 1.0
  gusts:
    random:
      probability: 0.5
  actuators: true
  sensor_noise: true
  reward_weights:
    velocity: 0.25
