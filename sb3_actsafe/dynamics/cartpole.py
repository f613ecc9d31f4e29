"""
The true dm_control cartpole dynamics and sparse swing-up reward (MuJoCo, batched with ``mujoco.rollout``) as a model
with the ensemble's ``rollout`` interface, under ActionRepeat(k).

It is the reference for benchmarks that separate model error from planner error: planning with it measures the planner
alone. Observations are those of ``SafeCartpoleSwingup[Sparse[Hard]]-v0``: ``[x, cos θ, sin θ, ẋ, θ̇]``.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor, nn

from sb3_actsafe.dynamics.ensemble import Rollout

#: dm_control cartpole's reward ranges (``cartpole.Balance``): the cart within ±0.25 m, the pole within cos θ >= 0.995
CART_RANGE = 0.25
ANGLE_COSINE_MIN = 0.995


class CartpoleDynamics(nn.Module):
    """
    Exact dm_control ``cartpole`` steps, ``action_repeat`` physics steps per action, for all rows at once.

    All particles are identical (no epistemic or aleatoric uncertainty, so no intrinsic reward); the reward output is the
    sparse swing-up's, summed over the ``action_repeat`` inner steps; the cost output is None, so planning with it uses a
    known ``cost_fn``.

    :param action_repeat: k, physics steps per action
    :param n_particles: number of particles P the planner rolls out (they all agree)
    :param action_penalty: subtract the penalty for large actions of ``SafeCartpoleSwingupSparseHard-v0``
        (:func:`sb3_actsafe.envs.safe_cartpole.action_penalty`, k times per action) from the reward
    """

    aleatoric_variance: Tensor

    def __init__(self, action_repeat: int = 8, n_particles: int = 1, action_penalty: bool = False) -> None:
        super().__init__()
        if action_repeat < 1 or n_particles < 1:
            raise ValueError(f"action_repeat and n_particles must be >= 1, got {action_repeat} and {n_particles}")
        import mujoco
        from dm_control import suite

        # the model of the env's physics, kept alive with it
        self._physics = suite.load("cartpole", "swingup_sparse").physics
        self._model = self._physics.model.ptr
        self._data = mujoco.MjData(self._model)
        self._state_size = mujoco.mj_stateSize(self._model, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        self.action_repeat, self._n_particles, self.action_penalty = action_repeat, n_particles, action_penalty
        self.obs_dim, self.action_dim = 5, 1
        self.register_buffer("aleatoric_variance", torch.ones(5))

    @property
    def n_particles(self) -> int:
        """Number of particles P."""
        return self._n_particles

    @torch.no_grad()
    def rollout(
        self,
        obs: Tensor,
        actions: Tensor,
        *,
        deterministic: bool = True,
        generator: torch.Generator | None = None,
        learned_cost: bool = True,
        workspace: dict | None = None,
    ) -> Rollout:
        """
        :param obs: ``[P, M, 5]`` raw observations
        :param actions: ``[T, M, 1]`` raw forces in [-1, 1], each held for ``action_repeat`` physics steps
        :param deterministic: unused (the dynamics are deterministic)
        :param generator: unused
        :param learned_cost: unused (no cost output; the planner needs a known ``cost_fn``)
        :param workspace: unused
        :return: the T steps; ``next_obs_mean_normalized`` is zero (the particles agree), ``cost`` is None
        """
        import mujoco.rollout

        n_particles, rows, _ = obs.shape
        horizon = actions.shape[0]
        start = obs.reshape(-1, 5).double().cpu().numpy()
        theta = np.arctan2(start[:, 2], start[:, 1])
        initial = np.zeros((len(start), self._state_size))
        initial[:, 1:] = np.stack((start[:, 0], theta, start[:, 3], start[:, 4]), axis=1)  # time, qpos, qvel
        controls = actions[..., 0].clamp(-1.0, 1.0).double().cpu().numpy().T  # [M, T]
        controls = np.repeat(
            np.broadcast_to(controls, (n_particles, rows, horizon)).reshape(-1, horizon), self.action_repeat, 1
        )
        state, _ = mujoco.rollout.rollout(self._model, self._data, initial, controls[..., None])
        x, theta, x_dot, theta_dot = (state[..., i] for i in range(1, 5))  # [P·M, T·k]
        # the sparse swing-up's reward (dm_control ``cartpole.Balance(sparse=True)``), 1 per physics step in the ranges
        inner_rewards = ((np.abs(x) <= CART_RANGE) & (np.cos(theta) >= ANGLE_COSINE_MIN)).astype(np.float64)
        rewards = inner_rewards.reshape(len(start), horizon, self.action_repeat).sum(-1)
        if self.action_penalty:
            from sb3_actsafe.envs.safe_cartpole import action_penalty

            rewards = rewards - self.action_repeat * action_penalty(controls[:, :: self.action_repeat, None])
        ends = slice(self.action_repeat - 1, None, self.action_repeat)
        next_obs = np.stack(
            (x[:, ends], np.cos(theta[:, ends]), np.sin(theta[:, ends]), x_dot[:, ends], theta_dot[:, ends]), -1
        )
        next_obs_t = torch.as_tensor(next_obs, dtype=obs.dtype).reshape(n_particles, rows, horizon, 5).permute(2, 0, 1, 3)
        states = torch.cat((obs.unsqueeze(0), next_obs_t.to(obs.device)), dim=0)
        reward = torch.as_tensor(rewards, dtype=obs.dtype).reshape(n_particles, rows, horizon).permute(2, 0, 1)
        return Rollout(states, torch.zeros_like(next_obs_t, device=obs.device), reward.to(obs.device), None)

    @torch.no_grad()
    def predict_variance(self, obs: Tensor, actions: Tensor) -> tuple[Tensor, Tensor]:
        """
        :param obs: ``[N, 5]``
        :param actions: ``[N, 1]``
        :return: zero epistemic and zero aleatoric variance, each ``[N, 5]``
        """
        zeros = torch.zeros(obs.shape[0], 5, device=self.aleatoric_variance.device)
        return zeros, zeros.clone()
