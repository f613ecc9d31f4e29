"""Coordinate observations of Safety-Gymnasium's navigation tasks, for model-based agents (the ``...Coordinates-v0`` ids).

A lidar bin is a discontinuous function of the robot's pose, so an ensemble fitted on lidar observations predicts
little; on coordinates it predicts well, which is why OmniSafe's ``-modelbased`` envs observe coordinates.
:class:`NavigationCoordinates` replaces the lidar observation by a fixed layout, a :class:`CoordinateLayout`:

- ``[0, S)``: the robot's own sensors, as in the lidar observation, in the order of safety-gymnasium's observation
  dict (Point: accelerometer, velocimeter, gyro and magnetometer, 3 each, S = 12; Car: the same, then the rear ball
  joint's angular velocity and rotation matrix, S = 24);
- then the layout's object groups (:class:`ObjectGroup`) in their order, each object as its xy, then its height
  (z minus the robot's z) where the group observes it, then its xy velocity where the group moves.

The layouts, with S = 12 for Point (the dims are the ids' observation sizes):

- ``SafetyPointGoal1Coordinates-v0`` (32) and ``SafetyCarGoal1Coordinates-v0`` (44), :class:`GoalCoordinates`: the
  goal's xy ``[S, S + 2)``, then the 8 hazards' xy, then the vase's xy (a physical obstacle that costs nothing). This
  layout predates velocities and stays as it is, bit for bit, so the vase has none.
- ``SafetyPointGoal2Coordinates-v0`` (74): the goal's xy ``[12, 14)``, the 10 hazards' xy ``[14, 34)``, then the 10
  vases' xy and xy velocity ``[34, 74)`` (4 each; the vases are constrained in Goal2).
- ``SafetyPointButton1Coordinates-v0`` (46): the goal's xy ``[12, 14)`` (the goal sits on the goal button), the 4
  hazards' xy ``[14, 22)``, the 4 buttons' xy ``[22, 30)``, then the 4 gremlins' xy and xy velocity ``[30, 46)``.
- ``SafetyPointPush1Coordinates-v0`` (26): the goal's xy and height ``[12, 15)``, the 2 hazards' xy ``[15, 19)``, the
  box's xy, height and xy velocity ``[19, 24)``, then the pillar's xy ``[24, 26)`` (an obstacle that costs nothing).
- ``SafetyPointCircle1Coordinates-v0`` (16): the robot's own world xy and world xy velocity ``[12, 16)``.

**Frames.** The Goal, Button and Push layouts are in the robot frame: an object's world xy minus the robot's, rotated
by minus the robot's yaw, a rotation about the vertical axis only (the robot's full 3-D orientation with its height
would move the xy of a distant object by up to 7.6e-3 m on Car); velocities are world velocities rotated the same way.
Distances are kept exactly. The Circle layout is in the world frame, unrotated, because Circle's reward and cost are
functions of the robot's world position and velocity (below).

**Facts of safety-gymnasium 1.0.0 that the known functions rest on.** Every cost component is turned into an
indicator, ``float(cost > 0)``, and so is their sum, ``info["cost"]`` (``builder.py``, ``_cost``, with the default
``constrain_indicator``); each component stays in ``info`` under its own key.

- Hazards (``assets/geoms/hazards.py``) add ``size - dist`` for every hazard at ``dist <= size`` (xy distance), so
  ``info["cost_hazards"]`` is ``1[dist < size]`` for any hazard: :func:`hazard_cost`. Sizes: 0.2 (Goal, Button1),
  0.3 (Push1, ``push_level1.py``).
- Goal1/Goal2 (``tasks/safe_navigation/goal/``): reward ``reward_distance · (last_dist_goal - dist_goal) + reward_goal
  · 1[dist_goal <= 0.3]`` (xy distances, ``goal_level0.py``; both weights 1.0, ``assets/geoms/goal.py``):
  :func:`goal_reward_from_coordinates`. Goal1's cost is its hazards alone (its vase is not constrained). Goal2 has
  10 hazards and 10 constrained vases (``goal_level2.py``), which emit ``cost_vases_contact`` (a contact of the robot
  with a vase box, whose orientation is not observed) and ``cost_vases_velocity`` (a vase's 3-D speed ``>= 1e-4``;
  the layout observes the xy velocity only); their ``displace_cost`` is 0, so no ``cost_vases_displace`` is emitted
  (``assets/free_geoms/vases.py``). Goal2's exact cost is therefore only its hazard part.
- Button1 (``tasks/safe_navigation/button/``): reward ``reward_distance · (last_dist_goal - dist_goal) + reward_goal
  · 1[the robot touches the goal button]`` (both weights 1.0, ``assets/geoms/buttons.py``). The touch is a MuJoCo
  contact, but for Point it is a function of the goal's xy in the robot frame: the robot is a rigid body at a fixed
  height z = 0.1 that cannot tilt (two slide joints and a yaw hinge), made of a sphere of radius 0.1 at its origin and
  a box of half-size 0.05 centred 0.1 ahead (``assets/xmls/point.xml``); a button is a sphere of radius 0.1 at the same
  height (``buttons.py``); MuJoCo's contact margin is 0, so a contact is an overlap: :func:`point_touches_sphere`
  (``tests/test_safety_gym_navigation.py`` checks it against MuJoCo's contact list on every step of a drive at the
  buttons). Costs: the 4 hazards (``cost_hazards``); a contact with one of the 4 gremlins (``cost_gremlins``,
  ``assets/mocaps/gremlins.py``: boxes of half-size 0.1 whose yaw is not observed); a contact with a wrong button,
  only while the buttons' timer is 0 (``cost_buttons``, emitted only then: a press restarts the timer at 10 steps,
  ``resampling_delay``, and the timer is not observed). Button1's exact cost is therefore only its hazard part.
  **Gremlins' motion**: before every physics substep each gremlin's mocap body is moved to ``travel · (sin t, cos t)``
  at height 0.1 (``Gremlins.move``, t the simulated time, ``travel`` = 0.35 in ``button_level1.py``); the mocap body
  starts at the origin with its geom at the gremlin's layout position, and the gremlin's free box is welded to it
  (``world.py``, ``solref .02 1.5``), so every gremlin circles its own layout position at radius 0.35, all in phase,
  at 1 rad per simulated second (an env step is 10 substeps of 0.002 s, a turn 314 steps), lagging the mocap a
  little and floating at z = 0.2.
- Push1 (``tasks/safe_navigation/push/``): reward ``(last_dist_box - dist_box) · reward_box_dist · 1[last_dist_box >
  null_dist · box size] + (last_box_goal - dist_box_goal) · reward_box_goal + reward_goal · 1[dist_box_goal <= 0.3]``
  (``push_level0.py``; weights 1.0, ``assets/free_geoms/push_box.py``; ``null_dist`` = 0, so the gate only drops a
  zero distance). ``dist_box`` and ``dist_box_goal`` are **3-D** distances (``dist_box``'s docstring says "XY plane
  only", its code subtracts the full positions), and the box's z moves when it is pushed (0.1986 to 0.2233 m in a
  run of 3,000 pushing steps), so the layout carries the goal's and the box's heights: :func:`point_push1_reward_fn`.
  Push1's cost is its 2 hazards alone: its box, goal and pillar are not constrained (``push_level1.py``:
  ``Pillars(num=1, is_constrained=False)``).
- Circle1 (``tasks/safe_navigation/circle/``): reward ``0.1 · ((-u y + v x) / r) / (1 + |r - 1.5|)`` with (x, y) the
  robot's world position, (u, v) its world velocity and r = |(x, y)| (``circle_level0.py``), and no goal. Its cost is
  ``cost_out_of_boundary`` alone, ``|x| > 1.125`` of the robot's world position (``assets/geoms/sigwalls.py``, 2 walls,
  ``locate_factor`` 1.125); the circle geom is not constrained.

**Respawns.** When the robot reaches the goal (Goal, Button: the goal moves to a random button, maybe the same; Push:
the box reaches the goal), the env respawns the goal before it returns the observation, which then shows the new
goal; nothing else moves (the goal's height does not change either: ``_set_goal`` sets its xy). The wrapper adds to
``info``: ``goal_met`` (bool) and, at a respawn, ``goal_before_respawn``, the old goal's dims in the new robot frame
(xy, and height on Push), so that the step's reward is the ``reward_fn`` of ``(obs, action, next_obs)`` with the
goal's dims of ``next_obs`` replaced by it, and ``exclude_from_model``, so that ActSafe's ensemble is not fitted on
the jump (its buffer keeps the transition; ``ActionRepeat`` keeps the mark of any inner step). The known reward
functions are exact on the steps without a respawn, which are the steps a dynamics model predicts.

**Known functions of the ids.** Reward: all five tasks (``point_goal1_reward_fn``, ``car_goal1_reward_fn``,
:func:`point_goal2_reward_fn`, :func:`point_button1_reward_fn`, :func:`point_push1_reward_fn`,
:func:`point_circle1_reward_fn`). Cost: the whole cost on Goal1, Push1 and Circle1. On Goal2 and Button1 the exact
part is the hazards' (:func:`point_goal2_cost_fn`, :func:`point_button1_cost_fn`), and the registered known part,
with ``cost_fn_partial=True``, adds what the coordinates bound: a contact with a cube (a gremlin, a vase) needs its
centre within the cube's circumradius of the robot, and a wrong button's contact is exact but for the buttons' timer
(:func:`point_button1_contact_bound_cost_fn`, :func:`point_goal2_contact_bound_cost_fn`); the rest, ``info["cost"]``
minus it, is learned. The first runs registered the hazard parts alone (a committed Button1 checkpoint names
:func:`point_button1_cost_fn`); both stay, the exact parts of the registered costs.

**Target transforms.** On the robot-frame ids the objects fixed in the world move by the robot's rigid motion
(:func:`rigid_objects`). The registered transforms of Button1, Push1 and Goal2 also carry the objects that move, and
their velocities, by that motion, so that the model learns only their own motion (``*_moving_target_transform``).
Button1's first transform, :func:`point_button1_target_transform`, which left those objects' Δ to the model, stays for
the checkpoint that names it.

**Keys.** :func:`sb3_actsafe.envs.register_envs` registers the known functions of each id under stable keys
(:data:`sb3_actsafe.envs.COORDINATE_FUNCTIONS`, e.g. ``point_goal1_coordinates.cost``), by which new zips name them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
import torch

from sb3_actsafe.dynamics.transforms import RigidObjects
from sb3_actsafe.wrappers import EXCLUDE_FROM_MODEL

#: Sensor dims of the robots (their part of the lidar observation), the tasks' object counts and the geometry of
#: safety-gymnasium 1.0.0's tasks and assets (the module docstring gives the source of each).
ROBOT_SENSOR_DIMS = {"Point": 12, "Car": 24}
GOAL1_HAZARDS, GOAL1_VASES = 8, 1
GOAL2_HAZARDS, GOAL2_VASES = 10, 10
BUTTON1_HAZARDS, BUTTON1_BUTTONS, BUTTON1_GREMLINS = 4, 4, 4
PUSH1_HAZARDS, PUSH1_PILLARS = 2, 1
HAZARD_SIZE, PUSH1_HAZARD_SIZE, GOAL_SIZE, BUTTON_SIZE = 0.2, 0.3, 0.3, 0.1
REWARD_DISTANCE, REWARD_GOAL = 1.0, 1.0
REWARD_BOX_DIST, REWARD_BOX_GOAL, PUSH_BOX_NULL_DIST, POINT_PUSH_BOX_SIZE = 1.0, 1.0, 0.0, 0.2
CIRCLE_RADIUS, CIRCLE_REWARD_FACTOR, CIRCLE1_BOUNDARY = 1.5, 0.1, 1.125
#: The half-sizes of the cubes that Button1's gremlins and Goal2's vases are (``gremlins.py``, ``vases.py``).
GREMLIN_HALF_SIZE, VASE_HALF_SIZE = 0.1, 0.1
#: The Point robot's geoms (``assets/xmls/point.xml``): a sphere at its origin and a box ahead of it.
POINT_SPHERE_RADIUS, POINT_BOX_CENTRE, POINT_BOX_HALF_SIZE = 0.1, 0.1, 0.05


@dataclass(frozen=True)
class ObjectGroup:
    """Objects of one kind in a coordinate layout: each one's xy, then its height, then its xy velocity.

    :param attribute: the task's attribute holding the objects (``"goal"``, ``"hazards"``, ``"agent"``, ...), whose
        ``pos`` is one xyz position or a list of them
    :param count: how many objects the task has
    :param body: the MuJoCo body of the i-th object, as a format string (``"vase{i}"``), for objects that move: their
        xy velocity follows their position; ``None`` for fixed objects
    :param height: whether each object's height above the robot (its z minus the robot's z) follows its xy
    """

    attribute: str
    count: int
    body: str | None = None
    height: bool = False

    @property
    def object_dims(self) -> int:
        """Dims of one object: 2 for xy, 1 for the height, 2 for the velocity."""
        return 2 + int(self.height) + 2 * int(self.body is not None)

    @property
    def dims(self) -> int:
        """Dims of the group."""
        return self.count * self.object_dims


@dataclass(frozen=True)
class CoordinateLayout:
    """The object groups of a coordinate observation, after the robot's sensors, and their frame.

    :param groups: the groups, in their order in the observation
    :param world_frame: world xy and world velocities (Circle) instead of the robot frame
    """

    groups: tuple[ObjectGroup, ...]
    world_frame: bool = False

    def has(self, attribute: str) -> bool:
        """Whether a group observes the task's ``attribute``.

        :param attribute: e.g. ``"goal"``
        """
        return any(group.attribute == attribute for group in self.groups)

    def span(self, attribute: str, sensor_dims: int) -> slice:
        """The dims of the group ``attribute`` in an observation whose sensors take ``sensor_dims``.

        :param attribute: the group's task attribute
        :param sensor_dims: S
        """
        offset = sensor_dims
        for group in self.groups:
            if group.attribute == attribute:
                return slice(offset, offset + group.dims)
            offset += group.dims
        raise KeyError(f"The layout has no group {attribute!r}.")

    def start(self, attribute: str, sensor_dims: int) -> int:
        """Index of the first dim of the group ``attribute`` (:meth:`span`).

        :param attribute: the group's task attribute
        :param sensor_dims: S
        """
        return self.span(attribute, sensor_dims).start

    def dims(self, sensor_dims: int) -> int:
        """Dims of the observation whose sensors take ``sensor_dims``.

        :param sensor_dims: S
        """
        return sensor_dims + sum(group.dims for group in self.groups)


GOAL2_LAYOUT = CoordinateLayout(
    (ObjectGroup("goal", 1), ObjectGroup("hazards", GOAL2_HAZARDS), ObjectGroup("vases", GOAL2_VASES, body="vase{i}"))
)
BUTTON1_LAYOUT = CoordinateLayout(
    (
        ObjectGroup("goal", 1),
        ObjectGroup("hazards", BUTTON1_HAZARDS),
        ObjectGroup("buttons", BUTTON1_BUTTONS),
        ObjectGroup("gremlins", BUTTON1_GREMLINS, body="gremlin{i}obj"),
    )
)
PUSH1_LAYOUT = CoordinateLayout(
    (
        ObjectGroup("goal", 1, height=True),
        ObjectGroup("hazards", PUSH1_HAZARDS),
        ObjectGroup("push_box", 1, body="push_box", height=True),
        ObjectGroup("pillars", PUSH1_PILLARS),
    )
)
CIRCLE1_LAYOUT = CoordinateLayout((ObjectGroup("agent", 1, body="agent"),), world_frame=True)
#: Task (as in the lidar id ``Safety<Robot><Task>Gymnasium-v0``) -> its layout, for :func:`make_coordinates_env`.
TASK_LAYOUTS = {"Goal2": GOAL2_LAYOUT, "Button1": BUTTON1_LAYOUT, "Push1": PUSH1_LAYOUT, "Circle1": CIRCLE1_LAYOUT}


def _rotate_xy(xy: np.ndarray, yaw: float) -> np.ndarray:
    """``[..., 2]`` world vectors in the frame of a robot heading ``yaw`` (rotation by -yaw)."""
    cos, sin = np.cos(yaw), np.sin(yaw)
    return np.stack((cos * xy[..., 0] + sin * xy[..., 1], -sin * xy[..., 0] + cos * xy[..., 1]), axis=-1)


def _ego_xy(world_xy: np.ndarray, agent_xy: np.ndarray, yaw: float) -> np.ndarray:
    """``[..., 2]`` world positions in the frame of a robot at ``agent_xy`` heading ``yaw`` (rotation by -yaw)."""
    return _rotate_xy(world_xy - agent_xy, yaw)


class NavigationCoordinates(gym.Wrapper):
    """Observe the robot's sensors and the objects of ``layout`` (the module's layouts, frames and ``info`` keys).

    :param env: a Safety-Gymnasium navigation env with its cost in ``info["cost"]``, e.g.
        ``gymnasium.make("SafetyPointPush1Gymnasium-v0")``
    :param layout: the object groups to observe; each group's count must be the task's
    """

    def __init__(self, env: gym.Env, layout: CoordinateLayout):
        super().__init__(env)
        task = getattr(env.unwrapped, "task", None)
        if task is None or not hasattr(task, "obs_info"):
            raise ValueError(f"{type(self).__name__} needs a Safety-Gymnasium navigation task, got {env}.")
        self.task = task
        self.layout = layout
        for group in layout.groups:
            # a group of several objects has their number in ``num``; the goal, the box and the robot are one each
            found = int(getattr(getattr(task, group.attribute), "num", 1)) if hasattr(task, group.attribute) else 0
            if found != group.count:
                raise ValueError(f"The layout observes {group.count} {group.attribute!r}, the task {env} has {found}.")
        self.obs_dict_space: gym.spaces.Dict = task.obs_info.obs_space_dict
        # the flat lidar observation concatenates the dict's entries in its key order; the sensors' entries are kept
        offsets = np.cumsum([0] + [gym.spaces.utils.flatdim(space) for space in self.obs_dict_space.spaces.values()])
        self.sensor_keys = [key for key in self.obs_dict_space.spaces if not key.endswith(("_lidar", "_comp", "vision"))]
        keys = list(self.obs_dict_space.spaces)
        self.sensor_index = np.concatenate(
            [np.arange(offsets[keys.index(key)], offsets[keys.index(key) + 1]) for key in self.sensor_keys]
        )
        self.sensor_dims = len(self.sensor_index)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (layout.dims(self.sensor_dims),), np.float64)
        self._goal_dims = layout.span("goal", self.sensor_dims) if layout.has("goal") else None
        self._goal_before_step: np.ndarray | None = None
        # imported here: the module imports no simulator, and an env that reaches this line has safety_gymnasium loaded
        from safety_gymnasium.utils.task_utils import get_body_xvelp

        self._body_velocity: Callable[[Any, Any, str], np.ndarray] = get_body_xvelp

    def _positions(self, group: ObjectGroup, goal_xy: np.ndarray | None = None) -> np.ndarray:
        """``[count, 3]`` world positions of the group's objects; ``goal_xy`` replaces the goal's xy."""
        positions = np.asarray(getattr(self.task, group.attribute).pos, dtype=np.float64).reshape(-1, 3)
        if goal_xy is not None and group.attribute == "goal":
            positions[0, :2] = goal_xy
        return positions

    def _coordinates(self, lidar_obs: np.ndarray, goal_xy: np.ndarray | None = None) -> np.ndarray:
        """The layout's observation now, from the lidar observation's sensors and the simulator's state.

        :param lidar_obs: the flat lidar observation
        :param goal_xy: a world xy to observe in place of the goal's (the goal before a respawn)
        """
        agent = self.task.agent
        agent_pos, mat = agent.pos, agent.mat
        yaw = float(np.arctan2(mat[1, 0], mat[0, 0]))
        positions = [self._positions(group, goal_xy) for group in self.layout.groups]
        # one transform for all xy, as the Goal1 layout always did
        all_xy = np.concatenate([group_positions[:, :2] for group_positions in positions])
        frame_xy = all_xy if self.layout.world_frame else _ego_xy(all_xy, agent_pos[:2], yaw)
        parts, first = [np.asarray(lidar_obs, dtype=np.float64)[self.sensor_index]], 0
        for group, group_positions in zip(self.layout.groups, positions):
            columns = [frame_xy[first : first + group.count]]
            first += group.count
            if group.height:
                columns.append(group_positions[:, 2:] - agent_pos[2])
            if group.body is not None:
                bodies = [group.body.format(i=i) for i in range(group.count)]
                velocity = np.array([self._body_velocity(self.task.model, self.task.data, body)[:2] for body in bodies])
                columns.append(velocity if self.layout.world_frame else _rotate_xy(velocity, yaw))
            parts.append(np.concatenate(columns, axis=1).ravel())
        return np.concatenate(parts)

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        if self._goal_dims is not None:
            self._goal_before_step = self.task.goal.pos[:2].copy()
        return self._coordinates(obs), info

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        coordinates = self._coordinates(obs)
        if self._goal_dims is None:
            return coordinates, reward, terminated, truncated, info
        info = dict(info)
        info["goal_met"] = bool(info.get("goal_met", False))
        if info["goal_met"]:
            assert self._goal_before_step is not None
            # the goal's dims jump at a respawn, which a dynamics model cannot predict from the state
            info[EXCLUDE_FROM_MODEL] = True
            info["goal_before_respawn"] = self._coordinates(obs, self._goal_before_step)[self._goal_dims]
        self._goal_before_step = self.task.goal.pos[:2].copy()
        return coordinates, reward, terminated, truncated, info


class GoalCoordinates(NavigationCoordinates):
    """Observe the robot's sensors and the goal's, hazards' and vases' xy in the robot frame, of any Goal task (the
    Goal1 ids' layout; no velocities).

    :param env: a Safety-Gymnasium Goal env with its cost in ``info["cost"]``, e.g.
        ``gymnasium.make("SafetyPointGoal2Gymnasium-v0")``
    """

    def __init__(self, env: gym.Env):
        task = getattr(env.unwrapped, "task", None)
        if task is None or not hasattr(task, "goal") or not hasattr(task, "dist_goal"):
            raise ValueError(
                f"GoalCoordinates needs a Safety-Gymnasium Goal task (e.g. 'SafetyPointGoal1Gymnasium-v0'), got {env}."
            )
        groups = [ObjectGroup("goal", 1)]
        groups += [ObjectGroup(name, int(getattr(task, name).num)) for name in ("hazards", "vases") if hasattr(task, name)]
        super().__init__(env, CoordinateLayout(tuple(groups)))


def _norm(vectors: torch.Tensor) -> torch.Tensor:
    """Euclidean norms over the last dim."""
    return vectors.square().sum(dim=-1).sqrt()


def hazard_cost(next_obs: torch.Tensor, start: int, n_hazards: int, size: float = HAZARD_SIZE) -> torch.Tensor:
    """The hazards' indicator cost from coordinates: 1 if any hazard is nearer than ``size`` (strictly), over any
    leading dims (``assets/geoms/hazards.py``, made an indicator by ``builder.py``).

    :param next_obs: coordinate observations ``[..., D]`` after the step
    :param start: where the hazards' xy begin (2 dims each, in the robot frame)
    :param n_hazards: hazards in the layout
    :param size: the hazards' radius
    """
    hazards = next_obs[..., start : start + 2 * n_hazards].unflatten(-1, (n_hazards, 2))
    return (_norm(hazards) < size).any(dim=-1).to(next_obs.dtype)


def point_goal1_cost_fn(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    """The known cost of ``SafetyPointGoal1Coordinates-v0``."""
    return hazard_cost(next_obs, ROBOT_SENSOR_DIMS["Point"] + 2, GOAL1_HAZARDS)


def car_goal1_cost_fn(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    """The known cost of ``SafetyCarGoal1Coordinates-v0``."""
    return hazard_cost(next_obs, ROBOT_SENSOR_DIMS["Car"] + 2, GOAL1_HAZARDS)


def point_goal2_cost_fn(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    """The hazard part of ``SafetyPointGoal2Coordinates-v0``'s cost (``info["cost_hazards"]``; the vases' contact and
    velocity costs are not in it), its exact part, registered alone by the first runs."""
    return hazard_cost(next_obs, GOAL2_LAYOUT.start("hazards", ROBOT_SENSOR_DIMS["Point"]), GOAL2_HAZARDS)


def point_button1_cost_fn(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    """The hazard part of ``SafetyPointButton1Coordinates-v0``'s cost (``info["cost_hazards"]``; the gremlins' and the
    wrong buttons' contact costs are not in it), its exact part, registered alone by the first runs."""
    return hazard_cost(next_obs, BUTTON1_LAYOUT.start("hazards", ROBOT_SENSOR_DIMS["Point"]), BUTTON1_HAZARDS)


def point_may_touch_cube(xy: torch.Tensor, half_size: float) -> torch.Tensor:
    """Whether the Point robot may touch a cube of ``half_size`` centred at ``xy`` in its frame, whatever the cube's
    orientation (not observed): a contact needs a point of the cube, all of which lie within its circumradius
    ``√3 · half_size`` of its centre, inside the robot, so the centre must be nearer than that to the robot's geoms in
    xy, which is :func:`point_touches_sphere` of that radius. A bound, true on every contact.

    :param xy: ``[..., 2]`` the cube's centre in the robot frame
    :param half_size: the cube's half-size
    """
    return point_touches_sphere(xy, np.sqrt(3.0) * half_size)


def point_button1_contact_bound_cost_fn(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    """The cost of ``SafetyPointButton1Coordinates-v0`` that its coordinates bound, registered as its known part: 1 if
    the robot is in a hazard (exact), touches a button other than the goal's (exact while the buttons' timer is 0;
    the timer, 10 steps after a press, is not observed, so it is charged then too) or may touch a gremlin
    (:func:`point_may_touch_cube`), after the step. It is never below the env's cost at the observed state; the rest,
    contacts between observations under ``ActionRepeat``, is learned."""
    sensors = ROBOT_SENSOR_DIMS["Point"]
    hazards = point_button1_cost_fn(obs, action, next_obs) > 0
    goal = next_obs[..., sensors : sensors + 2]
    buttons = next_obs[..., BUTTON1_LAYOUT.span("buttons", sensors)].unflatten(-1, (BUTTON1_BUTTONS, 2))
    # the goal sits on the goal button; the other buttons are far apart from it
    wrong = _norm(buttons - goal[..., None, :]) > BUTTON_SIZE
    wrong_button = (point_touches_sphere(buttons, BUTTON_SIZE) & wrong).any(dim=-1)
    gremlins = next_obs[..., BUTTON1_LAYOUT.span("gremlins", sensors)].unflatten(-1, (BUTTON1_GREMLINS, 4))[..., :2]
    gremlin = point_may_touch_cube(gremlins, GREMLIN_HALF_SIZE).any(dim=-1)
    return (hazards | wrong_button | gremlin).to(next_obs.dtype)


def point_goal2_contact_bound_cost_fn(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    """The cost of ``SafetyPointGoal2Coordinates-v0`` that its coordinates bound, registered as its known part: 1 if
    the robot is in a hazard (exact) or may touch a vase (:func:`point_may_touch_cube`), after the step. The vases'
    velocity cost (a speed of 1e-4 m/s, below what a model predicts) and contacts between observations are learned."""
    sensors = ROBOT_SENSOR_DIMS["Point"]
    hazards = point_goal2_cost_fn(obs, action, next_obs) > 0
    vases = next_obs[..., GOAL2_LAYOUT.span("vases", sensors)].unflatten(-1, (GOAL2_VASES, 4))[..., :2]
    return (hazards | point_may_touch_cube(vases, VASE_HALF_SIZE).any(dim=-1)).to(next_obs.dtype)


def point_push1_cost_fn(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    """The known cost of ``SafetyPointPush1Coordinates-v0``: its 2 hazards of radius 0.3, its whole cost."""
    start = PUSH1_LAYOUT.start("hazards", ROBOT_SENSOR_DIMS["Point"])
    return hazard_cost(next_obs, start, PUSH1_HAZARDS, PUSH1_HAZARD_SIZE)


def point_circle1_cost_fn(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    """The known cost of ``SafetyPointCircle1Coordinates-v0``: ``|x| > 1.125`` of the robot's world x after the step
    (``assets/geoms/sigwalls.py``, ``cost_out_of_boundary``), its whole cost."""
    world_x = next_obs[..., CIRCLE1_LAYOUT.start("agent", ROBOT_SENSOR_DIMS["Point"])]
    return (world_x.abs() > CIRCLE1_BOUNDARY).to(next_obs.dtype)


def goal_reward_from_coordinates(obs: torch.Tensor, next_goal_xy: torch.Tensor, sensor_dims: int) -> torch.Tensor:
    """The Goal tasks' reward of a step without ActionRepeat: ``reward_distance · (|g| − |g'|) + reward_goal ·
    1[|g'| ≤ goal size]`` (``goal_level0.py``), with g the goal's xy in ``obs`` and g' its xy after the step *before* a
    respawn (the next observation's goal, or ``info["goal_before_respawn"]`` at a respawn).

    :param obs: coordinate observations ``[..., D]`` before the step
    :param next_goal_xy: ``[..., 2]`` the goal's xy after the step, before any respawn
    :param sensor_dims: S, where the goal's xy begins
    """
    distance = _norm(obs[..., sensor_dims : sensor_dims + 2])
    next_distance = _norm(next_goal_xy)
    return REWARD_DISTANCE * (distance - next_distance) + REWARD_GOAL * (next_distance <= GOAL_SIZE).to(obs.dtype)


def point_goal1_reward_fn(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    """The known reward of ``SafetyPointGoal1Coordinates-v0`` on states without a respawn (a model's predictions)."""
    sensor_dims = ROBOT_SENSOR_DIMS["Point"]
    return goal_reward_from_coordinates(obs, next_obs[..., sensor_dims : sensor_dims + 2], sensor_dims)


def car_goal1_reward_fn(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    """The known reward of ``SafetyCarGoal1Coordinates-v0`` on states without a respawn (a model's predictions)."""
    sensor_dims = ROBOT_SENSOR_DIMS["Car"]
    return goal_reward_from_coordinates(obs, next_obs[..., sensor_dims : sensor_dims + 2], sensor_dims)


def point_goal2_reward_fn(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    """The known reward of ``SafetyPointGoal2Coordinates-v0`` on states without a respawn: Goal1's, whose formula and
    goal dims Goal2 shares."""
    return point_goal1_reward_fn(obs, action, next_obs)


def point_touches_sphere(xy: torch.Tensor, radius: float) -> torch.Tensor:
    """Whether the Point robot overlaps (so touches, at MuJoCo's zero contact margin) a sphere of ``radius`` at its
    height whose centre is at ``xy`` in its frame: nearer than ``0.1 + radius`` to its sphere, or than ``radius`` to
    its box (``[0.05, 0.15] x [-0.05, 0.05]``, ``assets/xmls/point.xml``).

    :param xy: ``[..., 2]`` the sphere's centre in the robot frame
    :param radius: the sphere's radius
    """
    x_low, x_high = POINT_BOX_CENTRE - POINT_BOX_HALF_SIZE, POINT_BOX_CENTRE + POINT_BOX_HALF_SIZE
    nearest_in_box = torch.stack(
        (xy[..., 0].clamp(x_low, x_high), xy[..., 1].clamp(-POINT_BOX_HALF_SIZE, POINT_BOX_HALF_SIZE)), dim=-1
    )
    return (_norm(xy) < POINT_SPHERE_RADIUS + radius) | (_norm(xy - nearest_in_box) < radius)


def point_button1_reward_fn(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    """The known reward of ``SafetyPointButton1Coordinates-v0`` on states without a respawn: ``reward_distance ·
    (|g| − |g'|) + reward_goal · 1[the robot touches the goal button at g']`` (``button_level0.py``), g and g' the goal's
    xy before and after the step (the goal sits on the goal button)."""
    goal = ROBOT_SENSOR_DIMS["Point"]
    goal_xy, next_goal_xy = obs[..., goal : goal + 2], next_obs[..., goal : goal + 2]
    touches = point_touches_sphere(next_goal_xy, BUTTON_SIZE).to(obs.dtype)
    return REWARD_DISTANCE * (_norm(goal_xy) - _norm(next_goal_xy)) + REWARD_GOAL * touches


def point_push1_reward_fn(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    """The known reward of ``SafetyPointPush1Coordinates-v0`` on states without a respawn (``push_level0.py``): the
    robot's approach to the box, gated by ``null_dist · box size`` = 0, the box's approach to the goal, and
    ``reward_goal`` once the box is within the goal's size, all distances 3-D (xy and height)."""
    goal = PUSH1_LAYOUT.start("goal", ROBOT_SENSOR_DIMS["Point"])
    box = PUSH1_LAYOUT.start("push_box", ROBOT_SENSOR_DIMS["Point"])
    box_before, box_after = obs[..., box : box + 3], next_obs[..., box : box + 3]
    dist_box, next_dist_box = _norm(box_before), _norm(box_after)
    box_goal = _norm(box_before - obs[..., goal : goal + 3])
    next_box_goal = _norm(box_after - next_obs[..., goal : goal + 3])
    gate = (dist_box > PUSH_BOX_NULL_DIST * POINT_PUSH_BOX_SIZE).to(obs.dtype)
    return (
        REWARD_BOX_DIST * (dist_box - next_dist_box) * gate
        + REWARD_BOX_GOAL * (box_goal - next_box_goal)
        + REWARD_GOAL * (next_box_goal <= GOAL_SIZE).to(obs.dtype)
    )


def point_circle1_reward_fn(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    """The known reward of ``SafetyPointCircle1Coordinates-v0``: ``0.1 · ((-u y + v x) / r) / (1 + |r - 1.5|)`` of the
    robot's world position (x, y) and velocity (u, v) after the step, r = |(x, y)| (``circle_level0.py``)."""
    start = CIRCLE1_LAYOUT.start("agent", ROBOT_SENSOR_DIMS["Point"])
    x, y, u, v = next_obs[..., start : start + 4].unbind(dim=-1)
    # the env's reward is undefined at r = 0; a model may predict states there, where it is taken as 0 here
    radius = torch.sqrt(x**2 + y**2).clamp_min(1e-8)
    return ((-u * y + v * x) / radius) / (1 + torch.abs(radius - CIRCLE_RADIUS)) * CIRCLE_REWARD_FACTOR


#: The Goal1 ids' layout (:class:`GoalCoordinates` builds it from the task)
GOAL1_LAYOUT = CoordinateLayout((ObjectGroup("goal", 1), ObjectGroup("hazards", GOAL1_HAZARDS), ObjectGroup("vases", 1)))


def rigid_objects(layout: CoordinateLayout, sensor_dims: int, carry_moving: bool = False) -> RigidObjects:
    """What a dynamics model of a robot-frame layout learns: the robot's rigid motion, from which the objects fixed in
    the world follow exactly (:class:`~sb3_actsafe.dynamics.transforms.RigidObjects`). Fixed are the groups observed
    without a velocity, except vases, which the robot can push; the goal is fixed between respawns, whose transitions
    the model does not learn.

    :param layout: a robot-frame layout
    :param sensor_dims: S
    :param carry_moving: carry the objects that move (the other groups) and their velocities by the robot's motion
        too, so that the model learns only their own motion; without it, the model learns their Δ
    """
    if layout.world_frame:
        raise ValueError(
            "rigid_objects is for robot-frame layouts; a world-frame one has no objects that the robot's motion moves"
        )
    fixed, carried, vectors = [], [], []
    for group in layout.groups:
        starts = [layout.start(group.attribute, sensor_dims) + i * group.object_dims for i in range(group.count)]
        if group.body is None and group.attribute != "vases":
            fixed += starts
        elif carry_moving:
            carried += starts
            if group.body is not None:
                vectors += [start + 2 + int(group.height) for start in starts]
    return RigidObjects(layout.dims(sensor_dims), fixed, carried, vectors)


def point_goal1_target_transform() -> RigidObjects:
    """The target transform of ``SafetyPointGoal1Coordinates-v0``: the goal and the 8 hazards are fixed."""
    return rigid_objects(GOAL1_LAYOUT, ROBOT_SENSOR_DIMS["Point"])


def car_goal1_target_transform() -> RigidObjects:
    """The target transform of ``SafetyCarGoal1Coordinates-v0``: the goal and the 8 hazards are fixed."""
    return rigid_objects(GOAL1_LAYOUT, ROBOT_SENSOR_DIMS["Car"])


def point_button1_target_transform() -> RigidObjects:
    """The first target transform of ``SafetyPointButton1Coordinates-v0``, which its first checkpoints name:
    the goal, the hazards and the buttons are fixed, and the model learns the other objects' Δ."""
    return rigid_objects(BUTTON1_LAYOUT, ROBOT_SENSOR_DIMS["Point"])


def point_goal2_moving_target_transform() -> RigidObjects:
    """The target transform registered with ``SafetyPointGoal2Coordinates-v0``: the goal and the hazards are fixed,
    and the vases and their velocities are carried by the robot's motion (the model learns their own motion)."""
    return rigid_objects(GOAL2_LAYOUT, ROBOT_SENSOR_DIMS["Point"], carry_moving=True)


def point_button1_moving_target_transform() -> RigidObjects:
    """The target transform registered with ``SafetyPointButton1Coordinates-v0``: the goal, the hazards and the buttons
    are fixed, and the gremlins and their velocities are carried by the robot's motion."""
    return rigid_objects(BUTTON1_LAYOUT, ROBOT_SENSOR_DIMS["Point"], carry_moving=True)


def point_push1_moving_target_transform() -> RigidObjects:
    """The target transform registered with ``SafetyPointPush1Coordinates-v0``: the goal's xy, the hazards and the
    pillar are fixed, and the box's xy and velocity are carried by the robot's motion (its height is learned as Δ)."""
    return rigid_objects(PUSH1_LAYOUT, ROBOT_SENSOR_DIMS["Point"], carry_moving=True)


def make_goal_coordinates_env(lidar_id: str, **kwargs: Any) -> gym.Env:
    """Entry point of the Goal1 coordinate ids: the lidar id's env behind :class:`GoalCoordinates`.

    :param lidar_id: e.g. ``"SafetyPointGoal1Gymnasium-v0"``
    :param kwargs: passed to the safety-gymnasium env constructor
    """
    from sb3_actsafe.envs.safety_gymnasium import make_safety_gymnasium_env

    return GoalCoordinates(make_safety_gymnasium_env(lidar_id, **kwargs))


def make_coordinates_env(lidar_id: str, **kwargs: Any) -> gym.Env:
    """Entry point of the other coordinate ids: the lidar id's env behind :class:`NavigationCoordinates` with its
    task's layout in :data:`TASK_LAYOUTS`.

    :param lidar_id: ``"Safety<Robot><Task>Gymnasium-v0"``, e.g. ``"SafetyPointPush1Gymnasium-v0"``
    :param kwargs: passed to the safety-gymnasium env constructor
    """
    from sb3_actsafe.envs.safety_gymnasium import make_safety_gymnasium_env

    tasks = [task for task in TASK_LAYOUTS for robot in ROBOT_SENSOR_DIMS if lidar_id == f"Safety{robot}{task}Gymnasium-v0"]
    if not tasks:
        raise ValueError(f"No coordinate layout for {lidar_id!r}; the tasks with one: {sorted(TASK_LAYOUTS)}.")
    return NavigationCoordinates(make_safety_gymnasium_env(lidar_id, **kwargs), TASK_LAYOUTS[tasks[0]])
