"""Registration of safe env ids with their safety metadata (DESIGN §4).

Gymnasium's :class:`~gymnasium.envs.registration.EnvSpec` has no room for a cost budget: ``kwargs`` go to the env
constructor. :func:`register_safe_env` therefore registers the id with gymnasium *and* records the per-episode
``cost_limit``, the name of a known vectorised ``cost_fn`` and the cost's upper bound in :data:`SAFE_ENVS`, from where
the algorithms read them back with :func:`get_safe_env_info`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium


@dataclass(frozen=True)
class SafeEnvInfo:
    """Safety metadata of a registered env id.

    :param env_id: the gymnasium id
    :param cost_limit: default per-episode cost budget
    :param max_episode_steps: episode length of the registration (``None``: unknown)
    :param cost_fn_name: ``"module:function"`` of a vectorised ``cost_fn(obs, action, next_obs)``, or ``None``
    :param cost_upper: upper bound of the per-step cost (used to clip predicted costs)
    """

    env_id: str
    cost_limit: float
    max_episode_steps: int | None
    cost_fn_name: str | None
    cost_upper: float


SAFE_ENVS: dict[str, SafeEnvInfo] = {}


def _callable_name(fn: Callable[..., Any] | str | None) -> str | None:
    if fn is None or isinstance(fn, str):
        return fn
    return f"{fn.__module__}:{fn.__qualname__}"


def register_safe_env(
    id: str,  # noqa: A002 - same name as gymnasium.register
    entry_point: Callable[..., gymnasium.Env] | str,
    max_episode_steps: int | None,
    cost_limit: float,
    cost_fn: Callable[..., Any] | str | None = None,
    cost_upper: float = 1.0,
    **kwargs: Any,
) -> None:
    """Register ``id`` with gymnasium and record its safety metadata (idempotent).

    An id already in gymnasium's registry is left as it is (no "Overriding environment" warning); its metadata is
    still recorded.

    :param id: the gymnasium id
    :param entry_point: env creator, or a ``"module:attr"`` string
    :param max_episode_steps: passed to :func:`gymnasium.register` (``TimeLimit``)
    :param cost_limit: default per-episode cost budget
    :param cost_fn: vectorised known cost function, or its ``"module:function"`` name
    :param cost_upper: upper bound of the per-step cost
    :param kwargs: further arguments of :func:`gymnasium.register` (e.g. ``kwargs=`` for the constructor)
    """
    if id not in gymnasium.registry:
        gymnasium.register(id=id, entry_point=entry_point, max_episode_steps=max_episode_steps, **kwargs)
    SAFE_ENVS[id] = SafeEnvInfo(
        env_id=id,
        cost_limit=float(cost_limit),
        max_episode_steps=max_episode_steps,
        cost_fn_name=_callable_name(cost_fn),
        cost_upper=float(cost_upper),
    )


def get_safe_env_info(env_id: str | None) -> SafeEnvInfo | None:
    """Return the safety metadata registered for ``env_id``, or ``None`` for an id without any.

    :param env_id: the gymnasium id
    """
    return SAFE_ENVS.get(env_id)
