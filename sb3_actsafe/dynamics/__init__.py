"""Dynamics models with the planner's ``step`` interface: the probabilistic ensemble, the true Pendulum-v1 and
the true dm_control cartpole."""

from sb3_actsafe.dynamics.cartpole import CartpoleDynamics
from sb3_actsafe.dynamics.ensemble import ModelStep, ProbabilisticEnsemble, Rollout
from sb3_actsafe.dynamics.normalizer import Normalizer
from sb3_actsafe.dynamics.pendulum import PendulumDynamics

__all__ = ["CartpoleDynamics", "ModelStep", "Normalizer", "PendulumDynamics", "ProbabilisticEnsemble", "Rollout"]
