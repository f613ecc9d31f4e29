"""Policies of :class:`~sb3_actsafe.ppo_lagrangian.PPOLagrangian`: actor-critic with a separate cost critic."""

from sb3_actsafe.common.policies import CostActorCriticPolicy

MlpPolicy = CostActorCriticPolicy

__all__ = ["CostActorCriticPolicy", "MlpPolicy"]
