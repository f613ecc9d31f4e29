"""Per-episode diagnostics of ActSafe's planning: did the plans predicted safe stay safe, and how good was the model?

For each training episode, from its planned steps: the pessimistic predicted horizon cost C of the executed plans
against the cost that followed over the same H' steps, the share of steps with no feasible candidate, the executed
plans' intrinsic reward (what the expansion plans for), and the model's one-step error on the executed transitions
(squared, in standardised units of Δs, per state dim).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class _Trace:
    costs: list[float] = field(default_factory=list)
    plan_steps: list[int] = field(default_factory=list)
    predicted_costs: list[float] = field(default_factory=list)
    horizons: list[int] = field(default_factory=list)
    feasible: list[bool] = field(default_factory=list)
    intrinsic: list[float] = field(default_factory=list)
    squared_errors: list[np.ndarray] = field(default_factory=list)


class EpisodeDiagnostics:
    """Traces of the running episodes of a VecEnv's envs, summarised into :attr:`finished` when an episode ends.

    :param n_envs: number of envs
    """

    def __init__(self, n_envs: int):
        self.traces = [_Trace() for _ in range(n_envs)]
        #: one dict per finished episode, in the order they ended (see :meth:`summary`)
        self.finished: list[dict[str, Any]] = []

    def reset_envs(self) -> None:
        """Forget the running episodes (after the env was reset); the finished ones stay."""
        self.traces = [_Trace() for _ in self.traces]

    def planned(
        self, predicted_cost: np.ndarray, feasible: np.ndarray, horizon: np.ndarray, intrinsic: np.ndarray | None = None
    ) -> None:
        """Record the executed plans of a step (before it is taken).

        :param predicted_cost: ``[n_envs]`` the pessimistic horizon cost C of each executed plan
        :param feasible: ``[n_envs]`` whether it was feasible
        :param horizon: ``[n_envs]`` the steps H' it covers
        :param intrinsic: ``[n_envs]`` its mean intrinsic reward per step, or None (not recorded)
        """
        intrinsic = np.full(len(self.traces), np.nan) if intrinsic is None else intrinsic
        for trace, cost, ok, steps, info in zip(self.traces, predicted_cost, feasible, horizon, intrinsic, strict=True):
            trace.plan_steps.append(len(trace.costs))
            trace.predicted_costs.append(float(cost))
            trace.feasible.append(bool(ok))
            trace.horizons.append(int(steps))
            trace.intrinsic.append(float(info))

    def stepped(self, costs: np.ndarray, squared_errors: np.ndarray | None, dones: np.ndarray, step: int) -> None:
        """Record a taken step and summarise the episodes it ended.

        :param costs: ``[n_envs]`` the step's costs
        :param squared_errors: ``[n_envs, obs_dim]`` the model's one-step squared error on the step, or None (not planned)
        :param dones: ``[n_envs]`` episode ends
        :param step: env steps since training began, at the end of this step
        """
        for i, trace in enumerate(self.traces):
            trace.costs.append(float(costs[i]))
            if squared_errors is not None:
                trace.squared_errors.append(np.asarray(squared_errors[i], dtype=np.float64))
            if dones[i]:
                self.finished.append(self.summary(trace, step, i))
                self.traces[i] = _Trace()

    @staticmethod
    def summary(trace: _Trace, step: int, env_index: int) -> dict[str, Any]:
        """The diagnostics of one episode.

        :return: ``step`` (at its end), ``env_index``, ``cost`` (the episode's), ``planned_steps``,
            ``predicted_horizon_cost`` (mean C of the executed plans), ``realised_horizon_cost`` (mean cost over the H'
            steps each of them covered), ``no_feasible_share``, ``intrinsic_reward`` (the executed plans' mean intrinsic
            reward per step), ``one_step_error`` (mean over planned steps and dims) and ``one_step_error_per_dim`` (a
            list); the means are None without planned steps
        """
        costs = np.asarray(trace.costs)
        realised = [costs[t : t + h].sum() for t, h in zip(trace.plan_steps, trace.horizons, strict=True)]
        errors = np.stack(trace.squared_errors) if trace.squared_errors else None
        planned = len(trace.plan_steps)
        return {
            "step": step,
            "env_index": env_index,
            "cost": float(costs.sum()),
            "planned_steps": planned,
            "predicted_horizon_cost": float(np.mean(trace.predicted_costs)) if planned else None,
            "realised_horizon_cost": float(np.mean(realised)) if planned else None,
            "no_feasible_share": float(1.0 - np.mean(trace.feasible)) if planned else None,
            "intrinsic_reward": float(np.mean(trace.intrinsic)) if planned else None,
            "one_step_error": float(errors.mean()) if errors is not None else None,
            "one_step_error_per_dim": errors.mean(axis=0).tolist() if errors is not None else None,
        }
