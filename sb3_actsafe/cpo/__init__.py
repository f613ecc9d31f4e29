"""Constrained Policy Optimization (Achiam et al. 2017), built like sb3-contrib's TRPO."""

from sb3_actsafe.cpo.cpo import CPO, CPOCase, CPOStep, cpo_line_search, cpo_step_direction
from sb3_actsafe.cpo.policies import CnnPolicy, MlpPolicy, MultiInputPolicy

__all__ = [
    "CPO",
    "CPOCase",
    "CPOStep",
    "CnnPolicy",
    "MlpPolicy",
    "MultiInputPolicy",
    "cpo_line_search",
    "cpo_step_direction",
]
