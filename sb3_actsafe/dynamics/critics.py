"""
Terminal values of an improving policy, LOOP's way (Sikchi et al. 2021): an ensemble of K soft Q-functions
``Q(s, T - t, a) -> (Q_r, Q_c, Q_int)`` and a tanh-Gaussian actor ``π(a | s, T - t)``, trained as soft actor-critic
(Haarnoja et al. 2018) off-policy on real transitions. The planner scores a plan's end state with
``V(s_H) = Q(s_H, n_H, μ_π(s_H))`` per member (the actor's mean action), so :class:`SoftQValues` stands in for
:class:`~sb3_actsafe.dynamics.values.TerminalValues`: the same units (r and r_int discounted with γ, the cost undiscounted
in the budget's units), 0 with no steps left, and the members' disagreement for the planner's pessimism.

Where :class:`~sb3_actsafe.dynamics.values.TerminalValues` fits the value of the data's behaviour, the critic's targets
take the actor's action at s', and the actor maximises the critic: a value of the policy that improves on the data.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from itertools import pairwise

import torch
from torch import Tensor, nn

from sb3_actsafe.dynamics.ensemble import members_forward
from sb3_actsafe.dynamics.normalizer import Normalizer
from sb3_actsafe.dynamics.values import (
    VALUE_NAMES,
    Trajectories,
    ValueEstimate,
    init_members,
    lambda_returns,
    value_discounts,
)

#: the actor's log-std range (SAC's usual clamp)
LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


class EnsembleMLP(nn.Module):
    """
    K MLPs evaluated together (``[K, N, in] -> [K, N, out]``, batched matrix products), SiLU between the layers.

    :param n_members: K
    :param sizes: the layer widths, input first, output last
    """

    def __init__(self, n_members: int, sizes: Sequence[int]) -> None:
        super().__init__()
        self.weights = nn.ParameterList([nn.Parameter(torch.empty(n_members, a, b)) for a, b in pairwise(sizes)])
        self.biases = nn.ParameterList([nn.Parameter(torch.zeros(n_members, 1, b)) for b in sizes[1:]])
        init_members(self.weights, self.biases)

    def forward(self, x: Tensor) -> Tensor:
        """:param x: ``[K, N, in]`` (or ``[1, N, in]``, shared by the members)"""
        return members_forward(self.weights, self.biases, x.expand(self.weights[0].shape[0], -1, -1))


class SoftQValues(nn.Module):
    """
    K soft Q-members and one tanh-Gaussian actor on the states and the episode's steps left, trained SAC-style on real
    transitions (:meth:`fit`); called like :class:`~sb3_actsafe.dynamics.values.TerminalValues`, it returns the members'
    ``Q(s, n, μ_π(s, n))``.

    Targets per member k on its own minibatch (drawn with replacement, a bootstrap, so the members disagree where the data
    say little), with ``a' ~ π(· | s', n - 1)`` and the polyak-averaged target members Q̄:

    - reward, clipped double-Q over a random pair (i, j) of the K target members (REDQ, Chen et al. 2021, with SAC's
      entropy term): ``y_r = r + γ (1 - d) [min(Q̄_r,i, Q̄_r,j)(s', n - 1, a') - α log π(a' | s')]``;
    - cost, the undiscounted cost to go of the actor's policy in the budget's units:
      ``y_c = c + (1 - d) Q̄_c,k(s', n - 1, a')``;
    - intrinsic: ``y_int = r_int + γ (1 - d) Q̄_int,k(s', n - 1, a')``;

    with d the end (a termination, or n - 1 = 0: the values are of the steps left, so a time limit is an end). The actor
    maximises the members' mean ``Q_r`` with SAC's entropy bonus, ``min E[α log π(a | s) - mean_k Q_r,k(s, n, a)]``, as
    OmniSafe's SafeLOOP actor does (the constraint is the planner's, with Q_c as its cost to go). α is tuned to a target
    entropy of ``-dim(A)`` (Haarnoja et al. 2018b), since a fixed α means something else at each reward scale.

    The inputs (s, n) and the three outputs are standardised with statistics fitted at the first :meth:`fit` (the outputs
    on the data's Monte-Carlo returns) and kept afterwards, so that the networks trained across fits keep their meaning.

    :param obs_dim: state dimension
    :param action_dim: action dimension (the actor's and the data's actions scaled to [-1, 1], as SB3's buffers store them)
    :param n_members: K (at least 2, for the clipped double-Q)
    :param net_arch: hidden sizes of each Q-member and of the actor
    :param gamma: γ of Q_r and Q_int (the planner's, per agent step); Q_c is undiscounted
    :param tau: polyak rate of the target members, ``Q̄ <- (1 - τ) Q̄ + τ Q``
    """

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        n_members: int = 5,
        net_arch: Sequence[int] = (128, 128),
        gamma: float = 0.99,
        tau: float = 0.005,
    ) -> None:
        super().__init__()
        if obs_dim < 1 or action_dim < 1:
            raise ValueError(f"SoftQValues needs obs_dim >= 1 and action_dim >= 1, got {obs_dim}, {action_dim}")
        if n_members < 2 or not net_arch or min(net_arch) < 1:
            raise ValueError(
                f"SoftQValues needs n_members >= 2 (clipped double-Q) and positive hidden sizes, got {n_members}, {net_arch}"
            )
        if not 0.0 <= gamma < 1.0 or not 0.0 < tau <= 1.0:
            raise ValueError(f"SoftQValues needs 0 <= gamma < 1 and 0 < tau <= 1, got {gamma}, {tau}")
        self.obs_dim, self.action_dim, self.n_members = obs_dim, action_dim, n_members
        self.gamma, self.tau = float(gamma), float(tau)
        self.net_arch = [int(width) for width in net_arch]
        self.critic = EnsembleMLP(n_members, [obs_dim + 1 + action_dim, *self.net_arch, len(VALUE_NAMES)])
        self.target_critic = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor = EnsembleMLP(1, [obs_dim + 1, *self.net_arch, 2 * action_dim])
        self.log_alpha = nn.Parameter(torch.zeros(()))
        self.target_entropy = -float(action_dim)
        self.input_normalizer = Normalizer(obs_dim + 1)
        self.target_normalizer = Normalizer(len(VALUE_NAMES))
        # whether fit has run: a planner ignores values that have not been fitted
        self.register_buffer("fitted", torch.tensor(False))
        # the optimisers live across fits (not in the state dict: a loaded policy's fit starts them afresh)
        self._optimizers: tuple[torch.optim.Optimizer, ...] | None = None

    @property
    def gammas(self) -> Tensor:
        """``[3]`` the discount of each value."""
        return value_discounts(self.gamma)

    def _inputs(self, obs: Tensor, steps_left: Tensor) -> Tensor:
        """``[..., obs_dim]`` states and ``[...]`` steps left -> ``[..., obs_dim + 1]`` standardised inputs."""
        return self.input_normalizer.normalize(torch.cat((obs, steps_left.to(obs)[..., None]), dim=-1))

    def policy(self, x: Tensor, generator: torch.Generator | None = None) -> tuple[Tensor, Tensor, Tensor]:
        """
        The actor at standardised inputs.

        :param x: ``[N, obs_dim + 1]``
        :param generator: RNG of the sampled actions
        :return: ``a ~ π`` (reparameterised), ``log π(a)`` and the mean action ``tanh(μ)``, ``[N, A]``, ``[N]``, ``[N, A]``
        """
        mean, log_std = self.actor(x[None])[0].chunk(2, dim=-1)
        std = log_std.clamp(LOG_STD_MIN, LOG_STD_MAX).exp()
        noise = torch.randn(mean.shape, generator=generator, device=mean.device, dtype=mean.dtype)
        u = mean + std * noise
        # tanh-Gaussian log-density (Haarnoja et al. 2018, eq. 21), log(1 - tanh²u) = 2 (log 2 - u - softplus(-2u))
        log_prob = (-0.5 * noise.square() - std.log() - 0.5 * math.log(2 * math.pi)).sum(dim=-1)
        log_prob = log_prob - (2.0 * (math.log(2.0) - u - nn.functional.softplus(-2.0 * u))).sum(dim=-1)
        return torch.tanh(u), log_prob, torch.tanh(mean)

    def _q(self, critic: EnsembleMLP, x: Tensor, action: Tensor) -> Tensor:
        """``[K or 1, N, obs_dim + 1]`` standardised inputs and ``[K or 1, N, A]`` actions -> ``[K, N, 3]`` raw Q."""
        return self.target_normalizer.denormalize(critic(torch.cat((x, action), dim=-1)))

    def action_values(self, obs: Tensor, steps_left: Tensor, actions: Tensor) -> Tensor:
        """Every member's raw ``(Q_r, Q_c, Q_int)`` of ``[N, A]`` actions at ``[N, obs_dim]`` states, ``[K, N, 3]``."""
        return self._q(self.critic, self._inputs(obs, steps_left)[None], actions[None])

    def forward(self, obs: Tensor, steps_left: Tensor) -> ValueEstimate:
        """
        ``Q(s, n, μ_π(s, n))`` per member: the value of the actor's mean action.

        :param obs: ``[..., obs_dim]`` raw states
        :param steps_left: ``[...]`` (or broadcastable to it) the episode's steps left at them; <= 0: the episode is over
        :return: each value ``[K, ...]``
        """
        batch = obs.shape[:-1]
        steps_left = torch.as_tensor(steps_left, device=obs.device).expand(batch)
        x = self._inputs(obs, steps_left).reshape(1, -1, self.obs_dim + 1)
        mean_action = torch.tanh(self.actor(x)[..., : self.action_dim])
        values = self._q(self.critic, x, mean_action).reshape(self.n_members, *batch, len(VALUE_NAMES))
        values = values * (steps_left > 0).to(values)[None, ..., None]
        return ValueEstimate(*values.unbind(dim=-1))

    def fit(
        self,
        data: Trajectories,
        *,
        rounds: int = 3,
        gradient_steps: int = 500,
        batch_size: int = 256,
        learning_rate: float = 3e-4,
        generator: torch.Generator | None = None,
    ) -> dict[str, float]:
        """
        ``rounds · gradient_steps`` SAC updates on ``data`` (each a critic step, an actor step, an α step and the polyak
        step), continuing from the previous fit: the critic and the actor are those of an improving policy, not refitted
        from scratch.

        :param data: the real trajectories, with their actions (``data.actions``, scaled to [-1, 1])
        :param rounds: blocks of updates (the statistics are the last block's)
        :param gradient_steps: updates per block
        :param batch_size: minibatch size of each member and of the actor
        :param learning_rate: Adam's learning rate of the critic, the actor and α
        :param generator: RNG of the minibatches and of the actor's samples
        :return: ``loss`` (the critic's standardised squared error), ``actor_loss``, ``alpha``, ``entropy`` (of the
            actor's samples) and ``target_<name>`` (the mean target), each the last block's mean
        """
        if rounds < 1 or gradient_steps < 1 or batch_size < 1:
            raise ValueError(
                f"rounds, gradient_steps and batch_size must be >= 1, got {rounds}, {gradient_steps}, {batch_size}"
            )
        if data.actions is None:
            raise ValueError("SoftQValues.fit needs the actions taken (Trajectories.actions)")
        n = data.obs.shape[0] * data.obs.shape[1]
        if n == 0:
            raise ValueError("SoftQValues.fit needs at least one transition")
        if bool((data.steps_left < 1).any()):
            raise ValueError("Trajectories.steps_left must be >= 1 at every stored state (the step taken counts)")
        if data.actions.shape[:2] != data.obs.shape[:2] or data.actions.shape[-1] != self.action_dim:
            raise ValueError(
                f"Trajectories.actions must be [T, E, {self.action_dim}] like obs {tuple(data.obs.shape)}, "
                f"got {tuple(data.actions.shape)}"
            )
        if bool((data.actions.abs() > 1.0 + 1e-6).any()):
            raise ValueError("Trajectories.actions must be scaled to [-1, 1]")
        obs, steps_left = data.obs.float().reshape(n, -1), data.steps_left.reshape(n)
        if not bool(self.fitted):
            self._first_fit(data, obs, steps_left)
        x, x_next = self._inputs(obs, steps_left), self._inputs(data.next_obs.float().reshape(n, -1), steps_left - 1)
        actions = data.actions.float().reshape(n, self.action_dim)
        signals = torch.stack((data.rewards, data.costs, data.intrinsic), dim=-1).float().reshape(n, len(VALUE_NAMES))
        # d: nothing follows s' (a termination, or no steps left after it)
        alive = (~(data.terminated.reshape(n) | (steps_left - 1 < 1))).float()
        if self._optimizers is None:
            self._optimizers = tuple(
                torch.optim.Adam(params, lr=learning_rate)
                for params in (self.critic.parameters(), self.actor.parameters(), [self.log_alpha])
            )
        for optimizer in self._optimizers:
            for group in optimizer.param_groups:
                group["lr"] = learning_rate
        stats: dict[str, float] = {}
        for _ in range(rounds):
            sums: dict[str, float] = {}
            for _ in range(gradient_steps):
                step = self._update(x, x_next, actions, signals, alive, batch_size, generator)
                for key, value in step.items():
                    sums[key] = sums.get(key, 0.0) + value
            stats = {key: value / gradient_steps for key, value in sums.items()}
        self.fitted.fill_(True)
        return stats

    @torch.no_grad()
    def _first_fit(self, data: Trajectories, obs: Tensor, steps_left: Tensor) -> None:
        """Fix the standardisation: the inputs' statistics, and the outputs' of the data's Monte-Carlo returns (λ = 1
        returns with zero values, which end at the ends and the cuts)."""
        self.input_normalizer.fit(torch.cat((obs, steps_left.float()[:, None]), dim=-1))
        signals = torch.stack((data.rewards, data.costs, data.intrinsic), dim=-1).float()
        returns = lambda_returns(torch.zeros_like(signals), signals, data.terminated, data.cut, self.gammas, 1.0)
        self.target_normalizer.fit(returns.reshape(-1, len(VALUE_NAMES)))

    def _update(
        self,
        x: Tensor,
        x_next: Tensor,
        actions: Tensor,
        signals: Tensor,
        alive: Tensor,
        batch_size: int,
        generator: torch.Generator | None,
    ) -> dict[str, float]:
        """One SAC update on each member's own minibatch; its statistics."""
        k, n = self.n_members, x.shape[0]
        critic_optimizer, actor_optimizer, alpha_optimizer = self._optimizers or ()
        rows = torch.randint(n, (k, batch_size), generator=generator)
        alpha = self.log_alpha.exp().detach()
        with torch.no_grad():
            next_action, next_log_prob, _ = self.policy(x_next[rows].reshape(k * batch_size, -1), generator)
            # every target member at every member's minibatch: [K (target member), K (minibatch), B, 3]
            next_x = torch.cat((x_next[rows].reshape(1, k * batch_size, -1), next_action[None]), dim=-1)
            next_q = self.target_normalizer.denormalize(self.target_critic(next_x)).reshape(k, k, batch_size, -1)
            # a random pair of target members per minibatch for the reward's clipped double-Q (REDQ, Chen et al. 2021)
            pair = torch.rand(k, k, generator=generator).argsort(dim=0)[:2]
            minibatch = torch.arange(k)
            reward_next = torch.minimum(next_q[pair[0], minibatch, :, 0], next_q[pair[1], minibatch, :, 0])
            own = next_q[minibatch, minibatch]  # [K, B, 3] each member's own target, for the cost and the intrinsic
            # SAC's soft target (Haarnoja et al. 2018, eq. 3): Q̄ - α log π at (s', a'), with r and r_int discounted
            soft = torch.stack((reward_next - alpha * next_log_prob.reshape(k, batch_size), own[..., 1], own[..., 2]), dim=-1)
            targets = signals[rows] + self.gammas * alive[rows][..., None] * soft
            standardized_targets = self.target_normalizer.normalize(targets)
        q = self.critic(torch.cat((x[rows], actions[rows]), dim=-1))
        loss = (q - standardized_targets).square().mean()
        critic_optimizer.zero_grad()
        loss.backward()
        critic_optimizer.step()
        # the actor: max E[mean_k Q_r,k(s, a) - α log π(a | s)], a ~ π reparameterised (Haarnoja et al. 2018, eq. 9)
        states = x[rows[0]]
        action, log_prob, _ = self.policy(states, generator)
        q_reward = self._q(self.critic, states[None], action[None])[..., 0].mean(dim=0)
        actor_loss = (alpha * log_prob - q_reward).mean()
        actor_optimizer.zero_grad()
        actor_loss.backward()
        actor_optimizer.step()
        # α towards the target entropy (Haarnoja et al. 2018b, eq. 18)
        alpha_loss = -(self.log_alpha * (log_prob.detach() + self.target_entropy)).mean()
        alpha_optimizer.zero_grad()
        alpha_loss.backward()
        alpha_optimizer.step()
        with torch.no_grad():
            for target, online in zip(self.target_critic.parameters(), self.critic.parameters()):
                target.lerp_(online, self.tau)
        stats = {
            "loss": float(loss.detach()),
            "actor_loss": float(actor_loss.detach()),
            "alpha": float(alpha),
            "entropy": -float(log_prob.detach().mean()),
        }
        for name, mean in zip(VALUE_NAMES, targets.mean(dim=(0, 1)).tolist()):
            stats[f"target_{name}"] = mean
        return stats

    def extra_repr(self) -> str:
        return (
            f"obs_dim={self.obs_dim}, action_dim={self.action_dim}, n_members={self.n_members}, net_arch={self.net_arch}, "
            f"gamma={self.gamma}, tau={self.tau}"
        )
