"""Bad input stops training with a clear error before anything is stored: non-finite env output, and known functions
whose output has the wrong shape. Also the meaning of ``exploration_scale``."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3.common.env_util import make_vec_env

from sb3_actsafe import CPO, ActSafe, PPOLagrangian
from sb3_actsafe.actsafe import group_policy_settings
from sb3_actsafe.common.step_checks import FunctionOutputError, NonFiniteStepError, check_finite_step
from sb3_actsafe.planning import ConstrainedICEM, PlannerConfig, PlanningTask
from sb3_actsafe.wrappers import CostWrapper
from tests.test_actsafe import SMALL
from tests.test_planning import BOX, PointModel

torch.set_num_threads(1)


class GlitchEnv(gym.Env):
    """A 3-dim observation with a cost; from step ``glitch_at`` on, the chosen ``part`` is non-finite.

    ``part``: ``"obs"`` (entry 1 of the next observation is NaN), ``"reward"`` (inf), ``"terminal"`` (the last
    observation of the episode, at truncation, is NaN, so only ``terminal_observation`` shows it), ``"reset"``.
    """

    observation_space = gym.spaces.Box(-10, 10, (3,), np.float32)
    action_space = gym.spaces.Box(-1, 1, (1,), np.float32)

    def __init__(self, part: str, glitch_at: int = 7, length: int = 10):
        self.part, self.glitch_at, self.length = part, glitch_at, length
        self.t = 0

    def reset(self, seed: int | None = None, options: Any = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.t = 0
        obs = np.zeros(3, np.float32)
        if self.part == "reset":
            obs[2] = np.nan
        return obs, {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        self.t += 1
        obs, reward = np.full(3, 0.1, np.float32), 0.0
        if self.t >= self.glitch_at:
            if self.part == "obs":
                obs[1] = np.nan
            elif self.part == "reward":
                reward = float("inf")
        truncated = self.t >= self.length
        if self.part == "terminal" and truncated:
            obs[0] = np.nan
        return obs, reward, False, truncated, {"cost": 0.0}


def _actsafe(env: gym.Env) -> ActSafe:
    return ActSafe("MlpPolicy", env, cost_limit=1.0, episode_length=10, **{**SMALL, "learning_starts": 5})


def _baseline(algo: type) -> Any:
    def make(env: gym.Env) -> Any:
        return algo("MlpPolicy", env, n_steps=32, batch_size=32, policy_kwargs=dict(net_arch=[8]), cost_limit=1.0)

    return make


MAKERS = {"actsafe": _actsafe, "ppolag": _baseline(PPOLagrangian), "cpo": _baseline(CPO)}


def _stored(model: Any) -> int:
    """Transitions in the model's buffer."""
    if isinstance(model, ActSafe):
        return model.replay_buffer.size()
    return model.rollout_buffer.pos


@pytest.mark.parametrize("algo", sorted(MAKERS))
@pytest.mark.parametrize(
    "part, message",
    [
        ("obs", r"env at index 0 returned a non-finite observation .*entries \(1,\)=nan of shape \(3,\)"),
        ("reward", r"env at index 0 returned a non-finite reward inf"),
        ("terminal", r"env at index 0 .*terminal observation .*terminal_observation.*entries \(0,\)=nan of shape \(3,\)"),
    ],
)
def test_a_non_finite_step_stops_training_before_it_is_stored(algo: str, part: str, message: str) -> None:
    model = MAKERS[algo](GlitchEnv(part))
    with pytest.raises(NonFiniteStepError, match=message):
        model.learn(40)
    glitch_step = 10 if part == "terminal" else 7
    assert _stored(model) == glitch_step - 1, "the bad step must not reach the buffer"
    if isinstance(model, ActSafe):
        assert np.isfinite(model.replay_buffer.next_observations[: glitch_step - 1]).all()


@pytest.mark.parametrize("algo", sorted(MAKERS))
def test_a_non_finite_reset_observation_is_refused_before_the_first_step(algo: str) -> None:
    model = MAKERS[algo](GlitchEnv("reset"))
    with pytest.raises(NonFiniteStepError, match=r"index 0 .*first observation, from env.reset\(\).*\(2,\)=nan"):
        model.learn(40)
    assert model.num_timesteps == 0


def test_the_error_names_the_env_index_and_every_bad_entry() -> None:
    obs = np.zeros((3, 4))
    obs[2, [0, 3]] = [np.nan, -np.inf]
    with pytest.raises(NonFiniteStepError, match=r"index 2 .*entries \(0,\)=nan, \(3,\)=-inf of shape \(4,\)"):
        check_finite_step(obs, np.zeros(3), np.zeros(3, bool), [{}] * 3)
    dict_obs = {"image": np.zeros((2, 3, 3), np.uint8), "state": np.array([[0.0], [np.nan]])}
    with pytest.raises(NonFiniteStepError, match=r"index 1 .*observation\['state'\]"):
        check_finite_step(dict_obs, np.zeros(2), np.zeros(2, bool), [{}] * 2)
    # a terminal observation is looked at only where the episode ended
    check_finite_step(np.zeros((1, 2)), np.zeros(1), np.zeros(1, bool), [{"terminal_observation": np.full(2, np.nan)}])


def vector_cost(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    return (next_obs[..., 2].abs() > 6).float()


def column_cost(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    return vector_cost(obs, action, next_obs)[..., None]


def summed_cost(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    return vector_cost(obs, action, next_obs).sum()


@pytest.mark.parametrize(
    "bad_fn, actual",
    [(column_cost, r"\(5, 3, 32, 1\).*expected shape \(5, 3, 32\) \(drop the trailing dimension"), (summed_cost, r"\(\)")],
)
def test_a_known_cost_fn_of_the_wrong_shape_is_named_at_its_first_call(bad_fn: Any, actual: str) -> None:
    model = ActSafe("MlpPolicy", "SafePendulum-v0", cost_fn=bad_fn, **{**SMALL, "learning_starts": 20})
    with pytest.raises(FunctionOutputError, match=rf"cost_fn must return one value per transition.*shape {actual}"):
        model.learn(40)
    assert model.num_timesteps == 20, "refused at the first plan, right after the warm-up"


def column_termination(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    return torch.zeros((*next_obs.shape[:-1], 1), dtype=torch.bool)


def test_a_termination_fn_of_the_wrong_shape_is_named() -> None:
    model = ActSafe("MlpPolicy", "SafePendulum-v0", termination_fn=column_termination, **{**SMALL, "learning_starts": 20})
    with pytest.raises(FunctionOutputError, match=r"termination_fn must .*shape \(5, 3, 32, 1\), expected shape \(5, 3, 32\)"):
        model.learn(40)


def test_cost_wrapper_names_a_cost_fn_of_the_wrong_shape() -> None:
    env = CostWrapper(gym.make("Pendulum-v1"), column_cost)
    env.reset(seed=0)
    with pytest.raises(
        FunctionOutputError, match=r"obs and next_obs of shape \(1, 3\).*shape \(1, 1\), expected shape \(1,\)"
    ):
        env.step(env.action_space.sample())
    env = CostWrapper(gym.make("Pendulum-v1"), vector_cost)
    env.reset(seed=0)
    assert env.step(env.action_space.sample())[-1]["cost"] == 0.0


# --- exploration_scale -------------------------------------------------------------------------------------------


def _expansion_scores(exploration_scale: float | None) -> Any:
    planner = ConstrainedICEM(2, PlannerConfig(horizon=4, population=16, iterations=1, exploration_scale=exploration_scale))
    model = PointModel(n_particles=3, spread=0.2)
    obs = torch.zeros(1, 2)
    sequences = torch.rand(1, 16, 4, 2, generator=torch.Generator().manual_seed(0)) * 2 - 1
    return planner.evaluate(
        model,
        PlanningTask(action_low=BOX[0], action_high=BOX[1]),
        obs,
        sequences,
        horizon_left=torch.tensor([4]),
        mode="expansion",
        deterministic=True,
    )


def test_exploration_scale_none_plans_for_the_intrinsic_reward_alone_and_a_number_adds_the_reward() -> None:
    pure = _expansion_scores(None)
    # the point model's particles spread along a fixed offset, so the bonus is the same for every candidate while the
    # predicted reward (x progress) differs: pure expansion cannot rank them, the weighed objective ranks by reward
    assert torch.allclose(pure.objective, pure.objective[0, 0].expand_as(pure.objective))
    assert pure.objective[0, 0] > 0
    weighed = _expansion_scores(2.0)
    assert torch.allclose(weighed.objective, weighed.ret + 2.0 * pure.objective)
    assert weighed.objective.argmax() == weighed.ret.argmax()
    assert torch.equal(weighed.epistemic, pure.epistemic), "the logged epistemic term does not depend on the scale"


@pytest.mark.parametrize("bad", [-1.0, True, "1"])
def test_a_bad_exploration_scale_is_refused(bad: Any) -> None:
    with pytest.raises(ValueError, match=r"exploration_scale must be None .*or a number >= 0"):
        ActSafe("MlpPolicy", "SafePendulum-v0", **group_policy_settings({**SMALL, "exploration_scale": bad}))


def test_exploration_scale_survives_save_and_load(tmp_path: Any) -> None:
    model = ActSafe("MlpPolicy", make_vec_env("SafePendulum-v0"), **group_policy_settings({**SMALL, "exploration_scale": 0.5}))
    model.save(tmp_path / "model")
    assert ActSafe.load(tmp_path / "model").policy.planner_config.exploration_scale == 0.5
    assert ActSafe("MlpPolicy", "SafePendulum-v0", **SMALL).policy.planner_config.exploration_scale is None


def nan_cost(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    return torch.where(next_obs[..., 2].abs() >= 0, torch.nan, 0.0)


def nan_reward(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    # NaN where cos θ is below the batch's mean: some entries of every call, wherever the pendulum is
    return torch.log(next_obs[..., 0] - next_obs[..., 0].mean())


@pytest.mark.parametrize("kind, fn", [("cost", nan_cost), ("reward", nan_reward)])
def test_a_known_function_with_non_finite_output_is_named_at_its_first_call(kind: str, fn: Any) -> None:
    model = ActSafe("MlpPolicy", "SafePendulum-v0", **{f"{kind}_fn": fn}, **{**SMALL, "learning_starts": 20})
    with pytest.raises(FunctionOutputError, match=rf"{kind}_fn returned \d+ non-finite value\(s\) \(NaN or inf\)"):
        model.learn(40)
    assert model.num_timesteps == 20, "refused at the first plan, right after the warm-up"


def test_predict_refuses_a_non_finite_observation() -> None:
    model = ActSafe("MlpPolicy", "SafePendulum-v0", **SMALL)
    with pytest.raises(NonFiniteStepError, match=r"predict was given a non-finite observation: env 1, dim 2 is nan"):
        model.predict(np.array([[1.0, 0.0, 0.0], [1.0, 0.0, np.nan]], dtype=np.float32), deterministic=True)


@pytest.mark.parametrize("algo", [ActSafe, PPOLagrangian, CPO])
def test_a_cost_limit_that_is_not_a_number_is_refused(algo: Any) -> None:
    with pytest.raises(TypeError, match=r"cost_limit must be a number .* got '25' of type str"):
        algo("MlpPolicy", "SafePendulum-v0", cost_limit="25")


def test_a_zip_of_another_algorithm_is_refused_naming_the_class_that_saved_it(tmp_path: Any) -> None:
    PPOLagrangian("MlpPolicy", "SafePendulum-v0", n_steps=64, batch_size=32).save(tmp_path / "ppolag.zip")
    ActSafe("MlpPolicy", "SafePendulum-v0", **SMALL).save(tmp_path / "actsafe")
    with pytest.raises(ValueError, match=r"ppolag.zip was saved by PPOLagrangian, not by ActSafe.*PPOLagrangian.load"):
        ActSafe.load(tmp_path / "ppolag.zip")
    for algo in (PPOLagrangian, CPO):
        with pytest.raises(ValueError, match=rf"saved by ActSafe, not by {algo.__name__}"):
            algo.load(tmp_path / "actsafe")
    with pytest.raises(ValueError, match="saved by PPOLagrangian, not by CPO"):
        CPO.load(tmp_path / "ppolag.zip")


def test_a_file_that_is_not_a_replay_buffer_is_refused(tmp_path: Any) -> None:
    (tmp_path / "buffer.pkl").write_bytes(b"not a pickle")
    model = ActSafe("MlpPolicy", "SafePendulum-v0", **SMALL)
    with pytest.raises(ValueError, match=r"buffer.pkl cannot be read as a replay buffer \(UnpicklingError"):
        model.load_replay_buffer(tmp_path / "buffer.pkl")
    with pytest.raises(FileNotFoundError):
        model.load_replay_buffer(tmp_path / "missing.pkl")


@pytest.mark.parametrize(
    "moved, policy_kwargs",
    [
        ({"horizon": 3}, {"horizon": 3}),
        ({"population": 32, "n_members": 3}, {"population": 32, "n_members": 3}),
        ({"n_model_elites": 2}, {"n_elites": 2}),
        ({"planner_kwargs": {"horizon": 3}}, {"horizon": 3}),
    ],
)
def test_an_actsafe_argument_that_moved_to_the_policy_names_the_policy_kwargs_to_give(
    moved: dict, policy_kwargs: dict
) -> None:
    with pytest.raises(TypeError, match="settings of ActSafePolicy, not of ActSafe") as error:
        ActSafe("MlpPolicy", "SafePendulum-v0", **moved)
    assert f"policy_kwargs={policy_kwargs!r}" in str(error.value)
    with pytest.raises(TypeError, match=r"unexpected keyword arguments \['horizn'\]"):
        ActSafe("MlpPolicy", "SafePendulum-v0", horizn=3)


@pytest.mark.parametrize(
    "policy_kwargs, match",
    [
        ({"net_arch": "big"}, r"net_arch must be a list of hidden layer widths .* got 'big'"),
        ({"net_arch": [64, 0]}, "net_arch must be a list of hidden layer widths"),
        ({"n_members": 2.5}, "n_members must be an int >= 1, got 2.5"),
        ({"horizon": "10"}, "horizon must be an int >= 1, got '10'"),
        ({"population": 0}, "population must be an int >= 1, got 0"),
        ({"gamma": 1.5}, r"gamma must be a number in \[0.0, 1.0\], got 1.5"),
        ({"pessimism": "median"}, "pessimism must be 'mean_std' or 'max'"),
        ({"holdout_fraction": 1.0}, r"holdout_fraction must be a number in \[0, 1\)"),
    ],
)
def test_settings_of_the_wrong_type_or_range_are_refused_before_any_work(policy_kwargs: dict, match: str, monkeypatch) -> None:
    built = []
    monkeypatch.setattr(ActSafe, "_setup_model", lambda self: built.append(self))
    with pytest.raises(ValueError, match=match):
        ActSafe("MlpPolicy", "SafePendulum-v0", policy_kwargs=policy_kwargs)
    assert not built, "refused before the model is built"
