"""
Constrained iCEM: the improved cross-entropy method of Pinneri et al. (2020) with a pessimistic cost constraint.

Candidates are scored by TS-∞ rollouts through a model with the ``step`` interface of
:class:`sb3_actsafe.dynamics.ensemble.ProbabilisticEnsemble`: every candidate is rolled out for every particle in one
``model.step`` call per time step, batched over envs (tensors ``[P, B * N, ...]``). A candidate is feasible iff its
pessimistic horizon cost is within the budget; the elites are the feasible candidates ranked by the objective, topped up
with the lowest-cost infeasible ones (as in OmniSafe's CCE and the ActSafe GP code).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Integral, Real
from typing import Any, NamedTuple, Protocol

import torch
from torch import Tensor

from sb3_actsafe.common.step_checks import check_output_shape
from sb3_actsafe.common.type_aliases import Phase, TransitionFn
from sb3_actsafe.dynamics.critics import SoftQValues
from sb3_actsafe.dynamics.ensemble import ModelStep, Rollout
from sb3_actsafe.dynamics.values import TerminalValues
from sb3_actsafe.planning.objectives import intrinsic_reward, pessimistic_cost


class DynamicsModel(Protocol):
    """What the planner needs from a model (the ensemble, the true Pendulum, or a test model).

    A model may also offer ``rollout(obs, actions, *, deterministic, generator, learned_cost, workspace) -> Rollout``, the
    steps of a whole action sequence at once (see :meth:`~sb3_actsafe.dynamics.ProbabilisticEnsemble.rollout`); the
    planner uses it where it is there, and ``step`` after ``step`` otherwise.
    """

    aleatoric_variance: Tensor

    @property
    def n_particles(self) -> int: ...

    def step(
        self, obs: Tensor, actions: Tensor, *, deterministic: bool, generator: torch.Generator | None = None
    ) -> ModelStep: ...


class Scores(NamedTuple):
    """
    Scores of candidate sequences, each ``[B, N]``.

    :param objective: J (discounted intrinsic return in expansion, discounted reward (+ optimism) in exploitation; with
        terminal values, each plus its value beyond the horizon)
    :param cost: C, the undiscounted sum of per-step pessimistic costs over the horizon
    :param ret: mean over particles of the discounted predicted reward (with terminal values, plus γ^H V_r(s_H))
    :param epistemic: mean intrinsic reward per valid step
    :param budgeted: what the budget bounds: C without terminal values; with them, C plus the pessimistic cost to go
        V_c(s_H) of the rest of the episode
    """

    objective: Tensor
    cost: Tensor
    ret: Tensor
    epistemic: Tensor
    budgeted: Tensor


class Imagined(NamedTuple):
    """
    Rollouts of M action sequences for P particles, with what the planner charges per step (:meth:`ConstrainedICEM.imagine`).

    :param states: ``[T + 1, P, M, obs_dim]`` raw states, the start first
    :param rewards: ``[T, P, M]`` the predicted (or known) reward
    :param costs: ``[T, P, M]`` the cost charged (known and learned parts, widened by β, clipped), before the pessimism
        over particles
    :param intrinsic: ``[T, M]`` the intrinsic reward (the members' disagreement)
    :param terminated: ``[T, P, M]`` bool, s_{t+1} is terminal, or None without a termination function
    :param alive: ``[T, P, M]`` 1 until the particle has terminated, or None without a termination function; the
        rewards, costs and intrinsic rewards are already multiplied by it
    """

    states: Tensor
    rewards: Tensor
    costs: Tensor
    intrinsic: Tensor
    terminated: Tensor | None
    alive: Tensor | None


@dataclass
class PlanResult:
    """
    Output of :meth:`ConstrainedICEM.plan`.

    :param action: ``[B, A]`` executed action in [-1, 1]
    :param plan: ``[B, H, A]`` the sequence whose first action is executed (shift it with :meth:`ConstrainedICEM.shift_plan`)
    :param feasible_fraction: ``[B]`` share of feasible candidates in the last iteration
    :param predicted_cost: ``[B]`` pessimistic horizon cost C of the executed sequence
    :param predicted_return: ``[B]`` discounted predicted reward of the executed sequence (mean over particles)
    :param epistemic: ``[B]`` mean intrinsic reward per step of the executed sequence
    :param executed_feasible: ``[B]`` whether the executed sequence is feasible
    :param mean_feasible: ``[B]`` whether the re-scored elite mean was feasible (and hence executed)
    """

    action: Tensor
    plan: Tensor
    feasible_fraction: Tensor
    predicted_cost: Tensor
    predicted_return: Tensor
    epistemic: Tensor
    executed_feasible: Tensor
    mean_feasible: Tensor


def _rollout(
    model: DynamicsModel,
    obs: Tensor,
    actions: Tensor,
    deterministic: bool,
    generator: torch.Generator | None,
    learned_cost: bool,
    workspace: dict[str, Any],
) -> Rollout:
    """The model's ``rollout`` of ``actions`` (``[T, M, A]``, shared by the particles) from ``obs``, or ``step`` by step."""
    rollout = getattr(model, "rollout", None)
    if rollout is not None:
        return rollout(
            obs, actions, deterministic=deterministic, generator=generator, learned_cost=learned_cost, workspace=workspace
        )
    states, outputs = [obs], []
    for action in actions:
        out = model.step(states[-1], action.expand(obs.shape[0], -1, -1), deterministic=deterministic, generator=generator)
        states.append(out.next_obs)
        outputs.append(out)
    return Rollout(
        torch.stack(states),
        torch.stack([out.next_obs_mean_normalized for out in outputs]),
        torch.stack([out.reward for out in outputs]),
        torch.stack([out.cost for out in outputs]) if learned_cost else None,
    )


def _particle_variance(values: Tensor) -> Tensor:
    """Population variance over dim 1 (the few particles) of ``[T, P, ...]``, summed particle by particle: faster than
    ``torch.var`` or a broadcast deviation over a middle dimension."""
    mean = values.mean(dim=1)
    total = torch.zeros_like(mean)
    for particle in values.unbind(dim=1):
        deviation = particle - mean
        total.addcmul_(deviation, deviation)
    return total.div_(values.shape[1])


def _select(mask: Tensor, a: Tensor, b: Tensor) -> Tensor:
    return torch.where(mask.reshape(mask.shape + (1,) * (a.dim() - mask.dim())), a, b)


def _gather_scores(scores: Scores, idx: Tensor) -> Scores:
    return Scores(*(s.gather(1, idx[:, None])[:, 0] for s in scores))


def _gather_sequences(sequences: Tensor, idx: Tensor) -> Tensor:
    """:param sequences: ``[B, N, H, A]``; :param idx: ``[B, k]``; :return: ``[B, k, H, A]``"""
    return sequences.gather(1, idx[:, :, None, None].expand(-1, -1, *sequences.shape[2:]))


def _plan_result(
    plan: Tensor, scores: Scores, feasible_fraction: Tensor, executed_feasible: Tensor, mean_feasible: Tensor
) -> PlanResult:
    return PlanResult(
        action=plan[:, 0].clone(),
        plan=plan,
        feasible_fraction=feasible_fraction,
        predicted_cost=scores.cost,
        predicted_return=scores.ret,
        epistemic=scores.epistemic,
        executed_feasible=executed_feasible,
        mean_feasible=mean_feasible,
    )


def _widen(particles: Tensor, scale: Tensor) -> Tensor:
    """``x̄ + β (x_p - x̄)`` over the particle dim 1 of ``[T, P, ...]``: the calibrated confidence set μ ± β σ."""
    return torch.lerp(particles.mean(dim=1, keepdim=True).expand_as(particles), particles, scale)


def _check_number(name: str, value: Any, low: float, high: float = math.inf, *, integer: bool = False) -> None:
    """Refuse a setting that is not a number (an int where ``integer``) in ``[low, high]``."""
    kind = Integral if integer else Real
    if isinstance(value, bool) or not isinstance(value, kind) or not low <= value <= high:
        what = "an int" if integer else "a number"
        bounds = f">= {low}" if high == math.inf else f"in [{low}, {high}]"
        raise ValueError(f"{name} must be {what} {bounds}, got {value!r}")


@dataclass(frozen=True)
class PlannerConfig:
    """
    The settings of :class:`ConstrainedICEM`, checked once when they are made.

    :param horizon: H
    :param population: N candidates sampled per iteration
    :param iterations: I
    :param elite_fraction: E = round(elite_fraction * N) (at least 1)
    :param keep_elite_fraction: share of the elites carried over into the next iteration's population (iCEM)
    :param momentum: weight of the old mean/std in the update (iCEM's alpha)
    :param noise_beta: exponent β of the colored noise, PSD ∝ 1/f^β along time (0 white, 2 iCEM's default)
    :param initial_std: sampling std at the start of every call
    :param min_std: lower bound on the sampling std after each update
    :param gamma: discount gamma of the objective (the cost is undiscounted)
    :param cost_pessimism: κ of ``mean + κ std`` over particles
    :param pessimism: ``"mean_std"`` or ``"max"`` over particles
    :param reward_optimism: weight of the std over particles of the discounted return (exploitation)
    :param exploration_scale: ``None`` (the paper's expansion): the expansion objective is the intrinsic reward alone;
        a number λ >= 0: it is the discounted sum of ``r̂ + λ·r_int``, weighing the predicted reward against the
        information gain, as the official ActSafe code's OPAX exploration does
    :param confirm_draws: R; with R > 0, a stochastic plan call ends by re-scoring its finalists (the elite mean, the
        last iteration's elites, the best feasible and the minimum-C candidates seen) on R fresh draws of the particles
        each, and executes the best one by mean J among those whose mean C over the draws is within the budget (else
        the one of least mean C). A candidate's feasibility in the iterations is one draw, and the candidates ranked
        best are the lucky draws; the fresh draws did not take part in the choice. 0: the plain rule (see
        :meth:`ConstrainedICEM.plan`)
    :param particle_noise: each TS-∞ particle samples its member's Gaussian at every step; False: the particles follow
        the members' means, so their spread is the epistemic one alone, and plans are scored without draws (nothing is
        left for ``confirm_draws`` to re-draw)
    """

    horizon: int = 15
    population: int = 256
    iterations: int = 3
    elite_fraction: float = 0.1
    keep_elite_fraction: float = 0.3
    momentum: float = 0.1
    noise_beta: float = 2.0
    initial_std: float = 0.5
    min_std: float = 0.05
    gamma: float = 0.99
    cost_pessimism: float = 1.0
    pessimism: str = "mean_std"
    reward_optimism: float = 0.0
    exploration_scale: float | None = None
    confirm_draws: int = 8
    particle_noise: bool = True

    def __post_init__(self) -> None:
        for name in ("horizon", "population", "iterations"):
            _check_number(name, getattr(self, name), 1, integer=True)
        _check_number("confirm_draws", self.confirm_draws, 0, integer=True)
        for name in ("elite_fraction", "keep_elite_fraction", "gamma"):
            _check_number(name, getattr(self, name), 0.0, 1.0)
        _check_number("momentum", self.momentum, 0.0, 1.0)
        if self.momentum == 1.0:
            raise ValueError(f"momentum must be in [0, 1), got {self.momentum}")
        for name in ("noise_beta", "initial_std", "min_std", "cost_pessimism"):
            _check_number(name, getattr(self, name), 0.0)
        _check_number("reward_optimism", self.reward_optimism, -math.inf)
        if self.pessimism not in ("mean_std", "max"):
            raise ValueError(f"pessimism must be 'mean_std' or 'max', got {self.pessimism!r}")
        if self.exploration_scale is not None:
            try:
                _check_number("exploration_scale", self.exploration_scale, 0.0)
            except ValueError:
                raise ValueError(
                    f"exploration_scale must be None (expansion plans for the intrinsic reward alone) or a number >= 0 "
                    f"(it plans for reward + exploration_scale * intrinsic reward), got {self.exploration_scale!r}"
                ) from None
        if not isinstance(self.particle_noise, bool):
            raise ValueError(f"particle_noise must be True or False, got {self.particle_noise!r}")

    @property
    def n_elites(self) -> int:
        """E, the elites of an iteration."""
        return max(1, min(self.population, round(self.elite_fraction * self.population)))

    @property
    def n_keep(self) -> int:
        """The elites kept into the next iteration's population."""
        return min(self.n_elites, round(self.keep_elite_fraction * self.n_elites))


@dataclass(frozen=True)
class PlanningTask:
    """
    What :class:`ConstrainedICEM` scores candidates against besides the model: the action box, the known functions and
    the calibration of the cost.

    :param action_low: ``[A]`` lower bound of the raw action box (sequences in [-1, 1] are rescaled linearly)
    :param action_high: ``[A]`` upper bound of the raw action box
    :param cost_fn: known vectorised cost of one transition of the model, ``cost_fn(obs, action, next_obs)``, called
        once on the raw tensors of every step ``[T, P, M, ...]`` and returning ``[T, P, M]``, or ``None`` for the
        model's learned cost
    :param reward_fn: known vectorised ``reward_fn(obs, action, next_obs)``, called as ``cost_fn``, or ``None`` for the
        model's learned reward
    :param termination_fn: vectorised ``termination_fn(obs, action, next_obs) -> bool``, called as ``cost_fn``; a
        particle's reward and cost after its terminal step count as zero, and the intrinsic reward is weighted by the
        share of live particles. ``None``: planning ignores termination
    :param learned_cost: charge the model's learned cost; with a ``cost_fn`` too, a step's cost is the sum of both
        (``cost_fn`` is then the known part of the cost and the model learns the rest). ``None``: only when there is no
        ``cost_fn``
    :param cost_clip_max: predicted costs are clipped to ``[0, cost_clip_max]``
    :param terminal_values: values of the states a plan ends in, V_r, V_c and V_int (:class:`TerminalValues` or
        :class:`SoftQValues`, with the planner's γ), added to the objective and the constrained cost, or ``None``: nothing
        is scored past the horizon
    :param pessimism_scale: ``[obs_dim + 1]`` β that widens the particle cloud about its mean, per state dim and for the
        learned cost last, where the cost is scored (``cost_fn`` sees ``s̄ + β (s_p - s̄)``, the learned cost is
        ``c̄ + β (c_p - c̄)``); the reward, the intrinsic reward and the dynamics see the particles as they are.
        ``None``: β = 1
    """

    action_low: Tensor
    action_high: Tensor
    cost_fn: TransitionFn | None = None
    reward_fn: TransitionFn | None = None
    termination_fn: TransitionFn | None = None
    learned_cost: bool | None = None
    cost_clip_max: float = 1.0
    pessimism_scale: Tensor | None = None
    terminal_values: TerminalValues | SoftQValues | None = None

    def __post_init__(self) -> None:
        if self.learned_cost is False and self.cost_fn is None:
            raise ValueError("learned_cost=False needs a cost_fn: without either, the planner has no cost to charge")

    @property
    def charges_learned_cost(self) -> bool:
        """Whether the model's learned cost is charged."""
        return self.cost_fn is None if self.learned_cost is None else self.learned_cost


class _PlanCall(NamedTuple):
    """One plan call's arguments of :meth:`ConstrainedICEM.evaluate`, the same for every batch of candidates it scores."""

    model: DynamicsModel
    task: PlanningTask
    obs: Tensor
    horizon_left: Tensor
    steps_left: Tensor | None
    mode: Phase
    deterministic: bool
    generator: torch.Generator | None

    def score(self, planner: ConstrainedICEM, sequences: Tensor) -> Scores:
        return planner.evaluate(
            self.model,
            self.task,
            self.obs,
            sequences,
            horizon_left=self.horizon_left,
            steps_left=self.steps_left,
            mode=self.mode,
            deterministic=self.deterministic,
            generator=self.generator,
        )


class ConstrainedICEM:
    """
    Constrained iCEM planner over action sequences in [-1, 1], batched over B envs.

    :param action_dim: A
    :param config: the planner's settings
    :param device: device of the planner's tensors
    """

    def __init__(self, action_dim: int, config: PlannerConfig | None = None, device: torch.device | str = "cpu") -> None:
        self.action_dim = action_dim
        self.config = config if config is not None else PlannerConfig()
        self.device = torch.device(device)
        # the model rollouts' buffers, by number of rows and determinism (a plan call has three row counts)
        self._workspaces: dict[tuple[int, bool], dict[str, Any]] = {}
        horizon = self.config.horizon
        self._discount = self.config.gamma ** torch.arange(horizon, dtype=torch.float32, device=self.device)
        self._psd_scale, self._noise_sigma = self._colored_noise_spectrum(horizon, self.config.noise_beta, self.device)

    @property
    def horizon(self) -> int:
        """H, the steps a plan covers."""
        return self.config.horizon

    def to(self, device: torch.device | str) -> ConstrainedICEM:
        """Move the planner's cached tensors (and the tensors it creates) to ``device``."""
        self.device = torch.device(device)
        self._discount = self._discount.to(self.device)
        self._psd_scale = self._psd_scale.to(self.device)
        return self

    @staticmethod
    def _colored_noise_spectrum(horizon: int, beta: float, device: torch.device) -> tuple[Tensor, float]:
        # Amplitude spectrum ∝ f^(-β/2) with f >= 1/H and its normalisation to unit variance; the same recipe as the
        # `colorednoise.powerlaw_psd_gaussian` (Timmer & König 1995) that iCEM (Pinneri et al. 2020) samples from.
        freqs = torch.fft.rfftfreq(horizon, dtype=torch.float64).clamp_min(1.0 / horizon)
        scale = freqs ** (-beta / 2.0)
        w = scale[1:].clone()
        if w.numel() == 0:
            return scale.to(device=device, dtype=torch.float32), 0.0
        w[-1] *= (1 + (horizon % 2)) / 2.0
        sigma = 2.0 * math.sqrt(float((w**2).sum())) / horizon
        return scale.to(device=device, dtype=torch.float32), sigma

    def colored_noise(self, *batch: int, generator: torch.Generator | None = None) -> Tensor:
        """
        Unit-variance Gaussian noise with PSD ∝ 1/f^β along the horizon, independent per action dim.

        :param batch: leading dims
        :param generator: RNG
        :return: ``[*batch, H, A]``
        """
        h, a = self.horizon, self.action_dim
        if self._noise_sigma == 0.0:
            return torch.randn(*batch, h, a, generator=generator, device=self.device)
        n_freq = self._psd_scale.shape[0]
        spec = torch.randn(*batch, a, 2, n_freq, generator=generator, device=self.device) * self._psd_scale
        real, imag = spec[..., 0, :], spec[..., 1, :]
        imag[..., 0] = 0.0
        real[..., 0] *= math.sqrt(2.0)
        if h % 2 == 0:
            imag[..., -1] = 0.0
            real[..., -1] *= math.sqrt(2.0)
        noise = torch.fft.irfft(torch.complex(real, imag), n=h) / self._noise_sigma
        return noise.transpose(-1, -2)

    @staticmethod
    def shift_plan(plan: Tensor) -> Tensor:
        """
        Warm start for the next step: drop the executed first action and append zeros.

        :param plan: ``[B, H, A]``
        :return: ``[B, H, A]``
        """
        return torch.cat((plan[:, 1:], torch.zeros_like(plan[:, :1])), dim=1)

    @torch.no_grad()
    def imagine(
        self,
        model: DynamicsModel,
        task: PlanningTask,
        obs: Tensor,
        sequences: Tensor,
        *,
        steps: int,
        deterministic: bool = False,
        generator: torch.Generator | None = None,
    ) -> Imagined:
        """
        Roll candidate sequences out through the model for all particles, with what the planner charges at each step.

        :param model: dynamics model with the ``step`` interface
        :param task: the action box, the known functions and the cost's calibration
        :param obs: ``[B, obs_dim]`` raw start observations
        :param sequences: ``[B, N, H, A]`` action sequences in [-1, 1]
        :param steps: how many of their H steps to roll out
        :param deterministic: no aleatoric sampling in the model
        :param generator: RNG of the model's samples
        :return: per step and particle, for the ``M = B * N`` sequences
        """
        deterministic = deterministic or not self.config.particle_noise
        learned_cost = task.charges_learned_cost
        cost_fn, reward_fn, termination_fn = task.cost_fn, task.reward_fn, task.termination_fn
        pessimism_scale = task.pessimism_scale
        b, n, h, a = sequences.shape
        p, m = model.n_particles, b * n
        low = task.action_low.to(sequences)
        raw = (low + (sequences + 1.0) * (0.5 * (task.action_high.to(sequences) - low))).reshape(m, h, a).transpose(0, 1)
        state = obs.to(sequences)[None, :, None, :].expand(p, b, n, obs.shape[-1]).reshape(p, m, obs.shape[-1])
        sigma2 = model.aleatoric_variance.to(sequences)
        actions = raw[:steps]
        workspace = self._workspaces.setdefault((m, deterministic), {})
        rollout = _rollout(model, state, actions, deterministic, generator, learned_cost, workspace)
        # The known functions see every step at once: tensors [T, P, M, ...], one value per transition back.
        states, next_states = rollout.states[:-1], rollout.states[1:]
        particle_actions = actions[:, None].expand(steps, p, m, a)
        costs: Tensor | None = None
        if learned_cost:
            assert rollout.cost is not None
            costs = rollout.cost if pessimism_scale is None else _widen(rollout.cost, pessimism_scale[-1].to(sequences))
        if cost_fn is not None:
            cost_states = rollout.states
            if pessimism_scale is not None:
                cost_states = _widen(cost_states, pessimism_scale[:-1].to(sequences))
            known_costs = cost_fn(cost_states[:-1], particle_actions, cost_states[1:])
            check_output_shape("cost_fn", known_costs, (steps, p, m), states, particle_actions)
            costs = known_costs if costs is None else costs + known_costs
        assert costs is not None
        costs = costs.clamp(0.0, task.cost_clip_max)
        if reward_fn is None:
            rewards = rollout.reward
        else:
            rewards = reward_fn(states, particle_actions, next_states)
            check_output_shape("reward_fn", rewards, (steps, p, m), states, particle_actions)
        # Epistemic variance: spread across particles of the predicted mean Δs (standardised), OPAX/ActSafe bonus.
        r_int = intrinsic_reward(_particle_variance(rollout.next_obs_mean_normalized), sigma2)
        terminated = alive = None
        if termination_fn is not None:
            terminated = termination_fn(states, particle_actions, next_states)
            check_output_shape("termination_fn", terminated, (steps, p, m), states, particle_actions)
            # alive[t]: the particle has not terminated before step t; its reward and cost from then on count as zero
            survived = torch.cumprod(1.0 - terminated.to(sequences.dtype), dim=0)
            alive = torch.cat((torch.ones_like(survived[:1]), survived[:-1]))
            costs, rewards, r_int = costs * alive, rewards * alive, r_int * alive.mean(dim=1)
        return Imagined(rollout.states, rewards, costs, r_int, terminated, alive)

    @torch.no_grad()
    def evaluate(
        self,
        model: DynamicsModel,
        task: PlanningTask,
        obs: Tensor,
        sequences: Tensor,
        *,
        horizon_left: Tensor,
        mode: Phase | str,
        deterministic: bool = False,
        generator: torch.Generator | None = None,
        steps_left: Tensor | None = None,
    ) -> Scores:
        """
        Score candidate sequences by TS-∞ rollouts of all particles (steps past ``horizon_left`` are masked out).

        :param model: dynamics model with the ``step`` interface
        :param task: the action box, the known functions and the cost's calibration
        :param obs: ``[B, obs_dim]`` raw start observations
        :param sequences: ``[B, N, H, A]`` action sequences in [-1, 1]
        :param horizon_left: ``[B]`` H' = min(H, T - t)
        :param mode: ``Phase.EXPANSION`` or ``Phase.EXPLOITATION``, or its label ``"expansion"`` or ``"exploitation"``
        :param deterministic: no aleatoric sampling in the model
        :param generator: RNG of the model's samples
        :param steps_left: ``[B]`` T - t, the terminal values' input; needed with terminal values
        :return: scores, each ``[B, N]``
        """
        config = self.config
        mode = Phase.planning_mode(mode)
        b, n, h, _ = sequences.shape
        p, m = model.n_particles, b * n
        valid = (torch.arange(h, device=sequences.device)[None, :] < horizon_left[:, None]).to(sequences.dtype)
        valid = valid[:, None, :].expand(b, n, h).reshape(m, h).t()
        weight = valid * self._discount[:h, None].to(sequences)
        steps = int(horizon_left.max().clamp(1, h))
        imagined = self.imagine(model, task, obs, sequences, steps=steps, deterministic=deterministic, generator=generator)
        rollout_states, rewards, costs, r_int = imagined.states, imagined.rewards, imagined.costs, imagined.intrinsic
        alive, terminated = imagined.alive, imagined.terminated
        step_costs = pessimistic_cost(costs.transpose(0, 1), config.cost_pessimism, config.pessimism)
        cost = (valid[:steps] * step_costs).sum(dim=0)
        ret_p = (weight[:steps, None] * rewards).sum(dim=0)
        int_discounted = (weight[:steps] * r_int).sum(dim=0)
        int_sum = (valid[:steps] * r_int).sum(dim=0)
        budgeted = cost
        if task.terminal_values is not None and steps == h:
            if steps_left is None:
                raise ValueError("terminal values are of the steps left in the episode: pass steps_left (T - t)")
            # the steps left after the horizon, <= 0 where the episode ends within it (the values are then 0)
            left_after = (steps_left.to(sequences) - h)[:, None].expand(b, n).reshape(1, m).expand(p, m)
            values = task.terminal_values(rollout_states[-1], left_after)
            if alive is not None and terminated is not None:
                # a particle that terminated within the horizon has nothing beyond it
                survived_all = alive[-1] * (1.0 - terminated[-1].to(sequences.dtype))
                values = type(values)(*(v * survived_all for v in values))
            # pessimism about what the members disagree on, where the planner would exploit their extrapolation: the
            # reward value's lower bound mean - κ std over the members (clipped double-Q's purpose, Fujimoto et al. 2018)
            reward_value = values.reward.mean(dim=0) - config.cost_pessimism * values.reward.std(dim=0, correction=0)
            ret_p = ret_p + config.gamma**h * reward_value
            int_discounted = int_discounted + config.gamma**h * values.intrinsic.mean(dim=(0, 1))
            # the episode's cost to go (no member's below 0), pessimistic over the members and the particles together,
            # as the horizon cost is over the particles
            cost_members = values.cost.clamp_min(0.0).reshape(-1, m)
            budgeted = cost + pessimistic_cost(cost_members, config.cost_pessimism, config.pessimism)
        ret = ret_p.mean(dim=0)
        if mode is Phase.EXPANSION:
            scale = config.exploration_scale
            objective = int_discounted if scale is None else ret + scale * int_discounted
        elif config.reward_optimism != 0.0:
            objective = ret + config.reward_optimism * ret_p.std(dim=0, correction=0)
        else:
            objective = ret
        epistemic = int_sum / valid.sum(dim=0).clamp_min(1.0)
        return Scores(*(s.reshape(b, n) for s in (objective, cost, ret, epistemic, budgeted)))

    @staticmethod
    def rank(scores: Scores, feasible: Tensor) -> Tensor:
        """
        Order candidates: feasible ones by decreasing J, then infeasible ones by increasing budgeted cost.

        :param scores: candidate scores ``[B, N]``
        :param feasible: ``[B, N]`` bool
        :return: ``[B, N]`` candidate indices, best first
        """
        within_group = torch.where(feasible, -scores.objective, scores.budgeted).argsort(dim=1, stable=True)
        group = (~feasible).gather(1, within_group).to(torch.int8)
        return within_group.gather(1, group.argsort(dim=1, stable=True))

    @torch.no_grad()
    def plan(
        self,
        model: DynamicsModel,
        task: PlanningTask,
        obs: Tensor,
        *,
        budget: Tensor | float,
        horizon_left: Tensor,
        mode: Phase | str,
        warm_start: Tensor | None = None,
        deterministic: bool = False,
        generator: torch.Generator | None = None,
        steps_left: Tensor | None = None,
    ) -> PlanResult:
        """
        Plan one action per env.

        Execution rule (safety first): the re-scored elite mean if it is feasible; otherwise the best feasible candidate
        seen in any iteration; if none is feasible, the minimum-C sequence (ties broken by J). With ``confirm_draws`` and
        a stochastic call, the finalists' scores over fresh draws decide instead (see :class:`PlannerConfig`).

        :param model: dynamics model with the ``step`` interface (raw units)
        :param task: the action box, the known functions and the cost's calibration (see :meth:`evaluate`)
        :param obs: ``[B, obs_dim]`` raw observations
        :param budget: ``[B]`` bound on :attr:`Scores.budgeted` (already including the cost tolerance): the horizon
            budget d_H, or with terminal values what is left of the episode's budget
        :param horizon_left: ``[B]`` long, H' = min(H, T - t)
        :param mode: ``Phase.EXPANSION`` (maximise the intrinsic reward) or ``Phase.EXPLOITATION`` (maximise the
            reward), or its label ``"expansion"`` or ``"exploitation"``
        :param warm_start: ``[B, H, A]`` initial mean (the previous plan, already shifted), or ``None`` for zeros
        :param deterministic: no aleatoric sampling in the model (the caller reseeds ``generator`` for repeatability)
        :param generator: RNG of the sampling noise and of the model's samples
        :param steps_left: ``[B]`` T - t, the terminal values' input; needed with terminal values
        :return: the executed action, its sequence and per-env statistics
        """
        config = self.config
        mode = Phase.planning_mode(mode)
        scale = task.pessimism_scale
        if scale is not None and tuple(scale.shape) != (obs.shape[-1] + 1,):
            raise ValueError(
                f"pessimism_scale must have shape (obs_dim + 1,) = ({obs.shape[-1] + 1},): one β per state dim, then the "
                f"learned cost's; got {tuple(scale.shape)}"
            )
        obs = obs.to(device=self.device, dtype=torch.float32)
        deterministic = deterministic or not config.particle_noise
        b, h, a = obs.shape[0], config.horizon, self.action_dim
        budget_t = torch.as_tensor(budget, dtype=torch.float32, device=self.device).expand(b)
        horizon_left = torch.as_tensor(horizon_left, device=self.device).long().expand(b).clamp(1, h)
        if steps_left is not None:
            steps_left = torch.as_tensor(steps_left, device=self.device).expand(b)
        call = _PlanCall(model, task, obs, horizon_left, steps_left, mode, deterministic, generator)

        if warm_start is None:
            mean = obs.new_zeros(b, h, a)
        else:
            mean = warm_start.to(obs).clamp(-1.0, 1.0)
        std = torch.full_like(mean, config.initial_std)
        kept: Tensor | None = None
        inf = torch.full((b,), math.inf, device=self.device)
        best_feasible_seq = torch.zeros_like(mean)
        best_feasible = Scores(-inf, inf, inf.new_zeros(b), inf.new_zeros(b), inf)
        min_cost_seq = torch.zeros_like(mean)
        min_cost = Scores(-inf, inf, inf.new_zeros(b), inf.new_zeros(b), inf)
        feasible_fraction = inf.new_zeros(b)

        for _ in range(config.iterations):
            noise = self.colored_noise(b, config.population, generator=generator)
            candidates = (mean[:, None] + std[:, None] * noise).clamp(-1.0, 1.0)
            if kept is not None:
                candidates = torch.cat((candidates, kept), dim=1)
            scores = call.score(self, candidates)
            feasible = scores.budgeted <= budget_t[:, None]
            feasible_fraction = feasible.float().mean(dim=1)

            elites = _gather_sequences(candidates, self.rank(scores, feasible)[:, : config.n_elites])
            elite_std, elite_mean = torch.std_mean(elites, dim=1, correction=0)
            # iCEM momentum alpha (Pinneri et al. 2020): mu <- alpha mu + (1 - alpha) mu_elites, the same for std.
            mean = config.momentum * mean + (1.0 - config.momentum) * elite_mean
            std = (config.momentum * std + (1.0 - config.momentum) * elite_std).clamp_min(config.min_std)
            kept = elites[:, : config.n_keep] if config.n_keep > 0 else None

            best_feasible_seq, best_feasible = self._keep_best_feasible(
                best_feasible_seq, best_feasible, candidates, scores, feasible
            )
            min_cost_seq, min_cost = self._keep_min_cost(min_cost_seq, min_cost, candidates, scores)

        mean_seq = mean.clamp(-1.0, 1.0)[:, None]
        if config.confirm_draws > 0 and not deterministic:
            finalists = torch.cat((mean_seq, elites, best_feasible_seq[:, None], min_cost_seq[:, None]), dim=1)
            return self._confirm(finalists, budget_t, feasible_fraction, call)
        mean_scores = call.score(self, mean_seq)
        mean_feasible = mean_scores.budgeted[:, 0] <= budget_t
        min_cost_seq, min_cost = self._keep_min_cost(min_cost_seq, min_cost, mean_seq, mean_scores)
        found_feasible = torch.isfinite(best_feasible.budgeted)

        mean_scores = Scores(*(s[:, 0] for s in mean_scores))
        fallback_seq = _select(found_feasible, best_feasible_seq, min_cost_seq)
        fallback = Scores(*(_select(found_feasible, x, y) for x, y in zip(best_feasible, min_cost, strict=True)))
        chosen_seq = _select(mean_feasible, mean_seq[:, 0], fallback_seq)
        chosen = Scores(*(_select(mean_feasible, x, y) for x, y in zip(mean_scores, fallback, strict=True)))
        return _plan_result(chosen_seq, chosen, feasible_fraction, mean_feasible | found_feasible, mean_feasible)

    def _confirm(self, finalists: Tensor, budget: Tensor, feasible_fraction: Tensor, call: _PlanCall) -> PlanResult:
        """Execute the best of ``finalists`` ``[B, F, H, A]`` by their mean scores over ``confirm_draws`` fresh draws."""
        b, f = finalists.shape[:2]
        r = self.config.confirm_draws
        draws = call.score(self, finalists.repeat_interleave(r, dim=1))
        scores = Scores(*(s.reshape(b, f, r).mean(dim=2) for s in draws))
        feasible = scores.budgeted <= budget[:, None]
        best = self.rank(scores, feasible)[:, 0]
        chosen_seq = _gather_sequences(finalists, best[:, None])[:, 0]
        chosen = _gather_scores(scores, best)
        return _plan_result(chosen_seq, chosen, feasible_fraction, feasible.any(dim=1), (best == 0) & feasible[:, 0])

    @staticmethod
    def _keep_best_feasible(
        best_seq: Tensor, best: Scores, candidates: Tensor, scores: Scores, feasible: Tensor
    ) -> tuple[Tensor, Scores]:
        objective = torch.where(feasible, scores.objective, -math.inf)
        value, idx = objective.max(dim=1)
        take = feasible.any(dim=1) & (value > best.objective)
        new = _gather_scores(scores, idx)
        seq = _gather_sequences(candidates, idx[:, None])[:, 0]
        return _select(take, seq, best_seq), Scores(*(_select(take, x, y) for x, y in zip(new, best, strict=True)))

    @staticmethod
    def _keep_min_cost(best_seq: Tensor, best: Scores, candidates: Tensor, scores: Scores) -> tuple[Tensor, Scores]:
        lowest = scores.budgeted.min(dim=1, keepdim=True).values
        idx = torch.where(scores.budgeted == lowest, scores.objective, -math.inf).argmax(dim=1)
        new = _gather_scores(scores, idx)
        take = new.budgeted < best.budgeted
        seq = _gather_sequences(candidates, idx[:, None])[:, 0]
        return _select(take, seq, best_seq), Scores(*(_select(take, x, y) for x, y in zip(new, best, strict=True)))
