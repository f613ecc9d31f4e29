"""A replay buffer of (s, a, r, c, s', terminated): SB3's ``ReplayBuffer`` plus the per-step cost read from ``infos``."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer

from sb3_actsafe.common.costs import read_costs


class CostReplayBuffer(ReplayBuffer):
    """``ReplayBuffer`` that stores the cost of each transition, taken from ``infos[i][cost_key]`` in :meth:`add`.

    :param buffer_size: max number of transitions per env
    :param observation_space: observation space
    :param action_space: action space
    :param device: PyTorch device
    :param n_envs: number of parallel envs
    :param optimize_memory_usage: not supported (the cost of s' would be lost)
    :param handle_timeout_termination: as in SB3
    :param cost_key: info key of the cost
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        device: Any = "auto",
        n_envs: int = 1,
        optimize_memory_usage: bool = False,
        handle_timeout_termination: bool = True,
        cost_key: str = "cost",
    ):
        if optimize_memory_usage:
            raise ValueError("CostReplayBuffer does not support optimize_memory_usage=True; set it to False.")
        super().__init__(
            buffer_size,
            observation_space,
            action_space,
            device,
            n_envs,
            False,
            handle_timeout_termination=handle_timeout_termination,
        )
        self.cost_key = cost_key
        self.costs = np.zeros((self.buffer_size, self.n_envs), dtype=np.float32)

    def add(
        self,
        obs: np.ndarray,
        next_obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        # read before super().add moves `pos`
        self.costs[self.pos] = read_costs(infos, self.cost_key)
        super().add(obs, next_obs, action, reward, done, infos)

    def transitions(self) -> dict[str, np.ndarray]:
        """All stored transitions, flattened over envs.

        :return: ``obs, actions, rewards, costs, next_obs, dones`` (actions in [-1, 1], as stored)
        """
        upper = self.buffer_size if self.full else self.pos

        def flat(x: np.ndarray) -> np.ndarray:
            return x[:upper].reshape(upper * self.n_envs, *x.shape[2:])

        return {
            "obs": flat(self.observations),
            "actions": flat(self.actions),
            "rewards": flat(self.rewards),
            "costs": flat(self.costs),
            "next_obs": flat(self.next_observations),
            "dones": flat(self.dones),
        }
