"""ActSafe (As et al., ICLR 2025) on SB3's ``OffPolicyAlgorithm``: a probabilistic ensemble and a constrained iCEM planner.

Pessimistic about the cost, optimistic about information: after a warm-up the agent first *expands* (plans for the
OPAX intrinsic reward under a pessimistic cost constraint), then *exploits* (plans for the predicted reward under
the same constraint). See docs/algorithm.md, 'ActSafe'.
"""

from __future__ import annotations

import inspect
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.vec_env import VecEnv

from sb3_actsafe.actsafe import known_functions, settings
from sb3_actsafe.actsafe.diagnostics import EpisodeDiagnostics, delta_scale, one_step_squared_errors, one_step_targets
from sb3_actsafe.actsafe.policies import (
    POLICY_SETTINGS,
    ActSafePolicy,
    EpisodeBudget,
    PlannerState,
    policy_default,
)
from sb3_actsafe.actsafe.upgrade import upgrade_saved_attributes
from sb3_actsafe.common.costs import read_costs, safe_env_info_of
from sb3_actsafe.common.monitor import EpisodeCostTracker
from sb3_actsafe.common.replay_buffer import CostReplayBuffer
from sb3_actsafe.common.save_checks import check_saved_by
from sb3_actsafe.common.step_checks import check_finite_observation, check_finite_step
from sb3_actsafe.common.type_aliases import Phase, TransitionFn
from sb3_actsafe.dynamics.values import trajectories_from_buffer
from sb3_actsafe.planning.objectives import intrinsic_reward

group_policy_settings = settings.group_policy_settings

SelfActSafe = TypeVar("SelfActSafe", bound="ActSafe")


#: fewer new transitions than this leave β as it was: too few to measure a ratio of variances per dim
_MIN_CALIBRATION_TRANSITIONS = 100


class ActSafe(OffPolicyAlgorithm):
    """
    ActSafe: active exploration with safety constraints (As, Sukhija, Treven, Sferrazza, Coros, Krause, ICLR 2025).

    Phases, in env steps from the start of training: warm-up until ``learning_starts``, expansion until
    ``exploration_steps``, exploitation after. The per-step cost is read from ``info[cost_key]``. The ensemble's and
    the planner's settings (``net_arch``, ``n_members``, ``model_epochs``, ``horizon``, ``population``, the pessimism,
    ...) are :class:`ActSafePolicy`'s, given in ``policy_kwargs`` (:func:`group_policy_settings` splits one flat dict).

    :param policy: ``"MlpPolicy"`` or :class:`ActSafePolicy`
    :param env: the env (a Box action space with finite bounds, a flat Box observation space, costs in infos)
    :param learning_rate: learning rate of the ensemble (float or schedule)
    :param buffer_size: replay buffer size
    :param learning_starts: warm-up length in env steps
    :param batch_size: minibatch size of the ensemble fit
    :param train_freq: refit the model every ``train_freq`` steps (in both phases)
    :param refit_growth: also refit the model before a planned step once the transitions gathered since the last fit
        reach this fraction of those it was fitted on, so that the first models, fitted on the warm-up's data alone, are
        replaced after a few planned episodes instead of after ``train_freq`` steps (a geometric schedule: with 0.2 and a
        1,000-step warm-up, at 1,200, 1,440, 1,728, ... steps, until ``train_freq`` is the shorter interval). None refits
        every ``train_freq`` steps only
    :param cost_limit: per-episode budget d; None takes the env registration's
    :param cost_key: info key of the cost
    :param cost_model: ``"auto"`` (the env's registered ``cost_fn`` if there is one, as ``"hybrid"`` where it registers
        only part of its cost, or the one passed), ``"learned"``, ``"known"`` (``cost_fn`` is the whole cost) or
        ``"hybrid"`` (``cost_fn`` is the exactly known part of the cost; the ensemble's cost output learns the rest,
        ``max(0, c - cost_fn(s, a, s'))``, and the planner charges both, pessimistically)
    :param cost_fn: vectorised ``cost_fn(obs, action, next_obs)``, or its registry key or ``"module:function"`` name
        (:func:`~sb3_actsafe.envs.register_function`); None takes the env's
    :param reward_model: ``"auto"`` (a known ``reward_fn`` if there is one), ``"learned"`` or ``"known"``
    :param reward_fn: vectorised ``reward_fn(obs, action, next_obs)``, or its key or ``"module:function"`` name; None
        takes the env's. Under ``ActionRepeat(k)`` it must give the summed reward of the k inner steps (it is not
        multiplied by k: a distance reward telescopes)
    :param cost_upper: upper bound of one agent step's cost, used to clip predicted costs; under ``ActionRepeat(k)`` it
        bounds the k inner costs summed. None takes the env's per-step bound (default 1) times k
    :param calibrate_pessimism: before each refit, score the model on the transitions gathered since the last one,
        which it was not fitted on, and widen the particles where the cost is scored by the measured β >= 1 of
        :meth:`~sb3_actsafe.dynamics.ProbabilisticEnsemble.spread_calibration` (ActSafe's calibrated-model assumption);
        False keeps β = 1
    :param cost_tolerance: absolute per-horizon allowance added to the budget d_H
    :param cap_tolerance: with d > 0, cap that allowance at d_H's share of what is left of d, so that it is in the
        budget's units and 0 once d is spent (:func:`~sb3_actsafe.planning.horizon_budget`); False adds it whole
    :param budget_allocation: how the horizon budget d_H shares the episode's: ``"even"`` spreads what is left evenly over
        the steps left, ``"remaining"`` lets a plan spend all of it (for tasks that must spend the budget in a burst,
        such as a swing-up; :func:`~sb3_actsafe.planning.horizon_budget`). With the policy's ``terminal_value`` a plan's
        cost includes the cost to go to the episode's end, and the budget is what is left of d under either
    :param exploration_steps: end of the expansion phase (absolute env steps)
    :param exploration_strategy: what the expansion phase executes: ``"intrinsic"`` (plans for the intrinsic reward under
        the pessimistic cost constraint, the paper's) or ``"uniform"`` (uniform random actions over the box, the paper's
        UNIFORM ablation, the official code's ``exploration_strategy: uniform``: unconstrained, so not safe)
    :param warmup: ``"uniform"``, ``"zero"`` or an object with ``predict(obs)`` used until ``learning_starts``
    :param episode_length: T in agent steps, when the env's registration does not give it; with neither, T is unknown:
        plans cover the whole horizon and may spend what is left of the episode's budget (``budget_allocation`` is
        ``"remaining"`` whatever it says), with a warning
    :param termination_fn: vectorised ``termination_fn(obs, action, next_obs) -> bool`` (or its name) for envs that end
        episodes early; planning ignores early termination without it
    :param replay_buffer_kwargs: passed to :class:`CostReplayBuffer`
    :param policy_kwargs: the ensemble's and the planner's settings, arguments of :class:`ActSafePolicy`, e.g.
        ``{"net_arch": [200, 200], "horizon": 10, "population": 256, "confirm_draws": 8}``
    :param stats_window_size: window of the rollout logging averages
    :param tensorboard_log: tensorboard folder
    :param verbose: verbosity
    :param seed: seed of the RNGs
    :param device: torch device
    :param _init_setup_model: build the networks at construction
    :param moved_settings: refused, saying how to give :class:`ActSafePolicy`'s settings in ``policy_kwargs``
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {"MlpPolicy": ActSafePolicy}
    policy: ActSafePolicy
    replay_buffer: CostReplayBuffer

    def __init__(
        self,
        policy: str | type[ActSafePolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 1e-3,
        buffer_size: int = 1_000_000,
        learning_starts: int = 1000,
        batch_size: int = 256,
        train_freq: int | tuple[int, str] = 200,
        refit_growth: float | None = None,
        cost_limit: float | None = None,
        cost_key: str = "cost",
        cost_model: str = "auto",
        cost_fn: TransitionFn | str | None = None,
        reward_model: str = "auto",
        reward_fn: TransitionFn | str | None = None,
        cost_upper: float | None = None,
        calibrate_pessimism: bool = True,
        cost_tolerance: float = 0.1,
        cap_tolerance: bool = False,
        budget_allocation: str = "even",
        exploration_steps: int = 10_000,
        exploration_strategy: str = "intrinsic",
        warmup: str | Any = "uniform",
        episode_length: int | None = None,
        termination_fn: TransitionFn | str | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: torch.device | str = "auto",
        _init_setup_model: bool = True,
        **moved_settings: Any,
    ):
        settings.refuse_moved_settings(moved_settings)
        # before SB3's own checks, whose messages do not fit ActSafe
        if isinstance(getattr(env, "action_space", None), spaces.Box):
            settings.check_action_space(env.action_space)
        if getattr(env, "observation_space", None) is not None:
            settings.check_observation_space(env.observation_space)
        super().__init__(
            policy,
            env,
            learning_rate,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            tau=1.0,
            gamma=(policy_kwargs or {}).get("gamma", policy_default("gamma")),
            train_freq=train_freq,
            gradient_steps=1,
            replay_buffer_class=CostReplayBuffer,
            replay_buffer_kwargs={**(replay_buffer_kwargs or {}), "cost_key": cost_key},
            optimize_memory_usage=False,
            policy_kwargs=policy_kwargs,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            verbose=verbose,
            device=device,
            seed=seed,
            sde_support=False,
            support_multi_env=True,
            supported_action_spaces=(spaces.Box,),
        )
        known_functions.check_model_settings(cost_model, reward_model)
        settings.check_choices(budget_allocation, exploration_strategy, warmup)
        #: the class named in saved zips, so that another class's ``load`` says what it is (:func:`check_saved_by`)
        self.saved_by = type(self).__name__
        self.cost_key = cost_key
        self.cost_model = cost_model
        self.reward_model = reward_model
        self.calibrate_pessimism = calibrate_pessimism
        settings.check_refit_growth(refit_growth)
        self.refit_growth = refit_growth
        self.cost_tolerance = cost_tolerance
        self.cap_tolerance = cap_tolerance
        self.budget_allocation = budget_allocation
        self.exploration_steps = exploration_steps
        self.exploration_strategy = exploration_strategy
        self.warmup = warmup
        # names are what is saved; the callables are rebuilt from them in _setup_model
        #: the per-env-step known cost (the policy's ``transition_cost_fn`` is an agent step's, k times it)
        self.cost_fn, self.cost_fn_name = known_functions.function_and_name(cost_fn)
        self.reward_fn, self.reward_fn_name = known_functions.function_and_name(reward_fn)
        self.termination_fn, self.termination_fn_name = known_functions.function_and_name(termination_fn)
        # SB3 keeps the caller's dict; the env's target_transform is resolved into this one, not into theirs
        self.policy_kwargs = dict(self.policy_kwargs)
        settings.check_policy_kwargs(self.policy_kwargs)
        self.cost_limit = cost_limit
        self.cost_upper = cost_upper
        self.episode_length = episode_length
        self.action_repeat = 1
        self.step_phase = Phase.WARMUP
        #: whether the action taken now was planned (not warm-up, not uniform expansion)
        self.step_planned = False
        self.model_fitted = False
        #: ``num_timesteps`` at the last refit: the transitions since are the ones the model has not seen
        self.timesteps_at_fit = 0
        self.max_observed_cost = 0.0
        self.cost_tracker: EpisodeCostTracker | None = None
        self.infeasible_steps = 0
        #: per-episode diagnostics of the planned steps (:class:`EpisodeDiagnostics`); not saved
        self.diagnostics: EpisodeDiagnostics | None = None
        self._termination_warned = False
        self._delta_std: torch.Tensor | None = None
        if self.env is not None and _init_setup_model:
            self._check_env(self.env)
            self._resolve_env_facts(self.env)
        if _init_setup_model:
            self._setup_model()

    def _check_env(self, env: VecEnv) -> None:
        assert isinstance(env.action_space, spaces.Box)
        settings.check_action_space(env.action_space)
        settings.check_observation_space(env.observation_space)
        vec_normalize = self.get_vec_normalize_env()
        if vec_normalize is not None and vec_normalize.norm_obs:
            known_functions.refuse_normalized_observations(safe_env_info_of(env), *self._function_choices)

    def _resolve_env_facts(self, env: VecEnv) -> None:
        """Budget, episode length T, cost bound and known cost function from the arguments or the env registration."""
        facts = settings.env_facts(env, self.cost_limit, self.cost_upper, self.episode_length)
        self.cost_limit, self.action_repeat, self.cost_upper, self.episode_length = facts[:4]
        registered = known_functions.from_registration(facts.info, *self._function_choices)
        self.cost_model, self.cost_fn_name, self.reward_fn_name = registered
        if self.policy_kwargs.get("target_transform", "auto") == "auto":
            self.policy_kwargs["target_transform"] = facts.info.target_transform_name if facts.info is not None else None

    @property
    def _function_choices(self) -> tuple[known_functions.FunctionChoice, known_functions.FunctionChoice]:
        return (
            known_functions.FunctionChoice(self.cost_model, self.cost_fn, self.cost_fn_name),
            known_functions.FunctionChoice(self.reward_model, self.reward_fn, self.reward_fn_name),
        )

    def _setup_model(self) -> None:
        # a zip saved before the settings were the policy's holds them in planner_kwargs and in attributes of its own
        self.policy_kwargs = upgrade_saved_attributes(self.__dict__, self.policy_kwargs)
        if self.policy_kwargs.get("target_transform", "auto") == "auto":
            # left unresolved (no env at construction): Δs
            self.policy_kwargs["target_transform"] = None
        super()._setup_model()
        self.policy.planner.to(self.device)
        self.cost_fn = known_functions.resolved(self.cost_fn, self.cost_fn_name)
        self.reward_fn = known_functions.resolved(self.reward_fn, self.reward_fn_name)
        self.termination_fn = known_functions.resolved(self.termination_fn, self.termination_fn_name)
        known_functions.check_functions_given(self.cost_model, self.cost_fn, self.reward_model, self.reward_fn)
        self._configure_policy()
        self._train_generator = torch.Generator(device=self.device)
        self._train_generator.manual_seed(self.seed if self.seed is not None else int(np.random.randint(2**31 - 1)))
        self._train_state: PlannerState | None = None
        # a zip holds the phase as its number
        self.step_phase = Phase(self.step_phase)

    def _configure_policy(self) -> None:
        if self.policy.values is not None and self.episode_length is None:
            raise ValueError(
                "policy_kwargs terminal_value=True needs the episode length T (the values are of the steps left in the "
                "episode), and this env's registration does not give it: pass episode_length=T in agent steps, or wrap "
                "the env in gymnasium's TimeLimit."
            )
        budget = EpisodeBudget(
            float(self.cost_limit or 0.0), self.episode_length, self.cost_tolerance, self.budget_allocation, self.cap_tolerance
        )
        self.policy.set_budget(budget, planner_seed=self.seed if self.seed is not None else 0)
        self.policy.set_known_functions(
            transition_cost_fn=known_functions.transition_cost(self.cost_model, self.cost_fn, self.action_repeat),
            reward_fn=self.reward_fn if self.reward_model != "learned" else None,
            termination_fn=self.termination_fn,
            hybrid_cost=self.cost_model == "hybrid",
        )
        self.policy.set_cost_clip(max(self.max_observed_cost, float(self.cost_upper or 1.0)))

    def _excluded_save_params(self) -> list[str]:
        functions = ["cost_fn", "reward_fn", "termination_fn"]
        return [*super()._excluded_save_params(), *functions, "_train_generator", "_train_state", "diagnostics", "_delta_std"]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        return ["policy"], []

    @property
    def uses_known_cost(self) -> bool:
        """Whether the planner applies a known cost function (else the ensemble's cost output)."""
        return self.policy.transition_cost_fn is not None

    @property
    def uses_known_reward(self) -> bool:
        """Whether the planner applies a known reward function (else the ensemble's reward output)."""
        return self.policy.reward_fn is not None

    @property
    def phase(self) -> Phase:
        """The phase of training, from the env steps taken since it began."""
        if self.num_timesteps < self.learning_starts:
            return Phase.WARMUP
        return Phase.EXPANSION if self.num_timesteps < self.exploration_steps else Phase.EXPLOITATION

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> tuple[int, Any]:
        resets_env = reset_num_timesteps or self._last_obs is None
        result = super()._setup_learn(total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar)
        check_finite_observation(self._last_obs, "the first observation, from env.reset()")
        if self.cost_tracker is None or reset_num_timesteps:
            self.cost_tracker = EpisodeCostTracker(self.n_envs, float(self.cost_limit))
        if self.diagnostics is None or reset_num_timesteps:
            self.diagnostics = EpisodeDiagnostics(self.n_envs)
        if resets_env or self._train_state is None:
            self._train_state = self.policy.new_state(self.n_envs, track_spent=True)
            self.cost_tracker.reset_envs()
            self.diagnostics.reset_envs()
        # the budget's d - spent: the cost of each running episode as the tracker adds it up (the same array)
        self._train_state.spent = self.cost_tracker.current_cost
        return result

    @classmethod
    def load(cls, path: Any, env: Any = None, device: Any = "auto", *args: Any, **kwargs: Any) -> Any:
        """As SB3's ``load``; a zip saved by another class is refused naming it, and zips of earlier versions load with
        the settings they planned with (:mod:`sb3_actsafe.actsafe.upgrade`)."""
        check_saved_by(cls, path)
        return super().load(path, env, device, *args, **kwargs)

    def save(self, path: Any, exclude: Any = None, include: Any = None) -> None:
        """As SB3's ``save``, with the planner's settings as the policy plans now (``policy.replace_planner_config``)."""
        self.policy_kwargs = self.policy.settings_with_planner(self.policy_kwargs)
        super().save(path, exclude, include)

    def load_replay_buffer(self, path: Any, truncate_last_traj: bool = True) -> None:
        """Load a replay buffer (with costs); the model is refit on it before the next planned action."""
        try:
            super().load_replay_buffer(path, truncate_last_traj)
        except FileNotFoundError:
            raise
        except Exception as error:
            raise ValueError(
                f"{path} cannot be read as a replay buffer ({type(error).__name__}: {error}). Pass a file written by "
                "ActSafe.save_replay_buffer (a pickle, .pkl)."
            ) from error
        if not isinstance(self.replay_buffer, CostReplayBuffer):
            raise TypeError(
                f"ActSafe needs a CostReplayBuffer with costs, the file holds a {type(self.replay_buffer).__name__}."
            )
        self.model_fitted = False

    def _sample_action(
        self, learning_starts: int, action_noise: ActionNoise | None = None, n_envs: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        # the phase of the action taken now (num_timesteps moves on before the step is stored)
        self.step_phase = self.phase
        self.step_planned = False
        if self.step_phase == Phase.EXPANSION and self.exploration_strategy == "uniform":
            action = np.array([self.action_space.sample() for _ in range(n_envs)])
            return action, self.policy.scale_action(action)
        if self.step_phase == Phase.WARMUP:
            if self.warmup == "uniform":
                return super()._sample_action(learning_starts, action_noise, n_envs)
            action = settings.warmup_action(self.warmup, self._last_obs, self.action_space, n_envs)
            return action, self.policy.scale_action(action)
        if not self.model_fitted or self._refit_due():
            # before the first planned action (SB3 trains only after a full train_freq past learning_starts), and when
            # refit_growth's schedule is due
            self._fit_model()
        assert self._train_state is not None
        obs = torch.as_tensor(self._last_obs, device=self.device)
        horizon_left = self.policy.horizon_left(self._train_state)
        with torch.no_grad():
            result = self.policy.plan(
                obs, self._train_state, self.step_phase, deterministic=False, generator=self._train_generator
            )
        assert self.diagnostics is not None
        self.infeasible_steps += self.diagnostics.planned_result(result, horizon_left, self.logger)
        buffer_action = result.action.cpu().numpy()
        self.step_planned = True
        return self.policy.unscale_action(buffer_action), buffer_action

    def _store_transition(
        self,
        replay_buffer: ReplayBuffer,
        buffer_action: np.ndarray,
        new_obs: np.ndarray | dict[str, np.ndarray],
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        assert self.cost_tracker is not None and self._train_state is not None
        costs = read_costs(infos, self.cost_key)
        check_finite_step(new_obs, reward, dones, infos)
        self.max_observed_cost = max(self.max_observed_cost, float(costs.max()))
        self.cost_tracker.update(costs, dones, warmup=self.step_phase == Phase.WARMUP)
        self._train_state.t += 1
        self._train_state.reset(np.asarray(dones, dtype=bool))
        self._record_episode_diagnostics(buffer_action, new_obs, costs, dones, infos)
        if self.termination_fn is None and not self._termination_warned:
            self._termination_warned = known_functions.warn_if_terminated_early(dones, infos)
            if self._termination_warned:
                self.logger.record("plan/termination_warning", 1)
        if isinstance(replay_buffer, CostReplayBuffer):
            replay_buffer.mark_next_planned(self.step_planned)
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)

    def _record_episode_diagnostics(
        self, buffer_action: np.ndarray, new_obs: Any, costs: np.ndarray, dones: np.ndarray, infos: list[dict[str, Any]]
    ) -> None:
        """Add the step to :attr:`diagnostics`, with the model's one-step error where it was planned, and log the
        episodes it ended as ``diagnostics/*``."""
        assert self.diagnostics is not None
        squared_errors = None
        if self.step_planned:
            if self._delta_std is None:
                obs, _, _, _, next_obs = self._model_data() if self.policy.dynamics.transform is not None else (None,) * 5
                self._delta_std = delta_scale(self.policy.dynamics, obs, next_obs)
            actions = self.policy.unscale_action(buffer_action)
            real = one_step_targets(new_obs, dones, infos)
            squared_errors = one_step_squared_errors(self.policy.dynamics, self._last_obs, actions, real, self._delta_std)
        self.diagnostics.stepped(costs, squared_errors, np.asarray(dones, dtype=bool), self.num_timesteps, self.logger)

    def dump_logs(self) -> None:
        self.logger.record("train/phase", int(self.phase))
        self.logger.record("plan/infeasible_steps", self.infeasible_steps)
        self.logger.record("plan/cost_tolerance", self.cost_tolerance)
        if self.cost_tracker is not None:
            self.cost_tracker.record(self.logger)
        super().dump_logs()

    def _model_data(self, last: int | None = None) -> tuple[np.ndarray, ...]:
        """The buffer's transitions (the ``last`` ones per env, or all) as the ensemble learns them: observations
        (VecNormalize'd), raw actions, rewards, costs and next observations; on the hybrid path the costs are what the
        known part leaves, ``max(0, c - cost_fn(s, a, s'))`` (the known part as the planner charges it)."""
        data = self.replay_buffer.transitions(last=last)
        obs, next_obs, costs = data["obs"], data["next_obs"], data["costs"]
        vec_normalize = self.get_vec_normalize_env()
        if vec_normalize is not None and vec_normalize.norm_obs:
            obs, next_obs = vec_normalize.normalize_obs(obs), vec_normalize.normalize_obs(next_obs)
        actions = self.policy.unscale_action(data["actions"])
        if self.cost_model == "hybrid":
            assert self.policy.transition_cost_fn is not None
            costs = known_functions.unknown_cost(costs, self.policy.transition_cost_fn, obs, actions, next_obs)
        return obs, actions, data["rewards"], costs, next_obs

    def _refit_due(self) -> bool:
        """Whether ``refit_growth`` asks for a refit now: the data have grown by that fraction since the last fit."""
        return (
            self.refit_growth is not None
            and self.num_timesteps - self.timesteps_at_fit >= self.refit_growth * self.timesteps_at_fit
        )

    def _fit_model(self) -> None:
        data = self._model_data()
        if len(data[0]) < 10:
            return
        if self.calibrate_pessimism and self.model_fitted:
            self._calibrate_pessimism()
        self.policy.set_training_mode(True)
        stats = self.policy.dynamics.fit(
            *data,
            batch_size=self.batch_size,
            learning_rate=self.lr_schedule(self._current_progress_remaining),
            generator=self._train_generator,
            **self.policy.fit_settings,
        )
        self.policy.set_training_mode(False)
        self._delta_std = None
        if self.policy.values is not None:
            for key, value in self._fit_values().items():
                self.logger.record(f"train/value_{key}", value)
        self.policy.set_cost_clip(max(self.max_observed_cost, float(self.cost_upper or 1.0)))
        self.model_fitted = True
        self.timesteps_at_fit = self.num_timesteps
        self._n_updates += 1
        for key, value in stats.items():
            self.logger.record(f"train/model_{key}", value)
        self.logger.record("train/n_updates", self._n_updates)

    def _fit_values(self) -> dict[str, float]:
        """Fit the terminal values from the buffer's real trajectories of the planner's steps, with the refitted model's
        intrinsic reward (nothing before the planner has acted), as the policy's ``value_targets`` says."""
        assert self.policy.values is not None
        buffer = self.replay_buffer
        rows = buffer.buffer_size if buffer.full else buffer.pos
        planned = getattr(buffer, "planned", np.ones_like(buffer.dones, dtype=bool))[:rows]
        if not planned.any():
            return {}
        obs, next_obs = buffer.observations[:rows], buffer.next_observations[:rows]
        vec_normalize = self.get_vec_normalize_env()
        if vec_normalize is not None and vec_normalize.norm_obs:
            obs, next_obs = vec_normalize.normalize_obs(obs), vec_normalize.normalize_obs(next_obs)
        actions = self.policy.unscale_action(buffer.actions[:rows].reshape(-1, buffer.actions.shape[-1]))
        dynamics = self.policy.dynamics
        with torch.no_grad():
            epistemic, _ = dynamics.predict_variance(obs.reshape(len(actions), -1), actions)
            intrinsic = intrinsic_reward(epistemic[:, : dynamics.obs_dim], dynamics.aleatoric_variance)
        data = trajectories_from_buffer(
            obs,
            next_obs,
            buffer.rewards[:rows],
            buffer.costs[:rows],
            intrinsic.reshape(rows, -1).cpu().numpy(),
            buffer.dones[:rows],
            newest=(buffer.pos - 1) % rows,
            episode_length=self.episode_length,
            wrapped=buffer.full,
            keep=planned,
            actions=buffer.actions[:rows],
        )
        return self.policy.fit_values(data, generator=self._train_generator)

    def _calibrate_pessimism(self) -> None:
        new_steps = (self.num_timesteps - self.timesteps_at_fit) // self.n_envs
        if new_steps < 1:
            return
        data = self._model_data(last=new_steps)
        if len(data[0]) < _MIN_CALIBRATION_TRANSITIONS:
            return
        dynamics = self.policy.dynamics
        scale = dynamics.spread_calibration(*data, epistemic_only=not self.policy.planner_config.particle_noise)
        obs_dim = dynamics.obs_dim
        self.policy.set_pessimism_scale(scale[:obs_dim], float(scale[-1]) if dynamics.learn_cost else 1.0)
        self.logger.record("train/pessimism_scale_mean", float(scale[:obs_dim].mean()))
        self.logger.record("train/pessimism_scale_max", float(scale[:obs_dim].max()))
        if dynamics.learn_cost:
            self.logger.record("train/pessimism_scale_cost", float(scale[-1]))

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        """Refit the ensemble on the whole replay buffer (called every ``train_freq`` steps past ``learning_starts``)."""
        self._update_learning_rate([])
        self._fit_model()
        self.logger.record("train/phase", int(self.phase))

    def learn(
        self: SelfActSafe,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "ActSafe",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfActSafe:
        return super().learn(total_timesteps, callback, log_interval, tb_log_name, reset_num_timesteps, progress_bar)


#: the keys of the flat settings that :func:`group_policy_settings` takes: ActSafe's arguments and ActSafePolicy's
FLAT_SETTINGS = frozenset(
    name
    for name in (*inspect.signature(ActSafe.__init__).parameters, *POLICY_SETTINGS)
    if name not in ("self", "_init_setup_model", "moved_settings")
)
