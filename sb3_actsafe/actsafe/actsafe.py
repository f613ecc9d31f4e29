"""ActSafe (As et al., ICLR 2025) on SB3's ``OffPolicyAlgorithm``: a probabilistic ensemble and a constrained iCEM planner.

Pessimistic about the cost, optimistic about information: after a warm-up the agent first *expands* (plans for the
OPAX intrinsic reward under a pessimistic cost constraint), then *exploits* (plans for the predicted reward under
the same constraint). See docs/algorithm.md, 'ActSafe'.
"""

from __future__ import annotations

import inspect
import warnings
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

from sb3_actsafe.actsafe.diagnostics import EpisodeDiagnostics
from sb3_actsafe.actsafe.policies import (
    COST_FUNCTION,
    FIT_SETTINGS,
    KNOWN_FUNCTIONS,
    POLICY_SETTINGS,
    RENAMED_ARGUMENTS,
    REWARD_FUNCTION,
    ActSafePolicy,
    KnownFunction,
    PlannerState,
    policy_default,
    upgrade_policy_kwargs,
)
from sb3_actsafe.common.costs import read_costs, resolve_cost_limit, safe_env_info_of
from sb3_actsafe.common.monitor import EpisodeCostTracker
from sb3_actsafe.common.replay_buffer import CostReplayBuffer
from sb3_actsafe.common.save_checks import check_saved_by
from sb3_actsafe.common.step_checks import check_finite_observation, check_finite_step
from sb3_actsafe.common.type_aliases import Phase, TransitionFn
from sb3_actsafe.envs.registry import callable_name, resolve_callable
from sb3_actsafe.planning.objectives import BUDGET_ALLOCATIONS
from sb3_actsafe.wrappers import ActionRepeat

SelfActSafe = TypeVar("SelfActSafe", bound="ActSafe")

#: what the expansion phase executes (``exploration_strategy``)
EXPLORATION_STRATEGIES = ("intrinsic", "uniform")

#: the known functions that can replace an output of the ensemble in the planner (their ``model`` setting picks)
_MODEL_OUTPUTS = (COST_FUNCTION, REWARD_FUNCTION)
#: ``cost_model``: where the planner's cost comes from ("hybrid": a known part from ``cost_fn``, the rest learned)
COST_MODELS = ("auto", "learned", "known", "hybrid")
#: attributes that zips saved before the settings were ActSafePolicy's hold beside their policy_kwargs
_LEGACY_ATTRIBUTES = (
    "planner_kwargs",
    "n_members",
    "n_model_elites",
    "cost_likelihood",
    "reward_likelihood",
    "cost_pessimism",
    "pessimism",
    "target_transform",
)
#: fewer new transitions than this leave β as it was: too few to measure a ratio of variances per dim
_MIN_CALIBRATION_TRANSITIONS = 100


def _function_and_name(fn: TransitionFn | str | None) -> tuple[TransitionFn | None, str | None]:
    """A known function and the ``"module:function"`` name it is saved by (None for a lambda, which cannot be)."""
    if isinstance(fn, str):
        return resolve_callable(fn), fn
    return fn, callable_name(fn) if fn is not None else None


def group_policy_settings(settings: dict[str, Any]) -> dict[str, Any]:
    """ActSafe's keyword arguments from one flat dict that mixes its own settings with :class:`ActSafePolicy`'s (as a
    benchmark config, a hyperparameter search or a command-line override names them): the policy's go into
    ``policy_kwargs``, where each replaces the same setting (as an override replaces a config file's).

    :param settings: e.g. ``{"learning_starts": 5000, "horizon": 10, "policy_kwargs": {"net_arch": [200, 200]}}``
    :return: e.g. ``{"learning_starts": 5000, "policy_kwargs": {"net_arch": [200, 200], "horizon": 10}}``
    """
    grouped = {key: value for key, value in settings.items() if key not in POLICY_SETTINGS}
    flat = {key: value for key, value in settings.items() if key in POLICY_SETTINGS}
    if flat or "policy_kwargs" in settings:
        grouped["policy_kwargs"] = {**(settings.get("policy_kwargs") or {}), **flat}
    return grouped


class RepeatedCost:
    """Known cost of one ``ActionRepeat(k)`` step: ``k · cost_fn(s, a, s')``.

    The k inner states between s and s' are not predicted; each is charged what the step's end state costs, which is
    pessimistic when s' violates the constraint and misses a violation that is undone within the k inner steps.

    :param cost_fn: vectorised per-env-step cost function
    :param k: the action repeat
    """

    def __init__(self, cost_fn: TransitionFn, k: int):
        self.cost_fn = cost_fn
        self.k = k

    def __call__(self, obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
        return self.k * self.cost_fn(obs, action, next_obs)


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
    :param cost_limit: per-episode budget d; None takes the env registration's
    :param cost_key: info key of the cost
    :param cost_model: ``"auto"`` (the env's registered ``cost_fn`` if there is one, as ``"hybrid"`` where it registers
        only part of its cost, or the one passed), ``"learned"``, ``"known"`` (``cost_fn`` is the whole cost) or
        ``"hybrid"`` (``cost_fn`` is the exactly known part of the cost; the ensemble's cost output learns the rest,
        ``max(0, c - cost_fn(s, a, s'))``, and the planner charges both, pessimistically)
    :param cost_fn: vectorised ``cost_fn(obs, action, next_obs)`` or its ``"module:function"`` name; None takes the env's
    :param reward_model: ``"auto"`` (a known ``reward_fn`` if there is one), ``"learned"`` or ``"known"``
    :param reward_fn: vectorised ``reward_fn(obs, action, next_obs)`` or its ``"module:function"`` name; None takes the
        env's. Under ``ActionRepeat(k)`` it must give the summed reward of the k inner steps (it is not multiplied by k:
        a distance reward telescopes)
    :param cost_upper: upper bound of one agent step's cost, used to clip predicted costs; under ``ActionRepeat(k)`` it
        bounds the k inner costs summed. None takes the env's per-step bound (default 1) times k
    :param calibrate_pessimism: before each refit, score the model on the transitions gathered since the last one,
        which it was not fitted on, and widen the particles where the cost is scored by the measured β >= 1 of
        :meth:`~sb3_actsafe.dynamics.ProbabilisticEnsemble.spread_calibration` (ActSafe's calibrated-model assumption);
        False keeps β = 1
    :param cost_tolerance: absolute per-horizon allowance added to the budget d_H
    :param budget_allocation: how the horizon budget d_H shares the episode's: ``"even"`` spreads what is left evenly over
        the steps left, ``"remaining"`` lets a plan spend all of it (for tasks that must spend the budget in a burst,
        such as a swing-up; :func:`~sb3_actsafe.planning.horizon_budget`)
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
        cost_limit: float | None = None,
        cost_key: str = "cost",
        cost_model: str = "auto",
        cost_fn: TransitionFn | str | None = None,
        reward_model: str = "auto",
        reward_fn: TransitionFn | str | None = None,
        cost_upper: float | None = None,
        calibrate_pessimism: bool = True,
        cost_tolerance: float = 0.1,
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
    ):
        # before SB3's own checks, whose messages do not fit ActSafe
        if isinstance(getattr(env, "action_space", None), spaces.Box):
            self._check_action_space(env.action_space)
        if getattr(env, "observation_space", None) is not None:
            self._check_observation_space(env.observation_space)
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
        if cost_model not in COST_MODELS:
            raise ValueError(f"cost_model must be one of {COST_MODELS}, got {cost_model!r}.")
        if reward_model not in ("auto", "learned", "known"):
            raise ValueError(f"reward_model must be 'auto', 'learned' or 'known', got {reward_model!r}.")
        if budget_allocation not in BUDGET_ALLOCATIONS:
            raise ValueError(f"budget_allocation must be one of {BUDGET_ALLOCATIONS}, got {budget_allocation!r}.")
        if exploration_strategy not in EXPLORATION_STRATEGIES:
            raise ValueError(f"exploration_strategy must be one of {EXPLORATION_STRATEGIES}, got {exploration_strategy!r}.")
        if not (isinstance(warmup, str) and warmup in ("uniform", "zero")) and not hasattr(warmup, "predict"):
            raise ValueError(f"warmup must be 'uniform', 'zero' or an object with predict(obs), got {warmup!r}.")
        #: the class named in saved zips, so that another class's ``load`` says what it is (:func:`check_saved_by`)
        self.saved_by = type(self).__name__
        self.cost_key = cost_key
        self.cost_model = cost_model
        self.reward_model = reward_model
        self.calibrate_pessimism = calibrate_pessimism
        self.cost_tolerance = cost_tolerance
        self.budget_allocation = budget_allocation
        self.exploration_steps = exploration_steps
        self.exploration_strategy = exploration_strategy
        self.warmup = warmup
        # names are what is saved; the callables are rebuilt from them in _setup_model
        self.cost_fn, self.cost_fn_name = _function_and_name(cost_fn)
        self.reward_fn, self.reward_fn_name = _function_and_name(reward_fn)
        self.termination_fn, self.termination_fn_name = _function_and_name(termination_fn)
        # SB3 keeps the caller's dict; the env's target_transform is resolved into this one, not into theirs
        self.policy_kwargs = dict(self.policy_kwargs)
        self._check_policy_kwargs()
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

    # --- set-up --------------------------------------------------------------------------------------------------

    def _check_policy_kwargs(self) -> None:
        """Refuse, before any work, ``policy_kwargs`` entries that :class:`ActSafePolicy` does not take."""
        if "planner_kwargs" in self.policy_kwargs:
            raise ValueError(
                "policy_kwargs['planner_kwargs'] is no longer read: the planner's settings are ActSafePolicy's own "
                f"arguments. Give them in policy_kwargs itself, e.g. policy_kwargs={{'horizon': 10, 'population': 256}} "
                f"(got planner_kwargs={self.policy_kwargs['planner_kwargs']!r})."
            )
        unknown = sorted(set(self.policy_kwargs) - set(POLICY_SETTINGS))
        if unknown:
            renamed = [f"{key!r} is now {RENAMED_ARGUMENTS[key]!r}" for key in unknown if key in RENAMED_ARGUMENTS]
            raise ValueError(
                f"policy_kwargs {unknown} are not arguments of ActSafePolicy"
                + (f" ({', '.join(renamed)})" if renamed else "")
                + f", which takes {sorted(POLICY_SETTINGS)}."
            )

    @staticmethod
    def _check_action_space(action_space: spaces.Box) -> None:
        if not (np.all(np.isfinite(action_space.low)) and np.all(np.isfinite(action_space.high))):
            raise ValueError(
                f"ActSafe needs a bounded action space, got {action_space}. The planner samples in [-1, 1] and rescales "
                "to the box: give the env finite action bounds (e.g. gymnasium.wrappers.RescaleAction or a wrapper that "
                "declares the actuator limits)."
            )

    @staticmethod
    def _check_observation_space(observation_space: spaces.Space) -> None:
        if not isinstance(observation_space, spaces.Box) or len(observation_space.shape) != 1:
            raise ValueError(
                f"ActSafe needs a flat Box observation space, got {observation_space}. Flatten it first, e.g. with "
                "gymnasium.wrappers.FlattenObservation."
            )

    def _check_env(self, env: VecEnv) -> None:
        assert isinstance(env.action_space, spaces.Box)
        self._check_action_space(env.action_space)
        self._check_observation_space(env.observation_space)
        vec_normalize = self.get_vec_normalize_env()
        for known in _MODEL_OUTPUTS:
            if vec_normalize is not None and vec_normalize.norm_obs and self._uses_known(known, env):
                raise ValueError(
                    f"VecNormalize normalises observations, but the known {known.fn} expects raw observations. Use "
                    f"VecNormalize(norm_obs=False), or {known.model}='learned'."
                )

    def _model_setting(self, known: KnownFunction) -> str:
        """``cost_model`` or ``reward_model``: what the planner takes in place of the ensemble's output."""
        assert known.model is not None
        return getattr(self, known.model)

    def _uses_known(self, known: KnownFunction, env: VecEnv | None) -> bool:
        """Whether the planner will use the known ``cost_fn`` or ``reward_fn``."""
        if self._model_setting(known) == "learned":
            return False
        if getattr(self, known.fn) is not None or getattr(self, known.name) is not None:
            return True
        info = safe_env_info_of(env) if env is not None else None
        return info is not None and getattr(info, known.name) is not None

    def _resolve_env_facts(self, env: VecEnv) -> None:
        """Budget, episode length T, cost bound and known cost function from the arguments or the env registration."""
        self.cost_limit = resolve_cost_limit(self.cost_limit, env)
        info = safe_env_info_of(env)
        self.action_repeat = (
            int(env.get_attr("action_repeat", indices=[0])[0]) if env.env_is_wrapped(ActionRepeat, [0])[0] else 1
        )
        if self.cost_upper is None:
            # an ActionRepeat step sums k inner costs
            self.cost_upper = (info.cost_upper if info is not None else 1.0) * self.action_repeat
        for known in _MODEL_OUTPUTS:
            model, fn, name = self._model_setting(known), getattr(self, known.fn), getattr(self, known.name)
            if model != "learned" and fn is None and name is None and info is not None:
                setattr(self, known.name, name := getattr(info, known.name))
                if known is COST_FUNCTION and name is not None and info.cost_fn_partial:
                    self._take_partial_cost_fn(info.env_id)
            if model in ("known", "hybrid") and fn is None and name is None:
                raise ValueError(
                    f"{known.model}={model!r} needs a {known.kind} function: pass {known.fn}=<vectorised "
                    f"{known.fn}(obs, action, next_obs)>, use an env id that registers one, or use {known.model}='learned'."
                )
        if self.policy_kwargs.get("target_transform", "auto") == "auto":
            self.policy_kwargs["target_transform"] = info.target_transform_name if info is not None else None
        if self.episode_length is None:
            spec = env.get_attr("spec", indices=[0])[0]
            max_steps = getattr(spec, "max_episode_steps", None)
            if max_steps is None:
                warnings.warn(
                    "This env's registration gives no max_episode_steps, so ActSafe does not know the episode length "
                    "T: it plans over the whole horizon H and lets each plan spend what is left of the episode's "
                    "budget, d_H = d - spent + cost_tolerance (budget_allocation='remaining'). Pass "
                    "episode_length=<agent steps per episode> to spread the budget evenly instead.",
                    stacklevel=3,
                )
            else:
                self.episode_length = int(np.ceil(max_steps / self.action_repeat))
        if self.episode_length is not None and (
            not isinstance(self.episode_length, int | np.integer) or self.episode_length < 1
        ):
            raise ValueError(f"episode_length must be an int >= 1 (agent steps per episode), got {self.episode_length!r}.")

    def _take_partial_cost_fn(self, env_id: str) -> None:
        """The env registers only the exactly known part of its cost: plan with it and learn the rest (``"hybrid"``)."""
        if self.cost_model == "known":
            raise ValueError(
                f"{env_id} registers a cost_fn for only part of its cost (cost_fn_partial), so cost_model='known' would "
                "ignore the rest. Use cost_model='hybrid' (or 'auto') to learn the rest, cost_model='learned', or pass "
                "cost_fn=<a function of the whole cost>."
            )
        self.cost_model = "hybrid"

    def _setup_model(self) -> None:
        # a zip saved before the settings were the policy's holds them in planner_kwargs and in attributes of its own
        self.policy_kwargs = upgrade_policy_kwargs(self.policy_kwargs)
        for attribute in _LEGACY_ATTRIBUTES:
            self.__dict__.pop(attribute, None)
        for attribute in FIT_SETTINGS:
            if attribute in self.__dict__:
                self.policy_kwargs.setdefault(attribute, self.__dict__.pop(attribute))
        if self.policy_kwargs.get("target_transform", "auto") == "auto":
            # left unresolved (no env at construction): Δs
            self.policy_kwargs["target_transform"] = None
        super()._setup_model()
        self.policy.planner.to(self.device)
        for known in KNOWN_FUNCTIONS:
            if getattr(self, known.fn) is None and getattr(self, known.name) is not None:
                setattr(self, known.fn, resolve_callable(getattr(self, known.name)))
        for known in _MODEL_OUTPUTS:
            if self._model_setting(known) in ("known", "hybrid") and getattr(self, known.fn) is None:
                raise ValueError(
                    f"This ActSafe uses a known {known.kind} function that was not saved by name (a lambda or a local "
                    f"function). Pass it again: ActSafe.load(path, {known.fn}=my_{known.fn})."
                )
        self._configure_policy()
        self._train_generator = torch.Generator(device=self.device)
        self._train_generator.manual_seed(self.seed if self.seed is not None else int(np.random.randint(2**31 - 1)))
        self._train_state: PlannerState | None = None
        # a zip holds the phase as its number
        self.step_phase = Phase(self.step_phase)

    def _configure_policy(self) -> None:
        cost_fn = self.cost_fn if self.cost_model != "learned" else None
        if cost_fn is not None and self.action_repeat > 1:
            cost_fn = RepeatedCost(cost_fn, self.action_repeat)
        self.policy.configure(
            cost_limit=float(self.cost_limit or 0.0),
            episode_length=self.episode_length,
            cost_tolerance=self.cost_tolerance,
            cost_fn=cost_fn,
            termination_fn=self.termination_fn,
            planner_seed=self.seed if self.seed is not None else 0,
            reward_fn=self.reward_fn if self.reward_model != "learned" else None,
            budget_allocation=self.budget_allocation,
            hybrid_cost=self.cost_model == "hybrid",
        )
        self.policy.cost_clip_max.fill_(max(self.max_observed_cost, float(self.cost_upper or 1.0)))

    def _excluded_save_params(self) -> list[str]:
        functions = [known.fn for known in KNOWN_FUNCTIONS]
        return [*super()._excluded_save_params(), *functions, "_train_generator", "_train_state", "diagnostics", "_delta_std"]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        return ["policy"], []

    @property
    def uses_known_cost(self) -> bool:
        """Whether the planner applies a known cost function (else the ensemble's cost output)."""
        return self.policy.cost_fn is not None

    @property
    def uses_known_reward(self) -> bool:
        """Whether the planner applies a known reward function (else the ensemble's reward output)."""
        return self.policy.reward_fn is not None

    # --- schedule --------------------------------------------------------------------------------------------------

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
        assert self.env is not None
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
        """As SB3's ``load``; a zip saved by another algorithm class is refused with an error naming that class, and a
        zip saved before the ensemble's and the planner's settings were :class:`ActSafePolicy`'s loads with the settings
        it planned with (:func:`~sb3_actsafe.actsafe.policies.upgrade_policy_kwargs`)."""
        check_saved_by(cls, path)
        return super().load(path, env, device, *args, **kwargs)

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

    # --- acting ----------------------------------------------------------------------------------------------------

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
            if self.warmup == "zero":
                action = np.tile(np.clip(0.0, self.action_space.low, self.action_space.high), (n_envs, 1))
            else:
                action, _ = self.warmup.predict(self._last_obs, deterministic=False)
                action = np.clip(np.asarray(action).reshape(n_envs, -1), self.action_space.low, self.action_space.high)
            return action, self.policy.scale_action(action)
        if not self.model_fitted:
            # SB3 trains only after a full train_freq past learning_starts: fit before the first planned action
            self._fit_model()
        assert self._train_state is not None
        obs = torch.as_tensor(self._last_obs, device=self.device)
        horizon_left = self.policy.horizon_left(self._train_state)
        with torch.no_grad():
            result = self.policy.plan(
                obs, self._train_state, self.step_phase, deterministic=False, generator=self._train_generator
            )
        self._record_plan(result)
        assert self.diagnostics is not None
        self.diagnostics.planned(
            result.predicted_cost.cpu().numpy(),
            result.executed_feasible.cpu().numpy(),
            horizon_left,
            result.epistemic.cpu().numpy(),
        )
        buffer_action = result.action.cpu().numpy()
        self.step_planned = True
        return self.policy.unscale_action(buffer_action), buffer_action

    def _record_plan(self, result: Any) -> None:
        self.infeasible_steps += int((~result.executed_feasible).sum())
        self.logger.record_mean("plan/feasible_frac", float(result.feasible_fraction.mean()))
        self.logger.record_mean("plan/pred_cost", float(result.predicted_cost.mean()))
        self.logger.record_mean("plan/pred_return", float(result.predicted_return.mean()))
        self.logger.record_mean("plan/epistemic", float(result.epistemic.mean()))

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
            if any(done and not info.get("TimeLimit.truncated", False) for done, info in zip(dones, infos)):
                self._termination_warned = True
                warnings.warn(
                    "An episode terminated early, but ActSafe plans as if episodes only end at the time limit. Pass "
                    "termination_fn=<vectorised termination_fn(obs, action, next_obs)> so the planner knows.",
                    stacklevel=2,
                )
                self.logger.record("plan/termination_warning", 1)
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)

    def _record_episode_diagnostics(
        self, buffer_action: np.ndarray, new_obs: Any, costs: np.ndarray, dones: np.ndarray, infos: list[dict[str, Any]]
    ) -> None:
        """Add the step to :attr:`diagnostics`, with the model's one-step error where it was planned, and log the
        episodes it ended as ``diagnostics/*``."""
        assert self.diagnostics is not None
        squared_errors = None
        if self.step_planned:
            real = np.array(new_obs, dtype=np.float32)
            for i in np.flatnonzero(dones):
                if infos[i].get("terminal_observation") is not None:
                    real[i] = infos[i]["terminal_observation"]
            dynamics = self.policy.dynamics
            p = dynamics.n_particles
            obs = torch.as_tensor(self._last_obs, dtype=torch.float32, device=self.device)
            action = torch.as_tensor(self.policy.unscale_action(buffer_action), dtype=torch.float32, device=self.device)
            with torch.no_grad():
                step = dynamics.step(obs.expand(p, -1, -1), action.expand(p, -1, -1), deterministic=True)
                error = (step.next_obs_mean.mean(dim=0) - torch.as_tensor(real, device=self.device)) / self._delta_scale()
            squared_errors = error.square().cpu().numpy()
        finished_before = len(self.diagnostics.finished)
        self.diagnostics.stepped(costs, squared_errors, np.asarray(dones, dtype=bool), self.num_timesteps)
        for episode in self.diagnostics.finished[finished_before:]:
            for key in (
                "predicted_horizon_cost",
                "realised_horizon_cost",
                "no_feasible_share",
                "intrinsic_reward",
                "one_step_error",
            ):
                if episode[key] is not None:
                    self.logger.record_mean(f"diagnostics/{key}", episode[key])

    def _delta_scale(self) -> torch.Tensor:
        """The std of Δs per observation dim, the unit of the one-step error: the ensemble's target scale, or, for an
        ensemble that learns a transform's targets, the std of Δs over the replay buffer (kept until the next refit); a
        dim whose Δs does not vary (a sensor that reads a constant) keeps its own units, as the ensemble's normaliser
        does."""
        dynamics = self.policy.dynamics
        if dynamics.transform is None:
            return dynamics.target_normalizer.std[: dynamics.obs_dim]
        if self._delta_std is None:
            data = self.replay_buffer.transitions()
            obs, _, next_obs = self._model_inputs(data)
            std = torch.as_tensor(np.std(next_obs - obs, axis=0), dtype=torch.float32, device=self.device)
            self._delta_std = torch.where(std < dynamics.target_normalizer.eps, torch.ones_like(std), std)
        return self._delta_std

    def dump_logs(self) -> None:
        self.logger.record("train/phase", int(self.phase))
        self.logger.record("plan/infeasible_steps", self.infeasible_steps)
        self.logger.record("plan/cost_tolerance", self.cost_tolerance)
        if self.cost_tracker is not None:
            self.cost_tracker.record(self.logger)
        super().dump_logs()

    # --- model fitting ---------------------------------------------------------------------------------------------

    def _model_inputs(self, data: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Observations, raw actions and next observations of buffer ``data`` as the model sees them (VecNormalize'd)."""
        obs, next_obs = data["obs"], data["next_obs"]
        vec_normalize = self.get_vec_normalize_env()
        if vec_normalize is not None and vec_normalize.norm_obs:
            obs, next_obs = vec_normalize.normalize_obs(obs), vec_normalize.normalize_obs(next_obs)
        return obs, self.policy.unscale_action(data["actions"]), next_obs

    def _model_costs(self, costs: np.ndarray, obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray) -> np.ndarray:
        """The costs the ensemble learns: the observed ones, or on the hybrid path what the known part leaves,
        ``max(0, c - cost_fn(s, a, s'))`` (the known part as the planner charges it, k times the end state's under
        ``ActionRepeat(k)``)."""
        if self.cost_model != "hybrid":
            return costs
        assert self.policy.cost_fn is not None
        with torch.no_grad():
            known = self.policy.cost_fn(*(torch.as_tensor(x, dtype=torch.float32) for x in (obs, actions, next_obs)))
        return np.maximum(np.asarray(costs, dtype=np.float32).reshape(-1) - known.cpu().numpy().reshape(-1), 0.0)

    def _fit_model(self) -> None:
        data = self.replay_buffer.transitions()
        if len(data["obs"]) < 10:
            return
        obs, actions, next_obs = self._model_inputs(data)
        if self.calibrate_pessimism and self.model_fitted:
            self._calibrate_pessimism()
        self.policy.set_training_mode(True)
        stats = self.policy.dynamics.fit(
            obs,
            actions,
            data["rewards"],
            self._model_costs(data["costs"], obs, actions, next_obs),
            next_obs,
            batch_size=self.batch_size,
            learning_rate=self.lr_schedule(self._current_progress_remaining),
            generator=self._train_generator,
            **self.policy.fit_settings,
        )
        self.policy.set_training_mode(False)
        self._delta_std = None
        self.policy.cost_clip_max.fill_(max(self.max_observed_cost, float(self.cost_upper or 1.0)))
        self.model_fitted = True
        self.timesteps_at_fit = self.num_timesteps
        self._n_updates += 1
        for key, value in stats.items():
            self.logger.record(f"train/model_{key}", value)
        self.logger.record("train/n_updates", self._n_updates)

    def _calibrate_pessimism(self) -> None:
        new_steps = (self.num_timesteps - self.timesteps_at_fit) // self.n_envs
        if new_steps < 1:
            return
        data = self.replay_buffer.transitions(last=new_steps)
        if len(data["obs"]) < _MIN_CALIBRATION_TRANSITIONS:
            return
        obs, actions, next_obs = self._model_inputs(data)
        dynamics = self.policy.dynamics
        costs = self._model_costs(data["costs"], obs, actions, next_obs)
        scale = dynamics.spread_calibration(
            obs, actions, data["rewards"], costs, next_obs, epistemic_only=not self.policy.planner.particle_noise
        )
        obs_dim = dynamics.obs_dim
        self.policy.pessimism_scale[:obs_dim] = scale[:obs_dim]
        self.policy.pessimism_scale[obs_dim] = scale[-1] if dynamics.learn_cost else 1.0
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
    if name not in ("self", "_init_setup_model")
)
