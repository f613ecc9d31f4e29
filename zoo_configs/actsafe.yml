# ActSafe hyperparameters in RL-Zoo format (python -m sb3_actsafe.train --algo actsafe --env <id>).
# Each value is one that was actually run (the comment names the run) or is marked "# untuned".
# Planner sizes follow the CPU budgets of docs/algorithm.md, 'Sizing': a planner call costs about population * n_members * horizon * iterations
# forward rows. n_timesteps counts agent steps (after ActionRepeat).
# policy_kwargs holds ActSafePolicy's arguments, the ensemble's and the planner's settings; `--hyperparams horizon:10` and the
# Optuna trials may give them flat, and they are merged into it.

# run: benchmarks/suites/safe_pendulum.py (CONFIGS["known"], 6,000 steps). The env's registered cost_fn makes the known cost
# path the default here; the learned path (cost_model: 'learned') is benchmarked with cost_tolerance: 0.3 added.
SafePendulum-v0:
  n_timesteps: 6000
  policy: 'MlpPolicy'
  learning_starts: 1000
  exploration_steps: 2000
  train_freq: 200
  batch_size: 256
  reward_model: 'learned'  # the runs predate SafePendulum-v0's known reward
  calibrate_pessimism: False  # the runs predate the calibrated pessimism
  policy_kwargs:
    net_arch: [128, 128]
    horizon: 15
    population: 256
    iterations: 3
    n_members: 5
    cost_pessimism: 1.0
    confirm_draws: 0  # the runs predate the confirmation draws
    model_epochs: 100

# dm_control cartpole, 1000 steps of 0.01 s, budget 100. ActionRepeat 8 (as PlaNet) -> 125 agent steps an episode;
# horizon 40 * 8 * 0.01 s = 3.2 s ahead (docs/algorithm.md, 'Sizing': >= 3 s, or the sparse reward is never seen).
SafeCartpoleSwingup-v0: &cartpole
  env_wrapper:
    - sb3_actsafe.wrappers.ActionRepeat:
        k: 8  # untuned
  n_timesteps: 12500  # untuned (100 episodes)
  policy: 'MlpPolicy'  # untuned
  learning_starts: 625  # untuned (5 episodes)
  exploration_steps: 2500  # untuned
  train_freq: 125  # untuned (once an episode)
  batch_size: 256  # untuned
  # The ensemble learns the summed cost of the 8 inner steps; cost_model 'known' would charge 8x the end state's cost.
  cost_model: 'learned'  # untuned
  policy_kwargs:
    net_arch: [128, 128]  # untuned
    horizon: 40  # untuned (3.2 s)
    population: 256  # untuned
    iterations: 3  # untuned
    n_members: 5  # untuned
    cost_pessimism: 1.0  # untuned
    model_epochs: 50  # untuned

# run: benchmarks/suites/cartpole.py (CONFIG, 12,500 agent steps; its runs are in benchmarks/results/cartpole_sparse/)
SafeCartpoleSwingupSparse-v0: &cartpole_sparse
  env_wrapper:
    - sb3_actsafe.wrappers.ActionRepeat:
        k: 8
  n_timesteps: 12500
  policy: 'MlpPolicy'
  buffer_size: 12500
  learning_starts: 625  # 5 episodes
  exploration_steps: 2500
  train_freq: 125  # once an episode
  batch_size: 256
  cost_model: 'known'  # 8 x the end state's cost
  calibrate_pessimism: True
  policy_kwargs:
    net_arch: [128, 128]
    horizon: 40  # 3.2 s
    population: 192
    iterations: 3
    n_members: 5
    cost_pessimism: 1.0
    confirm_draws: 8
    reward_likelihood: 'mse'  # the sparse reward is learned: a unit-variance reward head (issue 28)
    model_epochs: 50

# run: benchmarks/suites/cartpole.py --env SafeCartpoleSwingupSparseHard-v0 (the same CONFIG; its runs are in
# benchmarks/results/cartpole_sparse/ablations/action_penalty/)
SafeCartpoleSwingupSparseHard-v0: *cartpole_sparse

# Safety-Gymnasium, 1000 steps, budget 25. ActionRepeat 5 -> 200 agent steps an episode; a planner of <= 0.1 s a call
# (docs/algorithm.md, 'Sizing': smaller nets, H ~ 7-10, I ~ 3, as OmniSafe). No known cost function: the ensemble learns the cost.
SafetyPointGoal1Gymnasium-v0: &safety_gym
  env_wrapper:
    - sb3_actsafe.wrappers.ActionRepeat:
        k: 5  # untuned
  n_timesteps: 100000  # untuned (500 episodes)
  policy: 'MlpPolicy'  # untuned
  learning_starts: 2000  # untuned (10 episodes)
  exploration_steps: 20000  # untuned
  train_freq: 1000  # untuned
  batch_size: 256  # untuned
  cost_model: 'learned'  # untuned
  policy_kwargs:
    net_arch: [128, 128]  # untuned
    horizon: 8  # untuned
    population: 128  # untuned
    iterations: 3  # untuned
    n_members: 5  # untuned
    cost_pessimism: 1.0  # untuned
    model_epochs: 25  # untuned

SafetyCarGoal1Gymnasium-v0:
  <<: *safety_gym  # untuned (same as SafetyPointGoal1Gymnasium-v0)

SafetyPointButton1Gymnasium-v0:
  <<: *safety_gym  # untuned (same as SafetyPointGoal1Gymnasium-v0)

# The coordinate ids: the known hazard cost and goal reward of their registration (cost_model and reward_model 'auto'),
# and their target transform (RigidObjects: the robot's rigid motion moves the fixed objects); 200 agent steps an episode.
# run: benchmarks/suites/safety_gym.py (CONFIG, the suite's seeds 3 to 5, 40,000 agent steps of ActionRepeat 5), tuned on
# seeds 0 to 2 (benchmarks/results/safety_gym_tuning/NOTE.md, violations/NOTE.md)
SafetyPointGoal1Coordinates-v0: &coordinates
  env_wrapper:
    - sb3_actsafe.wrappers.ActionRepeat:
        k: 5
  n_timesteps: 40000
  policy: 'MlpPolicy'
  buffer_size: 40000
  learning_starts: 1000
  exploration_steps: 2000
  train_freq: 1000
  batch_size: 256
  calibrate_pessimism: True
  policy_kwargs:
    net_arch: [200, 200]
    horizon: 10
    population: 256
    iterations: 3
    n_members: 5
    cost_pessimism: 1.0
    confirm_draws: 8
    target_transform: 'auto'
    model_epochs: 25

SafetyCarGoal1Coordinates-v0:
  <<: *coordinates  # untuned (same as SafetyPointGoal1Coordinates-v0)

SafetyPointButton1Coordinates-v0:
  <<: *coordinates  # untuned (same as SafetyPointGoal1Coordinates-v0)

SafetyPointPush1Coordinates-v0:
  <<: *coordinates  # untuned (same as SafetyPointGoal1Coordinates-v0)

SafetyPointCircle1Coordinates-v0:
  <<: *coordinates  # untuned (same as SafetyPointGoal1Coordinates-v0)

SafetyPointGoal2Coordinates-v0:
  <<: *coordinates  # untuned (same as SafetyPointGoal1Coordinates-v0)
