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
import torch
from stable_baselines3.common.logger import Logger

from sb3_actsafe.dynamics import ProbabilisticEnsemble
from sb3_actsafe.planning import PlanResult

#: the episode diagnostics logged as ``diagnostics/<key>``
_LOGGED = ("predicted_horizon_cost", "realised_horizon_cost", "no_feasible_share", "intrinsic_reward", "one_step_error")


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

    def planned_result(self, result: PlanResult, horizon: np.ndarray, logger: Logger | None = None) -> int:
        """Record the executed plans of a step (:meth:`planned`) from the planner's result, and log their means as
        ``plan/*``.

        :param result: the plan call's result
        :param horizon: ``[n_envs]`` the steps H' each plan covers
        :param logger: where to log, or None
        :return: how many of the executed plans were infeasible
        """
        self.planned(
            result.predicted_cost.cpu().numpy(),
            result.executed_feasible.cpu().numpy(),
            horizon,
            result.epistemic.cpu().numpy(),
        )
        if logger is not None:
            logger.record_mean("plan/feasible_frac", float(result.feasible_fraction.mean()))
            logger.record_mean("plan/pred_cost", float(result.predicted_cost.mean()))
            logger.record_mean("plan/pred_return", float(result.predicted_return.mean()))
            logger.record_mean("plan/epistemic", float(result.epistemic.mean()))
        return int((~result.executed_feasible).sum())

    def stepped(
        self,
        costs: np.ndarray,
        squared_errors: np.ndarray | None,
        dones: np.ndarray,
        step: int,
        logger: Logger | None = None,
    ) -> None:
        """Record a taken step, summarise the episodes it ended and log their means as ``diagnostics/*``.

        :param costs: ``[n_envs]`` the step's costs
        :param squared_errors: ``[n_envs, obs_dim]`` the model's one-step squared error on the step, or None (not planned)
        :param dones: ``[n_envs]`` episode ends
        :param step: env steps since training began, at the end of this step
        :param logger: where to log the ended episodes' diagnostics, or None
        """
        for i, trace in enumerate(self.traces):
            trace.costs.append(float(costs[i]))
            if squared_errors is not None:
                trace.squared_errors.append(np.asarray(squared_errors[i], dtype=np.float64))
            if dones[i]:
                episode = self.summary(trace, step, i)
                self.finished.append(episode)
                self.traces[i] = _Trace()
                for key in _LOGGED:
                    if logger is not None and episode[key] is not None:
                        logger.record_mean(f"diagnostics/{key}", episode[key])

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


def delta_scale(dynamics: ProbabilisticEnsemble, obs: np.ndarray | None, next_obs: np.ndarray | None) -> torch.Tensor:
    """The unit of the one-step error: the std of Δs per observation dim.

    It is the ensemble's target scale, or, for an ensemble that learns a transform's targets, the std of Δs over the
    given transitions (the replay buffer); a dim whose Δs does not vary (a sensor that reads a constant) keeps its own
    units, as the ensemble's normaliser does.

    :param dynamics: the ensemble
    :param obs: ``[N, obs_dim]`` observations, read only for a transformed ensemble
    :param next_obs: ``[N, obs_dim]`` the next observations
    """
    if dynamics.transform is None:
        return dynamics.target_normalizer.std[: dynamics.obs_dim]
    assert obs is not None and next_obs is not None
    std = torch.as_tensor(np.std(next_obs - obs, axis=0), dtype=torch.float32, device=dynamics.device)
    return torch.where(std < dynamics.target_normalizer.eps, torch.ones_like(std), std)


def one_step_targets(new_obs: np.ndarray, dones: np.ndarray, infos: list[dict[str, Any]]) -> np.ndarray:
    """The real next observations of a step: an ended episode's is its ``terminal_observation``, not the reset's."""
    real = np.array(new_obs, dtype=np.float32)
    for i in np.flatnonzero(dones):
        if infos[i].get("terminal_observation") is not None:
            real[i] = infos[i]["terminal_observation"]
    return real


@torch.no_grad()
def one_step_squared_errors(
    dynamics: ProbabilisticEnsemble, obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray, scale: torch.Tensor
) -> np.ndarray:
    """The model's one-step squared error on real transitions: the elites' mean predicted next state against the real
    one, in units of ``scale`` (:func:`delta_scale`).

    :param dynamics: the ensemble
    :param obs: ``[n_envs, obs_dim]`` observations
    :param actions: ``[n_envs, action_dim]`` raw actions taken
    :param next_obs: ``[n_envs, obs_dim]`` the real next observations
    :param scale: ``[obs_dim]`` the unit per dim
    :return: ``[n_envs, obs_dim]``
    """
    p, device = dynamics.n_particles, dynamics.device
    obs_t, action_t = (torch.as_tensor(x, dtype=torch.float32, device=device) for x in (obs, actions))
    step = dynamics.step(obs_t.expand(p, -1, -1), action_t.expand(p, -1, -1), deterministic=True)
    error = (step.next_obs_mean.mean(dim=0) - torch.as_tensor(next_obs, dtype=torch.float32, device=device)) / scale
    return error.square().cpu().numpy()
