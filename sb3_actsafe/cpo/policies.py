"""Policies of :class:`~sb3_actsafe.cpo.CPO`: actor-critic with a separate cost critic."""

from sb3_actsafe.common.policies import CostActorCriticPolicy

MlpPolicy = CostActorCriticPolicy

__all__ = ["CostActorCriticPolicy", "MlpPolicy"]
