"""An env factory for a spawned SubprocVecEnv worker (``tests/test_function_names.py``), in a module of its own so that
the worker imports no more than the factory needs."""

from __future__ import annotations

import gymnasium as gym


def pendulum_costed_by_its_registered_key() -> gym.Env:
    """SafePendulum-v0's dynamics with the cost function that its registration names by key, resolved in the worker."""
    from gymnasium.envs.classic_control.pendulum import PendulumEnv

    from sb3_actsafe.envs import get_safe_env_info, resolve_callable
    from sb3_actsafe.wrappers import CostWrapper

    info = get_safe_env_info("SafePendulum-v0")
    assert info is not None and info.cost_fn_name == "safe_pendulum.cost"
    return CostWrapper(PendulumEnv(), resolve_callable(info.cost_fn_name))
