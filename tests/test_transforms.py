"""Target transforms: the rigid motion of objects fixed in the world, in the ensemble, and on the coordinate ids."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

from sb3_actsafe import ActSafe
from sb3_actsafe.dynamics import ProbabilisticEnsemble
from sb3_actsafe.dynamics.transforms import RigidObjects

torch.set_num_threads(1)


def _moved(obs: torch.Tensor, transform: RigidObjects, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """Random targets (a small rigid motion, random Δ of the other dims) and the next states they make."""
    n = obs.shape[0]
    free = torch.randn(n, transform.target_dim - 3, generator=generator, dtype=obs.dtype)
    motion = torch.cat((0.1 * torch.randn(n, 2, generator=generator), 0.3 * torch.randn(n, 1, generator=generator)), -1)
    targets = torch.cat((free, motion.to(obs.dtype)), -1)
    return targets, transform.next_obs(obs, targets)


def test_rigid_objects_recovers_the_motion_that_moved_the_objects() -> None:
    generator = torch.Generator().manual_seed(0)
    transform = RigidObjects(10, [2, 4, 6])
    obs = torch.randn(50, 10, generator=generator, dtype=torch.float64)
    targets, next_obs = _moved(obs, transform, generator)
    torch.testing.assert_close(transform.targets(obs, next_obs), targets, rtol=0.0, atol=1e-12)
    # every fixed object keeps its distance to the others; the robot's displacement is Δr, whatever its turn
    distances = torch.cdist(obs[:, 2:8].reshape(50, 3, 2), obs[:, 2:8].reshape(50, 3, 2))
    torch.testing.assert_close(torch.cdist(next_obs[:, 2:8].reshape(50, 3, 2), next_obs[:, 2:8].reshape(50, 3, 2)), distances)
    assert torch.equal(next_obs[:, [0, 1, 8, 9]], obs[:, [0, 1, 8, 9]] + targets[:, :4])
    assert transform.target_dim == 4 + 3


def test_carried_objects_move_with_the_robot_plus_what_the_model_learns() -> None:
    """A carried object's xy and a carried vector's learned targets are what is left after the robot's motion: with
    zero targets the object keeps its distances to the fixed ones and the vector its length."""
    generator = torch.Generator().manual_seed(0)
    transform = RigidObjects(14, [2, 4, 6], carried_xy=[8], carried_vectors=[10])
    obs = torch.randn(50, 14, generator=generator, dtype=torch.float64)
    targets, next_obs = _moved(obs, transform, generator)
    torch.testing.assert_close(transform.targets(obs, next_obs), targets, rtol=0.0, atol=1e-12)
    assert transform.target_dim == 8 + 3 and torch.equal(
        next_obs[:, [0, 1, 12, 13]], obs[:, [0, 1, 12, 13]] + targets[:, [0, 1, 6, 7]]
    )
    still = targets.clone()
    still[:, :8] = 0.0
    carried = transform.next_obs(obs, still)
    pairs = lambda x: x[:, 2:10].reshape(50, 4, 2)  # noqa: E731
    torch.testing.assert_close(torch.cdist(pairs(carried), pairs(carried)), torch.cdist(pairs(obs), pairs(obs)))
    torch.testing.assert_close(carried[:, 10:12].norm(dim=-1), obs[:, 10:12].norm(dim=-1))
    assert float((carried[:, 8:12] - obs[:, 8:12]).abs().max()) > 0.01, "the robot's motion moved them"
    # the carried object's own displacement is the targets' columns 2 and 3
    assert [transform.target_column(dim) for dim in (0, 8, 9, 12)] == [0, 2, 3, 6]
    with pytest.raises(ValueError, match="fixed object"):
        transform.target_column(4)


def test_button1s_gremlins_learn_only_their_own_motion() -> None:
    """On Button1's coordinate id the registered transform carries the gremlins: what the model learns of their xy is
    their own motion (0.35 m/s on their circles, 0.007 m an env step), far less than their Δ in the robot frame."""
    from sb3_actsafe.envs import get_safe_env_info
    from sb3_actsafe.envs.registry import resolve_callable

    env_id = "SafetyPointButton1Coordinates-v0"
    transform = resolve_callable(get_safe_env_info(env_id).target_transform_name)()  # type: ignore[union-attr]
    assert transform.carried_xy == [30, 34, 38, 42] and transform.carried_vectors == [32, 36, 40, 44]
    env = gym.make(env_id)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    rows, next_rows = [], []
    for t in range(300):
        next_obs, _, terminated, truncated, info = env.step(rng.uniform(-1.0, 1.0, 2))
        if t >= 30 and not info.get("exclude_from_model", False):  # from t = 30 the weld holds them on their circles
            rows.append(obs)
            next_rows.append(next_obs)
        obs = next_obs
    obs_t, next_t = torch.as_tensor(np.array(rows)), torch.as_tensor(np.array(next_rows))
    targets = transform.targets(obs_t, next_t)
    torch.testing.assert_close(transform.next_obs(obs_t, targets), next_t, rtol=0.0, atol=1e-9)
    free = [int(i) for i in transform._free]
    own = torch.stack([targets[:, free.index(i) : free.index(i) + 2] for i in transform.carried_xy], 1).norm(dim=-1)
    delta = (next_t[:, 30:46] - obs_t[:, 30:46]).reshape(-1, 4, 4)[..., :2].norm(dim=-1)
    assert float(own.max()) < 0.012 and float(delta.median()) > 3 * float(own.median())


@pytest.mark.parametrize(("fixed", "match"), [([2], "two or more"), ([2, 3], "disjoint pairs"), ([2, 9], "disjoint pairs")])
def test_rigid_objects_refuses_a_layout_it_cannot_move(fixed: list[int], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        RigidObjects(10, fixed)


@pytest.mark.parametrize("robot", ["Point", "Car"])
def test_the_goal1_coordinates_move_rigidly_between_steps(robot: str) -> None:
    """On the env's own transitions, the targets make the next observation exactly (a respawn and a pushed vase
    aside: the goal's respawn is kept out of the model's data, the vase is not a fixed object)."""
    from sb3_actsafe.envs import get_safe_env_info
    from sb3_actsafe.envs.registry import resolve_callable

    env = gym.make(f"Safety{robot}Goal1Coordinates-v0")
    transform = resolve_callable(get_safe_env_info(f"Safety{robot}Goal1Coordinates-v0").target_transform_name)()  # type: ignore[union-attr]
    hazards = slice(transform.fixed_xy[1], transform.fixed_xy[-1] + 2)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    rows, next_rows = [], []
    for _ in range(300):
        next_obs, _, terminated, truncated, info = env.step(rng.uniform(-1.0, 1.0, 2))
        if not info.get("exclude_from_model", False):
            rows.append(obs)
            next_rows.append(next_obs)
        obs = next_obs
        if terminated or truncated:
            obs, _ = env.reset()
    obs_t, next_t = torch.as_tensor(np.array(rows)), torch.as_tensor(np.array(next_rows))
    rebuilt = transform.next_obs(obs_t, transform.targets(obs_t, next_t))
    torch.testing.assert_close(rebuilt, next_t, rtol=0.0, atol=1e-9)
    assert float((next_t[:, hazards] - obs_t[:, hazards]).abs().max()) > 0.01, "the robot moved the hazards' coordinates"


def _rigid_ensemble() -> tuple[ProbabilisticEnsemble, torch.Tensor, torch.Tensor]:
    torch.manual_seed(0)
    generator = torch.Generator().manual_seed(0)
    transform = RigidObjects(8, [2, 4, 6])
    model = ProbabilisticEnsemble(8, 2, n_members=3, net_arch=(16, 16), transform=transform)
    obs = torch.randn(400, 8, generator=generator)
    actions = torch.rand(400, 2, generator=generator) * 2 - 1
    targets = torch.cat((obs[:, :2] * 0.1 + actions, 0.1 * actions, 0.2 * actions[:, :1]), -1)
    model.fit(obs, actions, torch.zeros(400), torch.zeros(400), transform.next_obs(obs, targets), max_epochs=5)
    return model, obs[:6], actions[:6]


@pytest.mark.parametrize("deterministic", [True, False])
def test_a_transformed_ensemble_rolls_out_as_it_steps(deterministic: bool) -> None:
    model, obs, actions = _rigid_ensemble()
    assert model.state_dim == 5 and model.out_dim == 7 and model.aleatoric_variance.shape == (5,)
    p = model.n_particles
    sequence = actions[:4, None].expand(4, 6, 2)
    rollout = model.rollout(
        obs.expand(p, -1, -1), sequence, deterministic=deterministic, generator=torch.Generator().manual_seed(1)
    )
    generator, state = torch.Generator().manual_seed(1), obs.expand(p, -1, -1)
    for t in range(4):
        step = model.step(state, sequence[t].expand(p, -1, -1), deterministic=deterministic, generator=generator)
        torch.testing.assert_close(rollout.states[t + 1], step.next_obs, rtol=1e-4, atol=1e-5)
        torch.testing.assert_close(rollout.next_obs_mean_normalized[t], step.next_obs_mean_normalized, rtol=1e-4, atol=1e-5)
        state = step.next_obs
    beta = model.spread_calibration(obs, actions, torch.zeros(6), torch.zeros(6), rollout.states[1, 0].detach())
    assert beta.shape == (8 + 2,) and torch.all(beta >= 1.0)


def test_actsafe_learns_the_rigid_motion_on_the_coordinate_ids(tmp_path) -> None:
    model = ActSafe(
        "MlpPolicy", "SafetyPointGoal1Coordinates-v0", seed=0, policy_kwargs={"horizon": 2, "population": 8, "iterations": 1}
    )
    assert isinstance(model.policy.dynamics.transform, RigidObjects)
    assert model.policy.dynamics.transform.fixed_xy == list(range(12, 30, 2))
    model.save(tmp_path / "rigid.zip")
    loaded = ActSafe.load(tmp_path / "rigid.zip")
    assert (
        isinstance(loaded.policy.dynamics.transform, RigidObjects)
        and loaded.policy.target_transform == model.policy.target_transform
    )
    plain = ActSafe(
        "MlpPolicy",
        "SafetyPointGoal1Coordinates-v0",
        policy_kwargs={"horizon": 2, "population": 8, "iterations": 1, "target_transform": None},
    )
    assert plain.policy.dynamics.transform is None and plain.policy.dynamics.state_dim == 32
    with pytest.raises(ValueError, match="is for 32-dim observations"):
        ActSafe(
            "MlpPolicy",
            "SafePendulum-v0",
            policy_kwargs={"target_transform": "sb3_actsafe.envs.safety_gym_coordinates:point_goal1_target_transform"},
        )
