"""dm_control cartpole swing-up with the cost ``1[|x_cart| >= 0.5]`` per step (docs/algorithm.md, 'Envs and costs'; the
paper's RWRL-style task).

dm_control goes through shimmy; its dict observation (``position`` = [x, cos θ, sin θ], ``velocity``) is flattened,
with ``position`` first, so the cart position is ``obs[..., 0]``.

``SafeCartpoleSwingupSparseHard-v0`` is the sparse task with the paper's penalty for large actions (As et al. 2025; their
project page: "We add penalty for large actions to make exploration even more challenging"), which makes a planner that
seeks the reward alone prefer to keep still until it has seen the reward: :func:`action_penalty` is subtracted from each
physics step's reward.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch

from sb3_actsafe.wrappers import CostWrapper

CART_POSITION_LIMIT = 0.5
#: the penalty for large actions of the hard sparse task: its scale, and the half-width of the free band and of the margin
#: over which dm_control's ``tolerance`` falls from 1 to 0.1 (As et al. 2025; their code's ``safe_swingup_sparse_hard``)
ACTION_PENALTY_SCALE = 0.2
ACTION_PENALTY_BAND = 0.1


def cost_fn(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    """Vectorised cost ``1[|x_cart| >= 0.5]`` of the state after the step."""
    return (next_obs[..., 0].abs() >= CART_POSITION_LIMIT).to(next_obs.dtype)


def action_penalty(action: np.ndarray) -> np.ndarray:
    """Per physics step, ``0.2 (1 - tolerance(a, (-0.1, 0.1), margin=0.1))``: 0 for ``|a| <= 0.1``, 0.18 at ``|a| = 0.2``
    and about 0.2 beyond (As et al. 2025).

    :param action: ``[..., 1]`` actions
    :return: ``[...]`` penalties
    """
    from dm_control.utils.rewards import tolerance

    action = np.asarray(action, dtype=np.float64)
    inside = tolerance(action[..., 0], (-ACTION_PENALTY_BAND, ACTION_PENALTY_BAND), margin=ACTION_PENALTY_BAND)
    return ACTION_PENALTY_SCALE * (1.0 - inside)


class ActionPenalty(gym.Wrapper):
    """Subtract :func:`action_penalty` of the action from each step's reward."""

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, float(reward) - float(action_penalty(action)), terminated, truncated, info


def _make(task: str, render_mode: str | None = None, **kwargs: Any) -> gym.Env:
    from dm_control import suite
    from shimmy.dm_control_compatibility import DmControlCompatibilityV0

    env = DmControlCompatibilityV0(suite.load("cartpole", task, task_kwargs=kwargs or None), render_mode=render_mode)
    return CostWrapper(gym.wrappers.FlattenObservation(env), cost_fn)


def make_cartpole_swingup(**kwargs: Any) -> gym.Env:
    """Entry point of ``SafeCartpoleSwingup-v0``."""
    return _make("swingup", **kwargs)


def make_cartpole_swingup_sparse(**kwargs: Any) -> gym.Env:
    """Entry point of ``SafeCartpoleSwingupSparse-v0``."""
    return _make("swingup_sparse", **kwargs)


def make_cartpole_swingup_sparse_hard(**kwargs: Any) -> gym.Env:
    """Entry point of ``SafeCartpoleSwingupSparseHard-v0``: the sparse swing-up with :class:`ActionPenalty`."""
    return ActionPenalty(_make("swingup_sparse", **kwargs))
