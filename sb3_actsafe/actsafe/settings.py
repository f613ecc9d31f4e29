"""ActSafe's arguments: their checks, the grouping of a flat dict of settings, and what the env's registration fills in.

Everything here runs before any model is built, so a wrong argument fails at once with what to give instead.
"""

from __future__ import annotations

import warnings
from numbers import Real
from typing import Any, NamedTuple

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv

from sb3_actsafe.actsafe.policies import POLICY_SETTINGS, EpisodeBudget, check_ensemble_settings, policy_default
from sb3_actsafe.actsafe.upgrade import RENAMED_ARGUMENTS
from sb3_actsafe.common.costs import resolve_cost_limit, safe_env_info_of
from sb3_actsafe.envs.registry import SafeEnvInfo
from sb3_actsafe.planning import PlannerConfig
from sb3_actsafe.planning.objectives import BUDGET_ALLOCATIONS
from sb3_actsafe.wrappers import ActionRepeat

#: what the expansion phase executes (``exploration_strategy``)
EXPLORATION_STRATEGIES = ("intrinsic", "uniform")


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


def refuse_moved_settings(settings: dict[str, Any]) -> None:
    """Refuse keyword arguments that ``ActSafe`` does not take, saying how a setting of :class:`ActSafePolicy` (which
    earlier versions took as ``ActSafe``'s own) goes into ``policy_kwargs``.

    :param settings: the keyword arguments ``ActSafe`` does not name
    :raises TypeError: when there are any
    """
    moved: dict[str, Any] = {}
    for name, value in settings.items():
        if name == "planner_kwargs" and isinstance(value, dict):
            moved.update(value)
        elif name in POLICY_SETTINGS or name in RENAMED_ARGUMENTS:
            moved[RENAMED_ARGUMENTS.get(name, name)] = value
    if moved:
        raise TypeError(
            f"{sorted(settings)} are settings of ActSafePolicy, not of ActSafe: give them in policy_kwargs, "
            f"ActSafe(..., policy_kwargs={moved!r}) (sb3_actsafe.actsafe.group_policy_settings splits one flat dict)."
        )
    if settings:
        raise TypeError(f"ActSafe got unexpected keyword arguments {sorted(settings)}.")


def check_policy_kwargs(policy_kwargs: dict[str, Any]) -> None:
    """Refuse ``policy_kwargs`` entries that :class:`ActSafePolicy` does not take, or of the wrong type or range.

    :param policy_kwargs: ``ActSafe``'s ``policy_kwargs``
    """
    if "planner_kwargs" in policy_kwargs:
        raise ValueError(
            "policy_kwargs['planner_kwargs'] is no longer read: the planner's settings are ActSafePolicy's own "
            f"arguments. Give them in policy_kwargs itself, e.g. policy_kwargs={{'horizon': 10, 'population': 256}} "
            f"(got planner_kwargs={policy_kwargs['planner_kwargs']!r})."
        )
    unknown = sorted(set(policy_kwargs) - set(POLICY_SETTINGS))
    if unknown:
        renamed = [f"{key!r} is now {RENAMED_ARGUMENTS[key]!r}" for key in unknown if key in RENAMED_ARGUMENTS]
        raise ValueError(
            f"policy_kwargs {unknown} are not arguments of ActSafePolicy"
            + (f" ({', '.join(renamed)})" if renamed else "")
            + f", which takes {sorted(POLICY_SETTINGS)}."
        )
    values = {name: policy_kwargs.get(name, policy_default(name)) for name in POLICY_SETTINGS}
    check_ensemble_settings(
        values["net_arch"] if values["net_arch"] is not None else [200, 200, 200],
        *(values[name] for name in ("n_members", "n_elites", "model_epochs", "model_patience", "holdout_fraction")),
    )
    PlannerConfig(**{name: values[name] for name in PlannerConfig.__dataclass_fields__})


def check_action_space(action_space: spaces.Box) -> None:
    """Refuse an action box with an infinite bound: the planner samples in [-1, 1] and rescales to the box."""
    if not (np.all(np.isfinite(action_space.low)) and np.all(np.isfinite(action_space.high))):
        raise ValueError(
            f"ActSafe needs a bounded action space, got {action_space}. The planner samples in [-1, 1] and rescales "
            "to the box: give the env finite action bounds (e.g. gymnasium.wrappers.RescaleAction or a wrapper that "
            "declares the actuator limits)."
        )


def check_observation_space(observation_space: spaces.Space) -> None:
    """Refuse an observation space that is not a flat Box."""
    if not isinstance(observation_space, spaces.Box) or len(observation_space.shape) != 1:
        raise ValueError(
            f"ActSafe needs a flat Box observation space, got {observation_space}. Flatten it first, e.g. with "
            "gymnasium.wrappers.FlattenObservation."
        )


def check_choices(budget_allocation: str, exploration_strategy: str, warmup: Any) -> None:
    """Refuse a ``budget_allocation``, ``exploration_strategy`` or ``warmup`` that ActSafe does not know."""
    if budget_allocation not in BUDGET_ALLOCATIONS:
        raise ValueError(f"budget_allocation must be one of {BUDGET_ALLOCATIONS}, got {budget_allocation!r}.")
    if exploration_strategy not in EXPLORATION_STRATEGIES:
        raise ValueError(f"exploration_strategy must be one of {EXPLORATION_STRATEGIES}, got {exploration_strategy!r}.")
    if not (isinstance(warmup, str) and warmup in ("uniform", "zero")) and not hasattr(warmup, "predict"):
        raise ValueError(f"warmup must be 'uniform', 'zero' or an object with predict(obs), got {warmup!r}.")


def check_refit_growth(refit_growth: Any) -> None:
    """Refuse a ``refit_growth`` that is neither None nor a number > 0."""
    number = isinstance(refit_growth, Real) and not isinstance(refit_growth, bool)
    if refit_growth is not None and (not number or refit_growth <= 0):
        raise ValueError(
            "refit_growth must be None or a number > 0 (the fraction by which the data must grow since the last fit "
            f"before a planned step refits the model, e.g. 0.2), got {refit_growth!r}."
        )


class EnvFacts(NamedTuple):
    """What ActSafe takes from the env where its arguments leave it open.

    :param cost_limit: the per-episode budget d
    :param action_repeat: k of an ``ActionRepeat`` wrapper, else 1
    :param cost_upper: the upper bound of one agent step's cost
    :param episode_length: T in agent steps, or None when unknown
    :param info: the env's registration, or None
    """

    cost_limit: float
    action_repeat: int
    cost_upper: float
    episode_length: int | None
    info: SafeEnvInfo | None


def env_facts(env: VecEnv, cost_limit: float | None, cost_upper: float | None, episode_length: int | None) -> EnvFacts:
    """The budget, the action repeat, the cost bound and T, from the arguments or else the env and its registration.

    :param env: the training env
    :param cost_limit: ``ActSafe``'s ``cost_limit`` (None: the registration's)
    :param cost_upper: ``ActSafe``'s ``cost_upper`` (None: the registration's per-step bound, default 1, times k)
    :param episode_length: ``ActSafe``'s ``episode_length`` (None: the registration's ``max_episode_steps`` / k)
    """
    info = safe_env_info_of(env)
    action_repeat = int(env.get_attr("action_repeat", indices=[0])[0]) if env.env_is_wrapped(ActionRepeat, [0])[0] else 1
    if cost_upper is None:
        # an ActionRepeat step sums k inner costs
        cost_upper = (info.cost_upper if info is not None else 1.0) * action_repeat
    if episode_length is None:
        max_steps = getattr(env.get_attr("spec", indices=[0])[0], "max_episode_steps", None)
        if max_steps is None:
            warnings.warn(
                "This env's registration gives no max_episode_steps, so ActSafe does not know the episode length "
                "T: it plans over the whole horizon H and lets each plan spend what is left of the episode's "
                "budget, d_H = d - spent + cost_tolerance (budget_allocation='remaining'). Pass "
                "episode_length=<agent steps per episode> to spread the budget evenly instead.",
                stacklevel=4,
            )
        else:
            episode_length = int(np.ceil(max_steps / action_repeat))
    if episode_length is not None:
        EpisodeBudget(episode_length=episode_length)  # refuses what is not an int >= 1
    return EnvFacts(resolve_cost_limit(cost_limit, env), action_repeat, float(cost_upper), episode_length, info)


def warmup_action(warmup: Any, obs: Any, action_space: spaces.Box, n_envs: int) -> np.ndarray:
    """The action of a warm-up that is not uniform: the zero action (clipped to the box), or the given policy's.

    :param warmup: ``"zero"`` or an object with ``predict(obs)``
    :param obs: the envs' observations
    :param action_space: the action box
    :param n_envs: number of envs
    :return: ``[n_envs, action_dim]`` actions in the box
    """
    if isinstance(warmup, str) and warmup == "zero":
        return np.tile(np.clip(0.0, action_space.low, action_space.high), (n_envs, 1))
    action, _ = warmup.predict(obs, deterministic=False)
    return np.clip(np.asarray(action).reshape(n_envs, -1), action_space.low, action_space.high)
