"""The hybrid cost path: a known part from ``cost_fn``, the rest learned by the ensemble, both charged by the planner."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3.common.env_util import make_vec_env
from torch import Tensor

from sb3_actsafe import ActSafe
from sb3_actsafe.envs import register_safe_env
from sb3_actsafe.envs.safe_pendulum import cost_fn as pendulum_cost_fn
from sb3_actsafe.planning import ConstrainedICEM, PlannerConfig, PlanningTask
from tests.test_actsafe import SMALL
from tests.test_planning import PointModel

torch.set_num_threads(1)


_TASK_FIELDS = set(PlanningTask.__dataclass_fields__)


def _task(arguments: dict) -> dict:
    """The entries of a dict of plan arguments that are the planning task's."""
    return {key: value for key, value in arguments.items() if key in _TASK_FIELDS}


def _rest(arguments: dict) -> dict:
    """The entries of a dict of plan arguments that are the plan call's own."""
    return {key: value for key, value in arguments.items() if key not in _TASK_FIELDS}


class PointModelWithLearnedCost(PointModel):
    """:class:`PointModel` whose learned cost is 1 above the strip y > 0.25."""

    def step(self, obs: Tensor, actions: Tensor, *, deterministic: bool, generator: torch.Generator | None = None) -> Any:
        out = super().step(obs, actions, deterministic=deterministic, generator=generator)
        return out._replace(cost=(out.next_obs[..., 1] > 0.25).float())


def right_of_075(obs: Tensor, action: Tensor, next_obs: Tensor) -> Tensor:
    return (next_obs[..., 0] > 0.75).float()


def _diagonal_cost(**kwargs: Any) -> float:
    """Pessimistic cost of four steps of (0.5, 0.5) from the origin: (0.5, 0.5), (1, 1), (1.5, 1.5), (2, 2)."""
    planner = ConstrainedICEM(2, PlannerConfig(horizon=4, population=1))
    scores = planner.evaluate(
        PointModelWithLearnedCost(),
        PlanningTask(
            action_low=torch.tensor([-0.5, -0.5]), action_high=torch.tensor([0.5, 0.5]), cost_clip_max=2.0, **_task(kwargs)
        ),
        torch.zeros(1, 2),
        torch.ones(1, 1, 4, 2),
        horizon_left=torch.tensor([4]),
        mode="exploitation",
        **_rest(kwargs),
    )
    return float(scores.cost[0, 0])


def test_the_planner_charges_the_known_and_the_learned_part() -> None:
    # known: x > 0.75 on steps 2-4 (3); learned: y > 0.25 on every step (4)
    assert _diagonal_cost(cost_fn=right_of_075) == 3.0
    assert _diagonal_cost() == 4.0
    assert _diagonal_cost(cost_fn=right_of_075, learned_cost=True) == 7.0
    with pytest.raises(ValueError, match="learned_cost=False needs a cost_fn"):
        _diagonal_cost(learned_cost=False)


class ActionMagnitudeCost(gym.Wrapper):
    """SafePendulum whose cost also counts torques above 1.5 in magnitude, a part its ``cost_fn`` does not know."""

    def step(self, action: Any) -> Any:
        obs, reward, terminated, truncated, info = self.env.step(action)
        info = {**info, "cost": float(info["cost"]) + float(abs(float(np.asarray(action).reshape(-1)[0])) > 1.5)}
        return obs, reward, terminated, truncated, info


def _hybrid_env() -> Any:
    return make_vec_env("SafePendulum-v0", n_envs=1, seed=0, wrapper_class=ActionMagnitudeCost)


def test_the_ensemble_learns_what_the_known_part_leaves(tmp_path) -> None:
    model = ActSafe("MlpPolicy", _hybrid_env(), seed=0, cost_model="hybrid", cost_fn=pendulum_cost_fn, **SMALL)
    model.learn(300)
    assert model.policy.hybrid_cost and model.uses_known_cost
    data = model.replay_buffer.transitions()
    obs, actions, _, residual, _ = model._model_data()
    extra = (np.abs(actions[:, 0]) > 1.5).astype(np.float32)
    assert extra.sum() > 10 and np.asarray(data["costs"]).reshape(-1).sum() > extra.sum()
    np.testing.assert_array_equal(residual, extra)

    model.save(tmp_path / "hybrid.zip")
    loaded = ActSafe.load(tmp_path / "hybrid.zip", env=_hybrid_env())
    assert loaded.cost_model == "hybrid" and loaded.policy.hybrid_cost


def test_a_registered_partial_cost_fn_takes_the_hybrid_path() -> None:
    register_safe_env(
        "PartialCostPendulumTest-v0",
        "sb3_actsafe.envs.safe_pendulum:make_safe_pendulum",
        max_episode_steps=200,
        cost_limit=0.0,
        cost_fn="sb3_actsafe.envs.safe_pendulum:cost_fn",
        cost_fn_partial=True,
    )
    model = ActSafe("MlpPolicy", "PartialCostPendulumTest-v0", **SMALL)
    assert model.cost_model == "hybrid" and model.policy.hybrid_cost
    with pytest.raises(ValueError, match="registers a cost_fn for only part of its cost"):
        ActSafe("MlpPolicy", "PartialCostPendulumTest-v0", cost_model="known", **SMALL)
    assert ActSafe("MlpPolicy", "PartialCostPendulumTest-v0", cost_model="learned", **SMALL).policy.transition_cost_fn is None
