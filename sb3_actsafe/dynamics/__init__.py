"""Dynamics models with the planner's ``step`` interface: the probabilistic ensemble and the true Pendulum-v1."""

from sb3_actsafe.dynamics.ensemble import ModelStep, ProbabilisticEnsemble, Rollout
from sb3_actsafe.dynamics.normalizer import Normalizer
from sb3_actsafe.dynamics.pendulum import PendulumDynamics

__all__ = ["ModelStep", "Normalizer", "PendulumDynamics", "ProbabilisticEnsemble", "Rollout"]
