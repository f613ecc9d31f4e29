"""
Terminal values for the planner: an ensemble of small MLPs that estimate, from a state and the steps left in its episode,
what follows it until the episode ends: the discounted reward V_r, the undiscounted cost V_c (in the units of the
episode's budget) and the discounted intrinsic reward V_int.

They extend a plan's score past its horizon H (``Σ_{t<H} γ^t r̂_t + γ^H V_r(s_H)``), as the official ActSafe code's critics
(As et al. 2025) and LOOP's (Sikchi et al. 2021) do, and turn the constraint into the episode's: cost spent, plus the
horizon's, plus V_c, within d. The steps left are an input, so a value ends with the episode (a finite-horizon value,
zero with no steps left) and the time limit is no bootstrap. The members are fitted with TD(λ) targets, each member
bootstrapping on itself, so that their disagreement measures how little the data says about a state's value (the planner
is pessimistic about V_c over it): on real trajectories of the replay buffer, or on the model's rollouts of the planner's
own plans from replay states (:func:`rollout_trajectories`, the official ActSafe code's way). Both are values of the data's
behaviour; LOOP's soft Q-function of an improving actor is :class:`~sb3_actsafe.dynamics.critics.SoftQValues`.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import pairwise
from typing import NamedTuple

import numpy as np
import torch
from torch import Tensor, nn

from sb3_actsafe.dynamics.ensemble import members_forward
from sb3_actsafe.dynamics.normalizer import Normalizer

#: the three values each member outputs, in order
VALUE_NAMES = ("reward", "cost", "intrinsic")
#: which of them are discounted with γ (the cost to go is the episode's undiscounted sum, as the budget d is)
DISCOUNTED = (True, False, True)


def value_discounts(gamma: float) -> Tensor:
    """``[3]`` the discount of each of :data:`VALUE_NAMES`: γ, or 1 for the undiscounted cost."""
    return torch.tensor([gamma if discounted else 1.0 for discounted in DISCOUNTED])


def init_members(weights: Sequence[Tensor], biases: Sequence[Tensor]) -> None:
    """Fresh ``[K, in, out]`` weights, each member its own draw of nn.Linear's default U(-1/√fan_in, 1/√fan_in), and zero
    biases."""
    with torch.no_grad():
        for weight, bias in zip(weights, biases):
            bound = weight.shape[1] ** -0.5
            weight.uniform_(-bound, bound)
            bias.zero_()


class ValueEstimate(NamedTuple):
    """The members' estimates, each ``[K, ...]`` (K members over the batch shape of the states)."""

    reward: Tensor
    cost: Tensor
    intrinsic: Tensor


class Trajectories(NamedTuple):
    """
    Real transitions in time order, ``[T, E, ...]`` for E parallel envs (the replay buffer's layout).

    :param obs: ``[T, E, obs_dim]`` s_t
    :param next_obs: ``[T, E, obs_dim]`` s_{t+1} (the terminal observation where an episode ended)
    :param steps_left: ``[T, E]`` the episode's steps left at s_t, including the step taken (T - t, >= 1)
    :param rewards: ``[T, E]`` r_t
    :param costs: ``[T, E]`` c_t
    :param intrinsic: ``[T, E]`` the intrinsic reward of (s_t, a_t) under the current model
    :param terminated: ``[T, E]`` s_{t+1} is terminal (nothing follows it; an episode's end at its time limit is also
        terminal here, since the values are of the steps left)
    :param cut: ``[T, E]`` row t+1 does not continue row t although the episode goes on (the newest row): the λ-return
        stops there and bootstraps on V(s_{t+1})
    :param actions: ``[T, E, action_dim]`` a_t scaled to [-1, 1] (as SB3's buffers store them), or None: the soft Q-values
        (:class:`~sb3_actsafe.dynamics.critics.SoftQValues`) need them, the TD(λ) values do not
    """

    obs: Tensor
    next_obs: Tensor
    steps_left: Tensor
    rewards: Tensor
    costs: Tensor
    intrinsic: Tensor
    terminated: Tensor
    cut: Tensor
    actions: Tensor | None = None


def lambda_returns(
    values_next: Tensor, signals: Tensor, terminated: Tensor, cut: Tensor, gamma: float | Tensor, lam: float
) -> Tensor:
    """
    TD(λ) targets along time (Sutton & Barto 2018, eq. 12.18, in its recursive form):
    ``G_t = x_t + γ (1 - term_t) [(1 - λ) V(s_{t+1}) + λ G_{t+1}]``, with ``G_{t+1}`` replaced by ``V(s_{t+1})`` where
    the trajectory is cut.

    :param values_next: ``[..., T, E, C]`` V(s_{t+1}) (any leading dims, e.g. the members)
    :param signals: ``[T, E, C]`` per-step rewards x_t (one channel per value)
    :param terminated: ``[T, E]`` bool
    :param cut: ``[T, E]`` bool
    :param gamma: γ, a number or ``[C]`` (one per channel)
    :param lam: λ
    :return: ``[..., T, E, C]``
    """
    # the recursion runs step by step over T: in numpy, whose per-step overhead is a fraction of torch's
    values = values_next.detach().cpu().numpy()
    rewards = signals.detach().cpu().numpy()
    discount = np.asarray(gamma.cpu() if isinstance(gamma, Tensor) else gamma, dtype=values.dtype)
    alive = discount * (~terminated).cpu().numpy()[..., None]
    follows = lam * (~cut).cpu().numpy()[..., None]
    targets = np.empty_like(values)
    following = values[..., -1, :, :]
    for t in range(rewards.shape[0] - 1, -1, -1):
        following = rewards[t] + alive[t] * (values[..., t, :, :] + follows[t] * (following - values[..., t, :, :]))
        targets[..., t, :, :] = following
    return torch.as_tensor(targets, device=values_next.device)


class TerminalValues(nn.Module):
    """
    K members, each an MLP ``(s, T - t) -> (V_r, V_c, V_int)`` with SiLU activations, on standardised inputs and outputs;
    every value is 0 with no steps left.

    :param obs_dim: state dimension
    :param n_members: K
    :param net_arch: hidden sizes of each member
    :param gamma: γ of V_r and V_int (the planner's, per agent step); V_c is undiscounted
    :param td_lambda: λ of the TD(λ) targets
    """

    def __init__(
        self,
        obs_dim: int,
        n_members: int = 5,
        net_arch: Sequence[int] = (128, 128),
        gamma: float = 0.99,
        td_lambda: float = 0.95,
    ) -> None:
        super().__init__()
        if n_members < 1 or not net_arch or min(net_arch) < 1:
            raise ValueError(f"TerminalValues needs n_members >= 1 and positive hidden sizes, got {n_members}, {net_arch}")
        if not 0.0 <= gamma < 1.0 or not 0.0 <= td_lambda <= 1.0:
            raise ValueError(f"TerminalValues needs 0 <= gamma < 1 and 0 <= td_lambda <= 1, got {gamma}, {td_lambda}")
        self.obs_dim, self.n_members, self.gamma, self.td_lambda = obs_dim, n_members, float(gamma), float(td_lambda)
        self.net_arch = [int(width) for width in net_arch]
        sizes = [obs_dim + 1, *self.net_arch, len(VALUE_NAMES)]
        self.weights = nn.ParameterList([nn.Parameter(torch.empty(n_members, a, b)) for a, b in pairwise(sizes)])
        self.biases = nn.ParameterList([nn.Parameter(torch.zeros(n_members, 1, b)) for b in sizes[1:]])
        self.input_normalizer = Normalizer(obs_dim + 1)
        self.target_normalizer = Normalizer(len(VALUE_NAMES))
        # whether fit has run: a planner ignores values that have not been fitted
        self.register_buffer("fitted", torch.tensor(False))
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """Fresh weights (each member its own draw), zero biases and identity normalisers."""
        init_members(self.weights, self.biases)

    @property
    def gammas(self) -> Tensor:
        """``[3]`` the discount of each value."""
        return value_discounts(self.gamma)

    def _standardized(self, x: Tensor) -> Tensor:
        """``[K, N, obs_dim + 1]`` standardised inputs -> ``[K, N, 3]`` standardised values."""
        return members_forward(self.weights, self.biases, x)

    def _inputs(self, obs: Tensor, steps_left: Tensor) -> Tensor:
        """``[..., obs_dim]`` states and ``[...]`` steps left -> ``[1, N, obs_dim + 1]`` standardised inputs."""
        x = torch.cat((obs, steps_left.to(obs)[..., None]), dim=-1).reshape(1, -1, self.obs_dim + 1)
        return self.input_normalizer.normalize(x)

    def forward(self, obs: Tensor, steps_left: Tensor) -> ValueEstimate:
        """
        :param obs: ``[..., obs_dim]`` raw states
        :param steps_left: ``[...]`` (or broadcastable to it) the episode's steps left at them; <= 0: the episode is over
        :return: each value ``[K, ...]``
        """
        batch = obs.shape[:-1]
        steps_left = torch.as_tensor(steps_left, device=obs.device).expand(batch)
        x = self._inputs(obs, steps_left).expand(self.n_members, -1, -1)
        values = self.target_normalizer.denormalize(self._standardized(x)).reshape(self.n_members, *batch, len(VALUE_NAMES))
        values = values * (steps_left > 0).to(values)[None, ..., None]
        return ValueEstimate(*values.unbind(dim=-1))

    def fit(
        self,
        data: Trajectories,
        *,
        rounds: int = 3,
        gradient_steps: int = 500,
        batch_size: int = 256,
        learning_rate: float = 1e-3,
        generator: torch.Generator | None = None,
    ) -> dict[str, float]:
        """
        Fitted TD(λ): ``rounds`` times, compute each member's λ-returns on ``data`` with its current values, then regress
        it on them for ``gradient_steps`` Adam steps on minibatches drawn with replacement (each member its own draws, a
        bootstrap).

        :param data: the trajectories
        :param rounds: target computations
        :param gradient_steps: Adam steps per round
        :param batch_size: minibatch size
        :param learning_rate: Adam's learning rate
        :param generator: RNG of the minibatches
        :return: ``loss`` (the last round's mean squared error, standardised) and ``target_<name>`` (its mean target)
        """
        if rounds < 1 or gradient_steps < 1 or batch_size < 1:
            raise ValueError(
                f"rounds, gradient_steps and batch_size must be >= 1, got {rounds}, {gradient_steps}, {batch_size}"
            )
        n = data.obs.shape[0] * data.obs.shape[1]
        if n == 0:
            raise ValueError("TerminalValues.fit needs at least one transition")
        if bool((data.steps_left < 1).any()):
            raise ValueError("Trajectories.steps_left must be >= 1 at every stored state (the step taken counts)")
        obs, steps_left = data.obs.float().reshape(-1, self.obs_dim), data.steps_left.reshape(-1)
        self.input_normalizer.fit(torch.cat((obs, steps_left.float()[:, None]), dim=-1))
        inputs = self._inputs(obs, steps_left)[0]
        optimizer = torch.optim.Adam(self.parameters(), lr=learning_rate)
        stats: dict[str, float] = {}
        for _ in range(rounds):
            with torch.no_grad():
                targets = self._targets(data)
                self.target_normalizer.fit(targets.reshape(-1, len(VALUE_NAMES)))
                standardized_targets = self.target_normalizer.normalize(targets)
            members = torch.arange(self.n_members)[:, None]
            for _ in range(gradient_steps):
                rows = torch.randint(n, (self.n_members, batch_size), generator=generator)
                loss = (self._standardized(inputs[rows]) - standardized_targets[members, rows]).square().mean()
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()
            stats["loss"] = float(loss.detach())
            for name, mean in zip(VALUE_NAMES, targets.mean(dim=(0, 1)).tolist()):
                stats[f"target_{name}"] = mean
        self.fitted.fill_(True)
        return stats

    def _targets(self, data: Trajectories) -> Tensor:
        """Each member's λ-returns on ``data`` with its current values, ``[K, T * E, 3]``."""
        signals = torch.stack((data.rewards, data.costs, data.intrinsic), dim=-1).float()
        next_steps_left = data.steps_left - 1
        values_next = torch.stack(self(data.next_obs.float(), next_steps_left), dim=-1)  # [K, T, E, 3]
        terminated = data.terminated | (next_steps_left < 1)
        targets = lambda_returns(values_next, signals, terminated, data.cut, self.gammas, self.td_lambda)
        return targets.reshape(self.n_members, -1, len(VALUE_NAMES))

    def extra_repr(self) -> str:
        return f"obs_dim={self.obs_dim}, n_members={self.n_members}, net_arch={self.net_arch}, gamma={self.gamma}"


def trajectories_from_buffer(
    obs: np.ndarray,
    next_obs: np.ndarray,
    rewards: np.ndarray,
    costs: np.ndarray,
    intrinsic: np.ndarray,
    dones: np.ndarray,
    newest: int,
    episode_length: int,
    wrapped: bool,
    keep: np.ndarray | None = None,
    actions: np.ndarray | None = None,
) -> Trajectories:
    """
    A replay buffer's ``[S, E, ...]`` arrays as :class:`Trajectories`, oldest row first, with each state's steps left
    counted from its episode's start.

    :param newest: the row written last (the buffer's ``pos - 1``); the row after it in storage is the oldest
    :param dones: episode ends, terminations and time limits alike: nothing of the episode follows either
    :param episode_length: T, the episode's time limit in the buffer's steps
    :param wrapped: the circular buffer has overwritten its oldest rows, so the oldest stored episode began before the
        oldest row: its steps are counted back from its first stored end, taken as its time limit
    :param keep: ``[S, E]`` the rows to keep (e.g. the planner's steps), or None for all; a kept row whose successor is
        dropped is cut there. With several envs a row is kept where every env's is
    :param actions: ``[S, E, action_dim]`` the actions scaled to [-1, 1], or None
    """
    order = (np.arange(len(obs)) + newest + 1) % len(obs)
    done = np.asarray(dones, dtype=bool)[order]
    rows = np.arange(len(done))
    t = np.empty(done.shape, dtype=np.int64)
    for env in range(done.shape[1]):
        ends = np.flatnonzero(done[:, env])
        # the first row of each row's episode: the row after the last end before it (0 before the first end)
        starts = np.zeros(len(done), dtype=np.int64)
        restarts = ends[ends + 1 < len(done)] + 1
        starts[restarts] = restarts
        t[:, env] = rows - np.maximum.accumulate(starts)
        if wrapped and len(ends):
            first = rows <= ends[0]
            t[first, env] = episode_length - 1 - (ends[0] - rows[first])
    kept = np.ones(len(done), dtype=bool) if keep is None else np.asarray(keep, dtype=bool)[order].all(axis=1)
    # a row is cut where the next stored row does not follow it: the newest, and those before a dropped row
    cut = np.zeros(done.shape, dtype=bool)
    cut[-1] = ~done[-1]
    cut[:-1] |= (~kept[1:, None]) & ~done[:-1]

    def tensor(x: np.ndarray) -> Tensor:
        return torch.as_tensor(np.asarray(x)[order][kept])

    return Trajectories(
        tensor(obs).float(),
        tensor(next_obs).float(),
        torch.as_tensor(np.clip(episode_length - t, 1, None)[kept]),
        tensor(rewards).float(),
        tensor(costs).float(),
        tensor(intrinsic).float(),
        torch.as_tensor(done[kept]),
        torch.as_tensor(cut[kept]),
        None if actions is None else tensor(actions).float(),
    )


def cost_spent(data: Trajectories) -> Tensor:
    """
    The cost of each row's episode before its step, ``[T, E]``: a running sum of ``data.costs`` that restarts after each
    end (an episode whose first rows are not stored counts from its first stored row).

    :param data: trajectories in time order
    """
    costs, ends = data.costs.double().cpu().numpy(), data.terminated.cpu().numpy()
    spent = np.zeros_like(costs)
    for t in range(1, len(costs)):
        spent[t] = np.where(ends[t - 1], 0.0, spent[t - 1] + costs[t - 1])
    return torch.as_tensor(spent, dtype=data.costs.dtype)


def rollout_trajectories(
    states: Tensor, rewards: Tensor, costs: Tensor, intrinsic: Tensor, terminated: Tensor | None, steps_left: Tensor
) -> Trajectories:
    """
    A model's rollouts of M action sequences by P particles as :class:`Trajectories` of E = P·M columns, cut at their
    last step (the λ-return bootstraps on V of the last state).

    :param states: ``[T + 1, P, M, obs_dim]`` the start first
    :param rewards: ``[T, P, M]``
    :param costs: ``[T, P, M]``
    :param intrinsic: ``[T, M]``, shared by the particles
    :param terminated: ``[T, P, M]`` bool, or None where nothing terminates
    :param steps_left: ``[M]`` the episode's steps left at each start, more than T
    """
    horizon, particles, m = rewards.shape
    if bool((steps_left <= horizon).any()):
        raise ValueError(f"rollout_trajectories needs more than T = {horizon} steps left at every start")
    obs_dim = states.shape[-1]
    done = torch.zeros(horizon, particles, m, dtype=torch.bool) if terminated is None else terminated.bool()
    cut = torch.zeros_like(done)
    cut[-1] = ~done[-1]
    left = steps_left.to(states.device)[None, None, :] - torch.arange(horizon, device=states.device)[:, None, None]
    return Trajectories(
        states[:-1].reshape(horizon, -1, obs_dim),
        states[1:].reshape(horizon, -1, obs_dim),
        left.expand(horizon, particles, m).reshape(horizon, -1),
        rewards.reshape(horizon, -1),
        costs.reshape(horizon, -1),
        intrinsic[:, None].expand(horizon, particles, m).reshape(horizon, -1),
        done.reshape(horizon, -1),
        cut.reshape(horizon, -1),
    )
