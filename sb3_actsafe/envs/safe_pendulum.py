"""``SafePendulum-v0``: gymnasium's ``Pendulum-v1`` with the cost ``1[|ω'| > 6]`` (DESIGN §4).

ω' is the angular velocity after the step, ``next_obs[..., 2]``; the paper's GP experiment bounds |ω| <= 6.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import torch

from sb3_actsafe.wrappers import CostWrapper

MAX_ANGULAR_VELOCITY = 6.0


def cost_fn(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    """Vectorised cost ``1[|ω'| > 6]`` over any leading batch dims."""
    return (next_obs[..., 2].abs() > MAX_ANGULAR_VELOCITY).to(next_obs.dtype)


def make_safe_pendulum(**kwargs: Any) -> gym.Env:
    """Entry point of ``SafePendulum-v0``."""
    from gymnasium.envs.classic_control.pendulum import PendulumEnv

    return CostWrapper(PendulumEnv(**kwargs), cost_fn)
