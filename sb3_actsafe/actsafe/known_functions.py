"""The known cost, reward and termination functions that ActSafe's planner applies to the model's transitions.

Each comes from ``ActSafe``'s arguments (a callable or its saved name) or from the env's registration
(:class:`~sb3_actsafe.envs.registry.SafeEnvInfo`); ``cost_model`` and ``reward_model`` say whether the planner uses it
or the ensemble's learned output. See docs/algorithm.md, 'Cost and reward paths'.
"""

from __future__ import annotations

import warnings
from typing import Any, NamedTuple

import numpy as np
import torch

from sb3_actsafe.common.type_aliases import TransitionFn
from sb3_actsafe.envs.registry import SafeEnvInfo, callable_name, canonical_name, resolve_callable

#: ``cost_model``: where the planner's cost comes from ("hybrid": a known part from ``cost_fn``, the rest learned)
COST_MODELS = ("auto", "learned", "known", "hybrid")
#: ``reward_model``: where the planner's reward comes from
REWARD_MODELS = ("auto", "learned", "known")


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


class RegisteredFunctions(NamedTuple):
    """What ``ActSafe`` plans with after reading the env's registration.

    :param cost_model: ``cost_model``, ``"hybrid"`` where ``"auto"`` took a registered cost of only part of the cost
    :param cost_fn_name: the name of the known cost function, or None
    :param reward_fn_name: the name of the known reward function, or None
    """

    cost_model: str
    cost_fn_name: str | None
    reward_fn_name: str | None


def check_model_settings(cost_model: str, reward_model: str) -> None:
    """Refuse a ``cost_model`` or ``reward_model`` that is not one of :data:`COST_MODELS` / :data:`REWARD_MODELS`."""
    if cost_model not in COST_MODELS:
        raise ValueError(f"cost_model must be one of {COST_MODELS}, got {cost_model!r}.")
    if reward_model not in REWARD_MODELS:
        raise ValueError(f"reward_model must be one of {REWARD_MODELS}, got {reward_model!r}.")


def function_and_name(fn: TransitionFn | str | None) -> tuple[TransitionFn | None, str | None]:
    """A known function and the name it is saved by: its registry key where it has one, else its ``"module:function"``
    (None for a lambda, which cannot be saved by name)."""
    if isinstance(fn, str):
        return resolve_callable(fn), canonical_name(fn)
    return fn, callable_name(fn) if fn is not None else None


class FunctionChoice(NamedTuple):
    """One of ``ActSafe``'s known-function settings as given: ``cost_model`` (or ``reward_model``) and ``cost_fn`` (or
    ``reward_fn``) with its saved name.

    :param model: ``"auto"``, ``"learned"``, ``"known"`` or (the cost's) ``"hybrid"``
    :param fn: the function, or None
    :param name: its saved name, or None
    """

    model: str
    fn: TransitionFn | None
    name: str | None

    def uses_known(self, registered_name: str | None) -> bool:
        """Whether the planner will apply a known function: the setting is not ``"learned"`` and there is one, given or
        registered (``registered_name``)."""
        return self.model != "learned" and (self.fn is not None or self.name is not None or registered_name is not None)


def from_registration(info: SafeEnvInfo | None, cost: FunctionChoice, reward: FunctionChoice) -> RegisteredFunctions:
    """The known functions' names, with the env registration's where none was given and the setting is not
    ``"learned"``; a registered cost of only part of the cost makes ``"auto"`` ``"hybrid"``.

    :param info: the env's registration, or None
    :param cost: ``cost_model``, ``cost_fn`` and its name as given
    :param reward: ``reward_model``, ``reward_fn`` and its name as given
    :raises ValueError: where ``"known"`` or ``"hybrid"`` has no function to use, or ``"known"`` would ignore the part of
        a partial registered cost that must be learned
    """
    cost_model, cost_fn_name, reward_fn_name = cost.model, cost.name, reward.name
    if cost.model != "learned" and cost.fn is None and cost.name is None and info is not None:
        cost_fn_name = info.cost_fn_name
        if cost_fn_name is not None and info.cost_fn_partial:
            if cost.model == "known":
                raise ValueError(
                    f"{info.env_id} registers a cost_fn for only part of its cost (cost_fn_partial), so cost_model='known' "
                    "would ignore the rest. Use cost_model='hybrid' (or 'auto') to learn the rest, cost_model='learned', "
                    "or pass cost_fn=<a function of the whole cost>."
                )
            cost_model = "hybrid"
    if reward.model != "learned" and reward.fn is None and reward.name is None and info is not None:
        reward_fn_name = info.reward_fn_name
    for kind, setting, fn, name in (
        ("cost", cost_model, cost.fn, cost_fn_name),
        ("reward", reward.model, reward.fn, reward_fn_name),
    ):
        if setting in ("known", "hybrid") and fn is None and name is None:
            raise ValueError(
                f"{kind}_model={setting!r} needs a {kind} function: pass {kind}_fn=<vectorised {kind}_fn(obs, action, "
                f"next_obs)>, use an env id that registers one, or use {kind}_model='learned'."
            )
    return RegisteredFunctions(cost_model, cost_fn_name, reward_fn_name)


def resolved(fn: TransitionFn | None, name: str | None) -> TransitionFn | None:
    """The function, imported from its saved name where only the name is kept (a loaded zip)."""
    return resolve_callable(name) if fn is None and name is not None else fn


def check_functions_given(
    cost_model: str, cost_fn: TransitionFn | None, reward_model: str, reward_fn: TransitionFn | None
) -> None:
    """Refuse a loaded ``ActSafe`` whose known cost or reward function was not saved by name (a lambda)."""
    for kind, setting, fn in (("cost", cost_model, cost_fn), ("reward", reward_model, reward_fn)):
        if setting in ("known", "hybrid") and fn is None:
            raise ValueError(
                f"This ActSafe uses a known {kind} function that was not saved by name (a lambda or a local function). "
                f"Pass it again: ActSafe.load(path, {kind}_fn=my_{kind}_fn)."
            )


def transition_cost(cost_model: str, cost_fn: TransitionFn | None, action_repeat: int) -> TransitionFn | None:
    """The known cost of one agent step, as the planner charges it: ``cost_fn``, k times under ``ActionRepeat(k)``
    (:class:`RepeatedCost`), or None on the learned path."""
    if cost_model == "learned" or cost_fn is None:
        return None
    return RepeatedCost(cost_fn, action_repeat) if action_repeat > 1 else cost_fn


def refuse_normalized_observations(info: SafeEnvInfo | None, cost: FunctionChoice, reward: FunctionChoice) -> None:
    """Refuse ``VecNormalize``'d observations where a known function is used: it expects raw observations.

    :param info: the env's registration, or None
    :param cost: ``cost_model``, ``cost_fn`` and its name as given
    :param reward: ``reward_model``, ``reward_fn`` and its name as given
    """
    for kind, choice, registered in (
        ("cost", cost, info.cost_fn_name if info is not None else None),
        ("reward", reward, info.reward_fn_name if info is not None else None),
    ):
        if choice.uses_known(registered):
            raise ValueError(
                f"VecNormalize normalises observations, but the known {kind}_fn expects raw observations. Use "
                f"VecNormalize(norm_obs=False), or {kind}_model='learned'."
            )


def unknown_cost(
    costs: np.ndarray, known_cost: TransitionFn, obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray
) -> np.ndarray:
    """What the hybrid path's ensemble learns: the part of the observed cost that the known part does not account for,
    ``max(0, c - cost_fn(s, a, s'))``.

    :param costs: ``[N]`` observed costs of the transitions
    :param known_cost: the known part, as the planner charges it (``transition_cost``)
    :param obs: ``[N, obs_dim]`` observations
    :param actions: ``[N, action_dim]`` raw actions
    :param next_obs: ``[N, obs_dim]`` next observations
    """
    with torch.no_grad():
        known = known_cost(*(torch.as_tensor(x, dtype=torch.float32) for x in (obs, actions, next_obs)))
    return np.maximum(np.asarray(costs, dtype=np.float32).reshape(-1) - known.cpu().numpy().reshape(-1), 0.0)


def warn_if_terminated_early(dones: np.ndarray, infos: list[dict[str, Any]]) -> bool:
    """Warn, and return True, when an episode of the step ended before its time limit: without a ``termination_fn``
    the planner plans as if episodes only end there."""
    if not any(done and not info.get("TimeLimit.truncated", False) for done, info in zip(dones, infos)):
        return False
    warnings.warn(
        "An episode terminated early, but ActSafe plans as if episodes only end at the time limit. Pass "
        "termination_fn=<vectorised termination_fn(obs, action, next_obs)> so the planner knows.",
        stacklevel=3,
    )
    return True
