"""``ActSafePolicy``: the probabilistic ensemble and the constrained iCEM planner behind SB3's ``BasePolicy``.

See docs/algorithm.md, 'ActSafe'.
"""

from __future__ import annotations

import inspect
import warnings
from dataclasses import asdict, dataclass, replace
from numbers import Integral
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from stable_baselines3.common.utils import ConstantSchedule, get_device

from sb3_actsafe.actsafe.upgrade import upgrade_policy_kwargs
from sb3_actsafe.common.step_checks import NonFiniteStepError
from sb3_actsafe.common.type_aliases import Phase, TransitionFn
from sb3_actsafe.dynamics import ProbabilisticEnsemble
from sb3_actsafe.dynamics.critics import SoftQValues
from sb3_actsafe.dynamics.values import TerminalValues, Trajectories, cost_spent, rollout_trajectories
from sb3_actsafe.envs.registry import resolve_callable
from sb3_actsafe.planning import ConstrainedICEM, PlannerConfig, PlanningTask
from sb3_actsafe.planning.icem import PlanResult
from sb3_actsafe.planning.objectives import BUDGET_ALLOCATIONS, horizon_budget

#: the planner's defaults, which are :class:`ActSafePolicy`'s
_PLANNER = PlannerConfig()
#: what the terminal values can be fitted on (``ActSafePolicy(value_targets=...)``)
VALUE_TARGETS = ("replay", "imagined", "soft_q")
#: the replay states planned from per round of an imagined fit of the values
IMAGINED_STARTS = 128


@dataclass(frozen=True)
class EpisodeBudget:
    """How the planner spreads the episode's cost budget over its horizons (:func:`~sb3_actsafe.planning.horizon_budget`).

    :param cost_limit: per-episode budget d
    :param episode_length: T in agent steps, or None when it is unknown (see :meth:`ActSafePolicy.budget`)
    :param cost_tolerance: absolute per-horizon allowance added to the budget
    :param budget_allocation: how d_H shares the episode budget, ``"even"`` or ``"remaining"``
    :param cap_tolerance: cap the allowance at d_H's share of what is left of d, where d > 0
    """

    cost_limit: float = 0.0
    episode_length: int | None = 1
    cost_tolerance: float = 0.1
    budget_allocation: str = "even"
    cap_tolerance: bool = False

    def __post_init__(self) -> None:
        if self.budget_allocation not in BUDGET_ALLOCATIONS:
            raise ValueError(f"budget_allocation must be one of {BUDGET_ALLOCATIONS}, got {self.budget_allocation!r}.")
        if not isinstance(self.cap_tolerance, bool):
            raise ValueError(f"cap_tolerance must be True or False, got {self.cap_tolerance!r}.")
        if self.episode_length is not None and (not isinstance(self.episode_length, Integral) or self.episode_length < 1):
            raise ValueError(f"episode_length must be an int >= 1 (agent steps per episode), got {self.episode_length!r}.")


def _check_positive_int(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, Integral) or value < 1:
        raise ValueError(f"{name} must be an int >= 1, got {value!r}")


def check_ensemble_settings(
    net_arch: Any, n_members: Any, n_elites: Any, model_epochs: Any, model_patience: Any, holdout_fraction: Any
) -> None:
    """Refuse ensemble settings of the wrong type or range before anything is built, with what to give instead."""
    if (
        isinstance(net_arch, str | bytes)
        or not hasattr(net_arch, "__iter__")
        or not all(isinstance(width, Integral) and not isinstance(width, bool) and width >= 1 for width in net_arch)
    ):
        raise ValueError(
            f"net_arch must be a list of hidden layer widths (ints >= 1), e.g. policy_kwargs={{'net_arch': [200, 200]}}, "
            f"got {net_arch!r}"
        )
    for name, value in (("n_members", n_members), ("model_epochs", model_epochs), ("model_patience", model_patience)):
        _check_positive_int(name, value)
    if n_elites is not None:
        _check_positive_int("n_elites", n_elites)
    if isinstance(holdout_fraction, bool) or not isinstance(holdout_fraction, int | float) or not 0 <= holdout_fraction < 1:
        raise ValueError(f"holdout_fraction must be a number in [0, 1), got {holdout_fraction!r}")


def check_value_settings(
    terminal_value: Any, value_net_arch: Any, value_members: Any, value_lambda: Any, value_targets: Any
) -> None:
    """Refuse terminal-value settings of the wrong type or range before anything is built."""
    if not isinstance(terminal_value, bool):
        raise ValueError(f"terminal_value must be True or False, got {terminal_value!r}")
    if value_targets not in VALUE_TARGETS:
        raise ValueError(f"value_targets must be one of {VALUE_TARGETS}, got {value_targets!r}")
    if isinstance(value_net_arch, str | bytes) or not all(
        isinstance(width, Integral) and not isinstance(width, bool) and width >= 1 for width in value_net_arch
    ):
        raise ValueError(
            f"value_net_arch must be a list of hidden layer widths (ints >= 1), e.g. [128, 128], got {value_net_arch!r}"
        )
    _check_positive_int("value_members", value_members)
    if value_targets == "soft_q" and value_members < 2:
        raise ValueError(f"value_targets='soft_q' needs value_members >= 2 (its clipped double-Q), got {value_members!r}")
    if isinstance(value_lambda, bool) or not isinstance(value_lambda, int | float) or not 0 <= value_lambda <= 1:
        raise ValueError(f"value_lambda must be a number in [0, 1], got {value_lambda!r}")


@dataclass
class PlannerState:
    """Per-env planning state: step t in the episode, cost spent so far (None: unknown) and the warm-start plan.

    :param t: ``[B]`` agent steps taken in the current episode
    :param spent: ``[B]`` cost incurred in the current episode, or None when the caller cannot know it
    :param warm_start: ``[B, H, A]`` the previous plan shifted by one step (zeros after a reset)
    """

    t: np.ndarray
    spent: np.ndarray | None
    warm_start: torch.Tensor

    @classmethod
    def zeros(cls, n_envs: int, horizon: int, action_dim: int, track_spent: bool, device: torch.device) -> PlannerState:
        spent = np.zeros(n_envs) if track_spent else None
        return cls(np.zeros(n_envs, dtype=np.int64), spent, torch.zeros(n_envs, horizon, action_dim, device=device))

    def reset(self, mask: np.ndarray) -> None:
        """Start new episodes in the envs where ``mask`` is true."""
        self.t[mask] = 0
        if self.spent is not None:
            self.spent[mask] = 0.0
        self.warm_start[torch.as_tensor(mask, device=self.warm_start.device)] = 0.0


class ActSafePolicy(BasePolicy):
    """Model-predictive policy: plans each action with constrained iCEM through a probabilistic ensemble.

    ``squash_output=True``: plans live in [-1, 1] and ``predict`` rescales them to the action box (SB3 would clip
    them otherwise, giving a Pendulum 1 N·m of torque instead of 2).

    ``predict`` always plans in exploitation mode (predicted reward under the pessimistic cost constraint), with the rule
    that training executes: fresh sampling noise at every call, TS-∞ draws, and the confirmation of the finalists on
    fresh draws. ``deterministic=True`` makes it reproducible rather than greedy: the planner's generator is seeded with
    ``planner_seed`` when the prediction state is made (the first call, after ``load``, or when the number of envs
    changes) and again whenever every env starts an episode at once (as ``evaluate_policy`` does), so a save/load
    round-trip, or two evaluations of the same model, give equal actions. (Executing the elite mean under a fixed noise
    instead scores about 0 on a sparse objective: the mean of diverse elites need not be rewarded.)
    ``deterministic=False`` draws from torch's global RNG. Without
    infos it cannot know the cost spent in the episode, so it plans against the fixed per-step share ``d·H'/T`` under
    either budget allocation, unless the caller reports each step's cost with :meth:`record_cost`, as
    :func:`~sb3_actsafe.common.evaluation.evaluate_policy_with_cost` does.

    The ensemble's and the planner's settings are this policy's arguments, which ``ActSafe`` takes in its
    ``policy_kwargs`` (as SB3's TQC takes ``n_quantiles``). The planner's are gathered once into the frozen
    :class:`~sb3_actsafe.planning.PlannerConfig` (:attr:`planner_config`), which :class:`~sb3_actsafe.planning.ConstrainedICEM`
    takes whole, with the same names and defaults. The ensemble's have the names of
    :class:`~sb3_actsafe.dynamics.ProbabilisticEnsemble` and of its ``fit``, except ``model_epochs`` and
    ``model_patience``, which ``fit`` calls ``max_epochs`` and ``patience``. Their docstrings give the details. What the
    algorithm sets beyond the weights goes through :meth:`set_budget`, :meth:`set_known_functions`,
    :meth:`set_cost_clip` and :meth:`set_pessimism_scale`.

    :param observation_space: flat Box observation space
    :param action_space: bounded Box action space
    :param lr_schedule: learning rate schedule of the ensemble
    :param net_arch: hidden sizes of each ensemble member
    :param n_members: ensemble size K
    :param n_elites: members used as particles (picked on the hold-out), None for all
    :param cost_likelihood: likelihood of the ensemble's cost output: ``"bernoulli"`` (a logit of ``c / cost_scale``,
        for bounded costs such as indicators) or ``"gaussian"`` (one more standardised Gaussian target)
    :param reward_likelihood: how the ensemble fits its reward output: ``"mse"`` (a unit-variance Gaussian, i.e. squared
        error on the standardised reward, as Dreamer's reward head), ``"beta_nll"`` (β-NLL, Seitzer et al. 2022) or
        ``"gaussian"`` (a learned variance, which explains a rare reward as noise about 0; chosen by measurement in
        ``benchmarks/results/cartpole_sparse/reward_likelihood.md``). The state dims keep their Gaussian NLL
    :param target_transform: what the ensemble learns of the next state: the registry key or ``"module:function"`` of a
        function of no arguments returning a :class:`~sb3_actsafe.dynamics.transforms.TargetTransform`, ``None`` for
        Δs, or ``"auto"``: the env registration's, which ``ActSafe`` looks up (the Safety-Gymnasium coordinate ids
        register :class:`~sb3_actsafe.dynamics.transforms.RigidObjects`); a policy made without ``ActSafe`` takes
        ``"auto"`` as Δs
    :param horizon: planning horizon H
    :param population: candidates N per iteration
    :param iterations: iCEM iterations I
    :param elite_fraction: share of elites E/N
    :param keep_elite_fraction: share of elites kept across iterations
    :param momentum: iCEM momentum
    :param noise_beta: colored-noise exponent
    :param initial_std: initial sampling std
    :param min_std: lower bound of the sampling std
    :param gamma: discount of the planning objective
    :param cost_pessimism: κ of the pessimistic cost ``mean + κ·std`` over particles
    :param pessimism: ``"mean_std"`` or ``"max"`` over particles
    :param reward_optimism: weight of the std of the predicted return in exploitation
    :param exploration_scale: the expansion objective: ``None`` (the paper's) plans for the intrinsic reward alone; a
        number λ >= 0 plans for the predicted reward plus λ times the intrinsic reward
    :param confirm_draws: R fresh draws of the particles on which a training plan's finalists are re-scored before
        one is executed: the feasible candidates ranked best in the iterations are the ones whose single draw was
        luckiest; 0 executes them as ranked
    :param particle_noise: the planner's TS-∞ particles sample each member's Gaussian; False: they follow the members'
        means, and ``ActSafe``'s calibrated pessimism then measures β against the members' spread alone (As et al.
        2025, Assumption 2: |f - μ| <= β σ with σ the epistemic std)
    :param model_epochs: cap on epochs per refit of the ensemble
    :param model_patience: early-stopping patience of a refit (epochs)
    :param holdout_fraction: hold-out share for early stopping and the elites
    :param weight_decay: weight decay of the ensemble's weights
    :param terminal_value: score plans past the horizon with learned values of their end states (V_r in the objective,
        a pessimistic cost to go V_c in the constraint, V_int in expansion), fitted with the ensemble (:attr:`values`,
        :class:`~sb3_actsafe.dynamics.values.TerminalValues`); the constraint is then the episode's (``docs/algorithm.md``,
        'Terminal values'), which needs T. False: nothing is scored past the horizon
    :param value_net_arch: hidden sizes of each value member
    :param value_members: value members K
    :param value_lambda: λ of the values' TD(λ) targets (unused by ``"soft_q"``)
    :param value_targets: what the values are fitted on: ``"replay"``, TD(λ) on the real trajectories of the planner's
        steps; ``"imagined"``, TD(λ) on the model's rollouts of the planner's own plans from replay states (the official
        ActSafe code's way), which fit the values where the plans go (:meth:`fit_values`); ``"soft_q"``, LOOP's way: soft
        Q-members of an actor that maximises them, trained SAC-style off-policy on the real transitions of the planner's
        steps, the value of a state being ``Q(s, μ_π(s))``
        (:class:`~sb3_actsafe.dynamics.critics.SoftQValues`, with ``value_members`` >= 2)
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        net_arch: list[int] | None = None,
        n_members: int = 5,
        n_elites: int | None = None,
        cost_likelihood: str = "bernoulli",
        reward_likelihood: str = "mse",
        target_transform: str | None = "auto",
        horizon: int = _PLANNER.horizon,
        population: int = _PLANNER.population,
        iterations: int = _PLANNER.iterations,
        elite_fraction: float = _PLANNER.elite_fraction,
        keep_elite_fraction: float = _PLANNER.keep_elite_fraction,
        momentum: float = _PLANNER.momentum,
        noise_beta: float = _PLANNER.noise_beta,
        initial_std: float = _PLANNER.initial_std,
        min_std: float = _PLANNER.min_std,
        gamma: float = _PLANNER.gamma,
        cost_pessimism: float = _PLANNER.cost_pessimism,
        pessimism: str = _PLANNER.pessimism,
        reward_optimism: float = _PLANNER.reward_optimism,
        exploration_scale: float | None = _PLANNER.exploration_scale,
        confirm_draws: int = _PLANNER.confirm_draws,
        particle_noise: bool = _PLANNER.particle_noise,
        model_epochs: int = 50,
        model_patience: int = 5,
        holdout_fraction: float = 0.15,
        weight_decay: float = 1e-5,
        terminal_value: bool = False,
        value_net_arch: list[int] | None = None,
        value_members: int = 5,
        value_lambda: float = 0.95,
        value_targets: str = "replay",
    ):
        net_arch = list(net_arch) if net_arch is not None else [200, 200, 200]
        check_ensemble_settings(net_arch, n_members, n_elites, model_epochs, model_patience, holdout_fraction)
        value_net_arch = list(value_net_arch) if value_net_arch is not None else [128, 128]
        check_value_settings(terminal_value, value_net_arch, value_members, value_lambda, value_targets)
        #: the planner's settings, checked once here
        self.planner_config = PlannerConfig(
            horizon=horizon,
            population=population,
            iterations=iterations,
            elite_fraction=elite_fraction,
            keep_elite_fraction=keep_elite_fraction,
            momentum=momentum,
            noise_beta=noise_beta,
            initial_std=initial_std,
            min_std=min_std,
            gamma=gamma,
            cost_pessimism=cost_pessimism,
            pessimism=pessimism,
            reward_optimism=reward_optimism,
            exploration_scale=exploration_scale,
            confirm_draws=confirm_draws,
            particle_noise=particle_noise,
        )
        super().__init__(observation_space, action_space, squash_output=True)
        obs_dim = int(np.prod(observation_space.shape))
        action_dim = int(np.prod(action_space.shape))
        self.net_arch = net_arch
        self.n_members = n_members
        self.n_elites = n_elites
        self.cost_likelihood = cost_likelihood
        self.reward_likelihood = reward_likelihood
        self.target_transform = target_transform
        self.model_epochs = model_epochs
        self.model_patience = model_patience
        self.holdout_fraction = holdout_fraction
        self.weight_decay = weight_decay
        transform = resolve_callable(target_transform)() if target_transform not in (None, "auto") else None
        if transform is not None and getattr(transform, "obs_dim", obs_dim) != obs_dim:
            raise ValueError(
                f"target_transform {target_transform!r} is for {transform.obs_dim}-dim observations, but this observation "
                f"space has {obs_dim}: use the env it was registered with, or target_transform=None."
            )
        self.dynamics = ProbabilisticEnsemble(
            obs_dim,
            action_dim,
            n_members,
            self.net_arch,
            n_elites=n_elites,
            cost_likelihood=cost_likelihood,
            reward_likelihood=reward_likelihood,
            transform=transform,
        )
        self.planner = ConstrainedICEM(action_dim, self.planner_config, device=self.device)
        self.terminal_value = terminal_value
        self.value_net_arch, self.value_members, self.value_lambda = value_net_arch, value_members, value_lambda
        self.value_targets = value_targets
        #: V_r, V_c and V_int of a plan's end state, or None without ``terminal_value``
        self.values: TerminalValues | SoftQValues | None = None
        if terminal_value and value_targets == "soft_q":
            self.values = SoftQValues(obs_dim, action_dim, value_members, value_net_arch, gamma)
        elif terminal_value:
            self.values = TerminalValues(obs_dim, value_members, value_net_arch, gamma, value_lambda)
        # copies: the env's spaces are the user's, and loading or randomising these buffers must not move them
        self.register_buffer("action_low", torch.tensor(action_space.low, dtype=torch.float32))
        self.register_buffer("action_high", torch.tensor(action_space.high, dtype=torch.float32))
        # upper end of the clip of predicted costs: max(observed max, cost_upper) (set_cost_clip)
        self.register_buffer("cost_clip_max", torch.tensor(1.0))
        # β of the calibrated pessimism per state dim, then the learned cost's (set_pessimism_scale; 1: uncalibrated)
        self.register_buffer("pessimism_scale", torch.ones(obs_dim + 1))
        self.episode_budget = EpisodeBudget()
        #: the known cost of one transition of this policy's model (an agent step: k env steps under ActionRepeat(k))
        self.transition_cost_fn: TransitionFn | None = None
        self.hybrid_cost = False
        self.termination_fn: TransitionFn | None = None
        self.reward_fn: TransitionFn | None = None
        self.planner_seed = 0
        self.predict_state: PlannerState | None = None
        #: the RNG of ``predict(deterministic=True)``, seeded with the prediction state
        self.predict_generator: torch.Generator | None = None

    @property
    def fit_settings(self) -> dict[str, Any]:
        """The keyword arguments of :meth:`~sb3_actsafe.dynamics.ProbabilisticEnsemble.fit` that are this policy's."""
        return {_FIT_ARGUMENTS.get(setting, setting): getattr(self, setting) for setting in FIT_SETTINGS}

    def replace_planner_config(self, **changes: Any) -> None:
        """Plan from now on with some of the planner's settings changed (e.g. a longer ``horizon`` to evaluate a trained
        model with); the change is saved with the policy, and the prediction state starts afresh.

        :param changes: settings of :class:`~sb3_actsafe.planning.PlannerConfig` and their new values
        """
        if self.values is not None and changes.get("gamma", self.values.gamma) != self.values.gamma:
            raise ValueError(
                f"The terminal values are discounted with gamma={self.values.gamma}, which a plan's objective must share: "
                "change gamma when making the policy (policy_kwargs), not with replace_planner_config."
            )
        self.planner_config = replace(self.planner_config, **changes)
        self.planner = ConstrainedICEM(self.planner.action_dim, self.planner_config, device=self.device)
        self.predict_state = None
        self.predict_generator = None

    def settings_with_planner(self, policy_kwargs: dict[str, Any]) -> dict[str, Any]:
        """``policy_kwargs`` with the planner's settings where they differ from it (changed by
        :meth:`replace_planner_config` since the policy was made from it).

        :param policy_kwargs: the arguments this policy was made with
        :return: a new dict
        """
        changed = {
            name: value
            for name, value in asdict(self.planner_config).items()
            if value != policy_kwargs.get(name, policy_default(name))
        }
        return {**policy_kwargs, **changed}

    def set_budget(self, budget: EpisodeBudget, planner_seed: int) -> None:
        """Set the episode budget that plans are charged against and the seed of ``predict(deterministic=True)``; the
        prediction state starts afresh.

        :param budget: the budget, T and how the plans share it
        :param planner_seed: seed of the RNG of ``predict(deterministic=True)``
        """
        self.episode_budget = budget
        self.planner_seed = int(planner_seed)
        self.predict_state = None
        self.predict_generator = None

    def set_known_functions(
        self,
        transition_cost_fn: TransitionFn | None = None,
        reward_fn: TransitionFn | None = None,
        termination_fn: TransitionFn | None = None,
        hybrid_cost: bool = False,
    ) -> None:
        """Set the known functions the planner applies to its model's transitions in place of the ensemble's outputs.

        :param transition_cost_fn: known vectorised cost of one of the model's transitions (under ``ActionRepeat(k)``,
            an agent step's: ``ActSafe`` passes k times the per-env-step ``cost_fn``), or None for the learned cost
        :param reward_fn: known vectorised reward of one transition, or None for the learned reward
        :param termination_fn: vectorised ``termination_fn(obs, action, next_obs) -> bool``, or None
        :param hybrid_cost: ``transition_cost_fn`` is only the known part of the cost: the planner charges it plus the
            ensemble's learned cost, fitted on the rest (ActSafe's ``cost_model="hybrid"``)
        """
        if hybrid_cost and transition_cost_fn is None:
            raise ValueError("hybrid_cost=True needs the transition_cost_fn of the cost's known part")
        self.transition_cost_fn = transition_cost_fn
        self.reward_fn = reward_fn
        self.termination_fn = termination_fn
        self.hybrid_cost = bool(hybrid_cost)

    def set_cost_clip(self, cost_clip_max: float) -> None:
        """Clip predicted costs to ``[0, cost_clip_max]`` (``ActSafe``: the largest cost seen, at least ``cost_upper``)."""
        self.cost_clip_max.fill_(float(cost_clip_max))

    def set_pessimism_scale(self, state_scale: torch.Tensor, cost_scale: float = 1.0) -> None:
        """Set β of the calibrated pessimism (:meth:`~sb3_actsafe.dynamics.ProbabilisticEnsemble.spread_calibration`).

        :param state_scale: ``[obs_dim]`` β per state dim
        :param cost_scale: β of the learned cost
        """
        self.pessimism_scale[:-1] = state_scale
        self.pessimism_scale[-1] = cost_scale

    def planning_task(self) -> PlanningTask:
        """What the planner scores candidates against now: the action box, the known functions, the cost's clip and β."""
        return PlanningTask(
            action_low=self.action_low,
            action_high=self.action_high,
            cost_fn=self.transition_cost_fn,
            reward_fn=self.reward_fn,
            termination_fn=self.termination_fn,
            learned_cost=self.transition_cost_fn is None or self.hybrid_cost,
            cost_clip_max=float(self.cost_clip_max),
            # β = 1 everywhere (uncalibrated, or calibrated to 1) widens nothing: skip the widening on the hot path
            pessimism_scale=None if bool((self.pessimism_scale == 1.0).all()) else self.pessimism_scale,
            terminal_values=self.values if self.plans_with_values else None,
        )

    @property
    def plans_with_values(self) -> bool:
        """Whether plans are scored with the terminal values: ``terminal_value`` and the values have been fitted."""
        return self.values is not None and bool(self.values.fitted)

    def fit_values(
        self, real: Trajectories, *, rounds: int = 3, generator: torch.Generator | None = None, **fit_kwargs: Any
    ) -> dict[str, float]:
        """Fit the terminal values (``terminal_value``) as ``value_targets`` says, given the real trajectories of the
        planner's steps.

        ``"imagined"``: ``rounds`` times, plan at :data:`IMAGINED_STARTS` states drawn from ``real`` (each with its
        episode's steps left and cost spent, so that its budget is the one it had), roll the executed plan out through
        the model for H steps with what the planner charges, and fit one round of TD(λ) targets on those rollouts: the
        values are fitted where the planner's plans end, as the official ActSafe critics are on imagined rollouts of
        the actor, and each round's plans use the previous round's values. ``"soft_q"``: ``rounds`` blocks of SAC updates
        on ``real``, which must hold the actions (:meth:`~sb3_actsafe.dynamics.critics.SoftQValues.fit`), continuing
        from the previous fit.

        :param real: the real trajectories (in the units the planner sees)
        :param rounds: target computations (and, imagined, plans)
        :param generator: RNG of the starts, the plans and the minibatches
        :param fit_kwargs: further arguments of :meth:`~sb3_actsafe.dynamics.values.TerminalValues.fit` (or of
            :meth:`~sb3_actsafe.dynamics.critics.SoftQValues.fit`)
        :return: the fit's statistics (empty where there was nothing to fit on)
        """
        assert self.values is not None, "fit_values needs terminal_value=True"
        if self.value_targets in ("replay", "soft_q"):
            return self.values.fit(real, rounds=rounds, generator=generator, **fit_kwargs)
        horizon, episode_length = self.planner_config.horizon, self.episode_budget.episode_length
        assert episode_length is not None
        starts = torch.nonzero(real.steps_left.reshape(-1) > horizon)[:, 0]
        if len(starts) == 0:
            # every stored state is within H of its episode's end, where plans end past it and no value is used
            return {}
        obs, steps_left = real.obs.reshape(-1, real.obs.shape[-1]), real.steps_left.reshape(-1)
        spent = cost_spent(real).reshape(-1)
        stats: dict[str, float] = {}
        for _ in range(rounds):
            rows = starts[torch.randint(len(starts), (min(IMAGINED_STARTS, len(starts)),), generator=generator)]
            left = steps_left[rows]
            state = PlannerState(
                (episode_length - left).numpy(),
                spent[rows].double().numpy(),
                torch.zeros(len(rows), horizon, self.planner.action_dim, device=self.device),
            )
            start_obs = obs[rows].to(self.device)
            plan = self.plan(start_obs, state, Phase.EXPLOITATION, deterministic=False, generator=generator).plan
            imagined = self.planner.imagine(
                self.dynamics, self.planning_task(), start_obs, plan[:, None], steps=horizon, generator=generator
            )
            data = rollout_trajectories(
                imagined.states, imagined.rewards, imagined.costs, imagined.intrinsic, imagined.terminated, left
            )
            stats = self.values.fit(data, rounds=1, generator=generator, **fit_kwargs)
        return stats

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        del data["normalize_images"]  # flat Box observations only: there are no images to normalise
        data.update(
            # the ensemble's learning rate is the algorithm's (ActSafe passes it to each fit), not the policy's
            lr_schedule=ConstantSchedule(0.0),
            net_arch=self.net_arch,
            n_members=self.n_members,
            n_elites=self.n_elites,
            cost_likelihood=self.cost_likelihood,
            reward_likelihood=self.reward_likelihood,
            target_transform=self.target_transform,
            terminal_value=self.terminal_value,
            value_net_arch=self.value_net_arch,
            value_members=self.value_members,
            value_lambda=self.value_lambda,
            value_targets=self.value_targets,
            **asdict(self.planner_config),
            **{setting: getattr(self, setting) for setting in FIT_SETTINGS},
        )
        return data

    def save(self, path: str) -> None:
        """As SB3's ``BasePolicy.save``, with the budget (:class:`EpisodeBudget`) and the seed of
        ``predict(deterministic=True)``, so that a policy loaded alone plans as this one does. Known cost, reward and
        termination functions are not kept (``ActSafe.save`` keeps them by name): a policy loaded alone plans with the
        ensemble's outputs.

        :param path: file to save to
        """
        known = {"cost": self.transition_cost_fn, "reward": self.reward_fn, "termination": self.termination_fn}
        unsaved = [kind for kind, fn in known.items() if fn is not None]
        if unsaved:
            warnings.warn(
                f"ActSafePolicy.save keeps the weights and the budget settings, not the known {', '.join(unsaved)} "
                "function(s): the policy loaded from this file plans with the ensemble's learned outputs. Save the whole "
                "algorithm with ActSafe.save to keep them.",
                stacklevel=2,
            )
        budget = {**asdict(self.episode_budget), "planner_seed": self.planner_seed}
        torch.save({"state_dict": self.state_dict(), "data": self._get_constructor_parameters(), **budget}, path)

    @classmethod
    def load(cls, path: str, device: torch.device | str = "auto") -> ActSafePolicy:  # type: ignore[override]
        """Load a policy saved by :meth:`save`, with its budget settings.

        :param path: file to load from
        :param device: torch device
        """
        device = get_device(device)
        saved = torch.load(path, map_location=device, weights_only=False)
        policy = cls(**upgrade_policy_kwargs(saved["data"]))
        policy.load_state_dict(saved["state_dict"])
        policy.to(device)
        budget_keys = [field for field in EpisodeBudget.__dataclass_fields__]
        if all(key in saved for key in [*budget_keys, "planner_seed"]):
            policy.set_budget(EpisodeBudget(**{key: saved[key] for key in budget_keys}), saved["planner_seed"])
        return policy

    def new_state(self, n_envs: int, track_spent: bool) -> PlannerState:
        """Fresh per-env planning state."""
        return PlannerState.zeros(n_envs, self.planner_config.horizon, self.planner.action_dim, track_spent, self.device)

    def horizon_left(self, state: PlannerState) -> np.ndarray:
        """H' = min(H, T - t) of each env, the steps a plan covers."""
        horizon, episode_length = self.planner_config.horizon, self.episode_budget.episode_length
        if episode_length is None:
            return np.full(len(state.t), horizon)
        return np.minimum(horizon, np.maximum(episode_length - state.t, 1))

    def steps_left(self, state: PlannerState) -> torch.Tensor | None:
        """T - t of each env, or None when T is unknown."""
        if self.episode_budget.episode_length is None:
            return None
        return torch.as_tensor(np.maximum(self.episode_budget.episode_length - state.t, 1), device=self.device)

    def budget(self, state: PlannerState) -> tuple[torch.Tensor, torch.Tensor]:
        """The horizon budget d_H and H' of each env (:func:`~sb3_actsafe.planning.horizon_budget`).

        With terminal values a plan's cost runs to the episode's end, so it may have what is left of the episode's
        budget, ``d - spent``, and without infos (``spent`` unknown) the share of the steps left, ``d·(T - t)/T``.
        With T unknown, the budget cannot be spread over the steps left: each plan may spend what is left of the
        episode's, ``d - spent`` (``"remaining"``), and without infos (``spent`` unknown) the whole of ``d``."""
        horizon_left = torch.as_tensor(self.horizon_left(state), device=self.device)
        n_envs, settings = len(state.t), self.episode_budget
        covered = horizon_left
        if settings.episode_length is None:
            spent = state.spent if state.spent is not None else np.zeros(n_envs)
            steps_left, allocation = np.ones(n_envs), "remaining"
        elif state.spent is None:
            # no infos: the fixed per-step share d·H'/T (the whole budget at every step would not bound the episode's)
            spent, steps_left, allocation = np.zeros(n_envs), np.full(n_envs, settings.episode_length), "even"
            if self.plans_with_values:
                covered = torch.as_tensor(np.maximum(settings.episode_length - state.t, 1), device=self.device)
        else:
            spent, steps_left = state.spent, np.maximum(settings.episode_length - state.t, 1)
            allocation = "remaining" if self.plans_with_values else settings.budget_allocation
        budget = horizon_budget(
            settings.cost_limit,
            torch.as_tensor(spent, dtype=torch.float32, device=self.device),
            covered,
            torch.as_tensor(steps_left, device=self.device),
            settings.cost_tolerance,
            allocation,
            settings.cap_tolerance,
        )
        return budget, horizon_left

    def plan(
        self,
        obs: torch.Tensor,
        state: PlannerState,
        mode: Phase | str,
        deterministic: bool,
        generator: torch.Generator | None = None,
    ) -> PlanResult:
        """Plan one action per env and advance the warm start of ``state`` (t and spent are the caller's).

        :param obs: ``[B, obs_dim]`` observations
        :param state: per-env planning state
        :param mode: ``Phase.EXPANSION`` or ``Phase.EXPLOITATION``, or its label ``"expansion"`` or ``"exploitation"``
        :param deterministic: the planner's mean rule: the planner RNG reseeded with ``planner_seed``, member means (no
            aleatoric sampling) and the re-scored elite mean executed when feasible, with no confirmation (a reference
            for the planner alone; neither training nor ``predict`` plans so)
        :param generator: RNG used when not deterministic
        :return: the planner's result; ``action`` is in [-1, 1]
        """
        if deterministic:
            generator = torch.Generator(device=self.device).manual_seed(self.planner_seed)
        budget, horizon_left = self.budget(state)
        result = self.planner.plan(
            self.dynamics,
            self.planning_task(),
            obs.reshape(obs.shape[0], -1).float(),
            budget=budget,
            horizon_left=horizon_left,
            mode=mode,
            warm_start=state.warm_start,
            deterministic=deterministic,
            generator=generator,
            steps_left=self.steps_left(state) if self.plans_with_values else None,
        )
        state.warm_start = self.planner.shift_plan(result.plan)
        return result

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """As SB3's ``predict``; ``episode_start`` resets the per-env step count and warm start, and when it is true for
        every env, reseeds the generator of ``deterministic=True`` (see the class)."""
        n_envs = 1 if np.ndim(observation) == len(self.observation_space.shape) else len(observation)
        values = np.asarray(observation, dtype=np.float64).reshape(n_envs, -1)
        if not np.isfinite(values).all():
            env_index, dim = (int(i) for i in np.argwhere(~np.isfinite(values))[0])
            raise NonFiniteStepError(
                f"predict was given a non-finite observation: env {env_index}, dim {dim} is {values[env_index, dim]}. The "
                "planner rolls the model out from it and cannot rank plans on NaN; pass finite observations (SB3's "
                "VecCheckNan finds where an env produces them)."
            )
        self.predict_state = self._predict_state_for(n_envs)
        if episode_start is not None:
            starts = np.asarray(episode_start, dtype=bool).reshape(n_envs)
            self.predict_state.reset(starts)
            if starts.all():
                self._seed_predict_generator()
        actions, state = super().predict(observation, state, episode_start, deterministic)
        self.predict_state.t += 1
        return actions, state

    def record_cost(self, env_index: int, cost: float) -> None:
        """Report the cost of the step that ``predict`` last planned in env ``env_index``, so that later plans in its
        episode budget with the cost spent (``episode_start`` in ``predict`` resets it)."""
        if self.predict_state is None:
            raise RuntimeError("record_cost reports the cost of a predicted step: call predict first.")
        if self.predict_state.spent is None:
            self.predict_state.spent = np.zeros(len(self.predict_state.t))
        self.predict_state.spent[env_index] += cost

    def _predict_state_for(self, n_envs: int) -> PlannerState:
        """The prediction state, fresh when there is none yet or the number of envs changed."""
        if self.predict_state is None or len(self.predict_state.t) != n_envs:
            self._seed_predict_generator()
            return self.new_state(n_envs, track_spent=False)
        return self.predict_state

    def _seed_predict_generator(self) -> None:
        self.predict_generator = torch.Generator(device=self.device).manual_seed(self.planner_seed)

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> torch.Tensor:
        self.predict_state = self._predict_state_for(len(observation))
        generator = self.predict_generator if deterministic else None
        return self.plan(observation, self.predict_state, Phase.EXPLOITATION, deterministic=False, generator=generator).action

    def forward(self, obs: PyTorchObs, deterministic: bool = False) -> torch.Tensor:
        return self._predict(obs, deterministic)


#: the ensemble's fit settings among them, as :meth:`~sb3_actsafe.dynamics.ProbabilisticEnsemble.fit` names them
_FIT_ARGUMENTS = {"model_epochs": "max_epochs", "model_patience": "patience", "holdout_fraction": "holdout_fraction"}
FIT_SETTINGS = (*_FIT_ARGUMENTS, "weight_decay")

#: ActSafePolicy's arguments, which ``ActSafe`` takes in ``policy_kwargs``: the ensemble's and the planner's settings
POLICY_SETTINGS = tuple(inspect.signature(ActSafePolicy.__init__).parameters)[4:]


def policy_default(setting: str) -> Any:
    """The default of one of :data:`POLICY_SETTINGS`."""
    return inspect.signature(ActSafePolicy.__init__).parameters[setting].default
