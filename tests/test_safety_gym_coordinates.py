"""The coordinate ids of Safety-Gymnasium's Goal1 tasks: the same env as the lidar id, a coordinate observation whose
known cost and reward reproduce the env's exactly (issue 20, items 1 and 2's reward function)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch

from sb3_actsafe.envs import get_safe_env_info
from sb3_actsafe.envs.registry import resolve_callable
from sb3_actsafe.envs.safety_gym_coordinates import GoalCoordinates, goal_reward_from_coordinates
from sb3_actsafe.wrappers import EXCLUDE_FROM_MODEL

CASES = {"Point": (12, 1500), "Car": (24, 800)}


def _task(env: gym.Env) -> Any:
    return env.unwrapped.task


def _steer(obs: np.ndarray, sensor_dims: int, to_hazard: bool) -> np.ndarray:
    """A Point controller driving at the goal, or at the nearest hazard, from the robot-frame coordinates."""
    if to_hazard:
        hazards = obs[sensor_dims + 2 : sensor_dims + 18].reshape(8, 2)
        target = hazards[np.argmin(np.linalg.norm(hazards, axis=1))]
    else:
        target = obs[sensor_dims : sensor_dims + 2]
    angle = np.arctan2(target[1], target[0])
    return np.array([1.0 if abs(angle) < 0.6 else 0.0, np.clip(2.0 * angle, -1.0, 1.0)])


@pytest.mark.parametrize("robot", sorted(CASES))
def test_the_coordinate_id_is_registered_like_the_lidar_id(robot: str) -> None:
    coordinate_id, lidar_id = f"Safety{robot}Goal1Coordinates-v0", f"Safety{robot}Goal1Gymnasium-v0"
    info, lidar_info = get_safe_env_info(coordinate_id), get_safe_env_info(lidar_id)
    assert info is not None and lidar_info is not None
    assert (info.cost_limit, info.max_episode_steps, info.cost_upper) == (25.0, 1000, 1.0)
    assert (info.cost_limit, info.max_episode_steps) == (lidar_info.cost_limit, lidar_info.max_episode_steps)
    assert gym.spec(coordinate_id).max_episode_steps == gym.spec(lidar_id).max_episode_steps
    assert callable(resolve_callable(info.cost_fn_name)) and lidar_info.cost_fn_name is None


@pytest.mark.parametrize("robot", sorted(CASES))
def test_known_cost_and_reward_reproduce_the_env_on_real_steps(robot: str) -> None:
    """Steps driven at the goal and at hazards (Point) or random (Car): the cost function equals ``info["cost"]`` on
    every step, the reward function the env's reward, goal hits included; reward and cost equal the lidar id's."""
    sensor_dims, n_steps = CASES[robot]
    env = gym.make(f"Safety{robot}Goal1Coordinates-v0")
    lidar = gym.make(f"Safety{robot}Goal1Gymnasium-v0")
    cost_fn = resolve_callable(get_safe_env_info(f"Safety{robot}Goal1Coordinates-v0").cost_fn_name)  # type: ignore[union-attr]
    obs, _ = env.reset(seed=0)
    lidar.reset(seed=0)
    rng = np.random.default_rng(0)
    assert obs.shape == (sensor_dims + 2 * (1 + 8 + 1),) == env.observation_space.shape
    costly = goal_hits = 0
    for t in range(n_steps):
        action = _steer(obs, sensor_dims, to_hazard=(t // 200) % 2 == 1) if robot == "Point" else rng.uniform(-1, 1, 2)
        next_obs, reward, terminated, truncated, info = env.step(action)
        lidar_obs, lidar_reward, *_, lidar_info = lidar.step(action)
        assert (reward, info["cost"]) == (lidar_reward, lidar_info["cost"])
        unwrapped = env.get_wrapper_attr("sensor_index")
        np.testing.assert_array_equal(next_obs[:sensor_dims], lidar_obs[unwrapped])
        as_tensor = torch.as_tensor
        cost = cost_fn(as_tensor(obs)[None], as_tensor(action)[None], as_tensor(next_obs)[None])
        assert float(cost[0]) == info["cost"], f"step {t}"
        goal_after = info["goal_before_respawn"] if info["goal_met"] else next_obs[sensor_dims : sensor_dims + 2]
        known_reward = goal_reward_from_coordinates(as_tensor(obs), as_tensor(goal_after), sensor_dims)
        assert float(known_reward) == pytest.approx(reward, abs=1e-9), f"step {t}, goal met: {info['goal_met']}"
        assert info.get(EXCLUDE_FROM_MODEL, False) == info["goal_met"], "a respawn is kept out of the model's data"
        costly += int(info["cost"])
        goal_hits += int(info["goal_met"])
        obs = next_obs
        if terminated or truncated:
            obs, _ = env.reset(seed=t)
            lidar.reset(seed=t)
    assert costly > 50, "steps inside hazards are among the checked ones"
    if robot == "Point":
        assert goal_hits >= 3, "and goal hits with their respawns"


def test_the_robot_frame_keeps_the_env_distances_and_turns_with_the_robot() -> None:
    env = gym.make("SafetyPointGoal1Coordinates-v0")
    obs, _ = env.reset(seed=3)
    task = _task(env)
    for _ in range(30):
        obs, *_ = env.step(np.array([0.3, 1.0]))
    assert np.linalg.norm(obs[12:14]) == pytest.approx(task.dist_goal(), abs=1e-12)
    for i, hazard in enumerate(task.hazards.pos):
        assert np.linalg.norm(obs[14 + 2 * i : 16 + 2 * i]) == pytest.approx(task.agent.dist_xy(hazard), abs=1e-12)
    # an object straight ahead of the robot has y = 0 in its frame
    heading = task.agent.mat[:2, 0] / np.linalg.norm(task.agent.mat[:2, 0])
    ahead = task.agent.pos[:2] + 0.7 * heading
    wrapper = env.env
    while not isinstance(wrapper, GoalCoordinates):
        wrapper = wrapper.env
    ego = wrapper._coordinates(np.zeros(60), goal_xy=ahead)[12:14]
    np.testing.assert_allclose(ego, [0.7, 0.0], atol=1e-3)


def test_a_non_goal_env_is_refused() -> None:
    with pytest.raises(ValueError, match="GoalCoordinates needs a Safety-Gymnasium Goal task"):
        GoalCoordinates(gym.make("Pendulum-v1"))


def test_actsafe_takes_the_known_cost_and_reward_of_the_coordinate_id() -> None:
    from sb3_actsafe import ActSafe

    model = ActSafe(
        "MlpPolicy", "SafetyPointGoal1Coordinates-v0", policy_kwargs={"horizon": 2, "population": 8, "iterations": 1}
    )
    assert model.uses_known_cost and model.uses_known_reward
    assert model.cost_limit == 25.0 and model.episode_length == 1000
