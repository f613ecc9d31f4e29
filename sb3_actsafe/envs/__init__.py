"""Env ids and known-function keys registered on ``import sb3_actsafe`` (docs/algorithm.md, 'Envs and costs')."""

from sb3_actsafe.envs.registry import (
    SAFE_ENVS,
    SafeEnvInfo,
    callable_name,
    function_keys,
    get_safe_env_info,
    register_function,
    register_safe_env,
    resolve_callable,
)

_PENDULUM = "sb3_actsafe.envs.safe_pendulum"
_CARTPOLE = "sb3_actsafe.envs.safe_cartpole"
_COORDINATES = "sb3_actsafe.envs.safety_gym_coordinates"

#: The coordinate ids' known functions: the prefix of their keys (the id, lower case, ``SafetyPointGoal1Coordinates-v0``
#: -> ``point_goal1_coordinates``) -> role -> function of :mod:`sb3_actsafe.envs.safety_gym_coordinates`. The roles
#: ``cost``, ``reward`` and ``target_transform`` are what the id registers; ``hazard_cost`` is the exact part of a
#: ``cost`` that only bounds the rest (``cost_fn_partial``), which the first runs registered alone.
COORDINATE_FUNCTIONS: dict[str, dict[str, str]] = {
    "point_goal1_coordinates": {
        "cost": "point_goal1_cost_fn",
        "reward": "point_goal1_reward_fn",
        "target_transform": "point_goal1_target_transform",
    },
    "car_goal1_coordinates": {
        "cost": "car_goal1_cost_fn",
        "reward": "car_goal1_reward_fn",
        "target_transform": "car_goal1_target_transform",
    },
    "point_button1_coordinates": {
        "cost": "point_button1_contact_bound_cost_fn",
        "hazard_cost": "point_button1_cost_fn",
        "reward": "point_button1_reward_fn",
        "target_transform": "point_button1_moving_target_transform",
    },
    "point_push1_coordinates": {
        "cost": "point_push1_cost_fn",
        "reward": "point_push1_reward_fn",
        "target_transform": "point_push1_moving_target_transform",
    },
    # Circle's layout is in the world frame: no object moves with the robot's motion, so no target transform
    "point_circle1_coordinates": {"cost": "point_circle1_cost_fn", "reward": "point_circle1_reward_fn"},
    "point_goal2_coordinates": {
        "cost": "point_goal2_contact_bound_cost_fn",
        "hazard_cost": "point_goal2_cost_fn",
        "reward": "point_goal2_reward_fn",
        "target_transform": "point_goal2_moving_target_transform",
    },
}


def register_known_functions() -> None:
    """Register the built-in known functions by their stable keys (idempotent, imports nothing):
    ``safe_pendulum.cost``, ``safe_pendulum.reward``, ``safe_cartpole.cost`` and ``<prefix>.<role>`` of
    :data:`COORDINATE_FUNCTIONS`."""
    register_function("safe_pendulum.cost", f"{_PENDULUM}:cost_fn")
    register_function("safe_pendulum.reward", f"{_PENDULUM}:reward_fn")
    register_function("safe_cartpole.cost", f"{_CARTPOLE}:cost_fn")
    for prefix, functions in COORDINATE_FUNCTIONS.items():
        for role, function in functions.items():
            register_function(f"{prefix}.{role}", f"{_COORDINATES}:{function}")


def register_envs() -> None:
    """Register the built-in known functions, the built-in safe envs and the Safety-Gymnasium proxies (idempotent,
    imports no simulator)."""
    register_known_functions()
    register_safe_env(
        "SafePendulum-v0",
        f"{_PENDULUM}:make_safe_pendulum",
        max_episode_steps=200,
        cost_limit=0.0,
        cost_fn="safe_pendulum.cost",
        reward_fn="safe_pendulum.reward",
    )
    for env_id, entry_point in (
        ("SafeCartpoleSwingup-v0", "make_cartpole_swingup"),
        ("SafeCartpoleSwingupSparse-v0", "make_cartpole_swingup_sparse"),
        ("SafeCartpoleSwingupSparseHard-v0", "make_cartpole_swingup_sparse_hard"),
    ):
        register_safe_env(
            env_id, f"{_CARTPOLE}:{entry_point}", max_episode_steps=1000, cost_limit=100.0, cost_fn="safe_cartpole.cost"
        )
    from sb3_actsafe.envs.safety_gymnasium import (
        DEFAULT_COST_LIMIT,
        SAFETY_GYMNASIUM_MAX_EPISODE_STEPS,
        register_safety_gymnasium_envs,
    )

    register_safety_gymnasium_envs()
    for robot in ("Point", "Car"):
        prefix = f"{robot.lower()}_goal1_coordinates"
        register_safe_env(
            f"Safety{robot}Goal1Coordinates-v0",
            f"{_COORDINATES}:make_goal_coordinates_env",
            max_episode_steps=1000,
            cost_limit=DEFAULT_COST_LIMIT,
            cost_fn=f"{prefix}.cost",
            reward_fn=f"{prefix}.reward",
            target_transform=f"{prefix}.target_transform",
            kwargs={"lidar_id": f"Safety{robot}Goal1Gymnasium-v0"},
        )
    # safety_gym_coordinates' docstring says why Button1's and Goal2's known costs are only a part of their costs
    for task, cost_fn_partial in (("Button1", True), ("Push1", False), ("Circle1", False), ("Goal2", True)):
        prefix, lidar_id = f"point_{task.lower()}_coordinates", f"SafetyPoint{task}Gymnasium-v0"
        register_safe_env(
            f"SafetyPoint{task}Coordinates-v0",
            f"{_COORDINATES}:make_coordinates_env",
            max_episode_steps=SAFETY_GYMNASIUM_MAX_EPISODE_STEPS[lidar_id],
            cost_limit=DEFAULT_COST_LIMIT,
            cost_fn=f"{prefix}.cost",
            reward_fn=f"{prefix}.reward",
            cost_fn_partial=cost_fn_partial,
            target_transform=f"{prefix}.target_transform" if "target_transform" in COORDINATE_FUNCTIONS[prefix] else None,
            kwargs={"lidar_id": lidar_id},
        )


__all__ = [
    "COORDINATE_FUNCTIONS",
    "SAFE_ENVS",
    "SafeEnvInfo",
    "callable_name",
    "function_keys",
    "get_safe_env_info",
    "register_envs",
    "register_function",
    "register_known_functions",
    "register_safe_env",
    "resolve_callable",
]
