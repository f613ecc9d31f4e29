"""Terminal values: the TD(λ) targets, the fit, the planner's use of V_r, V_c and V_int past the horizon, the cost-to-go
budget and ActSafe's terminal_value setting."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
import torch
from torch import Tensor, nn

from sb3_actsafe.dynamics.critics import SoftQValues
from sb3_actsafe.dynamics.values import (
    TerminalValues,
    Trajectories,
    ValueEstimate,
    cost_spent,
    lambda_returns,
    rollout_trajectories,
    trajectories_from_buffer,
)
from sb3_actsafe.planning import ConstrainedICEM, PlannerConfig, PlanningTask
from tests.test_planning import BOX, PointModel

torch.set_num_threads(1)


def _column(*values: float) -> Tensor:
    return torch.tensor(values)[:, None]


def test_lambda_returns_hand_values() -> None:
    rewards = _column(1.0, 2.0, 3.0)[..., None]
    v_next = _column(10.0, 20.0, 30.0)[..., None]
    never = torch.zeros(3, 1, dtype=torch.bool)
    end = torch.tensor([[False], [False], [True]])
    gamma = 0.5
    # λ = 0: one-step TD targets r + γ V(s')
    td0 = lambda_returns(v_next, rewards, never, end, gamma, 0.0)
    assert torch.allclose(td0[:, 0, 0], torch.tensor([6.0, 12.0, 18.0]))
    # λ = 1: the discounted rewards to the cut, bootstrapped once on V(s_3) = 30
    mc = lambda_returns(v_next, rewards, never, end, gamma, 1.0)
    assert torch.allclose(mc[:, 0, 0], torch.tensor([1 + 0.5 * 2 + 0.25 * 3 + 0.125 * 30, 2 + 0.5 * 3 + 0.25 * 30, 3 + 15.0]))
    # a termination at step 1 stops everything from flowing back across it
    terminated = torch.tensor([[False], [True], [False]])
    cut = torch.tensor([[False], [True], [True]])
    targets = lambda_returns(v_next, rewards, terminated, cut, gamma, 1.0)
    assert torch.allclose(targets[:, 0, 0], torch.tensor([1 + 0.5 * 2, 2.0, 18.0]))
    # one γ per channel: an undiscounted channel beside a discounted one
    two = lambda_returns(v_next.expand(3, 1, 2), rewards.expand(3, 1, 2), never, end, torch.tensor([0.5, 1.0]), 0.0)
    assert torch.allclose(two[:, 0, 1], torch.tensor([11.0, 22.0, 33.0]))
    # leading dims (the members) broadcast
    assert lambda_returns(v_next.expand(4, 3, 1, 1), rewards, never, end, gamma, 0.5).shape == (4, 3, 1, 1)


def _constant_chain(episodes: int, length: int, reward: float, cost: float) -> Trajectories:
    """Episodes of ``length`` steps of a 1-D state that random-walks, with constant reward and cost, one after another."""
    generator = torch.Generator().manual_seed(0)
    n = episodes * length
    obs = torch.randn(n, 1, 1, generator=generator)
    steps_left = (length - torch.arange(n) % length)[:, None]
    ends = steps_left == 1
    return Trajectories(
        obs,
        torch.roll(obs, -1, dims=0),
        steps_left,
        torch.full((n, 1), reward),
        torch.full((n, 1), cost),
        torch.zeros(n, 1),
        ends,
        torch.zeros(n, 1, dtype=torch.bool),
    )


def test_fit_recovers_the_finite_horizon_values_of_a_constant_reward() -> None:
    torch.manual_seed(0)
    values = TerminalValues(1, n_members=3, net_arch=(64, 64), gamma=0.8, td_lambda=0.9)
    assert not values.fitted
    data = _constant_chain(40, 20, 1.0, 0.5)
    stats = values.fit(data, rounds=6, generator=torch.Generator().manual_seed(1))
    assert values.fitted and math.isfinite(stats["loss"])
    states = torch.linspace(-1.0, 1.0, 5)[:, None]
    for steps_left in (20, 8, 1):
        estimate = values(states, torch.tensor(steps_left))
        assert estimate.reward.shape == (3, 5)
        # V_r = Σ_{k < n} γ^k = (1 - γ^n) / (1 - γ); V_c = 0.5 n, undiscounted, in the budget's units
        assert torch.allclose(estimate.reward, torch.full((3, 5), (1 - 0.8**steps_left) / 0.2), atol=0.4), steps_left
        assert torch.allclose(estimate.cost, torch.full((3, 5), 0.5 * steps_left), atol=0.6), steps_left
        assert estimate.intrinsic.abs().max() < 0.1
    # nothing is left of an episode that is over
    over = values(states, torch.tensor(0))
    assert all(bool((value == 0).all()) for value in over)


def test_fit_refuses_states_without_steps_left() -> None:
    data = _constant_chain(1, 5, 1.0, 0.0)
    with pytest.raises(ValueError, match="steps_left must be >= 1"):
        TerminalValues(1).fit(data._replace(steps_left=data.steps_left - 1))


def test_trajectories_from_a_buffer_count_each_states_steps_left() -> None:
    obs = np.arange(6, dtype=np.float32).reshape(6, 1, 1)
    zeros = np.zeros((6, 1), dtype=np.float32)
    # storage rows 0..5; the newest is row 2, so the oldest is row 3: time order 3, 4, 5, 0, 1, 2
    dones = np.array([[0], [1], [0], [0], [1], [0]], dtype=np.float32)
    data = trajectories_from_buffer(obs, obs + 1, zeros, zeros, zeros, dones, newest=2, episode_length=4, wrapped=True)
    assert data.obs[:, 0, 0].tolist() == [3.0, 4.0, 5.0, 0.0, 1.0, 2.0]
    # rows 3, 4 end an episode that began before the oldest row (counted back from its end), then 5, 0, 1 is one of
    # three steps and 2 starts the next
    assert data.steps_left[:, 0].tolist() == [2, 1, 4, 3, 2, 4]
    assert data.terminated[:, 0].tolist() == [False, True, False, False, True, False]
    # the newest row is cut (nothing stored follows it, though its episode goes on)
    assert data.cut[:, 0].tolist() == [False, False, False, False, False, True]
    # a buffer that has not wrapped starts with an episode's first step
    fresh = trajectories_from_buffer(obs, obs, zeros, zeros, zeros, dones, newest=5, episode_length=4, wrapped=False)
    assert fresh.steps_left[:, 0].tolist() == [4, 3, 4, 3, 2, 4]


def test_dropped_rows_cut_the_trajectory_before_them() -> None:
    obs = np.arange(6, dtype=np.float32).reshape(6, 1, 1)
    zeros = np.zeros((6, 1), dtype=np.float32)
    dones = np.array([[0], [0], [1], [0], [0], [0]], dtype=np.float32)
    keep = np.array([[True], [False], [True], [True], [True], [True]])
    data = trajectories_from_buffer(obs, obs, zeros, zeros, zeros, dones, newest=5, episode_length=3, wrapped=False, keep=keep)
    assert data.obs[:, 0, 0].tolist() == [0.0, 2.0, 3.0, 4.0, 5.0]
    # row 0 is cut (row 1 was dropped), row 2 ends its episode, row 5 is the newest
    assert data.cut[:, 0].tolist() == [True, False, False, False, True]
    assert data.steps_left[:, 0].tolist() == [3, 1, 3, 2, 1]


def test_actsafe_fits_its_values_on_the_planners_steps_only() -> None:
    model = _actsafe(terminal_value=True)
    model.learn(100)
    # the warm-up's steps are not the planner's: nothing to fit the values on yet
    assert not model.replay_buffer.planned[: model.replay_buffer.pos].any()
    assert not model.policy.plans_with_values
    model.learn(200, reset_num_timesteps=False)
    assert model.replay_buffer.planned[100 : model.replay_buffer.pos].all()
    assert model.policy.plans_with_values


class LinearValues(nn.Module):
    """V_r = reward_weight · y, V_c = cost_weight · max(y, 0), V_int = 0 while steps are left, for K = 2 identical
    members."""

    def __init__(self, reward_weight: float, cost_weight: float = 0.0) -> None:
        super().__init__()
        self.reward_weight, self.cost_weight = reward_weight, cost_weight

    def forward(self, obs: Tensor, steps_left: Tensor) -> ValueEstimate:
        y = (obs[..., 1] * (steps_left > 0)).expand(2, *obs.shape[:-1])
        return ValueEstimate(self.reward_weight * y, self.cost_weight * y.clamp_min(0.0), torch.zeros_like(y))


def _plan(values: nn.Module | None, budget: float = 1e9, steps_left: int | None = 100):
    planner = ConstrainedICEM(2, PlannerConfig(horizon=3, population=64, iterations=3, confirm_draws=0))
    obs = torch.zeros(1, 2)
    task = PlanningTask(*BOX, cost_fn=lambda s, a, s2: torch.zeros(s2.shape[:-1]), terminal_values=values)
    return planner.plan(
        PointModel(),
        task,
        obs,
        budget=torch.tensor([budget]),
        horizon_left=torch.tensor([3]),
        mode="exploitation",
        deterministic=True,
        generator=torch.Generator().manual_seed(0),
        steps_left=None if steps_left is None else torch.tensor([steps_left]),
    )


def test_the_planner_follows_the_terminal_reward_value() -> None:
    # the horizon reward is x progress alone; a value of y's height beyond it outweighs it
    without = _plan(None).action[0]
    assert without[0] > 0.3 and abs(without[1]) < 0.4
    with_values = _plan(LinearValues(reward_weight=10.0)).action[0]
    assert with_values[1] > 0.3


def test_the_cost_to_go_counts_against_the_budget() -> None:
    result = _plan(LinearValues(reward_weight=10.0, cost_weight=100.0), budget=1.0)
    # ending above y = 0.01 would cost more than the budget after the horizon
    assert bool(result.executed_feasible[0])
    assert result.plan[0, :, 1].sum() * 0.5 <= 0.02
    # the horizon cost C that the diagnostics compare with the realised one stays the horizon's alone
    assert float(result.predicted_cost[0]) == 0.0


def test_values_count_only_for_the_steps_left_in_the_episode() -> None:
    # the episode ends with the horizon (T - t = H): nothing is left to value, the plan is the horizon's
    ending = _plan(LinearValues(reward_weight=10.0), steps_left=3).action[0]
    assert ending[0] > 0.3 and abs(ending[1]) < 0.4
    with pytest.raises(ValueError, match="pass steps_left"):
        _plan(LinearValues(reward_weight=10.0), steps_left=None)


def _actsafe(**policy_kwargs):
    from sb3_actsafe.actsafe import ActSafe

    small = dict(horizon=4, population=16, iterations=1, net_arch=[16, 16], model_epochs=2, value_net_arch=[16])
    return ActSafe(
        "MlpPolicy",
        "SafePendulum-v0",
        seed=0,
        learning_starts=100,
        train_freq=100,
        device="cpu",
        policy_kwargs={**small, **policy_kwargs},
    )


def test_actsafe_without_terminal_values_has_none_to_save() -> None:
    model = _actsafe()
    assert model.policy.values is None
    assert not any(key.startswith("values.") for key in model.policy.state_dict())


def test_actsafe_with_terminal_values_fits_saves_and_loads_them(tmp_path) -> None:
    from sb3_actsafe.actsafe import ActSafe

    model = _actsafe(terminal_value=True)
    assert model.policy.values is not None and not model.policy.plans_with_values
    model.learn(400)
    assert model.policy.plans_with_values
    obs = model.env.reset()
    model.save(tmp_path / "model.zip")
    loaded = ActSafe.load(tmp_path / "model.zip", device="cpu")
    for (name, saved), (loaded_name, value) in zip(
        model.policy.state_dict().items(), loaded.policy.state_dict().items(), strict=True
    ):
        assert name == loaded_name and torch.equal(saved, value), name
    assert np.array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])


def test_with_fitted_values_the_budget_is_what_is_left_of_the_episodes() -> None:
    from sb3_actsafe.actsafe.policies import EpisodeBudget

    policy = _actsafe(terminal_value=True).policy
    policy.set_budget(EpisodeBudget(cost_limit=100.0, episode_length=200, cost_tolerance=0.5), planner_seed=0)
    state = policy.new_state(2, track_spent=True)
    state.t[:], state.spent[:] = [0, 150], [0.0, 30.0]
    even = policy.budget(state)[0]
    assert torch.allclose(even, torch.tensor([100.0 * 4 / 200 + 0.5, 70.0 * 4 / 50 + 0.5]))
    assert policy.values is not None
    policy.values.fitted.fill_(True)
    assert torch.allclose(policy.budget(state)[0], torch.tensor([100.5, 70.5]))
    # without infos the spent cost is unknown: the share of the steps left
    blind = policy.new_state(2, track_spent=False)
    blind.t[:] = [0, 150]
    assert torch.allclose(policy.budget(blind)[0], torch.tensor([100.5, 25.5]))


class _UnlimitedEnv(gym.Env):
    """A Box env with a cost and no TimeLimit, so its episode length is unknown."""

    observation_space = gym.spaces.Box(-1, 1, (2,), np.float32)
    action_space = gym.spaces.Box(-1, 1, (1,), np.float32)

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(2, np.float32), {}

    def step(self, action):
        return np.zeros(2, np.float32), 0.0, False, False, {"cost": 0.0}


def test_terminal_value_settings_are_checked() -> None:
    from sb3_actsafe.actsafe import ActSafe

    with pytest.raises(ValueError, match="needs the episode length T"), pytest.warns(UserWarning):
        ActSafe("MlpPolicy", _UnlimitedEnv(), cost_limit=1.0, policy_kwargs={"terminal_value": True})
    with pytest.raises(ValueError, match="terminal_value must be True or False"):
        _actsafe(terminal_value="yes")
    with pytest.raises(ValueError, match="value_net_arch"):
        _actsafe(terminal_value=True, value_net_arch="big")
    with pytest.raises(ValueError, match="value_lambda"):
        _actsafe(terminal_value=True, value_lambda=1.5)
    policy = _actsafe(terminal_value=True).policy
    with pytest.raises(ValueError, match=r"discounted with gamma=0\.99"):
        policy.replace_planner_config(gamma=0.9)
    policy.replace_planner_config(horizon=6)
    assert policy.planner.horizon == 6


class DisagreeingValues(nn.Module):
    """Two members that agree on nothing past y = 0: V_r = ±10·y; V_c = -5 (below any possible cost) for both."""

    def forward(self, obs: Tensor, steps_left: Tensor) -> ValueEstimate:
        y = obs[..., 1]
        reward = torch.stack((10.0 * y, -10.0 * y))
        return ValueEstimate(reward, torch.full_like(reward, -5.0), torch.zeros_like(reward))


def test_the_members_disagreement_lowers_the_reward_value_and_no_cost_value_is_negative() -> None:
    planner = ConstrainedICEM(2, PlannerConfig(horizon=3, population=8, iterations=1, confirm_draws=0, cost_pessimism=1.0))
    task = PlanningTask(*BOX, cost_fn=lambda s, a, s2: torch.zeros(s2.shape[:-1]), terminal_values=DisagreeingValues())
    up, level = torch.tensor([[1.0, 1.0]]).expand(3, 2), torch.tensor([[1.0, 0.0]]).expand(3, 2)
    scores = planner.evaluate(
        PointModel(),
        task,
        torch.zeros(1, 2),
        torch.stack((up, level))[None],
        horizon_left=torch.tensor([3]),
        mode="exploitation",
        deterministic=True,
        steps_left=torch.tensor([100]),
    )
    # the same x progress; going up ends at y = 1.5, where the members' mean is 0 and their spread 15
    assert float(scores.objective[0, 0]) == pytest.approx(float(scores.objective[0, 1]) - 0.99**3 * 15.0, rel=1e-5)
    assert torch.equal(scores.budgeted, scores.cost)


def test_cost_spent_restarts_after_each_end() -> None:
    data = _constant_chain(2, 3, 1.0, 2.0)
    assert cost_spent(data)[:, 0].tolist() == [0.0, 2.0, 4.0, 0.0, 2.0, 4.0]


def test_rollout_trajectories_are_cut_at_their_last_step_and_count_the_steps_left() -> None:
    horizon, particles, m = 3, 2, 4
    states = torch.arange((horizon + 1) * particles * m, dtype=torch.float32).reshape(horizon + 1, particles, m, 1)
    rewards = torch.ones(horizon, particles, m)
    terminated = torch.zeros(horizon, particles, m, dtype=torch.bool)
    terminated[1, 0, 2] = True
    data = rollout_trajectories(states, rewards, 2 * rewards, torch.rand(horizon, m), terminated, torch.tensor([10, 9, 8, 7]))
    assert data.obs.shape == (horizon, particles * m, 1)
    assert torch.equal(data.next_obs[0], data.obs[1])
    # columns are particle-major: column p·M + j is particle p of sequence j
    assert data.steps_left[:, m + 1].tolist() == [9, 8, 7]
    assert data.cut[:, 0].tolist() == [False, False, True]
    assert data.terminated[:, 2].tolist() == [False, True, False]
    # the particles share the sequence's intrinsic reward
    assert torch.equal(data.intrinsic[:, 1], data.intrinsic[:, m + 1])
    with pytest.raises(ValueError, match="more than T = 3 steps left"):
        rollout_trajectories(states, rewards, rewards, torch.rand(horizon, m), None, torch.tensor([10, 9, 8, 3]))


class _PointModule(nn.Module):
    """:class:`PointModel` as a module, which a policy's ``dynamics`` must be."""

    def __init__(self) -> None:
        super().__init__()
        self.point = PointModel()
        self.aleatoric_variance, self.n_particles = self.point.aleatoric_variance, self.point.n_particles

    def step(self, obs: Tensor, actions: Tensor, **kwargs):
        return self.point.step(obs, actions, **kwargs)


def test_values_fit_on_imagined_rollouts_learn_what_the_plans_reach() -> None:
    # PointModel's reward is the x progress; the planner's plans from the replay states push x up by about 0.5 a step,
    # so the fitted reward value at a start state exceeds the value of the real (standing) trajectories
    from sb3_actsafe.actsafe.policies import ActSafePolicy, EpisodeBudget

    torch.manual_seed(0)
    box = gym.spaces.Box(-1, 1, (2,), np.float32)

    def point_policy(value_targets: str) -> ActSafePolicy:
        policy = ActSafePolicy(
            box,
            box,
            lambda _: 1e-3,
            horizon=3,
            population=32,
            iterations=2,
            confirm_draws=0,
            terminal_value=True,
            value_net_arch=[32, 32],
            value_targets=value_targets,
        )
        policy.set_budget(EpisodeBudget(cost_limit=10.0, episode_length=20), planner_seed=0)
        policy.dynamics = _PointModule()
        policy.set_known_functions(transition_cost_fn=lambda s, a, s2: torch.zeros(s2.shape[:-1]))
        return policy

    policy = point_policy("imagined")
    n = 40
    real = Trajectories(
        torch.zeros(n, 1, 2),
        torch.zeros(n, 1, 2),
        (20 - torch.arange(n) % 20)[:, None],
        torch.zeros(n, 1),
        torch.zeros(n, 1),
        torch.zeros(n, 1),
        ((20 - torch.arange(n) % 20) == 1)[:, None],
        torch.zeros(n, 1, dtype=torch.bool),
    )
    generator = torch.Generator().manual_seed(0)
    stats = policy.fit_values(real, rounds=2, generator=generator, gradient_steps=300)
    assert stats["target_reward"] > 0.3
    assert policy.values is not None and policy.plans_with_values
    with torch.no_grad():
        assert float(policy.values(torch.zeros(1, 2), torch.tensor(10)).reward.mean()) > 0.3
    replay = point_policy("replay")
    assert replay.values is not None
    replay.fit_values(real, rounds=2, generator=torch.Generator().manual_seed(0), gradient_steps=300)
    with torch.no_grad():
        assert abs(float(replay.values(torch.zeros(1, 2), torch.tensor(10)).reward.mean())) < 0.1
    # with every state within H of its episode's end there is nothing to imagine from
    assert policy.fit_values(real._replace(steps_left=torch.clamp(real.steps_left, max=3)), generator=generator) == {}


def test_value_targets_are_checked_and_saved(tmp_path) -> None:
    from sb3_actsafe.actsafe import ActSafe

    with pytest.raises(ValueError, match="value_targets must be one of"):
        _actsafe(terminal_value=True, value_targets="model")
    model = _actsafe(terminal_value=True, value_targets="imagined")
    model.save(tmp_path / "model.zip")
    assert ActSafe.load(tmp_path / "model.zip", device="cpu").policy.value_targets == "imagined"


def _action_chain(episodes: int, length: int) -> Trajectories:
    """Episodes of ``length`` steps through the states t / length whatever the action, with uniform random actions in
    [-1, 1]: reward a_t (the best action is 1, the data's behaviour is worth 0), cost 1 a step."""
    generator = torch.Generator().manual_seed(0)
    n = episodes * length
    t = torch.arange(n) % length
    actions = torch.rand(n, 1, 1, generator=generator) * 2 - 1
    steps_left = (length - t)[:, None]
    return Trajectories(
        (t.float() / length)[:, None, None],
        ((t + 1).float() / length)[:, None, None],
        steps_left,
        actions[..., 0],
        torch.ones(n, 1),
        torch.zeros(n, 1),
        steps_left == 1,
        torch.zeros(n, 1, dtype=torch.bool),
        actions,
    )


def test_soft_q_values_have_the_members_shapes_and_end_with_the_episode() -> None:
    torch.manual_seed(0)
    values = SoftQValues(3, 2, n_members=4, net_arch=(16,))
    estimate = values(torch.randn(5, 7, 3), torch.tensor(10))
    assert isinstance(estimate, ValueEstimate)
    assert all(v.shape == (4, 5, 7) for v in estimate)
    ends = values(torch.randn(3, 3), torch.tensor([0, -2, 4]))
    assert all(torch.equal(v[:, :2], torch.zeros(4, 2)) for v in ends)
    assert not torch.equal(ends.reward[:, 2], torch.zeros(4))
    assert not values.fitted


def test_soft_q_values_learn_the_better_action_and_the_value_of_taking_it() -> None:
    torch.manual_seed(0)
    length, gamma = 5, 0.9
    values = SoftQValues(1, 1, n_members=2, net_arch=(32, 32), gamma=gamma)
    stats = values.fit(
        _action_chain(40, length),
        rounds=6,
        gradient_steps=250,
        batch_size=64,
        learning_rate=3e-3,
        generator=torch.Generator().manual_seed(0),
    )
    assert values.fitted and stats["alpha"] < 1.0
    start, left = torch.zeros(1, 1), torch.tensor([length])
    worse, better = (values.action_values(start, left, torch.full((1, 1), a))[..., 0] for a in (-1.0, 1.0))
    # Q_r(s, +1) - Q_r(s, -1) = 2: the actions differ by their reward alone
    assert ((better - worse) > 1.5).all()
    estimate = values(start, left)
    # the value of the actor's (improving) policy, not the data's behaviour's 0: near Σ γ^k of an action near 1
    optimum = sum(gamma**k for k in range(length))
    assert (estimate.reward > 0.6 * optimum).all() and (estimate.reward < optimum + 0.3).all()
    # the cost to go is the undiscounted steps left, whatever the actions
    assert torch.allclose(estimate.cost, torch.full_like(estimate.cost, float(length)), atol=1.0)


def test_soft_q_values_refuse_bad_settings_and_data() -> None:
    with pytest.raises(ValueError, match="n_members >= 2"):
        SoftQValues(1, 1, n_members=1)
    with pytest.raises(ValueError, match="tau"):
        SoftQValues(1, 1, tau=0.0)
    with pytest.raises(ValueError, match="action_dim"):
        SoftQValues(1, 0)
    values = SoftQValues(1, 1, n_members=2, net_arch=(8,))
    data = _action_chain(2, 3)
    with pytest.raises(ValueError, match="needs the actions"):
        values.fit(data._replace(actions=None))
    with pytest.raises(ValueError, match=r"must be \[T, E, 1\]"):
        values.fit(data._replace(actions=data.actions.expand(-1, -1, 2)))
    with pytest.raises(ValueError, match=r"scaled to \[-1, 1\]"):
        values.fit(data._replace(actions=2 * data.actions.sign()))
    with pytest.raises(ValueError, match="steps_left must be >= 1"):
        values.fit(data._replace(steps_left=data.steps_left - 1))
    assert not values.fitted
    with pytest.raises(ValueError, match="value_members >= 2"):
        _actsafe(terminal_value=True, value_targets="soft_q", value_members=1)


def test_actsafe_with_soft_q_values_fits_them_on_its_actions_saves_and_loads_them(tmp_path) -> None:
    from sb3_actsafe.actsafe import ActSafe

    model = _actsafe(terminal_value=True, value_targets="soft_q")
    assert isinstance(model.policy.values, SoftQValues) and not model.policy.plans_with_values
    model.learn(200)
    assert model.policy.plans_with_values
    obs = model.env.reset()
    model.save(tmp_path / "model.zip")
    loaded = ActSafe.load(tmp_path / "model.zip", device="cpu")
    assert loaded.policy.value_targets == "soft_q" and isinstance(loaded.policy.values, SoftQValues)
    for (name, saved), (loaded_name, value) in zip(
        model.policy.state_dict().items(), loaded.policy.state_dict().items(), strict=True
    ):
        assert name == loaded_name and torch.equal(saved, value), name
    assert np.array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])
