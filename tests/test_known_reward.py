"""ActSafe's known-reward path (issue 20, item 2): ``reward_model`` and ``reward_fn``, symmetric to the cost paths, and
the transitions an env marks as not for the model."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces

from sb3_actsafe import ActSafe
from sb3_actsafe.common.replay_buffer import CostReplayBuffer
from sb3_actsafe.common.step_checks import FunctionOutputError
from sb3_actsafe.envs.safe_pendulum import reward_fn as pendulum_reward_fn
from sb3_actsafe.planning import ConstrainedICEM, PlannerConfig, PlanningTask
from sb3_actsafe.wrappers import EXCLUDE_FROM_MODEL, ActionRepeat
from tests.test_actsafe import SMALL, NoCostEnv
from tests.test_planning import BOX, PointModel

_TASK_FIELDS = set(PlanningTask.__dataclass_fields__)


def _task(arguments: dict) -> dict:
    """The entries of a dict of plan arguments that are the planning task's."""
    return {key: value for key, value in arguments.items() if key in _TASK_FIELDS}


def _rest(arguments: dict) -> dict:
    """The entries of a dict of plan arguments that are the plan call's own."""
    return {key: value for key, value in arguments.items() if key not in _TASK_FIELDS}


def test_the_pendulum_reward_fn_is_the_env_reward() -> None:
    env = gym.make("SafePendulum-v0")
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(300):
        action = rng.uniform(-2.0, 2.0, 1).astype(np.float32)
        next_obs, reward, *_ = env.step(action)
        known = pendulum_reward_fn(torch.as_tensor(obs)[None], torch.as_tensor(action)[None], torch.as_tensor(next_obs)[None])
        assert float(known[0]) == pytest.approx(reward, rel=1e-5, abs=1e-5)
        obs = next_obs


def test_reward_model_auto_takes_the_registered_reward_and_survives_save_and_load(tmp_path: Any) -> None:
    model = ActSafe("MlpPolicy", "SafePendulum-v0", **SMALL)
    assert model.uses_known_reward and model.reward_fn_name == "safe_pendulum.reward"
    assert not ActSafe("MlpPolicy", "SafePendulum-v0", reward_model="learned", **SMALL).uses_known_reward
    model.save(tmp_path / "model")
    loaded = ActSafe.load(tmp_path / "model")
    assert loaded.uses_known_reward and loaded.policy.reward_fn is pendulum_reward_fn


def test_a_lambda_reward_fn_must_be_given_again_on_load(tmp_path: Any) -> None:
    model = ActSafe("MlpPolicy", "SafePendulum-v0", reward_model="known", reward_fn=lambda o, a, n: -o[..., 2].abs(), **SMALL)
    model.save(tmp_path / "model")
    with pytest.raises(ValueError, match=r"known reward function that was not saved by name.*reward_fn=my_reward_fn"):
        ActSafe.load(tmp_path / "model")
    assert ActSafe.load(tmp_path / "model", reward_fn=pendulum_reward_fn).uses_known_reward


def test_a_known_reward_needs_a_function() -> None:
    with pytest.raises(ValueError, match=r"reward_model='known' needs a reward function"):
        ActSafe("MlpPolicy", NoCostEnv(), cost_limit=1.0, episode_length=10, reward_model="known", **SMALL)
    with pytest.raises(ValueError, match="reward_model must be"):
        ActSafe("MlpPolicy", "SafePendulum-v0", reward_model="magic", **SMALL)


def column_reward(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    return pendulum_reward_fn(obs, action, next_obs)[..., None]


def test_a_reward_fn_of_the_wrong_shape_is_named_at_the_first_plan() -> None:
    model = ActSafe("MlpPolicy", "SafePendulum-v0", reward_fn=column_reward, **{**SMALL, "learning_starts": 20})
    with pytest.raises(FunctionOutputError, match=r"reward_fn must .*shape \(5, 3, 32, 1\), expected shape \(5, 3, 32\)"):
        model.learn(40)


def one(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    return torch.ones(next_obs.shape[:-1])


def test_the_planner_scores_the_known_reward_instead_of_the_model_s() -> None:
    planner = ConstrainedICEM(2, PlannerConfig(horizon=4, population=8, iterations=1, gamma=0.5))
    sequences = torch.rand(1, 8, 4, 2, generator=torch.Generator().manual_seed(0)) * 2 - 1
    arguments = dict(horizon_left=torch.tensor([3]), mode="exploitation", action_low=BOX[0], action_high=BOX[1])
    scores = planner.evaluate(
        PointModel(n_particles=2, spread=0.1),
        PlanningTask(reward_fn=one, **_task(arguments)),
        torch.zeros(1, 2),
        sequences,
        **_rest(arguments),
    )
    # a reward of 1 per step over the 3 steps left, discounted by 0.5: 1 + 0.5 + 0.25, whatever the model predicts
    torch.testing.assert_close(scores.ret, torch.full((1, 8), 1.75))
    learned = planner.evaluate(
        PointModel(n_particles=2, spread=0.1),
        PlanningTask(**_task(arguments)),
        torch.zeros(1, 2),
        sequences,
        **_rest(arguments),
    )
    assert not torch.allclose(learned.ret, scores.ret)


class _EventEnv(gym.Env):
    """Marks its third step of every episode as one the model should not learn."""

    observation_space = spaces.Box(-1, 1, (2,), np.float32)
    action_space = spaces.Box(-1, 1, (1,), np.float32)

    def reset(self, seed: int | None = None, options: Any = None) -> tuple[np.ndarray, dict]:
        self.t = 0
        return np.zeros(2, np.float32), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        self.t += 1
        return np.full(2, self.t / 10, np.float32), 0.0, False, False, {"cost": 0.0, EXCLUDE_FROM_MODEL: self.t == 3}


def test_action_repeat_keeps_a_mark_of_any_inner_step() -> None:
    env = ActionRepeat(_EventEnv(), 2)
    env.reset()
    marks = [env.step(np.zeros(1))[-1].get(EXCLUDE_FROM_MODEL, False) for _ in range(3)]
    assert marks == [False, True, False], "the mark of inner step 3 (agent step 2) is not lost under the last inner info"


def test_marked_transitions_stay_in_the_buffer_but_not_in_the_model_s_data() -> None:
    buffer = CostReplayBuffer(10, _EventEnv.observation_space, _EventEnv.action_space, device="cpu", n_envs=2)
    for step in range(4):
        infos = [{"cost": 0.0, EXCLUDE_FROM_MODEL: step == 1 and env == 0} for env in range(2)]
        obs = np.full((2, 2), step, np.float32)
        buffer.add(obs, obs + 1, np.zeros((2, 1)), np.zeros(2), np.zeros(2), infos)
    assert buffer.size() == 4
    data = buffer.transitions()
    assert len(data["obs"]) == 7 and (data["obs"][:, 0] == 1).sum() == 1
