"""Checks on what an env and a user's function return, made before anything reaches a buffer or the planner.

- :func:`check_finite_step`: a NaN or inf in an observation (the next one, or ``infos[i]["terminal_observation"]``,
  which the off-policy buffer stores in its place) or in a reward stops training with an error that names the env index
  and the entries. Unchecked, ActSafe would fit its model on it silently, and the on-policy baselines would crash deep
  inside torch's ``Normal``.
- :func:`check_output_shape`: a known ``cost_fn`` / ``reward_fn`` / ``termination_fn`` must return one value per
  transition of the batch it was given.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

_MAX_LISTED = 8
_DEBUG_HINT = (
    "Training stopped before it was stored in any buffer. Find where the env produces it (SB3's "
    "stable_baselines3.common.vec_env.VecCheckNan raises at the first NaN), or fix the env's dynamics or reward."
)


class NonFiniteStepError(ValueError):
    """The env returned a NaN or an infinite observation or reward."""


class FunctionOutputError(ValueError):
    """A user-given vectorised function returned an output of the wrong shape."""


def _non_finite_entries(value: np.ndarray) -> str:
    """``"(0, 2)=nan, (1,)=inf"``-style listing of the first non-finite entries of ``value``."""
    where = np.argwhere(~np.isfinite(value))
    listed = ", ".join(f"{tuple(int(i) for i in index)}={value[tuple(index)]}" for index in where[:_MAX_LISTED])
    more = f" and {len(where) - _MAX_LISTED} more" if len(where) > _MAX_LISTED else ""
    return f"entries {listed}{more} of shape {value.shape}"


def _observation_parts(obs: Any) -> list[tuple[str, np.ndarray]]:
    if isinstance(obs, dict):
        return [(f"observation[{key!r}]", np.asarray(value)) for key, value in obs.items()]
    return [("observation", np.asarray(obs))]


def _is_all_finite(value: np.ndarray) -> bool:
    return not np.issubdtype(value.dtype, np.inexact) or bool(np.isfinite(value).all())


def check_finite_observation(obs: Any, where: str = "observation") -> None:
    """Raise if a VecEnv batch of observations (an array or a dict of arrays, env index first) is not finite.

    :param obs: the batch, e.g. what ``VecEnv.reset`` returned
    :param where: what the batch is, for the message
    :raises NonFiniteStepError: naming the env index and the entries
    """
    for name, value in _observation_parts(obs):
        if not _is_all_finite(value):
            env_index = int(np.argwhere(~np.isfinite(value))[0][0])
            raise NonFiniteStepError(
                f"The env at index {env_index} returned a non-finite {name} ({where}): "
                f"{_non_finite_entries(value[env_index])}. {_DEBUG_HINT}"
            )


def check_finite_step(new_obs: Any, rewards: np.ndarray, dones: np.ndarray, infos: Sequence[dict[str, Any]]) -> None:
    """Raise if a VecEnv step returned a non-finite observation, terminal observation or reward.

    One ``np.isfinite`` over the batch when all is well; the details are worked out only for the message.

    :param new_obs: the step's observations (an array or a dict of arrays)
    :param rewards: ``[n_envs]`` rewards
    :param dones: ``[n_envs]`` episode ends
    :param infos: the step's infos (``terminal_observation`` is checked where ``dones``)
    :raises NonFiniteStepError: naming the env index and which entries are non-finite
    """
    rewards = np.asarray(rewards)
    if not _is_all_finite(rewards):
        env_index = int(np.flatnonzero(~np.isfinite(rewards))[0])
        raise NonFiniteStepError(
            f"The env at index {env_index} returned a non-finite reward {rewards[env_index]}. {_DEBUG_HINT}"
        )
    check_finite_observation(new_obs, "the step's next observation; after an episode end, the reset observation")
    for env_index in np.flatnonzero(dones):
        terminal = infos[env_index].get("terminal_observation")
        if terminal is None:
            continue
        for name, value in _observation_parts(terminal):
            if not _is_all_finite(value):
                raise NonFiniteStepError(
                    f"The env at index {env_index} returned a non-finite terminal {name} "
                    f"(infos[{env_index}]['terminal_observation']): {_non_finite_entries(value)}. {_DEBUG_HINT}"
                )


def check_output_shape(name: str, output: Any, expected: tuple[int, ...], obs: Any, action: Any) -> None:
    """Raise if a vectorised ``fn(obs, action, next_obs)`` did not return one value per transition.

    :param name: the function's role, e.g. ``"cost_fn"``
    :param output: what it returned
    :param expected: the shape it must have
    :param obs: the ``obs`` it was given (``next_obs`` has the same shape)
    :param action: the ``action`` it was given
    :raises FunctionOutputError: naming the expected and the actual shape
    """
    shape = tuple(getattr(output, "shape", ()))
    if shape != expected:
        hint = " (drop the trailing dimension, e.g. with .squeeze(-1))" if shape == (*expected, 1) else ""
        raise FunctionOutputError(
            f"{name} must return one value per transition: called as {name}(obs, action, next_obs) with obs and next_obs "
            f"of shape {tuple(obs.shape)} and action of shape {tuple(action.shape)}, it returned "
            f"{type(output).__name__} of shape {shape}, expected shape {expected}{hint}."
        )
    # one reduction over the values the planner already holds: cheap beside the rollout that made them
    if output.is_floating_point() and not bool(torch.isfinite(output).all()):
        bad = int((~torch.isfinite(output)).sum())
        raise FunctionOutputError(
            f"{name} returned {bad} non-finite value(s) (NaN or inf) of {output.numel()}, on the planner's predicted "
            f"states (obs and next_obs of shape {tuple(obs.shape)}). The planner cannot rank plans on them: make {name} "
            "finite on every state, e.g. guard divisions and logs (torch.nan_to_num, a clamp before log or sqrt)."
        )
