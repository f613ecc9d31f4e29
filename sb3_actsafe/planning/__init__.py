"""Constrained iCEM planner and its scoring pieces (intrinsic reward, pessimistic cost, horizon budget)."""

from sb3_actsafe.planning.icem import ConstrainedICEM, PlannerConfig, PlanningTask, PlanResult, Scores
from sb3_actsafe.planning.objectives import horizon_budget, intrinsic_reward, pessimistic_cost

__all__ = [
    "ConstrainedICEM",
    "PlanResult",
    "PlannerConfig",
    "PlanningTask",
    "Scores",
    "horizon_budget",
    "intrinsic_reward",
    "pessimistic_cost",
]
