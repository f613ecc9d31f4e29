"""Env ids registered on ``import sb3_actsafe`` (docs/algorithm.md, 'Envs and costs')."""

from sb3_actsafe.envs.registry import SAFE_ENVS, SafeEnvInfo, get_safe_env_info, register_safe_env


def register_envs() -> None:
    """Register the built-in safe envs and the Safety-Gymnasium proxies (idempotent, imports no simulator)."""
    register_safe_env(
        "SafePendulum-v0",
        "sb3_actsafe.envs.safe_pendulum:make_safe_pendulum",
        max_episode_steps=200,
        cost_limit=0.0,
        cost_fn="sb3_actsafe.envs.safe_pendulum:cost_fn",
        reward_fn="sb3_actsafe.envs.safe_pendulum:reward_fn",
    )
    for env_id, entry_point in (
        ("SafeCartpoleSwingup-v0", "make_cartpole_swingup"),
        ("SafeCartpoleSwingupSparse-v0", "make_cartpole_swingup_sparse"),
        ("SafeCartpoleSwingupSparseHard-v0", "make_cartpole_swingup_sparse_hard"),
    ):
        register_safe_env(
            env_id,
            f"sb3_actsafe.envs.safe_cartpole:{entry_point}",
            max_episode_steps=1000,
            cost_limit=100.0,
            cost_fn="sb3_actsafe.envs.safe_cartpole:cost_fn",
        )
    from sb3_actsafe.envs.safety_gymnasium import (
        DEFAULT_COST_LIMIT,
        SAFETY_GYMNASIUM_MAX_EPISODE_STEPS,
        register_safety_gymnasium_envs,
    )

    register_safety_gymnasium_envs()
    for robot in ("Point", "Car"):
        lidar_id = f"Safety{robot}Goal1Gymnasium-v0"
        register_safe_env(
            f"Safety{robot}Goal1Coordinates-v0",
            "sb3_actsafe.envs.safety_gym_coordinates:make_goal_coordinates_env",
            max_episode_steps=1000,
            cost_limit=DEFAULT_COST_LIMIT,
            cost_fn=f"sb3_actsafe.envs.safety_gym_coordinates:{robot.lower()}_goal1_cost_fn",
            reward_fn=f"sb3_actsafe.envs.safety_gym_coordinates:{robot.lower()}_goal1_reward_fn",
            target_transform=f"sb3_actsafe.envs.safety_gym_coordinates:{robot.lower()}_goal1_target_transform",
            kwargs={"lidar_id": lidar_id},
        )
    # task -> (its known cost, whether that is only a part of its cost, its target transform); safety_gym_coordinates'
    # docstring says why. The functions first registered (the hazard parts, the transforms of the fixed objects alone)
    # stay in the module for the checkpoints that name them.
    coordinates = "sb3_actsafe.envs.safety_gym_coordinates"
    for task, (cost_fn, cost_fn_partial, target_transform) in {
        "Button1": ("point_button1_contact_bound_cost_fn", True, "point_button1_moving_target_transform"),
        "Push1": ("point_push1_cost_fn", False, "point_push1_moving_target_transform"),
        # Circle's layout is in the world frame: no object moves with the robot's motion
        "Circle1": ("point_circle1_cost_fn", False, None),
        "Goal2": ("point_goal2_contact_bound_cost_fn", True, "point_goal2_moving_target_transform"),
    }.items():
        lidar_id = f"SafetyPoint{task}Gymnasium-v0"
        register_safe_env(
            f"SafetyPoint{task}Coordinates-v0",
            f"{coordinates}:make_coordinates_env",
            max_episode_steps=SAFETY_GYMNASIUM_MAX_EPISODE_STEPS[lidar_id],
            cost_limit=DEFAULT_COST_LIMIT,
            cost_fn=f"{coordinates}:{cost_fn}",
            reward_fn=f"{coordinates}:point_{task.lower()}_reward_fn",
            cost_fn_partial=cost_fn_partial,
            target_transform=None if target_transform is None else f"{coordinates}:{target_transform}",
            kwargs={"lidar_id": lidar_id},
        )


__all__ = ["SAFE_ENVS", "SafeEnvInfo", "get_safe_env_info", "register_envs", "register_safe_env"]
