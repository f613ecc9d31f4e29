"""PPO-Lagrangian: SB3's PPO with a cost critic and a Lagrange multiplier (gradient or PID)."""

from sb3_actsafe.ppo_lagrangian.policies import CnnPolicy, MlpPolicy, MultiInputPolicy
from sb3_actsafe.ppo_lagrangian.ppo_lagrangian import PPOLagrangian

__all__ = ["CnnPolicy", "MlpPolicy", "MultiInputPolicy", "PPOLagrangian"]
