import gymnasium as gym
import numpy as np
import pytest
import torch

from sb3_actsafe.wrappers import ActionRepeat, CostWrapper


class CountingEnv(gym.Env):
    """Reward t and cost 0.5 * t at inner step t; ends after `length` steps."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (1,), np.float32)
    action_space = gym.spaces.Box(-1, 1, (1,), np.float32)

    def __init__(self, length=7, with_cost=True):
        self.length = length
        self.with_cost = with_cost

    def reset(self, seed=None, options=None):
        self.t = 0
        return np.zeros(1, np.float32), {}

    def step(self, action):
        self.t += 1
        info = {"marker": self.t}
        if self.with_cost:
            info["cost"] = 0.5 * self.t
        return np.full(1, self.t, np.float32), float(self.t), self.t >= self.length, False, info


def test_action_repeat_sums_reward_and_cost():
    env = ActionRepeat(CountingEnv(length=7), k=3)
    env.reset()
    # inner steps 1..3, 4..6, then 7 (episode ends early)
    expected = [(6.0, 3.0, 3, False), (15.0, 7.5, 6, False), (7.0, 3.5, 7, True)]
    for reward, cost, marker, terminated in expected:
        obs, r, term, trunc, info = env.step(np.zeros(1))
        assert r == reward and info["cost"] == cost and info["marker"] == marker and term == terminated
        assert obs[0] == marker


def test_action_repeat_without_cost_leaves_it_missing():
    env = ActionRepeat(CountingEnv(with_cost=False), k=2)
    env.reset()
    _, reward, _, _, info = env.step(np.zeros(1))
    assert reward == 3.0 and "cost" not in info


@pytest.mark.parametrize("k", [0, -1, 1.5])
def test_action_repeat_bad_k(k):
    with pytest.raises(ValueError, match="integer k >= 1"):
        ActionRepeat(CountingEnv(), k=k)


def test_cost_wrapper_uses_transition():
    def cost_fn(obs, action, next_obs):
        return (next_obs[..., 0] - obs[..., 0]) * 10 + action[..., 0]

    env = CostWrapper(CountingEnv(with_cost=False), cost_fn, cost_key="c")
    env.reset()
    _, _, _, _, info = env.step(np.array([0.25], np.float32))
    assert info["c"] == pytest.approx(10.25)
    assert info["marker"] == 1


def test_cost_wrapper_checks():
    with pytest.raises(TypeError, match="callable"):
        CostWrapper(CountingEnv(), cost_fn=3)
    env = CostWrapper(CountingEnv(), lambda o, a, n: torch.zeros(1))
    with pytest.raises(RuntimeError, match="before reset"):
        env.step(np.zeros(1))
