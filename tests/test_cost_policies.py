"""PPOLagrangian and CPO with ``CnnPolicy`` and ``MultiInputPolicy``, the cost critic's own features extractor, and
``set_parameters`` with partial or mismatched multiplier states."""

from __future__ import annotations

import copy
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.envs import FakeImageEnv
from stable_baselines3.common.torch_layers import CombinedExtractor, NatureCNN

from sb3_actsafe.common.buffers import CostDictRolloutBuffer
from sb3_actsafe.common.lagrange import GradientLagrange, PIDLagrange
from sb3_actsafe.common.policies import CostActorCriticCnnPolicy, CostMultiInputActorCriticPolicy
from sb3_actsafe.cpo import CPO
from sb3_actsafe.ppo_lagrangian import PPOLagrangian
from sb3_actsafe.wrappers import CostWrapper

SIDE = 36  # the smallest image NatureCNN takes
N_STEPS = 16
ALGOS: list[tuple[type, dict[str, Any]]] = [
    (PPOLagrangian, dict(n_epochs=1, batch_size=N_STEPS)),
    (CPO, dict(n_critic_updates=1, batch_size=N_STEPS)),
]
ALGO_IDS = ["ppolag", "cpo"]


def first_action_positive_cost(obs: th.Tensor, action: th.Tensor, next_obs: th.Tensor) -> th.Tensor:
    """Cost 1 when the first action entry is positive."""
    return (action[:, 0] > 0).float()


class DictImageEnv(gym.Env):
    """A ``Dict`` observation (a small image and a vector), a ``Box`` action, a cost in ``info`` when the first action
    entry is positive; episodes are truncated after 6 steps, so the cost bootstrap reads dict terminal observations."""

    def __init__(self) -> None:
        self.observation_space = spaces.Dict(
            {
                "img": spaces.Box(0, 255, (SIDE, SIDE, 1), dtype=np.uint8),
                "vec": spaces.Box(-1.0, 1.0, (3,), dtype=np.float32),
            }
        )
        self.action_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self.steps = 0

    def _obs(self) -> dict[str, np.ndarray]:
        return {
            "img": self.np_random.integers(0, 256, (SIDE, SIDE, 1), dtype=np.uint8),
            "vec": self.np_random.uniform(-1.0, 1.0, 3).astype(np.float32),
        }

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        super().reset(seed=seed)
        self.steps = 0
        return self._obs(), {}

    def step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        self.steps += 1
        cost = float(action[0] > 0)
        return self._obs(), -float(np.square(action).sum()), False, self.steps >= 6, {"cost": cost}


def _image_env() -> gym.Env:
    env = FakeImageEnv(screen_height=SIDE, screen_width=SIDE, n_channels=1, discrete=False)  # 10-step episodes
    return CostWrapper(env, first_action_positive_cost)


POLICIES = {"CnnPolicy": _image_env, "MultiInputPolicy": DictImageEnv}
POLICY_CLASSES = {"CnnPolicy": CostActorCriticCnnPolicy, "MultiInputPolicy": CostMultiInputActorCriticPolicy}


def _make(algo: type, extra: dict[str, Any], policy: str, **kwargs: Any) -> Any:
    return algo(policy, POLICIES[policy](), n_steps=N_STEPS, cost_limit=1.0, seed=0, device="cpu", **extra, **kwargs)


def _observations(space: spaces.Space, n: int) -> Any:
    space.seed(1)
    samples = [space.sample() for _ in range(n)]
    if isinstance(space, spaces.Dict):
        return {key: np.stack([sample[key] for sample in samples]) for key in space.spaces}
    return np.stack(samples)


# ----------------------------------------------------------------------------------------------------------------------
# CnnPolicy and MultiInputPolicy
# ----------------------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("policy", list(POLICIES))
@pytest.mark.parametrize(("algo", "extra"), ALGOS, ids=ALGO_IDS)
def test_learn_save_load_round_trip(algo: type, extra: dict[str, Any], policy: str, tmp_path: Any) -> None:
    model = _make(algo, extra, policy)
    assert algo.policy_aliases[policy] is POLICY_CLASSES[policy] and type(model.policy) is POLICY_CLASSES[policy]
    assert isinstance(model.rollout_buffer, CostDictRolloutBuffer) == (policy == "MultiInputPolicy")
    cost_extractor_before = copy.deepcopy(model.policy.cost_value_features_extractor.state_dict())
    model.learn(2 * N_STEPS)
    assert model.cost_tracker.episodes >= 2 and model.cost_estimate is not None
    # the policy's optimizer trains the cost critic's own CNN
    cost_extractor_after = model.policy.cost_value_features_extractor.state_dict()
    assert any(not th.equal(cost_extractor_before[name], cost_extractor_after[name]) for name in cost_extractor_after)

    model.save(tmp_path / "model.zip")
    loaded = algo.load(tmp_path / "model.zip", env=model.get_env(), device="cpu")
    assert type(loaded.policy) is type(model.policy)
    state, loaded_state = model.policy.state_dict(), loaded.policy.state_dict()
    assert list(state) == list(loaded_state)
    for name in state:
        assert th.equal(state[name], loaded_state[name]), name
    obs = _observations(model.observation_space, 4)
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])
    with th.no_grad():
        obs_tensor = model.policy.obs_to_tensor(obs)[0]
        th.testing.assert_close(model.policy.predict_cost_values(obs_tensor), loaded.policy.predict_cost_values(obs_tensor))
    loaded.learn(N_STEPS, reset_num_timesteps=False)


@pytest.mark.parametrize(
    ("policy", "extractor_class"), [("CnnPolicy", NatureCNN), ("MultiInputPolicy", CombinedExtractor)], ids=list(POLICIES)
)
def test_cost_critic_has_its_own_features_extractor_among_the_critics(policy: str, extractor_class: type) -> None:
    model = _make(PPOLagrangian, dict(ALGOS[0][1], critic_learning_rate=1e-4), policy)
    policy_net = model.policy
    cost_extractor = policy_net.cost_value_features_extractor
    assert type(cost_extractor) is extractor_class and type(policy_net.vf_features_extractor) is extractor_class
    assert cost_extractor is not policy_net.vf_features_extractor and cost_extractor is not policy_net.pi_features_extractor
    cost_ids = {id(p) for p in cost_extractor.parameters()}
    value_ids = {id(p) for p in policy_net.vf_features_extractor.parameters()}
    assert cost_ids and cost_ids.isdisjoint(value_ids)
    critic_ids = {id(p) for p in policy_net.critic_parameters()}
    assert cost_ids <= critic_ids
    # critic_learning_rate puts it in the critics' group; the shared actor / value extractor stays with the actor
    actor_group, critic_group = policy_net.optimizer.param_groups
    assert cost_ids <= {id(p) for p in critic_group["params"]}
    assert value_ids <= {id(p) for p in actor_group["params"]}
    # sb3-contrib's TRPO skips the critics' parameters by a "value" in their names
    names = [name for name, p in policy_net.named_parameters() if id(p) in cost_ids]
    assert len(names) == len(cost_ids) and all("value" in name for name in names)


@pytest.mark.parametrize("policy", list(POLICIES))
def test_cpo_natural_gradient_step_leaves_the_critics_alone(policy: str) -> None:
    model = _make(CPO, ALGOS[1][1], policy)
    actor_ids: list[set[int]] = []
    compute_actor_grad = model._compute_actor_grad

    def spy(*args: Any) -> Any:
        result = compute_actor_grad(*args)
        actor_ids.append({id(p) for p in result[0]})
        return result

    model._compute_actor_grad = spy
    model.learn(N_STEPS)
    critic_ids = {id(p) for p in model.policy.critic_parameters()}
    assert len(actor_ids) == 1 and actor_ids[0]
    assert actor_ids[0].isdisjoint(critic_ids)
    assert {id(p) for p in model.policy.action_net.parameters()} <= actor_ids[0]


# ----------------------------------------------------------------------------------------------------------------------
# set_parameters: the multiplier's state, whole or partial
# ----------------------------------------------------------------------------------------------------------------------


def _ppolag(lagrangian: str) -> PPOLagrangian:
    model = PPOLagrangian(
        "MlpPolicy",
        "SafePendulum-v0",
        n_steps=64,
        batch_size=64,
        n_epochs=1,
        lagrangian=lagrangian,
        cost_limit=1.0,
        policy_kwargs=dict(net_arch=[8]),
        seed=0,
        device="cpu",
    )
    for cost in (5.0, 3.0, 4.0):
        model.lagrange.update(cost)
    return model


def test_set_parameters_partial_gradient_multiplier_loads_what_is_there() -> None:
    model = _ppolag("gradient")
    adam_state = copy.deepcopy(model.lagrange.optimizer.state_dict())
    policy_state = copy.deepcopy(model.policy.state_dict())
    model.set_parameters({"lagrange": {"multiplier": th.tensor(0.75)}}, exact_match=False)
    assert model.lagrange.value == 0.75
    assert th.equal(model.lagrange.optimizer.state_dict()["state"][0]["exp_avg"], adam_state["state"][0]["exp_avg"])
    assert all(th.equal(policy_state[name], value) for name, value in model.policy.state_dict().items())

    other = _ppolag("gradient")
    other.lagrange.update(100.0)
    model.set_parameters({"lagrange.optimizer": other.lagrange.optimizer.state_dict()}, exact_match=False)
    assert model.lagrange.value == 0.75  # kept
    assert model.lagrange.optimizer.state_dict()["state"][0]["step"] == 4
    # the layout of zips saved before the optimizer had an entry of its own: nested in "lagrange"
    model.set_parameters({"lagrange": {"optimizer": adam_state}}, exact_match=False)
    assert model.lagrange.optimizer.state_dict()["state"][0]["step"] == 3 and model.lagrange.value == 0.75
    # unexpected entries are ignored, as by torch's load_state_dict(strict=False)
    model.set_parameters({"lagrange": {"multiplier": th.tensor(0.5), "integral": 3.0}}, exact_match=False)
    assert model.lagrange.value == 0.5


def test_set_parameters_partial_pid_multiplier_loads_what_is_there() -> None:
    model = _ppolag("pid")
    before = model.lagrange.state_dict()
    model.set_parameters({"lagrange": {"integral": 42.0, "multiplier": 1.5}}, exact_match=False)
    after = model.lagrange.state_dict()
    assert after["integral"] == 42.0 and after["multiplier"] == 1.5
    for key in ("delta_ema", "cost_ema", "cost_ema_history"):
        assert th.equal(after[key], before[key]), key


@pytest.mark.parametrize(
    ("lagrangian", "state", "message"),
    [
        ("gradient", {"mult": th.tensor(1.0)}, r'GradientLagrange:\n\tMissing key\(s\) in state_dict: "multiplier"\.'),
        ("pid", {"integral": 1.0, "multiplier": 2.0}, r'Missing key\(s\) in state_dict: "delta_ema", "cost_ema", "cost_ema_h'),
        ("pid", {"multiplier": 1.0, "extra": 2.0}, r'Unexpected key\(s\) in state_dict: "extra"\.'),
    ],
    ids=["gradient-missing", "pid-missing", "pid-unexpected"],
)
def test_set_parameters_exact_match_names_the_missing_or_unexpected_keys(
    lagrangian: str, state: dict[str, Any], message: str
) -> None:
    model = _ppolag(lagrangian)
    before = model.lagrange.state_dict()
    params = model.get_parameters()
    params["lagrange"] = state
    with pytest.raises(RuntimeError, match=message):
        model.set_parameters(params, exact_match=True)
    # nothing of the bad state was loaded
    assert str(model.lagrange.state_dict()) == str(before)


@pytest.mark.parametrize("lagrangian", ["gradient", "pid"])
def test_get_parameters_set_parameters_round_trip(lagrangian: str) -> None:
    model, other = _ppolag(lagrangian), _ppolag(lagrangian)
    other.lagrange.update(50.0)
    other.set_parameters(model.get_parameters(), exact_match=True)
    assert other.lagrange.value == model.lagrange.value
    assert other.lagrange.update(2.0) == model.lagrange.update(2.0)
    params = model.get_parameters()
    del params["lagrange"]
    with pytest.raises(ValueError, match="Names of parameters do not match"):
        model.set_parameters(params, exact_match=True)


def test_lagrange_load_state_dict_strict_defaults_to_true() -> None:
    gradient, pid = GradientLagrange(1.0), PIDLagrange(1.0)
    with pytest.raises(RuntimeError, match='Missing key\\(s\\) in state_dict: "multiplier"'):
        gradient.load_state_dict({"value": th.tensor(2.0)})
    gradient.load_state_dict({"multiplier": th.tensor(2.0), "value": th.tensor(1.0)}, strict=False)
    assert gradient.value == 2.0
    pid.load_state_dict({"cost_ema_history": [1.0, 2.0]}, strict=False)
    assert list(pid.cost_ema_history) == [1.0, 2.0] and pid.integral == 0.0
