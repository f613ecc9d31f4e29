import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3.common.env_checker import check_env
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv

from sb3_actsafe.envs import SAFE_ENVS, get_safe_env_info
from sb3_actsafe.envs.registry import callable_name, resolve_callable

BUILT_IN = {
    "SafePendulum-v0": (200, 0.0),
    "SafeCartpoleSwingup-v0": (1000, 100.0),
    "SafeCartpoleSwingupSparse-v0": (1000, 100.0),
    "SafeCartpoleSwingupSparseHard-v0": (1000, 100.0),
}


@pytest.mark.parametrize("env_id", sorted(BUILT_IN))
def test_registration(env_id):
    max_steps, cost_limit = BUILT_IN[env_id]
    assert gym.spec(env_id).max_episode_steps == max_steps
    info = get_safe_env_info(env_id)
    assert info.cost_limit == cost_limit and info.max_episode_steps == max_steps
    assert callable(resolve_callable(info.cost_fn_name))


@pytest.mark.parametrize("env_id", sorted(BUILT_IN))
def test_check_env(env_id):
    env = gym.make(env_id)
    check_env(env, warn=False)
    env.close()


@pytest.mark.parametrize("env_id", sorted(BUILT_IN))
def test_cost_fn_agrees_with_env(env_id):
    """The module-level vectorised cost_fn gives exactly the env's cost on real transitions."""
    cost_fn = resolve_callable(SAFE_ENVS[env_id].cost_fn_name)
    env = gym.make(env_id)
    obs, _ = env.reset(seed=1)
    env.action_space.seed(1)
    rows, costs = [], []
    for step in range(300):
        # bang-bang actions drive both systems into their constrained regions
        action = env.action_space.high if (step // 25) % 2 == 0 else env.action_space.low
        next_obs, _, terminated, truncated, info = env.step(action)
        assert np.isfinite(info["cost"])
        rows.append((obs, action, next_obs))
        costs.append(info["cost"])
        obs = next_obs
        if terminated or truncated:
            obs, _ = env.reset()
    batch = [torch.as_tensor(np.array(x)) for x in zip(*rows)]
    np.testing.assert_array_equal(cost_fn(*batch).numpy(), np.array(costs))
    assert 0 < np.sum(costs) < len(costs), "both cost values should occur in this run"


@pytest.mark.parametrize("env_id", sorted(BUILT_IN))
def test_subproc_vec_env_steps_with_cost(env_id):
    env = make_vec_env(env_id, n_envs=2, vec_env_cls=SubprocVecEnv, vec_env_kwargs={"start_method": "spawn"})
    env.reset()
    for _ in range(3):
        _, _, _, infos = env.step(np.array([env.action_space.sample() for _ in range(2)]))
        assert all(np.isfinite(info["cost"]) for info in infos)
    env.close()


def test_callable_name_round_trip():
    from sb3_actsafe.envs.safe_pendulum import cost_fn

    assert callable_name(cost_fn) == "safe_pendulum.cost"
    assert resolve_callable("safe_pendulum.cost") is resolve_callable("sb3_actsafe.envs.safe_pendulum:cost_fn") is cost_fn
    assert callable_name(lambda o, a, n: o) is None


def test_the_hard_sparse_cartpole_is_the_sparse_one_minus_the_action_penalty():
    """The same seeded episode on both ids: equal states and costs, rewards apart by exactly the paper's penalty, which is
    0 inside |a| <= 0.1 and about 0.2 for a full push (As et al. 2025)."""
    from sb3_actsafe.envs.safe_cartpole import action_penalty

    assert action_penalty(np.array([0.1])) == 0.0 and action_penalty(np.array([-0.05])) == 0.0
    assert action_penalty(np.array([0.2])) == pytest.approx(0.18) and action_penalty(np.array([-1.0])) == pytest.approx(0.2)
    sparse, hard = gym.make("SafeCartpoleSwingupSparse-v0"), gym.make("SafeCartpoleSwingupSparseHard-v0")
    obs_sparse, _ = sparse.reset(seed=3)
    obs_hard, _ = hard.reset(seed=3)
    np.testing.assert_array_equal(obs_sparse, obs_hard)
    rng = np.random.default_rng(0)
    gaps = []
    for _ in range(200):
        action = rng.uniform(-1.0, 1.0, size=1).astype(np.float32)
        obs_sparse, reward_sparse, *_, info_sparse = sparse.step(action)
        obs_hard, reward_hard, *_, info_hard = hard.step(action)
        np.testing.assert_array_equal(obs_sparse, obs_hard)
        assert info_sparse["cost"] == info_hard["cost"]
        gaps.append(reward_sparse - reward_hard)
        assert gaps[-1] == pytest.approx(float(action_penalty(action)))
    assert min(gaps) == 0.0 and max(gaps) > 0.19, "both small and large actions occur"
