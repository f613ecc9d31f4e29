# CPO hyperparameters in RL-Zoo format (python -m sb3_actsafe.train --algo cpo --env <id>).
# Each value is one that was actually run (the comment names the run) or is marked "# untuned".
# target_kl is CPO's trust-region size (the KL step), as in sb3-contrib's TRPO.

SafePendulum-v0:
  n_envs: 2  # untuned
  n_timesteps: !!float 2e5  # untuned
  policy: 'MlpPolicy'  # untuned
  n_steps: 1024  # untuned
  batch_size: 128  # untuned
  gamma: 0.9  # untuned
  gae_lambda: 0.95  # untuned
  cost_gamma: 0.99  # untuned
  learning_rate: !!float 1e-3  # untuned
  target_kl: 0.01  # untuned
  cg_max_steps: 15  # untuned
  n_critic_updates: 10  # untuned

SafeCartpoleSwingup-v0: &cartpole
  n_envs: 4  # untuned
  n_timesteps: !!float 2e6  # untuned
  policy: 'MlpPolicy'  # untuned
  normalize: "dict(norm_obs=True, norm_reward=False)"  # untuned
  n_steps: 1000  # untuned
  batch_size: 200  # untuned
  gamma: 0.99  # untuned
  gae_lambda: 0.95  # untuned
  cost_gamma: 0.99  # untuned
  learning_rate: !!float 1e-3  # untuned
  target_kl: 0.01  # untuned
  cg_max_steps: 15  # untuned
  n_critic_updates: 10  # untuned
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]))"  # untuned

# The settings of benchmarks/suites/baselines_pointgoal.py (ALGOS["cpo"]): OmniSafe-like, 20,000-step rollouts, observation
# normalisation. Results: benchmarks/results/baselines_pointgoal/.
SafetyPointGoal1Gymnasium-v0: &safety_gym
  n_timesteps: !!float 1e6  # untuned (benchmarks/suites/baselines_pointgoal.py)
  policy: 'MlpPolicy'  # untuned
  normalize: "dict(norm_obs=True, norm_reward=False)"  # untuned (benchmarks/suites/baselines_pointgoal.py)
  n_steps: 20000  # untuned (benchmarks/suites/baselines_pointgoal.py)
  batch_size: 128  # untuned (benchmarks/suites/baselines_pointgoal.py)
  gamma: 0.99  # untuned (benchmarks/suites/baselines_pointgoal.py)
  gae_lambda: 0.95  # untuned (benchmarks/suites/baselines_pointgoal.py)
  cost_gamma: 0.99  # untuned (benchmarks/suites/baselines_pointgoal.py)
  cost_gae_lambda: 0.95  # untuned (benchmarks/suites/baselines_pointgoal.py)
  learning_rate: !!float 1e-3  # untuned (benchmarks/suites/baselines_pointgoal.py)
  target_kl: 0.01  # untuned (benchmarks/suites/baselines_pointgoal.py)
  cg_max_steps: 15  # untuned (benchmarks/suites/baselines_pointgoal.py)
  n_critic_updates: 10  # untuned (benchmarks/suites/baselines_pointgoal.py)
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]))"  # untuned (benchmarks/suites/baselines_pointgoal.py)

SafetyCarGoal1Gymnasium-v0:
  <<: *safety_gym  # untuned (same as SafetyPointGoal1Gymnasium-v0)

SafetyPointButton1Gymnasium-v0:
  <<: *safety_gym  # untuned (same as SafetyPointGoal1Gymnasium-v0)

# The coordinate ids (sb3_actsafe/envs/safety_gym_coordinates.py): the same simulator, reward and cost as the lidar ids.
# benchmarks/results/safety_gym/ runs these settings unchanged to 200,000 env steps.
SafetyPointGoal1Coordinates-v0:
  <<: *safety_gym  # untuned (same as SafetyPointGoal1Gymnasium-v0)

SafetyCarGoal1Coordinates-v0:
  <<: *safety_gym  # untuned (same as SafetyPointGoal1Gymnasium-v0)

SafetyPointButton1Coordinates-v0:
  <<: *safety_gym  # untuned (same as SafetyPointGoal1Gymnasium-v0)

SafetyPointPush1Coordinates-v0:
  <<: *safety_gym  # untuned (same as SafetyPointGoal1Gymnasium-v0)

SafetyPointCircle1Coordinates-v0:
  <<: *safety_gym  # untuned (same as SafetyPointGoal1Gymnasium-v0)

SafetyPointGoal2Coordinates-v0:
  <<: *safety_gym  # untuned (same as SafetyPointGoal1Gymnasium-v0)

# The settings of benchmarks/suites/cartpole.py (its baselines(): ALGOS["cpo"] of benchmarks/suites/baselines_pointgoal.py with
# 4,000-step rollouts, 25 updates in 100k steps). Results: benchmarks/results/cartpole_sparse/.
SafeCartpoleSwingupSparse-v0: &cartpole_sparse
  <<: *safety_gym  # untuned (benchmarks/suites/baselines_pointgoal.py)
  n_timesteps: !!float 1e5  # untuned (benchmarks/suites/cartpole.py)
  n_steps: 4000  # untuned (benchmarks/suites/cartpole.py)

# the same on the sparse cartpole with the paper's penalty for large actions
SafeCartpoleSwingupSparseHard-v0: *cartpole_sparse
