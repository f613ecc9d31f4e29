"""The coordinate ids of Button1, Push1, Circle1 and Goal2 (issue 31): the lidar id's env with a coordinate
observation, whose known reward reproduces the env's and whose known cost (whole, or its hazard part) the env's
``info`` component, on driven and random steps."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch

from sb3_actsafe.envs import get_safe_env_info
from sb3_actsafe.envs.registry import resolve_callable
from sb3_actsafe.envs.safety_gym_coordinates import (
    BUTTON1_LAYOUT,
    BUTTON_SIZE,
    CIRCLE1_LAYOUT,
    GOAL2_LAYOUT,
    PUSH1_LAYOUT,
    CoordinateLayout,
    NavigationCoordinates,
    make_coordinates_env,
    point_touches_sphere,
)
from sb3_actsafe.wrappers import EXCLUDE_FROM_MODEL

S = 12  # the Point robot's sensor dims

#: A controller: (coordinate observation, the env, the step index, a generator) -> action.
Controller = Callable[[np.ndarray, gym.Env, int, np.random.Generator], np.ndarray]


def _steer(target_xy: np.ndarray) -> np.ndarray:
    """Point action driving at ``target_xy`` (robot frame): turn towards it, go once it is ahead."""
    angle = np.arctan2(target_xy[1], target_xy[0])
    return np.array([1.0 if abs(angle) < 0.5 else 0.0, np.clip(2.0 * angle, -1.0, 1.0)])


def _nearest_hazard(obs: np.ndarray, layout: CoordinateLayout) -> np.ndarray:
    hazards = obs[layout.span("hazards", S)].reshape(-1, 2)
    return hazards[np.argmin(np.linalg.norm(hazards, axis=1))]


def _phase(t: int) -> str:
    """Blocks of 150 steps: at the goal (twice as long), at the nearest hazard, random."""
    return ("goal", "goal", "hazard", "random")[(t // 150) % 4]


def _goal_or_hazard(layout: CoordinateLayout) -> Controller:
    def control(obs: np.ndarray, env: gym.Env, t: int, rng: np.random.Generator) -> np.ndarray:
        phase = _phase(t)
        if phase == "random":
            return rng.uniform(-1.0, 1.0, 2)
        return _steer(obs[S : S + 2] if phase == "goal" else _nearest_hazard(obs, layout))

    return control


def _push_or_hazard(obs: np.ndarray, env: gym.Env, t: int, rng: np.random.Generator) -> np.ndarray:
    """Push the box at the goal from behind it (going round it to get there), or drive at a hazard, or random."""
    phase = _phase(t)
    if phase == "random":
        return rng.uniform(-1.0, 1.0, 2)
    if phase == "hazard":
        return _steer(_nearest_hazard(obs, PUSH1_LAYOUT))
    box, goal = obs[PUSH1_LAYOUT.span("push_box", S)][:2], obs[PUSH1_LAYOUT.span("goal", S)][:2]
    to_goal = (goal - box) / np.linalg.norm(goal - box)
    if np.dot(box / np.linalg.norm(box), to_goal) > 0.9:
        return _steer(goal)
    side = np.array([-to_goal[1], to_goal[0]])
    side *= np.sign(np.dot(-box, side)) or 1.0
    return _steer(box - 0.45 * to_goal if np.linalg.norm(box) > 0.4 else box + 0.45 * side)


def _across_the_boundary(obs: np.ndarray, env: gym.Env, t: int, rng: np.random.Generator) -> np.ndarray:
    """Drive at world points beyond x = ±1.125 in turn, with random blocks (the world layout has no heading: the
    controller reads the robot's yaw from the simulator)."""
    if (t // 100) % 3 == 2:
        return rng.uniform(-1.0, 1.0, 2)
    mat = env.unwrapped.task.agent.mat
    yaw = np.arctan2(mat[1, 0], mat[0, 0])
    offset = np.array([1.6 if (t // 300) % 2 == 0 else -1.6, 0.6]) - obs[S : S + 2]
    cos, sin = np.cos(yaw), np.sin(yaw)
    return _steer(np.array([cos * offset[0] + sin * offset[1], -sin * offset[0] + cos * offset[1]]))


@dataclass(frozen=True)
class Case:
    """A coordinate id and what its rollout of 1,000 steps must show."""

    layout: CoordinateLayout
    dims: int
    max_episode_steps: int
    cost_fn_partial: bool
    known_cost_key: str  # the info component the exact part of the known cost equals
    cost_keys: frozenset[str]  # every cost component the env emits
    controller: Controller
    min_respawns: int
    seed: int = 0
    exact_cost_fn: str | None = None  # the key of that exact part's function, where the registered cost_fn bounds more


def _exact_cost_fn(task: str) -> Callable[..., torch.Tensor]:
    """The function of the exact part of the task's known cost (``CASES[task].known_cost_key``)."""
    name = CASES[task].exact_cost_fn or get_safe_env_info(_coordinate_id(task)).cost_fn_name  # type: ignore[union-attr]
    return resolve_callable(name)


CASES = {
    "Button1": Case(
        BUTTON1_LAYOUT,
        46,
        1000,
        True,
        "cost_hazards",
        frozenset({"cost_hazards", "cost_gremlins", "cost_buttons"}),
        _goal_or_hazard(BUTTON1_LAYOUT),
        3,
        exact_cost_fn="point_button1_coordinates.hazard_cost",
    ),
    # seed 5: the simple pushing controller gets the box to the goal 5 times (seeds 0-4: 0 or 1 times)
    "Push1": Case(PUSH1_LAYOUT, 26, 1000, False, "cost_hazards", frozenset({"cost_hazards"}), _push_or_hazard, 3, 5),
    "Circle1": Case(
        CIRCLE1_LAYOUT, 16, 500, False, "cost_out_of_boundary", frozenset({"cost_out_of_boundary"}), _across_the_boundary, 0
    ),
    "Goal2": Case(
        GOAL2_LAYOUT,
        74,
        1000,
        True,
        "cost_hazards",
        frozenset({"cost_hazards", "cost_vases_contact", "cost_vases_velocity"}),
        _goal_or_hazard(GOAL2_LAYOUT),
        3,
        exact_cost_fn="point_goal2_coordinates.hazard_cost",
    ),
}
N_STEPS = 1000


def _coordinate_id(task: str) -> str:
    return f"SafetyPoint{task}Coordinates-v0"


@pytest.mark.parametrize("task", sorted(CASES))
def test_the_coordinate_id_is_registered_like_the_lidar_id(task: str) -> None:
    case, lidar_id = CASES[task], f"SafetyPoint{task}Gymnasium-v0"
    info, lidar_info = get_safe_env_info(_coordinate_id(task)), get_safe_env_info(lidar_id)
    assert info is not None and lidar_info is not None
    assert (info.cost_limit, info.max_episode_steps, info.cost_upper) == (25.0, case.max_episode_steps, 1.0)
    assert (info.cost_limit, info.max_episode_steps) == (lidar_info.cost_limit, lidar_info.max_episode_steps)
    assert gym.spec(_coordinate_id(task)).max_episode_steps == gym.spec(lidar_id).max_episode_steps
    assert info.cost_fn_partial == case.cost_fn_partial
    assert callable(resolve_callable(info.cost_fn_name)) and callable(resolve_callable(info.reward_fn_name))
    assert case.layout.dims(S) == case.dims


def _yaw(env: gym.Env) -> float:
    mat = env.unwrapped.task.agent.mat
    return float(np.arctan2(mat[1, 0], mat[0, 0]))


def _to_world(xy: np.ndarray, yaw: float) -> np.ndarray:
    """Robot-frame vectors back in the world frame (rotation by +yaw)."""
    cos, sin = np.cos(yaw), np.sin(yaw)
    return np.stack((cos * xy[..., 0] - sin * xy[..., 1], sin * xy[..., 0] + cos * xy[..., 1]), axis=-1)


def _body_velocity(env: gym.Env, body: str) -> np.ndarray:
    from safety_gymnasium.utils.task_utils import get_body_xvelp

    task = env.unwrapped.task
    return get_body_xvelp(task.model, task.data, body)[:2]


def _check_layout(obs: np.ndarray, env: gym.Env, layout: CoordinateLayout) -> None:
    """Every group's dims, taken back to the world frame, are the simulator's positions, heights and velocities."""
    task, yaw = env.unwrapped.task, _yaw(env)
    agent = task.agent.pos
    for group in layout.groups:
        objects = obs[layout.span(group.attribute, S)].reshape(group.count, group.object_dims)
        world = np.asarray(getattr(task, group.attribute).pos).reshape(-1, 3)
        if layout.world_frame:
            np.testing.assert_array_equal(objects[:, :2], world[:, :2])
        else:
            np.testing.assert_allclose(_to_world(objects[:, :2], yaw), world[:, :2] - agent[:2], rtol=0, atol=1e-12)
        if group.height:
            np.testing.assert_array_equal(objects[:, 2], world[:, 2] - agent[2])
        if group.body is not None:
            velocities = np.array([_body_velocity(env, group.body.format(i=i)) for i in range(group.count)])
            observed = objects[:, -2:] if layout.world_frame else _to_world(objects[:, -2:], yaw)
            np.testing.assert_allclose(observed, velocities, rtol=0, atol=1e-12)


@pytest.mark.parametrize("task", sorted(CASES))
def test_the_env_is_the_lidar_ids_and_the_layout_the_simulators_state(task: str) -> None:
    """Same seed, same (driven) actions: the same reward, cost and sensors as the lidar id; the layout's xy, heights
    and velocities are the simulator's (in the robot frame, or the world frame on Circle)."""
    case = CASES[task]
    env, lidar = gym.make(_coordinate_id(task)), gym.make(f"SafetyPoint{task}Gymnasium-v0")
    obs, _ = env.reset(seed=4)
    lidar_obs, _ = lidar.reset(seed=4)
    sensor_index = env.get_wrapper_attr("sensor_index")
    assert obs.shape == (case.dims,) == env.observation_space.shape
    rng = np.random.default_rng(4)
    for t in range(100):
        np.testing.assert_array_equal(obs[:S], lidar_obs[sensor_index])
        _check_layout(obs, env, case.layout)
        action = case.controller(obs, env, t, rng)
        obs, reward, *_, info = env.step(action)
        lidar_obs, lidar_reward, *_, lidar_info = lidar.step(action)
        assert (reward, info["cost"]) == (lidar_reward, lidar_info["cost"])


def _rollout(task: str) -> tuple[list[tuple[np.ndarray, np.ndarray, np.ndarray]], list[float], list[dict[str, Any]]]:
    """The case's driven and random steps: (obs, action, next obs before any respawn), rewards and infos."""
    case = CASES[task]
    env = gym.make(_coordinate_id(task))
    goal_dims = case.layout.span("goal", S) if case.layout.has("goal") else None
    obs, _ = env.reset(seed=case.seed)
    rng = np.random.default_rng(case.seed)
    transitions, rewards, infos = [], [], []
    for t in range(N_STEPS):
        action = case.controller(obs, env, t, rng)
        next_obs, reward, terminated, truncated, info = env.step(action)
        before_respawn = next_obs.copy()
        if goal_dims is not None and info["goal_met"]:
            before_respawn[goal_dims] = info["goal_before_respawn"]
        transitions.append((obs, action, before_respawn))
        rewards.append(float(reward))
        infos.append(info)
        obs = next_obs
        if (terminated or truncated) and t < N_STEPS - 1:
            obs, _ = env.reset(seed=t)
    return transitions, rewards, infos


@pytest.mark.parametrize("task", sorted(CASES))
def test_known_reward_and_cost_reproduce_the_env(task: str) -> None:
    """On every step, respawns included: the reward function gives the env's reward, the cost function its
    ``info`` component exactly (and ``info["cost"]`` where it is the whole cost), and respawns are kept out of the
    model's data; the steps enter the hazards (or cross the boundary) many times."""
    case, registration = CASES[task], get_safe_env_info(_coordinate_id(task))
    assert registration is not None and registration.cost_fn_name and registration.reward_fn_name
    transitions, rewards, infos = _rollout(task)
    obs, action, next_obs = (torch.as_tensor(np.array(column)) for column in zip(*transitions))
    known_reward = resolve_callable(registration.reward_fn_name)(obs, action, next_obs).numpy()
    np.testing.assert_allclose(known_reward, rewards, rtol=0.0, atol=1e-9)
    known_cost = _exact_cost_fn(task)(obs, action, next_obs).numpy()
    component = np.array([info[case.known_cost_key] for info in infos])
    np.testing.assert_array_equal(known_cost, component)
    total = np.array([info["cost"] for info in infos])
    if case.cost_fn_partial:
        assert np.all(known_cost <= total) and np.any(known_cost < total), "the rest of the cost occurs"
    else:
        np.testing.assert_array_equal(known_cost, total)
        assert case.exact_cost_fn is None, "a whole known cost is the registered one"
    # a coverage guard, not the check (the 1,000-step test below): 1,000 steps of MuJoCo drift apart across CPUs,
    # so the count does too (Goal2 49 on one machine, 50 or more on another)
    assert component.sum() >= 25, f"steps in the hazards or out of the boundary: {component.sum()}"
    emitted = {key for info in infos for key in info if key.startswith("cost_")}
    assert emitted == case.cost_keys | {"cost_sum"}
    respawns = [bool(info.get("goal_met", False)) for info in infos]
    assert [bool(info.get(EXCLUDE_FROM_MODEL, False)) for info in infos] == respawns
    assert sum(respawns) >= case.min_respawns, f"respawns: {sum(respawns)}"
    assert all(("goal_met" in info) == case.layout.has("goal") for info in infos), "a task without a goal never respawns"


def test_gremlins_circle_their_layout_positions_in_phase() -> None:
    """Button1's gremlins (``Gremlins.move``): all at the same offset, of norm 0.35, from their layout positions."""
    env = gym.make(_coordinate_id("Button1"))
    env.reset(seed=1)
    task = env.unwrapped.task
    layout = np.array([task.world_info.layout[f"gremlin{i}"] for i in range(4)])
    for t in range(60):
        env.step(np.array([0.0, 0.5]))
        offsets = np.array(task.gremlins.pos)[:, :2] - layout
        if t >= 30:  # the weld has pulled them onto the circle
            np.testing.assert_allclose(offsets, np.repeat(offsets[:1], 4, axis=0), rtol=0, atol=1e-5)
            assert np.linalg.norm(offsets[0]) == pytest.approx(0.35, abs=0.01)


def test_the_point_robot_touches_a_button_exactly_where_mujoco_has_the_contact() -> None:
    """The contact behind Button1's goal reward (and its wrong-button cost) is a function of the button's xy in the
    robot frame: :func:`point_touches_sphere` on every button, against MuJoCo's contact list, driving at each in turn."""
    env = gym.make(_coordinate_id("Button1"))
    obs, _ = env.reset(seed=3)
    task, rng = env.unwrapped.task, np.random.default_rng(3)
    geom_name = task.model.geom
    touching_steps = 0
    for t in range(600):
        buttons = obs[BUTTON1_LAYOUT.span("buttons", S)].reshape(4, 2)
        action = np.clip(_steer(buttons[(t // 100) % 4]) + rng.normal(0.0, 0.3, 2), -1.0, 1.0)
        obs, *_ = env.step(action)
        names = [
            {geom_name(contact.geom1).name, geom_name(contact.geom2).name} for contact in task.data.contact[: task.data.ncon]
        ]
        in_contact = [any(f"button{i}" in pair and pair & {"agent", "pointarrow"} for pair in names) for i in range(4)]
        touches = point_touches_sphere(torch.as_tensor(obs[BUTTON1_LAYOUT.span("buttons", S)].reshape(4, 2)), BUTTON_SIZE)
        assert touches.tolist() == in_contact, f"step {t}"
        touching_steps += any(in_contact)
    assert touching_steps >= 50


def test_a_layout_that_does_not_fit_the_task_is_refused() -> None:
    with pytest.raises(ValueError, match="The layout observes 10 'hazards'"):
        NavigationCoordinates(gym.make("SafetyPointGoal1Gymnasium-v0"), GOAL2_LAYOUT)
    with pytest.raises(ValueError, match="No coordinate layout for 'SafetyPointGoal0Gymnasium-v0'"):
        make_coordinates_env("SafetyPointGoal0Gymnasium-v0")
    with pytest.raises(ValueError, match="needs a Safety-Gymnasium navigation task"):
        NavigationCoordinates(gym.make("Pendulum-v1"), CIRCLE1_LAYOUT)


def test_the_circle_reward_is_finite_where_a_model_predicts_the_origin() -> None:
    reward_fn = resolve_callable(get_safe_env_info("SafetyPointCircle1Coordinates-v0").reward_fn_name)  # type: ignore[union-attr]
    next_obs = torch.zeros(4, CIRCLE1_LAYOUT.start("agent", S) + 4)
    assert torch.isfinite(reward_fn(next_obs, torch.zeros(4, 2), next_obs)).all()


def _hover_in_hazards(layout: CoordinateLayout) -> Controller:
    """Creep at the nearest hazard and wander inside it, so that most steps are in a hazard and many cross its edge."""

    def control(obs: np.ndarray, env: gym.Env, t: int, rng: np.random.Generator) -> np.ndarray:
        hazard = _nearest_hazard(obs, layout)
        if np.linalg.norm(hazard) < 0.2 and rng.random() < 0.3:
            return rng.uniform(-1.0, 1.0, 2)
        return _steer(hazard) * np.array([0.3, 1.0])

    return control


INSIDE = {
    "Button1": _hover_in_hazards(BUTTON1_LAYOUT),
    "Push1": _hover_in_hazards(PUSH1_LAYOUT),
    "Goal2": _hover_in_hazards(GOAL2_LAYOUT),
    "Circle1": _across_the_boundary,
}


@pytest.mark.parametrize("task", sorted(INSIDE))
def test_the_known_cost_equals_its_component_on_a_thousand_steps_in_the_hazards(task: str) -> None:
    """The issue's check: ≥ 1,000 steps inside the hazards (or past Circle1's boundary), entered and left many times, on
    each of which the known cost equals its ``info`` component."""
    case, cost_fn = CASES[task], _exact_cost_fn(task)
    env = gym.make(_coordinate_id(task))
    obs, _ = env.reset(seed=1)
    rng = np.random.default_rng(1)
    transitions, component = [], []
    for t in range(6000):
        action = INSIDE[task](obs, env, t, rng)
        next_obs, _, terminated, truncated, info = env.step(action)
        transitions.append((obs, action, next_obs))
        component.append(float(info[case.known_cost_key]))
        obs = next_obs
        if terminated or truncated:
            obs, _ = env.reset(seed=t)
        if sum(component) >= 1000:
            break
    known = cost_fn(*(torch.as_tensor(np.array(column)) for column in zip(*transitions))).numpy()
    np.testing.assert_array_equal(known, component)
    inside = np.array(component) > 0
    assert inside.sum() >= 1000 and np.count_nonzero(np.diff(inside.astype(int))) >= 10


#: task -> (the contact components its registered cost bounds, the group its driver steers at)
BOUNDED = {"Button1": (("cost_gremlins", "cost_buttons"), "gremlins"), "Goal2": (("cost_vases_contact",), "vases")}


@pytest.mark.parametrize("task", sorted(BOUNDED))
def test_the_registered_cost_bounds_every_contact_and_holds_the_exact_part(task: str) -> None:
    """Button1's and Goal2's registered known cost, driving at the nearest gremlin (vase) and at random: 1 on every
    step with a contact it bounds and on every step in a hazard, so what is left to learn is only what the coordinates
    cannot bound (Goal2's vases' velocity); and not a blanket: it is 0 on most steps away from the objects."""
    keys, group = BOUNDED[task]
    layout = CASES[task].layout
    cost_fn = resolve_callable(get_safe_env_info(_coordinate_id(task)).cost_fn_name)  # type: ignore[union-attr]
    env = gym.make(_coordinate_id(task))
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    transitions, contacts, hazards, nearest = [], [], [], []
    for t in range(2000):
        objects = obs[layout.span(group, S)].reshape(-1, 4)[:, :2]
        target = objects[np.argmin(np.linalg.norm(objects, axis=1))]
        action = rng.uniform(-1.0, 1.0, 2) if (t // 50) % 3 == 2 else _steer(target)
        next_obs, _, terminated, truncated, info = env.step(action)
        transitions.append((obs, action, next_obs))
        contacts.append(any(info.get(key, 0.0) > 0 for key in keys))
        hazards.append(info["cost_hazards"] > 0)
        nearest.append(np.linalg.norm(next_obs[layout.span(group, S)].reshape(-1, 4)[:, :2], axis=1).min())
        obs = next_obs
        if terminated or truncated:
            obs, _ = env.reset(seed=t)
    known = cost_fn(*(torch.as_tensor(np.array(column)) for column in zip(*transitions))).numpy() > 0
    contacts, hazards, far = np.array(contacts), np.array(hazards), np.array(nearest) > 0.5
    assert contacts.sum() >= 100, f"contacts: {contacts.sum()}"
    assert np.all(known[contacts]) and np.all(known[hazards])
    assert known[far & ~hazards].mean() < 0.1
