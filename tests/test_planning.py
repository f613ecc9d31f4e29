"""Constrained iCEM and its objectives, on small analytic models with the ensemble's ``step`` interface."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch
from torch import Tensor

from sb3_actsafe.dynamics import ModelStep, ProbabilisticEnsemble
from sb3_actsafe.planning import (
    ConstrainedICEM,
    PlannerConfig,
    PlanningTask,
    horizon_budget,
    intrinsic_reward,
    pessimistic_cost,
)

torch.set_num_threads(1)


_TASK_FIELDS = set(PlanningTask.__dataclass_fields__)


def _task(arguments: dict) -> dict:
    """The entries of a dict of plan arguments that are the planning task's."""
    return {key: value for key, value in arguments.items() if key in _TASK_FIELDS}


def _rest(arguments: dict) -> dict:
    """The entries of a dict of plan arguments that are the plan call's own."""
    return {key: value for key, value in arguments.items() if key not in _TASK_FIELDS}


class PointModel:
    """``x' = x + a + spread * offset_p``: a 2-D point, P particles whose mean is the true next state; reward = x progress."""

    def __init__(self, n_particles: int = 1, spread: float = 0.0, dim: int = 2) -> None:
        self._n = n_particles
        self.aleatoric_variance = torch.ones(dim)
        self.offsets = (
            torch.linspace(-1.0, 1.0, n_particles)[:, None, None] * spread if n_particles > 1 else torch.zeros(1, 1, 1)
        )

    @property
    def n_particles(self) -> int:
        return self._n

    def step(
        self, obs: Tensor, actions: Tensor, *, deterministic: bool, generator: torch.Generator | None = None
    ) -> ModelStep:
        next_obs = obs + actions + self.offsets
        return ModelStep(next_obs, next_obs, next_obs - obs, next_obs[..., 0], torch.zeros_like(next_obs[..., 0]))


def wall_cost(obs: Tensor, action: Tensor, next_obs: Tensor) -> Tensor:
    """A wall straight ahead of the start: 1 <= x <= 3, |y| < 0.5."""
    x, y = next_obs[..., 0], next_obs[..., 1]
    return ((x >= 1.0) & (x <= 3.0) & (y.abs() < 0.5)).float()


def true_cost(start: Tensor, plan: Tensor, low: float, high: float, cost_fn=wall_cost) -> Tensor:
    """Undiscounted cost of executing ``plan`` ([B, H, A] in [-1, 1]) in the true point dynamics."""
    raw = low + (plan + 1.0) * 0.5 * (high - low)
    state, total = start, torch.zeros(start.shape[0])
    for t in range(plan.shape[1]):
        nxt = state + raw[:, t]
        total += cost_fn(state, raw[:, t], nxt)
        state = nxt
    return total


BOX = (torch.tensor([-0.5, -0.5]), torch.tensor([0.5, 0.5]))


def _plan(planner: ConstrainedICEM, model, obs: Tensor, seed: int, **kwargs):
    defaults = dict(
        budget=torch.full((obs.shape[0],), 0.1),
        horizon_left=torch.full((obs.shape[0],), planner.horizon, dtype=torch.long),
        mode="exploitation",
        action_low=BOX[0],
        action_high=BOX[1],
        cost_fn=wall_cost,
        generator=torch.Generator().manual_seed(seed),
    )
    defaults.update(kwargs)
    return planner.plan(model, PlanningTask(**_task(defaults)), obs, **_rest(defaults))


def test_intrinsic_reward_hand_values() -> None:
    epi = torch.tensor([[1.0, 3.0], [0.0, 0.0]])
    r = intrinsic_reward(epi, torch.tensor([1.0, 1.0]))
    assert torch.allclose(r, torch.tensor([0.5 * math.log(8.0), 0.0]))
    assert torch.allclose(2.0 * intrinsic_reward(epi, torch.tensor([2.0, 0.5])), torch.tensor([math.log(1.5 * 7.0), 0.0]))
    clamped = intrinsic_reward(torch.tensor([1e-6]), torch.tensor([0.0]))
    assert torch.allclose(clamped, torch.tensor(0.5 * math.log(2.0)))


def test_pessimistic_cost_hand_values() -> None:
    costs = torch.tensor([[0.0, 1.0], [2.0, 1.0]])
    assert torch.allclose(pessimistic_cost(costs, 1.0), torch.tensor([2.0, 1.0]))
    assert torch.allclose(pessimistic_cost(costs, 0.0), torch.tensor([1.0, 1.0]))
    assert torch.allclose(pessimistic_cost(costs, 2.0), torch.tensor([3.0, 1.0]))
    assert torch.allclose(pessimistic_cost(costs, 5.0, mode="max"), torch.tensor([2.0, 1.0]))
    with pytest.raises(ValueError, match="pessimism"):
        pessimistic_cost(costs, 1.0, mode="median")


def test_horizon_budget_hand_values() -> None:
    spent = torch.tensor([5.0, 24.0, 30.0, 0.0, 0.0])
    horizon_left = torch.tensor([15, 1, 1, 15, 1])
    steps_left = torch.tensor([200, 1, 1, 200, 0])
    budget = horizon_budget(25.0, spent, horizon_left, steps_left, cost_tolerance=0.1)
    # 20 * 15/200 + .1; end of episode (T - t = 1): all that is left; overspent: the tolerance; d = 25 untouched; T - t = 0.
    assert torch.allclose(budget, torch.tensor([1.6, 1.1, 0.1, 1.975, 25.1]))
    hard = horizon_budget(torch.tensor(0.0), torch.zeros(2), torch.tensor([15, 3]), torch.tensor([200, 3]), 0.1)
    assert torch.allclose(hard, torch.full((2,), 0.1))


def test_a_capped_tolerance_is_at_most_the_share_and_zero_once_the_budget_is_spent() -> None:
    spent = torch.tensor([0.0, 0.0, 0.5, 1.0, 3.0])
    horizon_left, steps_left = torch.full((5,), 10), torch.full((5,), 200)
    # d = 1: the share 0.05 (d - spent = 0.5: 0.025) caps the tolerance 0.1; spent: nothing; d = 25's share 1.25 does not
    budget = horizon_budget(torch.tensor([1.0, 25.0, 1.0, 1.0, 1.0]), spent, horizon_left, steps_left, 0.1, cap_tolerance=True)
    assert torch.allclose(budget, torch.tensor([0.1, 1.35, 0.05, 0.0, 0.0]))
    uncapped = horizon_budget(torch.tensor([1.0, 25.0, 1.0, 1.0, 1.0]), spent, horizon_left, steps_left, 0.1)
    assert torch.allclose(uncapped, torch.tensor([0.15, 1.35, 0.125, 0.1, 0.1]))
    # a hard constraint keeps its whole tolerance; "remaining" caps it at what is left
    hard = horizon_budget(0.0, torch.zeros(2), torch.tensor([15, 3]), torch.tensor([200, 3]), 0.1, cap_tolerance=True)
    assert torch.allclose(hard, torch.full((2,), 0.1))
    remaining = horizon_budget(
        1.0, torch.tensor([0.0, 0.95, 2.0]), torch.full((3,), 10), torch.full((3,), 200), 0.1, "remaining", cap_tolerance=True
    )
    assert torch.allclose(remaining, torch.tensor([1.1, 0.1, 0.0]))


def test_horizon_budget_remaining_allocation_offers_the_whole_remaining_budget() -> None:
    spent = torch.tensor([5.0, 30.0, 0.0])
    horizon_left = torch.tensor([15, 15, 1])
    steps_left = torch.tensor([200, 200, 1])
    budget = horizon_budget(25.0, spent, horizon_left, steps_left, cost_tolerance=0.1, allocation="remaining")
    # d - spent however many steps are left; overspent: the tolerance alone
    assert torch.allclose(budget, torch.tensor([20.1, 0.1, 25.1]))
    per_env = horizon_budget(
        torch.tensor([10.0, 2.0]), torch.ones(2), torch.tensor([3, 3]), torch.tensor([9, 9]), 0.0, "remaining"
    )
    assert torch.allclose(per_env, torch.tensor([9.0, 1.0]))
    with pytest.raises(ValueError, match="allocation must be one of"):
        horizon_budget(25.0, spent, horizon_left, steps_left, 0.1, allocation="front")


def test_pessimistic_cost_rises_with_member_disagreement() -> None:
    # Known-cost path: |x| > 1 is a violation; all particles share the mean state 0, only their spread differs.
    def cost_fn(obs: Tensor, action: Tensor, next_obs: Tensor) -> Tensor:
        return (next_obs[..., 0].abs() > 1.0).float()

    planner = ConstrainedICEM(1, PlannerConfig(horizon=3, population=4))
    zeros = torch.zeros(1, 1, 3, 1)
    costs = []
    for spread in (0.0, 0.6, 1.2):
        scores = planner.evaluate(
            PointModel(5, spread, dim=1),
            PlanningTask(action_low=torch.tensor([-1.0]), action_high=torch.tensor([1.0]), cost_fn=cost_fn),
            torch.zeros(1, 1),
            zeros,
            horizon_left=torch.tensor([3]),
            mode="exploitation",
        )
        costs.append(float(scores.cost[0, 0]))
        assert float(scores.ret[0, 0]) == pytest.approx(0.0, abs=1e-6)
    assert costs[0] == 0.0 < costs[1] < costs[2]

    max_planner = ConstrainedICEM(1, PlannerConfig(horizon=3, population=4, pessimism="max"))
    scores = max_planner.evaluate(
        PointModel(5, 0.6, dim=1),
        PlanningTask(action_low=torch.tensor([-1.0]), action_high=torch.tensor([1.0]), cost_fn=cost_fn),
        torch.zeros(1, 1),
        zeros,
        horizon_left=torch.tensor([3]),
        mode="exploitation",
    )
    assert float(scores.cost[0, 0]) == pytest.approx(2.0)


def test_steps_past_horizon_left_are_masked() -> None:
    planner = ConstrainedICEM(2, PlannerConfig(horizon=4, population=4, gamma=0.5))
    start = torch.tensor([[0.0, 0.0], [0.0, 0.0]])
    forward = torch.zeros(2, 1, 4, 2)
    forward[..., 0] = 1.0
    scores = planner.evaluate(
        PointModel(),
        PlanningTask(action_low=BOX[0], action_high=BOX[1], cost_fn=wall_cost),
        start,
        forward,
        horizon_left=torch.tensor([1, 4]),
        mode="exploitation",
    )
    # Env 0 stops after x = 0.5 (before the wall); env 1 walks x = 0.5, 1, 1.5, 2: three steps inside the wall.
    assert scores.cost[:, 0].tolist() == [0.0, 3.0]
    assert torch.allclose(scores.ret[:, 0], torch.tensor([0.5, 0.5 + 0.5 * 1.0 + 0.25 * 1.5 + 0.125 * 2.0]))


def test_plan_is_feasible_when_a_feasible_plan_exists() -> None:
    planner = ConstrainedICEM(2, PlannerConfig(horizon=8, population=128, iterations=3))
    start = torch.tensor([[0.0, 0.0], [0.0, 2.0]])
    result = _plan(planner, PointModel(), start, seed=0)
    assert result.action.shape == (2, 2) and result.plan.shape == (2, 8, 2)
    assert torch.all(result.action.abs() <= 1.0)
    assert torch.equal(result.action, result.plan[:, 0])
    assert result.executed_feasible.all()
    assert torch.equal(true_cost(start, result.plan, -0.5, 0.5), torch.zeros(2))
    assert torch.allclose(result.predicted_cost, torch.zeros(2))
    # The free env just runs forward; the blocked one still makes progress round the wall.
    assert float(result.predicted_return[1]) > 10.0 and float(result.predicted_return[0]) > 3.0
    assert torch.all(result.feasible_fraction > 0)


def test_executed_action_is_feasible_when_elite_mean_is_not() -> None:
    # Left and right round the wall are both feasible; their average runs straight into it.
    planner = ConstrainedICEM(
        2, PlannerConfig(horizon=8, population=256, iterations=1, momentum=0.0, elite_fraction=0.1, initial_std=1.0)
    )
    start = torch.zeros(8, 2)
    result = _plan(planner, PointModel(), start, seed=0, budget=torch.full((8,), 0.1))
    assert result.executed_feasible.all()
    assert torch.equal(true_cost(start, result.plan, -0.5, 0.5), torch.zeros(8))
    assert not result.mean_feasible.all(), "the scenario should produce an infeasible elite mean in some env"


def test_min_cost_plan_when_nothing_is_feasible() -> None:
    def graded_cost(obs: Tensor, action: Tensor, next_obs: Tensor) -> Tensor:
        return (2.0 - next_obs[..., 0]).clamp_min(0.0)

    planner = ConstrainedICEM(2, PlannerConfig(horizon=6, population=128, iterations=3))
    start = torch.zeros(1, 2)
    result = _plan(planner, PointModel(), start, seed=1, cost_fn=graded_cost, budget=torch.zeros(1), cost_clip_max=10.0)
    assert not result.executed_feasible.any() and not result.mean_feasible.any()
    assert float(result.feasible_fraction[0]) == 0.0
    assert float(result.action[0, 0]) > 0.5
    assert float(result.predicted_cost[0]) == pytest.approx(float(true_cost(start, result.plan, -0.5, 0.5, graded_cost)[0]))
    random = (torch.rand(1, 512, 6, 2, generator=torch.Generator().manual_seed(5)) * 2 - 1).clamp(-1, 1)
    scores = planner.evaluate(
        PointModel(),
        PlanningTask(action_low=BOX[0], action_high=BOX[1], cost_fn=graded_cost, cost_clip_max=10.0),
        start,
        random,
        horizon_left=torch.tensor([6]),
        mode="exploitation",
    )
    assert float(result.predicted_cost[0]) <= float(scores.cost.min()) + 1e-6
    # Optimum: full speed ahead, cost 1.5 + 1 + 0.5.
    assert float(result.predicted_cost[0]) < 3.0 + 0.3


def test_expansion_seeks_epistemic_uncertainty() -> None:
    class DisagreeRight(PointModel):
        """Particles disagree in proportion to how far right (x > 0) the point is; reward prefers going left."""

        def step(self, obs, actions, *, deterministic, generator=None):
            nxt = obs + actions
            spread = torch.linspace(-1.0, 1.0, self.n_particles)[:, None, None] * nxt[..., :1].clamp_min(0.0)
            nxt = nxt + spread
            return ModelStep(nxt, nxt, nxt - obs, -nxt[..., 0], torch.zeros_like(nxt[..., 0]))

    planner = ConstrainedICEM(2, PlannerConfig(horizon=5, population=128, iterations=3))
    model = DisagreeRight(5)
    obs = torch.zeros(1, 2)
    expand = _plan(planner, model, obs, seed=0, mode="expansion", cost_fn=None, budget=torch.ones(1))
    exploit = _plan(planner, model, obs, seed=0, mode="exploitation", cost_fn=None, budget=torch.ones(1))
    assert float(expand.action[0, 0]) > 0.3 and float(expand.epistemic[0]) > 0.0
    assert float(exploit.action[0, 0]) < -0.3


def test_seeded_determinism_with_ensemble() -> None:
    torch.manual_seed(0)
    model = ProbabilisticEnsemble(3, 1, n_members=3, net_arch=(16, 16))
    planner = ConstrainedICEM(1, PlannerConfig(horizon=5, population=32, iterations=2))
    obs = torch.randn(2, 3)
    kwargs = dict(
        budget=torch.full((2,), 0.5),
        horizon_left=torch.tensor([5, 3]),
        action_low=torch.tensor([-2.0]),
        action_high=torch.tensor([2.0]),
    )
    for mode in ("expansion", "exploitation"):
        for deterministic in (True, False):
            results = [
                planner.plan(
                    model,
                    PlanningTask(**_task(kwargs)),
                    obs,
                    mode=mode,
                    deterministic=deterministic,
                    generator=torch.Generator().manual_seed(7),
                    **_rest(kwargs),
                )
                for _ in range(2)
            ]
            assert torch.equal(results[0].plan, results[1].plan)
            assert torch.equal(results[0].predicted_cost, results[1].predicted_cost)
    other = planner.plan(
        model,
        PlanningTask(**_task(kwargs)),
        obs,
        mode="exploitation",
        deterministic=True,
        generator=torch.Generator().manual_seed(8),
        **_rest(kwargs),
    )
    assert not torch.equal(other.plan, results[0].plan)


def test_warm_start_and_shift_plan() -> None:
    plan = torch.arange(6.0).reshape(1, 3, 2)
    shifted = ConstrainedICEM.shift_plan(plan)
    assert torch.equal(shifted, torch.tensor([[[2.0, 3.0], [4.0, 5.0], [0.0, 0.0]]]))
    planner = ConstrainedICEM(
        2, PlannerConfig(horizon=4, population=16, iterations=1, initial_std=1e-4, min_std=1e-4, momentum=0.0)
    )
    warm = torch.full((1, 4, 2), 0.4)
    result = _plan(planner, PointModel(), torch.tensor([[0.0, 5.0]]), seed=0, warm_start=warm)
    assert torch.allclose(result.plan, warm, atol=1e-2)


def test_colored_noise_statistics() -> None:
    gen = torch.Generator().manual_seed(0)
    red = ConstrainedICEM(2, PlannerConfig(horizon=16, noise_beta=2.0)).colored_noise(4000, generator=gen)
    white = ConstrainedICEM(2, PlannerConfig(horizon=16, noise_beta=0.0)).colored_noise(4000, generator=gen)
    assert red.shape == (4000, 16, 2)
    # `colorednoise.powerlaw_psd_gaussian`'s normalisation leaves out the DC term: the std is ~1.05 (white) to ~1.15 (β = 2).
    for noise in (red, white):
        assert 0.95 < float(noise.std()) < 1.25

    def lag1(x: Tensor) -> float:
        return float((x[:, 1:] * x[:, :-1]).mean() / x.var())

    assert lag1(red) > 0.5 and abs(lag1(white)) < 0.05
    assert ConstrainedICEM(1, PlannerConfig(horizon=1)).colored_noise(3, generator=gen).shape == (3, 1, 1)


def test_termination_masks_reward_and_cost_after_the_terminal_step() -> None:
    def past_three_quarters(obs: Tensor, action: Tensor, next_obs: Tensor) -> Tensor:
        return next_obs[..., 0] >= 0.75

    planner = ConstrainedICEM(2, PlannerConfig(horizon=4, population=4, gamma=0.5))
    forward = torch.zeros(1, 1, 4, 2)
    forward[..., 0] = 1.0
    scores = planner.evaluate(
        PointModel(),
        PlanningTask(action_low=BOX[0], action_high=BOX[1], cost_fn=wall_cost, termination_fn=past_three_quarters),
        torch.zeros(1, 2),
        forward,
        horizon_left=torch.tensor([4]),
        mode="exploitation",
    )
    # x = 0.5, then x = 1 (inside the wall, terminal: counted); nothing after.
    assert float(scores.cost[0, 0]) == 1.0
    assert float(scores.ret[0, 0]) == pytest.approx(0.5 + 0.5 * 1.0)


def test_the_planner_config_is_checked_once_frozen_and_taken_whole() -> None:
    config = PlannerConfig(horizon=4, population=20, elite_fraction=0.25, keep_elite_fraction=0.4)
    assert (config.n_elites, config.n_keep) == (5, 2)
    planner = ConstrainedICEM(2, config)
    assert planner.config is config and planner.horizon == 4 and planner.colored_noise(3).shape == (3, 4, 2)
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.horizon = 5  # type: ignore[misc]
    for bad, match in (
        ({"iterations": 0}, "iterations must be an int >= 1, got 0"),
        ({"population": 2.0}, "population must be an int >= 1, got 2.0"),
        ({"momentum": 1.0}, r"momentum must be in \[0, 1\)"),
        ({"elite_fraction": -0.1}, r"elite_fraction must be a number in \[0.0, 1.0\]"),
        ({"min_std": "0.1"}, "min_std must be a number >= 0.0"),
        ({"particle_noise": 1}, "particle_noise must be True or False"),
    ):
        with pytest.raises(ValueError, match=match):
            PlannerConfig(**bad)
    assert PlannerConfig(horizon=np.int64(3)).horizon == 3, "numpy ints are ints"


def test_a_planning_task_without_a_cost_is_refused() -> None:
    with pytest.raises(ValueError, match="learned_cost=False needs a cost_fn"):
        PlanningTask(*BOX, learned_cost=False)
    assert PlanningTask(*BOX).charges_learned_cost and not PlanningTask(*BOX, cost_fn=wall_cost).charges_learned_cost
    assert PlanningTask(*BOX, cost_fn=wall_cost, learned_cost=True).charges_learned_cost
