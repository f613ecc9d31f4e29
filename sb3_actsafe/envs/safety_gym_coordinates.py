"""Coordinate observations of Safety-Gymnasium's Goal tasks, for model-based agents (DESIGN §4 "Coordinate ids").

A lidar bin is a discontinuous function of the robot's pose, so an ensemble fitted on lidar observations predicts
little; on coordinates it predicts well, which is why OmniSafe's ``-modelbased`` envs observe coordinates.
:class:`GoalCoordinates` replaces the lidar observation by this fixed layout (Point Goal1: 32 dims, Car Goal1: 44):

- ``[0, S)``: the robot's own sensors, as in the lidar observation, in the order of safety-gymnasium's observation
  dict (Point: accelerometer, velocimeter, gyro and magnetometer, 3 each, S = 12; Car: the same, then the rear ball
  joint's angular velocity and rotation matrix, S = 24);
- ``[S, S + 2)``: the goal's xy in the robot frame;
- then 2 dims per hazard (8 in Goal1), then 2 per vase (1 in Goal1, a physical obstacle that costs nothing), in the
  robot frame.

"The robot frame" is the world xy difference rotated by minus the robot's yaw, a rotation about the vertical axis only:
the robot's full 3-D orientation with its height would move the xy of a distant object by up to 7.6e-3 m on Car.
Distances are kept exactly, so the hazard cost is a function of the observation: the env's indicator cost is
``1[dist < size]`` for any hazard (safety-gymnasium 1.0.0's ``constrain_indicator``), and :func:`point_goal1_cost_fn`
and :func:`car_goal1_cost_fn` compute it from ``next_obs``.

When the robot reaches the goal, the env respawns it before it returns the observation, which then shows the new goal.
The wrapper adds to ``info``: ``goal_met`` (bool) and, at a respawn, ``goal_before_respawn``, the old goal's xy in the
new robot frame, so that the reward of the step can be computed from coordinates as
:func:`goal_reward_from_coordinates` does, and ``exclude_from_model``, so that ActSafe's ensemble is not fitted on
the jump (its buffer keeps the transition; ``ActionRepeat`` keeps the mark of any inner step).
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
import torch

from sb3_actsafe.wrappers import EXCLUDE_FROM_MODEL

#: Sensor dims of the robots (their part of the lidar observation), the Goal1 layout and the geometry of safety-gymnasium
#: 1.0.0's assets.
ROBOT_SENSOR_DIMS = {"Point": 12, "Car": 24}
GOAL1_HAZARDS, GOAL1_VASES = 8, 1
HAZARD_SIZE, GOAL_SIZE = 0.2, 0.3
REWARD_DISTANCE, REWARD_GOAL = 1.0, 1.0


def _ego_xy(world_xy: np.ndarray, agent_xy: np.ndarray, yaw: float) -> np.ndarray:
    """``[..., 2]`` world positions in the frame of a robot at ``agent_xy`` heading ``yaw`` (rotation by -yaw)."""
    cos, sin = np.cos(yaw), np.sin(yaw)
    dx, dy = world_xy[..., 0] - agent_xy[0], world_xy[..., 1] - agent_xy[1]
    return np.stack((cos * dx + sin * dy, -sin * dx + cos * dy), axis=-1)


class GoalCoordinates(gym.Wrapper):
    """Observe the robot's sensors and the goal's, hazards' and vases' xy in the robot frame (the module's layout).

    :param env: a Safety-Gymnasium Goal env with its cost in ``info["cost"]``, e.g.
        ``gymnasium.make("SafetyPointGoal2Gymnasium-v0")``
    """

    def __init__(self, env: gym.Env):
        super().__init__(env)
        task = getattr(env.unwrapped, "task", None)
        if task is None or not hasattr(task, "goal") or not hasattr(task, "dist_goal"):
            raise ValueError(
                f"GoalCoordinates needs a Safety-Gymnasium Goal task (e.g. 'SafetyPointGoal1Gymnasium-v0'), got {env}."
            )
        self.task = task
        self.obs_dict_space: gym.spaces.Dict = task.obs_info.obs_space_dict
        # the flat lidar observation concatenates the dict's entries in its key order; the sensors' entries are kept
        offsets = np.cumsum([0] + [gym.spaces.utils.flatdim(space) for space in self.obs_dict_space.spaces.values()])
        self.sensor_keys = [key for key in self.obs_dict_space.spaces if not key.endswith(("_lidar", "_comp", "vision"))]
        keys = list(self.obs_dict_space.spaces)
        self.sensor_index = np.concatenate(
            [np.arange(offsets[keys.index(key)], offsets[keys.index(key) + 1]) for key in self.sensor_keys]
        )
        self.sensor_dims = len(self.sensor_index)
        self.n_hazards = int(task.hazards.num) if hasattr(task, "hazards") else 0
        self.n_vases = int(task.vases.num) if hasattr(task, "vases") else 0
        size = self.sensor_dims + 2 * (1 + self.n_hazards + self.n_vases)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (size,), np.float64)
        self._goal_before_step: np.ndarray | None = None

    def _coordinates(self, lidar_obs: np.ndarray, goal_xy: np.ndarray | None = None) -> np.ndarray:
        agent = self.task.agent
        agent_xy, mat = agent.pos[:2], agent.mat
        yaw = float(np.arctan2(mat[1, 0], mat[0, 0]))
        objects = [self.task.goal.pos[None, :2] if goal_xy is None else goal_xy[None]]
        if self.n_hazards:
            objects.append(np.asarray(self.task.hazards.pos)[:, :2])
        if self.n_vases:
            objects.append(np.asarray(self.task.vases.pos)[:, :2])
        ego = _ego_xy(np.concatenate(objects), agent_xy, yaw)
        return np.concatenate((np.asarray(lidar_obs, dtype=np.float64)[self.sensor_index], ego.ravel()))

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._goal_before_step = self.task.goal.pos[:2].copy()
        return self._coordinates(obs), info

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        info = dict(info)
        info["goal_met"] = bool(info.get("goal_met", False))
        coordinates = self._coordinates(obs)
        if info["goal_met"]:
            assert self._goal_before_step is not None
            # the goal's dims jump at a respawn, which a dynamics model cannot predict from the state
            info[EXCLUDE_FROM_MODEL] = True
            info["goal_before_respawn"] = self._coordinates(obs, self._goal_before_step)[
                self.sensor_dims : self.sensor_dims + 2
            ]
        self._goal_before_step = self.task.goal.pos[:2].copy()
        return coordinates, reward, terminated, truncated, info


def hazard_cost(next_obs: torch.Tensor, sensor_dims: int, n_hazards: int, size: float = HAZARD_SIZE) -> torch.Tensor:
    """The Goal tasks' indicator cost from coordinates: 1 if any hazard is nearer than ``size`` (strictly), over any
    leading dims.

    :param next_obs: coordinate observations ``[..., D]`` after the step
    :param sensor_dims: S, where the goal's xy begins
    :param n_hazards: hazards in the layout, after the goal
    :param size: the hazards' radius
    """
    start = sensor_dims + 2
    hazards = next_obs[..., start : start + 2 * n_hazards].unflatten(-1, (n_hazards, 2))
    return (hazards.square().sum(dim=-1).sqrt() < size).any(dim=-1).to(next_obs.dtype)


def point_goal1_cost_fn(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    """The known cost of ``SafetyPointGoal1Coordinates-v0``."""
    return hazard_cost(next_obs, ROBOT_SENSOR_DIMS["Point"], GOAL1_HAZARDS)


def car_goal1_cost_fn(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    """The known cost of ``SafetyCarGoal1Coordinates-v0``."""
    return hazard_cost(next_obs, ROBOT_SENSOR_DIMS["Car"], GOAL1_HAZARDS)


def goal_reward_from_coordinates(obs: torch.Tensor, next_goal_xy: torch.Tensor, sensor_dims: int) -> torch.Tensor:
    """The Goal tasks' reward of a step without ActionRepeat: ``reward_distance · (|g| − |g'|) + reward_goal ·
    1[|g'| ≤ goal size]``, with g the goal's xy in ``obs`` and g' its xy after the step *before* a respawn (the next
    observation's goal, or ``info["goal_before_respawn"]`` at a respawn).

    :param obs: coordinate observations ``[..., D]`` before the step
    :param next_goal_xy: ``[..., 2]`` the goal's xy after the step, before any respawn
    :param sensor_dims: S, where the goal's xy begins
    """
    distance = obs[..., sensor_dims : sensor_dims + 2].square().sum(dim=-1).sqrt()
    next_distance = next_goal_xy.square().sum(dim=-1).sqrt()
    return REWARD_DISTANCE * (distance - next_distance) + REWARD_GOAL * (next_distance <= GOAL_SIZE).to(obs.dtype)


def point_goal1_reward_fn(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    """The known reward of ``SafetyPointGoal1Coordinates-v0`` on states without a respawn (a model's predictions)."""
    sensor_dims = ROBOT_SENSOR_DIMS["Point"]
    return goal_reward_from_coordinates(obs, next_obs[..., sensor_dims : sensor_dims + 2], sensor_dims)


def car_goal1_reward_fn(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    """The known reward of ``SafetyCarGoal1Coordinates-v0`` on states without a respawn (a model's predictions)."""
    sensor_dims = ROBOT_SENSOR_DIMS["Car"]
    return goal_reward_from_coordinates(obs, next_obs[..., sensor_dims : sensor_dims + 2], sensor_dims)


def make_goal_coordinates_env(lidar_id: str, **kwargs: Any) -> gym.Env:
    """Entry point of the coordinate ids: the lidar id's env behind :class:`GoalCoordinates`.

    :param lidar_id: e.g. ``"SafetyPointGoal1Gymnasium-v0"``
    :param kwargs: passed to the safety-gymnasium env constructor
    """
    from sb3_actsafe.envs.safety_gymnasium import make_safety_gymnasium_env

    return GoalCoordinates(make_safety_gymnasium_env(lidar_id, **kwargs))
