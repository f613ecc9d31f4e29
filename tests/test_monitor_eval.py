import json

import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure
from stable_baselines3.common.monitor import load_results

from sb3_actsafe.common.evaluation import CostEvalCallback, evaluate_policy_with_cost
from sb3_actsafe.common.monitor import EpisodeCostTracker, VecCostMonitor


def test_episode_cost_tracker_counts_and_splits_warmup():
    tracker = EpisodeCostTracker(n_envs=2, cost_limit=1.0)
    tracker.update(np.array([1.0, 0.0]), np.array([False, False]), warmup=True)
    finished = tracker.update(np.array([1.0, 0.5]), np.array([True, False]), warmup=True)
    assert finished == [2.0]
    assert tracker.warmup_episodes == 1 and tracker.warmup_violating_episodes == 1
    # env 1's episode started in warm-up but ends under the learner: charged to training
    finished = tracker.update(np.array([0.0, 1.0]), np.array([False, True]), warmup=False)
    assert finished == [1.5]
    assert tracker.violating_episodes == 2 and tracker.warmup_violating_episodes == 1
    assert tracker.cumulative_cost == pytest.approx(3.5) and tracker.warmup_cumulative_cost == pytest.approx(2.5)
    logger = configure(None, [])
    tracker.record(logger)
    values = logger.name_to_value
    assert values["rollout/ep_cost_mean"] == pytest.approx(1.75)
    assert values["safety/violating_episodes"] == 2 and values["safety/warmup_violating_episodes"] == 1


def test_cost_monitor_csv_read_by_load_results(tmp_path):
    venv = make_vec_env("SafePendulum-v0", n_envs=2, seed=0)
    env = VecCostMonitor(venv, str(tmp_path), cost_limit=0.0, info_keywords=("TimeLimit.truncated",))
    env.reset()
    actions = np.full((2, 1), 2.0, dtype=np.float32)
    for _ in range(400):
        _, _, dones, infos = env.step(actions)
    env.close()
    frame = load_results(str(tmp_path))
    assert len(frame) == 4
    assert set(frame.columns) >= {"r", "l", "t", "c"}
    assert (frame["l"] == 200).all()
    np.testing.assert_allclose(sorted(frame["c"]), sorted(env.episode_costs), atol=1e-5)
    np.testing.assert_allclose(sorted(frame["r"]), sorted(env.episode_returns), atol=1e-4)
    assert frame["c"].max() > 0, "full torque spins the pendulum past |w| > 6"
    assert frame["TimeLimit.truncated"].all()
    header = json.loads((tmp_path / "monitor.csv").read_text().splitlines()[0][1:])
    assert header["cost_limit"] == 0.0 and header["env_id"] == "SafePendulum-v0"


class ConstantPolicy:
    def __init__(self, action):
        self.action = np.asarray(action, dtype=np.float32)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.tile(self.action, (len(obs), 1)), state


def _hand_count(action, seeds):
    """Run SafePendulum episodes by hand and count return and cost."""
    import gymnasium as gym

    returns, costs = [], []
    for seed in seeds:
        env = gym.make("SafePendulum-v0")
        env.reset(seed=seed)
        total_r = total_c = 0.0
        done = False
        while not done:
            _, r, term, trunc, info = env.step(np.asarray(action, dtype=np.float32))
            total_r += r
            total_c += info["cost"]
            done = term or trunc
        returns.append(total_r)
        costs.append(total_c)
    return returns, costs


def test_evaluate_policy_with_cost_matches_hand_count():
    env = make_vec_env("SafePendulum-v0", n_envs=1, seed=5)
    returns, lengths, costs = evaluate_policy_with_cost(
        ConstantPolicy([2.0]), env, n_eval_episodes=2, return_episode_rewards=True
    )
    # make_vec_env seeds env 0 with 5, then reset continues its RNG; a hand run reproduces the same seeds
    hand_returns, hand_costs = _hand_count([2.0], [5])
    assert lengths == [200, 200]
    assert returns[0] == pytest.approx(hand_returns[0], rel=1e-5)
    assert costs[0] == hand_costs[0] and costs[0] > 0


def test_evaluate_ppo_model_against_hand_count():
    env = make_vec_env("SafePendulum-v0", n_envs=2, seed=0)
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=32, n_epochs=1, seed=0)
    model.learn(64)
    episode_returns, _, episode_costs = evaluate_policy_with_cost(model, env, n_eval_episodes=4, return_episode_rewards=True)
    mean_reward, _, mean_cost = evaluate_policy_with_cost(model, env, n_eval_episodes=4)
    assert len(episode_costs) == 4
    # hand count: replay the deterministic policy in fresh envs with the same per-episode starts
    eval_env = make_vec_env("SafePendulum-v0", n_envs=1, seed=123)
    obs = eval_env.reset()
    total_r = total_c = 0.0
    for _ in range(200):
        action, _ = model.predict(obs, deterministic=True)
        obs, r, _, infos = eval_env.step(action)
        total_r += r[0]
        total_c += infos[0]["cost"]
    single_returns, _, single_costs = evaluate_policy_with_cost(
        model, make_vec_env("SafePendulum-v0", n_envs=1, seed=123), n_eval_episodes=1, return_episode_rewards=True
    )
    assert single_returns[0] == pytest.approx(total_r, rel=1e-5)
    assert single_costs[0] == total_c
    assert np.isfinite(mean_reward) and mean_cost >= 0


def test_cost_eval_callback_logs_mean_cost(tmp_path):
    env = make_vec_env("SafePendulum-v0", n_envs=1, seed=0)
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=1, seed=0)
    callback = CostEvalCallback(
        make_vec_env("SafePendulum-v0", n_envs=1, seed=1), eval_freq=64, n_eval_episodes=2, log_path=str(tmp_path)
    )
    model.learn(128, callback=callback)
    data = np.load(tmp_path / "evaluations.npz")
    assert data["costs"].shape == (2, 2)
    assert callback.last_mean_cost == pytest.approx(float(np.mean(data["costs"][-1])))
