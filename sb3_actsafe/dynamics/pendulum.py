"""
The true gymnasium ``Pendulum-v1`` dynamics as a torch model with the ensemble's ``step`` interface.

It is the reference for benchmarks that separate model error from planner error: planning with it measures the planner alone.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import Tensor, nn

from sb3_actsafe.dynamics.ensemble import ArrayLike, ModelStep


def angle_normalize(x: Tensor) -> Tensor:
    """
    Wrap an angle to ``[-pi, pi)`` exactly as gymnasium's ``angle_normalize``.

    :param x: angles
    :return: wrapped angles
    """
    return torch.remainder(x + math.pi, 2 * math.pi) - math.pi


class PendulumDynamics(nn.Module):
    """
    Exact ``Pendulum-v1`` step (g=10, m=1, l=1, dt=0.05, max speed 8, max torque 2) on observations ``[cos θ, sin θ, θ̇]``.

    All particles are identical (no epistemic or aleatoric uncertainty); the cost output is zero, so planning with it
    uses a known ``cost_fn``.

    :param n_particles: number of particles P the planner rolls out (they all agree)
    :param g: gravity
    :param m: mass
    :param length: pole length
    :param dt: time step
    :param max_speed: bound on θ̇
    :param max_torque: bound on the torque
    """

    aleatoric_variance: Tensor

    def __init__(
        self,
        n_particles: int = 1,
        g: float = 10.0,
        m: float = 1.0,
        length: float = 1.0,
        dt: float = 0.05,
        max_speed: float = 8.0,
        max_torque: float = 2.0,
    ) -> None:
        super().__init__()
        if n_particles < 1:
            raise ValueError(f"n_particles must be >= 1, got {n_particles}")
        self._n_particles = n_particles
        self.g, self.m, self.length, self.dt = g, m, length, dt
        self.max_speed, self.max_torque = max_speed, max_torque
        self.obs_dim, self.action_dim = 3, 1
        self.register_buffer("aleatoric_variance", torch.ones(3))

    @property
    def n_particles(self) -> int:
        """Number of particles P."""
        return self._n_particles

    def step(
        self, obs: Tensor, actions: Tensor, *, deterministic: bool = True, generator: torch.Generator | None = None
    ) -> ModelStep:
        """
        :param obs: ``[P, M, 3]`` raw observations
        :param actions: ``[P, M, 1]`` raw torques (clipped to the torque bound, as the env does)
        :param deterministic: unused (the dynamics are deterministic)
        :param generator: unused
        :return: the true next step; ``next_obs_mean_normalized`` is the raw Δs
        """
        cos_th, sin_th, thdot = obs[..., 0], obs[..., 1], obs[..., 2]
        th = torch.atan2(sin_th, cos_th)
        u = actions[..., 0].clamp(-self.max_torque, self.max_torque)
        reward = -(angle_normalize(th) ** 2 + 0.1 * thdot**2 + 0.001 * u**2)
        new_thdot = thdot + (3 * self.g / (2 * self.length) * torch.sin(th) + 3.0 / (self.m * self.length**2) * u) * self.dt
        new_thdot = new_thdot.clamp(-self.max_speed, self.max_speed)
        new_th = th + new_thdot * self.dt
        next_obs = torch.stack((torch.cos(new_th), torch.sin(new_th), new_thdot), dim=-1)
        return ModelStep(next_obs, next_obs, next_obs - obs, reward, torch.zeros_like(reward))

    @torch.no_grad()
    def predict_variance(self, obs: ArrayLike, actions: ArrayLike) -> tuple[Tensor, Tensor]:
        """
        :param obs: ``[N, 3]``
        :param actions: ``[N, 1]``
        :return: zero epistemic and zero aleatoric variance, each ``[N, 3]``
        """
        n = int(np.asarray(obs.shape)[0])
        zeros = torch.zeros(n, 3, device=self.aleatoric_variance.device)
        return zeros, zeros.clone()
