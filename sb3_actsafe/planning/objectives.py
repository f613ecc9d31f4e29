"""Scoring pieces of the constrained planner: intrinsic reward, pessimistic cost and the per-horizon cost budget."""

from __future__ import annotations

import torch
from torch import Tensor


def intrinsic_reward(epistemic_variance: Tensor, aleatoric_variance: Tensor) -> Tensor:
    """
    Information-gain bonus of OPAX (Sukhija et al. 2024) and ActSafe (As et al. 2025).

    ``r_int = 0.5 * sum_d log(1 + σ²_epi,d / σ²_d)``, with σ²_d a per-dimension constant (clamped at 1e-6).

    :param epistemic_variance: ``[..., D]`` variance across particles of the predicted means (standardised)
    :param aleatoric_variance: ``[D]`` mean aleatoric variance on the training data (standardised)
    :return: ``[...]``
    """
    return 0.5 * torch.log1p(epistemic_variance / aleatoric_variance.clamp_min(1e-6)).sum(dim=-1)


def pessimistic_cost(costs: Tensor, kappa: float, mode: str = "mean_std") -> Tensor:
    """
    Pessimistic per-step cost over the particle dimension 0.

    ``"mean_std"``: ``ĉ_pess = mean_p ĉ + κ std_p ĉ`` (population std, so one particle gives its own cost);
    ``"max"``: ``ĉ_pess = max_p ĉ`` (the RCE rule, Liu et al. 2020).

    :param costs: ``[P, ...]`` per-particle costs
    :param kappa: ``cost_pessimism`` κ (unused for ``"max"``)
    :param mode: ``"mean_std"`` or ``"max"``
    :return: ``[...]``
    """
    if mode == "mean_std":
        if kappa == 0.0:
            return costs.mean(dim=0)
        # two passes over the few particles, which is faster than torch.std_mean's reduction over a leading dim
        mean = costs.mean(dim=0)
        return mean + kappa * (costs - mean).square().mean(dim=0).sqrt()
    if mode == "max":
        return costs.amax(dim=0)
    raise ValueError(f"Unknown pessimism mode {mode!r}; use 'mean_std' or 'max'")


BUDGET_ALLOCATIONS = ("even", "remaining")


def horizon_budget(
    cost_limit: float | Tensor,
    spent: Tensor,
    horizon_left: Tensor,
    steps_left: Tensor,
    cost_tolerance: float,
    allocation: str = "even",
    cap_tolerance: bool = False,
) -> Tensor:
    """
    Cost budget of one planning horizon (docs/algorithm.md, 'Budget').

    - ``"even"``: ``d_H = max(0, d - spent) * H' / max(1, T - t) + cost_tolerance``, the remaining episode budget spread
      evenly over the remaining steps;
    - ``"remaining"``: ``d_H = max(0, d - spent) + cost_tolerance``, the whole remaining episode budget, which is the CMDP
      constraint itself (the episode's cost stays within d while the plans' predicted costs hold) and lets a plan spend it
      in one horizon, as a swing-up must.

    The absolute allowance keeps a hard constraint d = 0 from making every candidate infeasible. With ``cap_tolerance``
    and d > 0 the allowance is at most the horizon's share of what is left, ``min(cost_tolerance, share)``, so that it is
    in the budget's units: d_H is at most twice the share, and 0 once d is spent (the least-cost plan then runs).

    :param cost_limit: per-episode budget d (scalar or ``[B]``)
    :param spent: ``[B]`` cost incurred so far in the episode
    :param horizon_left: ``[B]`` H' = min(H, T - t)
    :param steps_left: ``[B]`` T - t
    :param cost_tolerance: absolute per-horizon allowance
    :param allocation: ``"even"`` or ``"remaining"``
    :param cap_tolerance: cap the allowance at the share where d > 0
    :return: ``[B]`` float budget
    """
    if allocation not in BUDGET_ALLOCATIONS:
        raise ValueError(f"allocation must be one of {BUDGET_ALLOCATIONS}, got {allocation!r}.")
    spent = spent.to(torch.get_default_dtype()) if not spent.is_floating_point() else spent
    limit = torch.as_tensor(cost_limit, dtype=spent.dtype, device=spent.device)
    remaining = (limit - spent).clamp_min(0.0)
    if allocation == "remaining":
        share = remaining.expand(spent.shape)
    else:
        share = remaining * horizon_left.to(spent.dtype) / steps_left.to(spent.dtype).clamp_min(1.0)
    if not cap_tolerance:
        return share + cost_tolerance
    return share + torch.where(limit > 0, share.clamp_max(cost_tolerance), cost_tolerance)
