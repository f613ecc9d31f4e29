"""Registration of safe env ids with their safety metadata, and of known functions by stable key (docs/algorithm.md,
'Envs and costs').

Gymnasium's :class:`~gymnasium.envs.registration.EnvSpec` has no room for a cost budget: ``kwargs`` go to the env
constructor. :func:`register_safe_env` therefore registers the id with gymnasium *and* records the per-episode
``cost_limit``, the name of a known vectorised ``cost_fn`` and the cost's upper bound in :data:`SAFE_ENVS`, from where
the algorithms read them back with :func:`get_safe_env_info`.

**Function names.** A zip names its known functions (``cost_fn``, ``reward_fn``, ``termination_fn``, the policy's
``target_transform``) rather than pickling them. :func:`register_function` gives a function a stable key, such as
``"safe_pendulum.cost"``, that stands for its ``"module:function"``; :func:`callable_name` saves a registered function
by its key and any other module-level function by its ``"module:function"``, and :func:`resolve_callable` takes both,
so the zips saved before the keys still load. Moving a registered function to another module then only changes its
registration. A registration records the ``"module:function"`` string and imports nothing until the key is resolved,
so ``import sb3_actsafe``, which registers the built-in keys (:func:`sb3_actsafe.envs.register_envs`), loads no
simulator. A process loads the zips that name built-in keys as soon as it has imported any part of ``sb3_actsafe``.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import gymnasium


@dataclass(frozen=True)
class SafeEnvInfo:
    """Safety metadata of a registered env id.

    :param env_id: the gymnasium id
    :param cost_limit: default per-episode cost budget
    :param max_episode_steps: episode length of the registration (``None``: unknown)
    :param cost_fn_name: key (:func:`register_function`) or ``"module:function"`` of a vectorised
        ``cost_fn(obs, action, next_obs)``, or ``None``
    :param cost_upper: upper bound of the per-step cost (used to clip predicted costs)
    :param reward_fn_name: key or ``"module:function"`` of a vectorised ``reward_fn(obs, action, next_obs)``, or
        ``None``
    :param cost_fn_partial: the registered ``cost_fn`` is only the exactly known part of the cost; the rest must be
        learned from ``info["cost"]`` minus it (ActSafe's ``cost_model="hybrid"``)
    :param target_transform_name: key or ``"module:function"`` of a function of no arguments that returns what a dynamics model
        of this observation learns (:mod:`sb3_actsafe.dynamics.transforms`), or ``None`` (Δs)
    """

    env_id: str
    cost_limit: float
    max_episode_steps: int | None
    cost_fn_name: str | None
    cost_upper: float
    reward_fn_name: str | None = None
    cost_fn_partial: bool = False
    target_transform_name: str | None = None


SAFE_ENVS: dict[str, SafeEnvInfo] = {}


def _callable_name(fn: Callable[..., Any] | str | None) -> str | None:
    if fn is None:
        return None
    if isinstance(fn, str):
        return canonical_name(fn)
    name = callable_name(fn)
    if name is None:
        raise ValueError(
            f"{fn!r} must be a module-level function, so that it can be imported back by name, or be registered by key "
            "(register_function)."
        )
    return name


def register_safe_env(
    id: str,
    entry_point: Callable[..., gymnasium.Env] | str,
    max_episode_steps: int | None,
    cost_limit: float,
    cost_fn: Callable[..., Any] | str | None = None,
    cost_upper: float = 1.0,
    reward_fn: Callable[..., Any] | str | None = None,
    cost_fn_partial: bool = False,
    target_transform: Callable[..., Any] | str | None = None,
    **kwargs: Any,
) -> None:
    """Register ``id`` with gymnasium and record its safety metadata (idempotent).

    An id already in gymnasium's registry is left as it is (no "Overriding environment" warning); its metadata is
    still recorded.

    :param id: the gymnasium id
    :param entry_point: env creator, or a ``"module:attr"`` string
    :param max_episode_steps: passed to :func:`gymnasium.register` (``TimeLimit``)
    :param cost_limit: default per-episode cost budget
    :param cost_fn: vectorised known cost function, or its key (:func:`register_function`) or ``"module:function"``;
        a registered function is recorded by its key
    :param cost_upper: upper bound of the per-step cost
    :param reward_fn: vectorised known reward function, or its key or ``"module:function"``
    :param cost_fn_partial: ``cost_fn`` computes only part of the cost (e.g. the hazards, not the contacts); the rest
        is to be learned
    :param target_transform: a function of no arguments returning the observation's
        :class:`~sb3_actsafe.dynamics.transforms.TargetTransform` (e.g. objects fixed in the world), or its key or
        ``"module:function"``
    :param kwargs: further arguments of :func:`gymnasium.register` (e.g. ``kwargs=`` for the constructor)
    """
    # gymnasium.envs.registration, not gymnasium: this also runs as gymnasium's plugin, while gymnasium is half imported.
    from gymnasium.envs.registration import register, registry

    if cost_fn_partial and cost_fn is None:
        raise ValueError(f"{id}: cost_fn_partial=True needs the cost_fn of the cost's known part.")
    if id not in registry:
        register(id=id, entry_point=entry_point, max_episode_steps=max_episode_steps, **kwargs)
    SAFE_ENVS[id] = SafeEnvInfo(
        env_id=id,
        cost_limit=float(cost_limit),
        max_episode_steps=max_episode_steps,
        cost_fn_name=_callable_name(cost_fn),
        cost_upper=float(cost_upper),
        reward_fn_name=_callable_name(reward_fn),
        cost_fn_partial=bool(cost_fn_partial),
        target_transform_name=_callable_name(target_transform),
    )


def get_safe_env_info(env_id: str | None) -> SafeEnvInfo | None:
    """Return the safety metadata registered for ``env_id``, or ``None`` for an id without any.

    :param env_id: the gymnasium id
    """
    if env_id is None:
        return None
    return SAFE_ENVS.get(env_id)


# ----------------------------------------------------------------------------------------------------------------------
# Known functions by stable key
# ----------------------------------------------------------------------------------------------------------------------

#: key -> ``"module:function"`` of a known function (imported on first use), or the function itself where it was
#: registered as an object that cannot be imported back by name (a lambda, a function of ``__main__``)
_FUNCTIONS: dict[str, str | Callable[..., Any]] = {}
#: ``"module:function"`` -> the first key registered for it
_KEY_OF_PATH: dict[str, str] = {}
#: ``id`` of a function registered as an object -> the first key registered for it (the object stays in
#: :data:`_FUNCTIONS`, so its id is not reused)
_KEY_OF_OBJECT: dict[int, str] = {}


def _check_key(key: str) -> None:
    if not isinstance(key, str) or not key or ":" in key or any(char.isspace() for char in key):
        raise ValueError(
            f"A function key must be a non-empty string without ':' or whitespace (':' marks a 'module:function' name), "
            f"got {key!r}; e.g. 'my_env.cost'."
        )


def _check_path(name: str) -> None:
    module_name, _, attr = name.partition(":")
    if not module_name or not attr:
        raise ValueError(f"Expected a 'module:function' name, got {name!r}.")


def _import_path(fn: Callable[..., Any]) -> str | None:
    """``"module:function"`` under which ``fn`` imports back as itself, or ``None``."""
    module, qualname = getattr(fn, "__module__", None), getattr(fn, "__qualname__", None)
    if module is None or qualname is None or "<" in qualname or module == "__main__":
        return None
    path = f"{module}:{qualname}"
    try:
        if _import(path) is fn:
            return path
    except (ImportError, AttributeError):
        return None
    return None


def _import(path: str) -> Callable[..., Any]:
    module_name, _, attr = path.partition(":")
    return getattr(importlib.import_module(module_name), attr)


def register_function(key: str, fn: Callable[..., Any] | str, replace: bool = False) -> None:
    """Register a known function (a ``cost_fn``, ``reward_fn``, ``termination_fn`` or ``target_transform``) under a
    stable ``key``, by which zips and :class:`SafeEnvInfo` then name it, so that moving or renaming its module does not
    break the zips saved with it: only the registration changes.

    A ``"module:function"`` string is recorded as it is and imported on first use, so registering imports nothing.
    Registering a key again with the same function does nothing. A function registered under several keys is saved by
    the first. A process that loads a zip naming a user's key must register that key first (the built-in keys are
    registered on ``import sb3_actsafe``)::

        register_function("my_env.cost", my_cost_fn)  # or "my_package.costs:my_cost_fn"
        model = ActSafe.load("model.zip")

    :param key: the stable name, e.g. ``"my_env.cost"``: no ``:`` (which marks a ``"module:function"`` name) and no
        whitespace
    :param fn: the function, or its ``"module:function"``; a function that cannot be imported back by name (a lambda,
        a function of ``__main__``) is kept as an object, and a later process must register it again
    :param replace: let ``key`` name another function than the one it names now
    :raises ValueError: on a malformed key or name, or when ``key`` already names another function and not ``replace``
    """
    _check_key(key)
    if isinstance(fn, str):
        _check_path(fn)
        target: str | Callable[..., Any] = fn
    elif callable(fn):
        target = _import_path(fn) or fn
    else:
        raise ValueError(f"register_function({key!r}, ...) takes a function or a 'module:function' string, got {fn!r}.")
    current = _FUNCTIONS.get(key)
    if current is not None and current is not target and current != target:
        if not replace:
            raise ValueError(
                f"The function key {key!r} already names {_shown(current)}, not {_shown(target)}: choose another key, or "
                "pass replace=True."
            )
    _FUNCTIONS[key] = target
    _index()


def _index() -> None:
    """Rebuild the reverse maps from :data:`_FUNCTIONS`, in the order of registration (the first key wins)."""
    _KEY_OF_PATH.clear()
    _KEY_OF_OBJECT.clear()
    for key, target in _FUNCTIONS.items():
        if isinstance(target, str):
            _KEY_OF_PATH.setdefault(target, key)
        else:
            _KEY_OF_OBJECT.setdefault(id(target), key)


def _shown(target: str | Callable[..., Any]) -> str:
    return repr(target) if isinstance(target, str) else f"the object {target!r}"


def function_keys() -> list[str]:
    """The keys of the registered known functions, sorted (:func:`register_function`)."""
    return sorted(_FUNCTIONS)


def resolve_callable(name: str) -> Callable[..., Any]:
    """The known function that ``name`` names: a key of :func:`register_function` (the form in which new zips save
    ``cost_fn``, ``reward_fn``, ``termination_fn`` and ``target_transform``) or a ``"module:function"`` (older zips).

    :param name: a key such as ``"safe_pendulum.cost"``, or ``"module:function"``
    :raises ValueError: for a key that is not registered, or a malformed name
    """
    if not isinstance(name, str):
        raise ValueError(f"Expected a function key or a 'module:function' name, got {name!r}.")
    if ":" in name:
        _check_path(name)
        return _import(name)
    target = _FUNCTIONS.get(name)
    if target is None:
        raise ValueError(
            f"Unknown function key {name!r}. Known keys: {', '.join(function_keys()) or 'none'}. Register it before "
            f"resolving it (or loading a zip that names it): sb3_actsafe.envs.register_function({name!r}, my_fn), or "
            f"register_function({name!r}, 'my_module:my_fn'); a 'module:function' name needs no registration."
        )
    return _import(target) if isinstance(target, str) else target


def callable_name(fn: Callable[..., Any]) -> str | None:
    """The name by which ``fn`` is saved: its key where it is registered (:func:`register_function`), else its
    ``"module:function"`` where it imports back as itself by that, else ``None`` (a lambda, a local function or one of
    ``__main__``, which a zip cannot name).

    :param fn: the function
    """
    key = _KEY_OF_OBJECT.get(id(fn))
    if key is not None and _FUNCTIONS.get(key) is fn:
        return key
    path = _import_path(fn)
    if path is None:
        return None
    return _KEY_OF_PATH.get(path, path)


def canonical_name(name: str) -> str:
    """The name by which a function given by ``name`` is saved: the key of a registered ``"module:function"``, else
    ``name`` as it is.

    :param name: a key or a ``"module:function"``
    """
    return _KEY_OF_PATH.get(name, name)
