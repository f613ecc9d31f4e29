"""The SB3 contract (issue 29): sb3-contrib's generic save/load, ``set_env``, exclude/include and policy save/load
patterns, for ActSafe on an env whose registration gives no episode length; ``get_parameters`` in SB3's shape for the
three algorithms; the user's ``policy_kwargs`` kept or refused, never overwritten."""

from __future__ import annotations

import inspect
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.envs.classic_control.pendulum import PendulumEnv
from gymnasium.wrappers import TimeLimit
from stable_baselines3.common.env_util import make_vec_env

from sb3_actsafe import CPO, ActSafe, PPOLagrangian
from sb3_actsafe.actsafe import FLAT_SETTINGS, group_policy_settings
from sb3_actsafe.actsafe.policies import POLICY_SETTINGS, ActSafePolicy, EpisodeBudget, policy_default
from sb3_actsafe.dynamics import ProbabilisticEnsemble
from sb3_actsafe.envs.safe_pendulum import cost_fn as pendulum_cost_fn
from sb3_actsafe.planning import ConstrainedICEM, PlannerConfig
from sb3_actsafe.wrappers import CostWrapper

torch.set_num_threads(1)

SMALL: dict[str, Any] = dict(
    learning_starts=50,
    exploration_steps=100,
    train_freq=50,
    batch_size=32,
    cost_limit=5.0,
    policy_kwargs={"net_arch": [16, 16], "horizon": 4, "population": 16, "iterations": 1, "n_members": 2, "model_epochs": 2},
)
OBSERVATIONS = np.array([[np.cos(0.5), np.sin(0.5), 1.0], [-1.0, 0.0, -2.0], [0.0, 1.0, 0.0]], dtype=np.float32)


def pendulum_without_length() -> gym.Env:
    """A user's env: built by hand, so it has no registration and no ``max_episode_steps`` (its TimeLimit is its own)."""
    return CostWrapper(TimeLimit(PendulumEnv(), 60), pendulum_cost_fn)


def unknown_length_model(**kwargs: Any) -> ActSafe:
    with pytest.warns(UserWarning, match="no max_episode_steps, so ActSafe does not know the episode length"):
        return ActSafe("MlpPolicy", make_vec_env(pendulum_without_length, seed=0), seed=0, **{**SMALL, **kwargs})


def assert_equal_parameters(a: dict[str, dict[str, Any]], b: dict[str, dict[str, Any]]) -> None:
    assert a.keys() == b.keys()
    for name in a:
        if "optim" in name:  # as SB3's tests: an optimizer's state is nested, not a state dict of tensors
            continue
        for key, value in a[name].items():
            torch.testing.assert_close(value, b[name][key], msg=f"{name}.{key}")


def test_actsafe_runs_without_an_episode_length_and_spends_what_is_left_of_the_budget() -> None:
    model = unknown_length_model()
    model.learn(150)
    policy = model.policy
    assert model.episode_length is None and policy.episode_budget.episode_length is None and model.phase == 2
    state = policy.new_state(2, track_spent=True)
    state.t[:], state.spent[:] = [10, 500], [2.0, 7.0]
    budget, horizon_left = policy.budget(state)
    assert horizon_left.tolist() == [4, 4], "no episode end to cut the horizon at"
    np.testing.assert_allclose(budget.numpy(), [5.0 - 2.0 + 0.1, 0.1], rtol=1e-6)
    without_costs = policy.new_state(1, track_spent=False)
    np.testing.assert_allclose(policy.budget(without_costs)[0].numpy(), [5.1], rtol=1e-6)


def test_save_load(tmp_path: Any) -> None:
    model = unknown_length_model()
    model.learn(120)
    params = model.get_parameters()
    actions, _ = model.predict(OBSERVATIONS, deterministic=True)
    model.save(tmp_path / "actsafe.zip")
    loaded = ActSafe.load(tmp_path / "actsafe.zip", env=make_vec_env(pendulum_without_length, seed=1))
    assert_equal_parameters(params, loaded.get_parameters())
    np.testing.assert_allclose(actions, loaded.predict(OBSERVATIONS, deterministic=True)[0], atol=1e-5)
    assert loaded.episode_length is None and loaded.policy.episode_budget.episode_length is None
    loaded.learn(60, reset_num_timesteps=False)


def test_set_env() -> None:
    model = unknown_length_model()
    model.learn(60)
    model.set_env(make_vec_env(pendulum_without_length, seed=3))
    model.learn(120, reset_num_timesteps=False)
    assert model.num_timesteps >= 180
    with pytest.raises(ValueError, match="Observation spaces do not match"):
        model.set_env(make_vec_env(lambda: CostWrapper(gym.make("MountainCarContinuous-v0"), pendulum_cost_fn)))


def test_exclude_include_saved_params(tmp_path: Any) -> None:
    model = unknown_length_model(cost_tolerance=0.3)
    model.save(tmp_path / "excluded.zip", exclude=["cost_tolerance"])
    assert ActSafe.load(tmp_path / "excluded.zip").cost_tolerance == 0.1, "the default"
    model.save(tmp_path / "included.zip", exclude=["cost_tolerance"], include=["cost_tolerance"])
    loaded = ActSafe.load(tmp_path / "included.zip")
    assert loaded.cost_tolerance == 0.3 and loaded.policy.episode_budget.cost_tolerance == 0.3


def test_save_load_policy(tmp_path: Any) -> None:
    model = unknown_length_model()
    model.learn(120)
    policy = model.policy
    state = {name: value.clone() for name, value in policy.state_dict().items()}
    actions, _ = policy.predict(OBSERVATIONS, deterministic=True)
    policy.save(tmp_path / "policy.pkl")
    loaded = ActSafePolicy.load(tmp_path / "policy.pkl")
    for name, value in loaded.state_dict().items():
        torch.testing.assert_close(value, state[name], msg=name)
    assert loaded.episode_budget == EpisodeBudget(5.0, None, 0.1, "even")
    np.testing.assert_allclose(actions, loaded.predict(OBSERVATIONS, deterministic=True)[0], atol=1e-5)


def test_a_policy_saved_alone_says_it_drops_the_known_functions(tmp_path: Any) -> None:
    model = ActSafe("MlpPolicy", "SafePendulum-v0", **{**SMALL, "cost_limit": None})
    with pytest.warns(UserWarning, match=r"not the known cost, reward function\(s\)"):
        model.policy.save(tmp_path / "policy.pkl")
    assert ActSafePolicy.load(tmp_path / "policy.pkl").transition_cost_fn is None


@pytest.mark.parametrize(
    "algo, kwargs",
    [
        (ActSafe, SMALL),
        (PPOLagrangian, dict(n_steps=64, batch_size=32, lagrangian="gradient")),
        (PPOLagrangian, dict(n_steps=64, batch_size=32, lagrangian="pid")),
        (CPO, dict(n_steps=64, batch_size=32)),
    ],
    ids=["actsafe", "ppolag-gradient", "ppolag-pid", "cpo"],
)
def test_get_parameters_gives_flat_state_dicts_of_tensors(algo: Any, kwargs: dict[str, Any]) -> None:
    model = algo("MlpPolicy", "SafePendulum-v0", seed=0, **kwargs)
    model.learn(128)
    params = model.get_parameters()
    for name, entry in params.items():
        if "optim" not in name:
            assert entry and all(isinstance(value, torch.Tensor) for value in entry.values()), name
    other = algo("MlpPolicy", "SafePendulum-v0", seed=1, **kwargs)
    other.set_parameters(params, exact_match=True)
    assert_equal_parameters(params, other.get_parameters())
    if algo is PPOLagrangian:
        assert other.lagrange.value == model.lagrange.value
        assert ("lagrange.optimizer" in params) == (kwargs["lagrangian"] == "gradient")


def test_the_ensemble_and_planner_settings_are_the_policys_with_one_name_and_default_per_layer() -> None:
    kept = ActSafe(
        "MlpPolicy", "SafePendulum-v0", policy_kwargs={"n_members": 3, "net_arch": [8], "min_std": 0.2, "horizon": 6}
    )
    assert kept.policy.dynamics.n_members == 3 and kept.policy.dynamics.net_arch == (8,)
    assert kept.policy.dynamics.reward_likelihood == "mse", "the default, whatever else policy_kwargs holds"
    assert kept.policy.planner_config.min_std == 0.2 and kept.policy.planner_config.horizon == 6
    assert not set(POLICY_SETTINGS) & set(inspect.signature(ActSafe.__init__).parameters), "each setting in one place"
    with pytest.raises(TypeError, match="horizon"):
        ActSafe("MlpPolicy", "SafePendulum-v0", horizon=6)
    # every layer below the policy names a setting as the policy does and gives it the same default
    layers = {
        PlannerConfig: {"self"},
        ProbabilisticEnsemble: {"self", "obs_dim", "action_dim", "learn_reward", "learn_cost", "transform"},
    }
    for layer, own in layers.items():
        for name, parameter in inspect.signature(layer.__init__).parameters.items():
            if name in own:
                continue
            assert name in POLICY_SETTINGS, f"{layer.__name__}'s {name} is not a setting of ActSafePolicy"
            if name == "net_arch":  # the policy's None stands for the list, made per policy
                assert list(parameter.default) == [200, 200, 200] and kept.policy.net_arch == [8]
            else:
                assert parameter.default == policy_default(name), f"{layer.__name__}'s {name}"
    assert ConstrainedICEM(1).config.confirm_draws == 8 and ProbabilisticEnsemble(1, 1).cost_likelihood == "bernoulli"


def test_policy_kwargs_that_the_policy_does_not_take_are_refused_with_what_to_give() -> None:
    with pytest.raises(ValueError, match=r"policy_kwargs \['n_member'\] are not arguments of ActSafePolicy, which takes"):
        ActSafe("MlpPolicy", "SafePendulum-v0", policy_kwargs={"n_member": 3})
    with pytest.raises(ValueError, match=r"\('n_model_elites' is now 'n_elites'\)"):
        ActSafe("MlpPolicy", "SafePendulum-v0", policy_kwargs={"n_model_elites": 3})
    with pytest.raises(ValueError, match=r"planner_kwargs'\] is no longer read: .* Give them in policy_kwargs itself"):
        ActSafe("MlpPolicy", "SafePendulum-v0", policy_kwargs={"planner_kwargs": {"horizon": 3}})


def test_flat_settings_are_grouped_with_a_flat_one_replacing_the_policy_kwargs_entry() -> None:
    flat = {"learning_starts": 7, "horizon": 3, "n_members": 2, "policy_kwargs": {"net_arch": [8], "horizon": 9}}
    assert group_policy_settings(flat) == {
        "learning_starts": 7,
        "policy_kwargs": {"net_arch": [8], "horizon": 3, "n_members": 2},
    }
    assert group_policy_settings({"learning_starts": 7}) == {"learning_starts": 7}
    assert {"horizon", "learning_starts", "policy_kwargs"} <= FLAT_SETTINGS and "self" not in FLAT_SETTINGS


def test_the_callers_policy_kwargs_are_not_changed() -> None:
    """The env's target transform is resolved into ActSafe's copy, so one dict can build models for several envs."""
    settings = {"horizon": 2, "population": 8, "iterations": 1}
    ActSafe("MlpPolicy", "SafePendulum-v0", policy_kwargs=settings)
    assert settings == {"horizon": 2, "population": 8, "iterations": 1}


@pytest.mark.parametrize("algo", ["actsafe", "ppolag", "cpo"])
def test_randomised_parameters_leave_the_envs_spaces_as_they_were(algo: str) -> None:
    """As sb3-contrib's ``test_save_load``: every parameter and buffer is set to random values, and the env's spaces,
    which the model's buffers describe, must not move (the buffers are copies, not views)."""
    env = make_vec_env("SafePendulum-v0")
    low, high = env.action_space.low.copy(), env.action_space.high.copy()
    obs_low, obs_high = env.observation_space.low.copy(), env.observation_space.high.copy()
    if algo == "actsafe":
        model = ActSafe("MlpPolicy", env, policy_kwargs={"net_arch": [8], "horizon": 2, "population": 8})
    else:
        model = (PPOLagrangian if algo == "ppolag" else CPO)("MlpPolicy", env, n_steps=64, batch_size=64)
    state = model.policy.state_dict()
    # floating tensors only: the ensemble's elite indices are integers
    randomised = {
        name: torch.rand_like(value) + 100.0 if value.is_floating_point() else value for name, value in state.items()
    }
    model.policy.load_state_dict(randomised)
    if algo == "actsafe":
        assert (model.policy.action_low >= 100).all(), "the policy's own bounds took the random values"
    np.testing.assert_array_equal(env.action_space.low, low)
    np.testing.assert_array_equal(env.action_space.high, high)
    np.testing.assert_array_equal(env.observation_space.low, obs_low)
    np.testing.assert_array_equal(env.observation_space.high, obs_high)
    env.action_space.sample()


def test_the_algorithm_sets_the_policy_through_its_documented_methods(tmp_path: Any) -> None:
    """The budget, the known functions and a changed planner setting reach the plans, and the change is saved."""
    model = ActSafe("MlpPolicy", "SafePendulum-v0", seed=0, **{**SMALL, "cost_limit": 3.0})
    policy = model.policy
    assert policy.episode_budget == EpisodeBudget(3.0, 200, 0.1, "even") and policy.transition_cost_fn is not None
    task = policy.planning_task()
    assert task.cost_fn is policy.transition_cost_fn and not task.charges_learned_cost and task.pessimism_scale is None
    policy.set_pessimism_scale(torch.full((3,), 2.0), 1.5)
    policy.set_cost_clip(4.0)
    task = policy.planning_task()
    assert task.cost_clip_max == 4.0 and task.pessimism_scale is not None and float(task.pessimism_scale[-1]) == 1.5
    horizon = SMALL["policy_kwargs"]["horizon"]
    policy.replace_planner_config(horizon=horizon + 2)
    assert policy.planner.config.horizon == horizon + 2 and policy.new_state(1, True).warm_start.shape[1] == horizon + 2
    model.save(tmp_path / "model.zip")
    assert ActSafe.load(tmp_path / "model.zip").policy.planner_config.horizon == horizon + 2
    with pytest.raises(ValueError, match="hybrid_cost=True needs the transition_cost_fn"):
        policy.set_known_functions(hybrid_cost=True)
    with pytest.raises(ValueError, match="budget_allocation must be one of"):
        EpisodeBudget(budget_allocation="front")
