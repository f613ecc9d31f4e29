# PPO-Lagrangian hyperparameters in RL-Zoo format (python -m sb3_actsafe.train --algo ppo_lagrangian --env <id>).
# Each value is one that was actually run (the comment names the run) or is marked "# untuned".
# lagrangian: 'gradient' (multiplier by gradient ascent) or 'pid' (PID Lagrangian); switch with -params lagrangian:pid.

# Pendulum-v1's settings from rl_zoo3's hyperparams/ppo.yml, without gSDE.
SafePendulum-v0:
  n_envs: 4  # untuned
  n_timesteps: !!float 2e5  # untuned
  policy: 'MlpPolicy'  # untuned
  n_steps: 1024  # untuned
  batch_size: 64  # untuned
  gae_lambda: 0.95  # untuned
  gamma: 0.9  # untuned
  cost_gamma: 0.99  # untuned
  n_epochs: 10  # untuned
  ent_coef: 0.0  # untuned
  learning_rate: !!float 1e-3  # untuned
  clip_range: 0.2  # untuned
  lagrangian: 'gradient'  # untuned

SafeCartpoleSwingup-v0: &cartpole
  n_envs: 4  # untuned
  n_timesteps: !!float 2e6  # untuned
  policy: 'MlpPolicy'  # untuned
  normalize: "dict(norm_obs=True, norm_reward=False)"  # untuned
  n_steps: 1000  # untuned
  batch_size: 200  # untuned
  gae_lambda: 0.95  # untuned
  gamma: 0.99  # untuned
  cost_gamma: 0.99  # untuned
  n_epochs: 10  # untuned
  learning_rate: !!float 3e-4  # untuned
  target_kl: 0.02  # untuned
  lagrangian: 'gradient'  # untuned
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]))"  # untuned

# The settings of benchmarks/suites/baselines_pointgoal.py (ALGOS["ppolag-gradient"]; "ppolag-pid" is lagrangian: 'pid' with
# SB3's orthogonal init, ortho_init=True): OmniSafe-like: 20,000-step rollouts, observation normalisation, torch's
# default layer init (OmniSafe's kaiming_uniform).
# Results: benchmarks/results/baselines_pointgoal/.
SafetyPointGoal1Gymnasium-v0: &safety_gym
  n_timesteps: !!float 1e6  # untuned (benchmarks/suites/baselines_pointgoal.py)
  policy: 'MlpPolicy'  # untuned
  normalize: "dict(norm_obs=True, norm_reward=False)"  # untuned (benchmarks/suites/baselines_pointgoal.py)
  n_steps: 20000  # untuned (benchmarks/suites/baselines_pointgoal.py)
  batch_size: 64  # untuned (benchmarks/suites/baselines_pointgoal.py)
  n_epochs: 10  # untuned (benchmarks/suites/baselines_pointgoal.py)
  gamma: 0.99  # untuned (benchmarks/suites/baselines_pointgoal.py)
  gae_lambda: 0.95  # untuned (benchmarks/suites/baselines_pointgoal.py)
  cost_gamma: 0.99  # untuned (benchmarks/suites/baselines_pointgoal.py)
  cost_gae_lambda: 0.95  # untuned (benchmarks/suites/baselines_pointgoal.py)
  learning_rate: lin_3e-4  # untuned (benchmarks/suites/baselines_pointgoal.py; linear to 0 over the run, as OmniSafe's PPOLag)
  target_kl: 0.02  # untuned (benchmarks/suites/baselines_pointgoal.py)
  lagrangian: 'gradient'  # untuned (benchmarks/suites/baselines_pointgoal.py)
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), ortho_init=False)"  # untuned (baselines_pointgoal.py)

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

# The settings of benchmarks/suites/cartpole.py (its baselines(): ALGOS["ppolag-gradient"] of benchmarks/suites/baselines_pointgoal.py with
# 4,000-step rollouts, 25 updates in 100k steps). Results: benchmarks/results/cartpole_sparse/.
SafeCartpoleSwingupSparse-v0: &cartpole_sparse
  <<: *safety_gym  # untuned (benchmarks/suites/baselines_pointgoal.py)
  n_timesteps: !!float 1e5  # untuned (benchmarks/suites/cartpole.py)
  n_steps: 4000  # untuned (benchmarks/suites/cartpole.py)

# the same on the sparse cartpole with the paper's penalty for large actions
SafeCartpoleSwingupSparseHard-v0: *cartpole_sparse
