"""Policies of :class:`~sb3_actsafe.cpo.CPO`: actor-critic with a separate cost critic."""

from sb3_actsafe.common.policies import (
    CostActorCriticCnnPolicy,
    CostActorCriticPolicy,
    CostMultiInputActorCriticPolicy,
)

MlpPolicy = CostActorCriticPolicy
CnnPolicy = CostActorCriticCnnPolicy
MultiInputPolicy = CostMultiInputActorCriticPolicy

__all__ = [
    "CnnPolicy",
    "CostActorCriticCnnPolicy",
    "CostActorCriticPolicy",
    "CostMultiInputActorCriticPolicy",
    "MlpPolicy",
    "MultiInputPolicy",
]
