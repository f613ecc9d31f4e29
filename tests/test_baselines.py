"""PPOLagrangian and CPO: cost GAE, multipliers, the CPO step, and SB3-style run / save-load / determinism tests."""

from __future__ import annotations

import copy
import math
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.logger import KVWriter, Logger
from stable_baselines3.common.vec_env import DummyVecEnv

import sb3_actsafe  # noqa: F401  (registers SafePendulum-v0)
from sb3_actsafe.common.buffers import CostRolloutBuffer
from sb3_actsafe.common.costs import CostError
from sb3_actsafe.common.evaluation import CostEvalCallback
from sb3_actsafe.common.lagrange import GradientLagrange, PIDLagrange, make_lagrangian
from sb3_actsafe.common.policies import CostActorCriticPolicy
from sb3_actsafe.cpo import CPO, CPOCase, cpo_line_search, cpo_step_direction
from sb3_actsafe.ppo_lagrangian import PPOLagrangian

TINY = dict(n_steps=128, batch_size=64, policy_kwargs=dict(net_arch=[16]), cost_limit=5.0)
ALGOS: list[tuple[type, dict[str, Any]]] = [
    (PPOLagrangian, dict(n_epochs=2, lagrangian="gradient")),
    (PPOLagrangian, dict(n_epochs=2, lagrangian="pid")),
    (CPO, dict(n_critic_updates=2)),
    (PPOLagrangian, dict(n_epochs=3, target_kl=0.01, kl_early_stop="epoch")),
    (PPOLagrangian, dict(n_epochs=2, learning_rate=lambda progress: 1e-3 * progress, critic_learning_rate=5e-4)),
]
ALGO_IDS = ["ppolag-gradient", "ppolag-pid", "cpo", "ppolag-epoch-kl", "ppolag-critic-lr"]


class _Capture(KVWriter):
    def __init__(self) -> None:
        self.records: list[dict[str, Any]] = []

    def write(self, key_values: dict[str, Any], key_excluded: dict[str, Any], step: int = 0) -> None:
        self.records.append(dict(key_values))

    def close(self) -> None:
        pass


def _make(algo: type, extra: dict[str, Any], env: Any = "SafePendulum-v0", seed: int = 0) -> Any:
    return algo("MlpPolicy", env, seed=seed, device="cpu", **TINY, **extra)


# ----------------------------------------------------------------------------------------------------------------------
# Runs, save/load, determinism, errors, evaluation
# ----------------------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("algo", "extra"), ALGOS, ids=ALGO_IDS)
def test_smoke_learn_logs_cost_metrics(algo: type, extra: dict[str, Any]) -> None:
    model = _make(algo, extra)
    assert isinstance(model.policy, CostActorCriticPolicy)
    assert isinstance(model.rollout_buffer, CostRolloutBuffer)
    capture = _Capture()
    model.set_logger(Logger(folder=None, output_formats=[capture]))
    model.learn(3 * 128)
    keys = set().union(*capture.records)
    logged = ("rollout/ep_cost_mean", "safety/cumulative_cost", "safety/violating_episodes", "train/cost_estimate_stale")
    for key in (*logged, "train/cost_advantage_std"):
        assert key in keys
    assert ("train/lagrange_multiplier" if algo is PPOLagrangian else "train/cpo_case") in keys
    # the last update's records wait in the logger for the next dump, beside the rollout that update used
    cost_advantage_std = model.logger.name_to_value["train/cost_advantage_std"]
    assert cost_advantage_std == pytest.approx(float(model.rollout_buffer.cost_advantages.std())) and cost_advantage_std > 0
    # 384 steps of 200-step episodes: one episode finished, in the 2nd rollout; the 3rd rollout reuses its estimate.
    stale = [r["train/cost_estimate_stale"] for r in capture.records if "train/cost_estimate_stale" in r]
    assert stale == [1, 0] and model.cost_estimate_stale
    assert model.cost_tracker.episodes == 1
    assert model.cost_estimate == pytest.approx(model.cost_tracker.episode_costs[0])


@pytest.mark.parametrize(("algo", "extra"), ALGOS, ids=ALGO_IDS)
def test_save_load_round_trip(algo: type, extra: dict[str, Any], tmp_path: Any) -> None:
    model = _make(algo, extra)
    model.learn(2 * 128 + 200)
    model.save(tmp_path / "model.zip")
    loaded = algo.load(tmp_path / "model.zip", device="cpu")
    for (name, a), (_, b) in zip(model.policy.state_dict().items(), loaded.policy.state_dict().items(), strict=True):
        assert th.equal(a, b), name
    obs = np.array([[1.0, 0.0, 0.5], [0.0, 1.0, -3.0]], dtype=np.float32)
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])
    assert loaded.cost_limit == 5.0 and loaded.cost_estimate == model.cost_estimate
    assert loaded.cost_tracker.cumulative_cost == model.cost_tracker.cumulative_cost
    if algo is PPOLagrangian:
        assert loaded.kl_early_stop == model.kl_early_stop
        assert type(loaded.lagrange) is type(model.lagrange)
        assert loaded.lagrange.value == model.lagrange.value
        a_state, b_state = model.lagrange.state_dict(), loaded.lagrange.state_dict()
        assert a_state.keys() == b_state.keys() and all(th.equal(a_state[k], b_state[k]) for k in a_state)
        if isinstance(model.lagrange, GradientLagrange):
            a_adam, b_adam = model.lagrange.optimizer.state_dict(), loaded.lagrange.optimizer.state_dict()
            assert th.equal(a_adam["state"][0]["exp_avg"], b_adam["state"][0]["exp_avg"])
        learning_rates = [[g["lr"] for g in m.policy.optimizer.param_groups] for m in (model, loaded)]
        assert learning_rates[0] == learning_rates[1]
        loaded.set_env(model.get_env())
        loaded.learn(128, reset_num_timesteps=False)


@pytest.mark.parametrize(("algo", "extra"), ALGOS, ids=ALGO_IDS)
def test_seeded_determinism(algo: type, extra: dict[str, Any]) -> None:
    params = []
    for _ in range(2):
        model = _make(algo, extra, seed=3)
        model.learn(2 * 128 + 200)
        params.append(model.policy.parameters_to_vector())
    np.testing.assert_array_equal(params[0], params[1])


@pytest.mark.parametrize("algo", [PPOLagrangian, CPO])
def test_missing_cost_fails_at_first_step(algo: type) -> None:
    model = algo("MlpPolicy", "Pendulum-v1", n_steps=64, batch_size=64, cost_limit=5.0, device="cpu")
    with pytest.raises(CostError, match="cost key 'cost', env index 0"):
        model.learn(64)
    assert model.num_timesteps == 0


@pytest.mark.parametrize("algo", [PPOLagrangian, CPO])
def test_cost_limit_none_comes_from_registration(algo: type) -> None:
    assert algo("MlpPolicy", "SafePendulum-v0", n_steps=64, batch_size=64, device="cpu").cost_limit == 0.0
    with pytest.raises(ValueError, match="no registered default budget"):
        algo("MlpPolicy", "Pendulum-v1", n_steps=64, batch_size=64, device="cpu")


@pytest.mark.parametrize(("algo", "extra"), [ALGOS[0], ALGOS[2]], ids=["ppolag", "cpo"])
def test_cost_eval_callback(algo: type, extra: dict[str, Any]) -> None:
    model = _make(algo, extra)
    callback = CostEvalCallback(gym.make("SafePendulum-v0"), eval_freq=128, n_eval_episodes=1, warn=False)
    model.learn(128, callback=callback)
    assert len(callback.evaluations_costs) == 1 and math.isfinite(callback.last_mean_cost)


def test_epoch_kl_stop_measures_the_whole_rollout_after_each_epoch() -> None:
    records = {}
    for target_kl in (1e-6, 10.0):
        model = _make(PPOLagrangian, dict(n_epochs=5, target_kl=target_kl, kl_early_stop="epoch"))
        policy_before = copy.deepcopy(model.policy)
        model.learn(128)  # one rollout, then one update, whose records are not yet dumped
        records[target_kl] = dict(model.logger.name_to_value)
    # a KL above the tiny target after the first epoch stops there; a huge target lets all 5 epochs run
    assert records[1e-6]["train/epochs"] == 1 and records[10.0]["train/epochs"] == 5
    # train/kl of the stopped update is KL(pi_old || pi) summed over the action and averaged over the rollout
    observations = th.as_tensor(model.rollout_buffer.observations).reshape(128, -1)
    with th.no_grad():
        old = policy_before.get_distribution(observations).distribution
        new = model.policy.get_distribution(observations).distribution
    expected = th.distributions.kl_divergence(old, new).sum(-1).mean().item()
    assert records[10.0]["train/kl"] == pytest.approx(expected, rel=1e-5) and expected > 0


def test_minibatch_kl_stop_logs_its_epochs_but_no_whole_rollout_kl() -> None:
    model = _make(PPOLagrangian, dict(n_epochs=4))
    model.learn(128)
    assert model.logger.name_to_value["train/epochs"] == 4 and "train/kl" not in model.logger.name_to_value


def test_bad_kl_early_stop_is_refused() -> None:
    with pytest.raises(ValueError, match=r"kl_early_stop='per_batch' is not one of .* use 'minibatch'"):
        _make(PPOLagrangian, dict(kl_early_stop="per_batch"))


def test_critic_learning_rate_trains_the_critics_in_their_own_group() -> None:
    model = _make(PPOLagrangian, dict(n_epochs=2, learning_rate=lambda progress: 1e-3 * progress, critic_learning_rate=1e-12))
    policy = model.policy
    actor_group, critic_group = policy.optimizer.param_groups
    critics = [policy.mlp_extractor.value_net, policy.value_net, policy.cost_value_net]
    critic_ids = {id(p) for module in critics for p in module.parameters()}
    assert {id(p) for p in critic_group["params"]} == critic_ids
    assert {id(p) for p in actor_group["params"]} == {id(p) for p in policy.parameters()} - critic_ids
    before = copy.deepcopy(policy.state_dict())
    model.learn(2 * 128)
    # the actor's lr followed its schedule, down to 0 at the last update (progress remaining 0); the critics' stayed put
    assert actor_group["lr"] == 0.0 and critic_group["lr"] == 1e-12
    assert model.logger.name_to_value["train/critic_learning_rate"] == 1e-12
    after = policy.state_dict()
    critic_names = [n for n in after if n.startswith(("mlp_extractor.value_net", "value_net", "cost_value_net"))]
    assert critic_names and all(th.allclose(before[n], after[n], atol=1e-9) for n in critic_names)
    assert not th.allclose(before["action_net.weight"], after["action_net.weight"])


@pytest.mark.parametrize("bad", [0.0, -1e-3, "lin_3e-4", True])
def test_bad_critic_learning_rate_is_refused(bad: float | str | bool) -> None:
    with pytest.raises(ValueError, match=r"critic_learning_rate=.* must be > 0, a schedule, or None"):
        _make(PPOLagrangian, dict(critic_learning_rate=bad))


CRITIC_PREFIXES = ("mlp_extractor.value_net", "value_net", "cost_value_net")


@pytest.mark.parametrize("algo", [PPOLagrangian, CPO])
def test_critic_l2_penalty_is_the_coefficient_times_the_critics_squared_parameters(algo: type, tmp_path: Any) -> None:
    model = _make(algo, dict(critic_l2_coef=0.01))
    critic_ids = {id(p) for p in model.policy.critic_parameters()}
    named = dict(model.policy.named_parameters())
    critics = [p for name, p in named.items() if name.startswith(CRITIC_PREFIXES)]
    assert critic_ids == {id(p) for p in critics}
    by_hand = 0.01 * sum(float((p.detach().double() ** 2).sum()) for p in critics)
    assert model.critic_l2_penalty().item() == pytest.approx(by_hand, rel=1e-5)
    assert _make(algo, {}).critic_l2_penalty().item() == 0.0
    model.save(tmp_path / "model.zip")
    assert algo.load(tmp_path / "model.zip", device="cpu").critic_l2_coef == 0.01


@pytest.mark.parametrize("algo", [PPOLagrangian, CPO])
def test_critic_l2_penalty_shrinks_the_critics(algo: type) -> None:
    def critic_norm(model: Any) -> float:
        return float(sum((p.detach() ** 2).sum() for p in model.policy.critic_parameters()))

    # a large lr, so that a few Adam steps can move the weights far
    extra = dict(learning_rate=0.01, **(dict(n_epochs=2) if algo is PPOLagrangian else dict(n_critic_updates=2)))
    plain, penalised = _make(algo, extra), _make(algo, dict(extra, critic_l2_coef=10.0))
    assert critic_norm(plain) == pytest.approx(critic_norm(penalised))
    plain.learn(4 * 128)
    penalised.learn(4 * 128)
    assert critic_norm(penalised) < 0.9 * critic_norm(plain)
    assert penalised.logger.name_to_value["train/critic_l2_penalty"] > 0
    assert "train/critic_l2_penalty" not in plain.logger.name_to_value


@pytest.mark.parametrize("bad", [-1e-3, True, "0.001", None])
@pytest.mark.parametrize("algo", [PPOLagrangian, CPO])
def test_bad_critic_l2_coef_is_refused(algo: type, bad: Any) -> None:
    with pytest.raises(ValueError, match=r"critic_l2_coef=.* must be a number >= 0"):
        _make(algo, dict(critic_l2_coef=bad))


# ----------------------------------------------------------------------------------------------------------------------
# Cost GAE with a time-limit truncation
# ----------------------------------------------------------------------------------------------------------------------


class _CostSequenceEnv(gym.Env):
    """Constant observation, costs 1, 0, 2, 0, 1, ... over all steps (across resets)."""

    observation_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
    COSTS = (1.0, 0.0, 2.0, 0.0, 1.0)

    def __init__(self) -> None:
        self.t = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        return np.zeros(1, np.float32), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        cost = self.COSTS[self.t % len(self.COSTS)]
        self.t += 1
        return np.zeros(1, np.float32), 0.0, False, False, {"cost": cost}


def test_cost_gae_with_truncation_against_hand_values() -> None:
    env = DummyVecEnv([lambda: gym.wrappers.TimeLimit(_CostSequenceEnv(), max_episode_steps=3)])
    model = PPOLagrangian(
        "MlpPolicy", env, n_steps=5, batch_size=5, cost_gamma=0.9, cost_gae_lambda=0.8, cost_limit=5.0, device="cpu"
    )
    with th.no_grad():
        last = model.policy.cost_value_net[-1]
        last.weight.zero_()
        last.bias.fill_(1.0)  # V_c(s) = 1 everywhere
    _, callback = model._setup_learn(5)
    assert model.collect_rollouts(model.env, callback, model.rollout_buffer, n_rollout_steps=5)
    buffer = model.rollout_buffer
    # Steps 0-2 form an episode truncated at step 2, steps 3-4 a running one. gamma_c = 0.9, lambda_c = 0.8, V_c == 1:
    # c_2 = 2 + gamma_c*V_c(s_terminal) = 2.9; delta_t = c_t + gamma_c*V_c(s_{t+1})*(1 - done_t) - V_c(s_t):
    # delta = [0.9, -0.1, 1.9, -0.1, 0.9]; A_4 = 0.9; A_3 = -0.1 + 0.72*0.9 = 0.548; A_2 = 1.9 (episode end);
    # A_1 = -0.1 + 0.72*1.9 = 1.268; A_0 = 0.9 + 0.72*1.268 = 1.81296.
    np.testing.assert_allclose(buffer.costs[:, 0], [1.0, 0.0, 2.9, 0.0, 1.0], rtol=1e-6)
    np.testing.assert_allclose(buffer.cost_advantages[:, 0], [1.81296, 1.268, 1.9, 0.548, 0.9], rtol=1e-5)
    np.testing.assert_allclose(buffer.cost_returns[:, 0], [2.81296, 2.268, 2.9, 1.548, 1.9], rtol=1e-5)
    # J_c counts the raw episode cost 1 + 0 + 2, not the bootstrap.
    assert model.cost_estimate == pytest.approx(3.0) and not model.cost_estimate_stale
    assert model.cost_tracker.cumulative_cost == pytest.approx(4.0)


# ----------------------------------------------------------------------------------------------------------------------
# Lagrange multipliers
# ----------------------------------------------------------------------------------------------------------------------


def _adam_reference(costs: list[float], d: float, lr: float, init: float) -> list[float]:
    """Adam (beta = 0.9, 0.999, eps = 1e-8) on L(lambda) = -lambda(J - d), clamped at 0, written out by hand."""
    lam, m, v, out = init, 0.0, 0.0, []
    for k, cost in enumerate(costs, start=1):
        grad = -(cost - d)
        m = 0.9 * m + 0.1 * grad
        v = 0.999 * v + 0.001 * grad**2
        lam -= lr * (m / (1 - 0.9**k)) / (math.sqrt(v / (1 - 0.999**k)) + 1e-8)
        lam = max(lam, 0.0)
        out.append(lam)
    return out


def test_gradient_lagrange_against_hand_sequence() -> None:
    lagrange = make_lagrangian("gradient", cost_limit=25.0)
    assert isinstance(lagrange, GradientLagrange) and lagrange.value == pytest.approx(0.001)
    costs = [30.0, 30.0, 30.0] + [0.0] * 12
    values = [lagrange.update(c) for c in costs]
    # While J_c > d, each Adam step moves lambda by lr = 0.035 (m_hat / sqrt(v_hat) = sign of the gradient).
    np.testing.assert_allclose(values[:3], [0.036, 0.071, 0.106], rtol=1e-6)
    np.testing.assert_allclose(values, _adam_reference(costs, 25.0, 0.035, 0.001), rtol=1e-5, atol=1e-7)
    assert values[3] < values[2] and min(values) >= 0.0 and values[-1] == 0.0


def test_pid_lagrange_against_hand_sequence() -> None:
    pid = PIDLagrange(cost_limit=25.0, delay=2)
    assert (pid.kp, pid.ki, pid.kd, pid.ema_alpha, pid.cap, pid.value) == (0.1, 0.01, 0.01, 0.95, 100.0, 0.0)
    # By hand, alpha = 0.95: Delta = J - d, I = (I + Delta)_+, P = EMA(Delta), D = (EMA(J) - EMA(J) 2 updates back)_+
    #   J=35: Delta=10, I=10, P=0.5,        EMA=1.75,       D=1.75       -> lambda = 0.05 + 0.1 + 0.0175
    #   J=35: Delta=10, I=20, P=0.975,      EMA=3.4125,     D=3.4125     -> lambda = 0.0975 + 0.2 + 0.034125
    #   J=15: Delta=-10, I=10, P=0.42625,   EMA=3.991875,   D=2.241875   -> lambda = 0.042625 + 0.1 + 0.02241875
    #   J=15: Delta=-10, I=0, P=-0.0950625, EMA=4.54228125, D=1.12978125 -> lambda = -0.00950625 + 0 + 0.0112978125
    #   J=0:  Delta=-25, I=0 (not -25),     P=-1.340309375, D=0.3232921875 -> lambda = (-0.134 + 0.0032)_+ = 0
    expected = [0.1675, 0.331625, 0.16504375, 0.0017915625, 0.0]
    values = [pid.update(c) for c in (35.0, 35.0, 15.0, 15.0, 0.0)]
    np.testing.assert_allclose(values, expected, rtol=1e-9, atol=1e-12)
    assert pid.integral == 0.0
    pid.update(30.0)
    assert pid.integral == pytest.approx(5.0)  # the integral did not wind below 0 during the J < d updates
    for _ in range(3000):
        pid.update(1e6)
    assert pid.value == 100.0  # cap


def test_lagrange_state_dict_round_trip() -> None:
    for kind in ("gradient", "pid"):
        a, b = make_lagrangian(kind, 25.0), make_lagrangian(kind, 25.0)
        for cost in (40.0, 10.0, 30.0):
            a.update(cost)
        b.load_state_dict(a.state_dict())
        if kind == "gradient":  # Adam's state is the optimizer's own entry (SB3's get_parameters: lagrange.optimizer)
            b.optimizer.load_state_dict(copy.deepcopy(a.optimizer.state_dict()))
        assert b.value == a.value
        assert b.update(50.0) == a.update(50.0)
    with pytest.raises(ValueError, match="lagrangian must be one of"):
        make_lagrangian("adam", 25.0)


def test_lagrangian_kwargs_must_belong_to_the_chosen_multiplier() -> None:
    with pytest.raises(ValueError, match=r"\['lr'\] are not arguments of the 'pid' multiplier \(PIDLagrange\), which takes"):
        make_lagrangian("pid", 25.0, lr=0.01)
    with pytest.raises(ValueError, match="are not arguments of the 'gradient' multiplier"):
        PPOLagrangian("MlpPolicy", "SafePendulum-v0", lagrangian="gradient", lagrangian_kwargs=dict(kp=0.1))


# ----------------------------------------------------------------------------------------------------------------------
# The CPO step on hand-solved quadratic problems
# ----------------------------------------------------------------------------------------------------------------------


def _solve(h: list[float], g: list[float], b: list[float], c: float, delta: float):
    hd, gt, bt = th.tensor(h, dtype=th.float64), th.tensor(g, dtype=th.float64), th.tensor(b, dtype=th.float64)
    return cpo_step_direction(gt, bt, gt / hd, bt / hd, c, delta)


def test_cpo_step_inactive() -> None:
    # H = I, delta = 0.5 (||d|| <= 1); c = -2, s = 1: B = 1 - 4 < 0, the whole trust region is feasible: TRPO step (1, 0).
    sol = _solve([1, 1], [1, 0], [0, 1], c=-2.0, delta=0.5)
    assert sol.case == CPOCase.INACTIVE
    np.testing.assert_allclose(sol.step, [1.0, 0.0], atol=1e-6)
    assert _solve([1, 1], [1, 0], [0, 0], c=3.0, delta=0.5).case == CPOCase.INACTIVE  # s ~ 0


def test_cpo_step_feasible_active() -> None:
    # max t1 s.t. t1 + t2 <= 0.5, ||t|| <= 1: on both boundaries, t1 = (1 + sqrt(7)) / 4, t2 = 0.5 - t1.
    sol = _solve([1, 1], [1, 0], [1, 1], c=-0.5, delta=0.5)
    assert sol.case == CPOCase.FEASIBLE_ACTIVE
    t1 = (1 + math.sqrt(7)) / 4
    np.testing.assert_allclose(sol.step, [t1, 0.5 - t1], atol=1e-6)
    # The same problem in the metric H = diag(4, 1): y = H^(1/2) d maps it onto the one above, d = H^(-1/2) y.
    sol = _solve([4, 1], [2, 0], [2, 1], c=-0.5, delta=0.5)
    assert sol.case == CPOCase.FEASIBLE_ACTIVE
    np.testing.assert_allclose(sol.step, [t1 / 2, 0.5 - t1], atol=1e-6)


def test_cpo_step_infeasible_recoverable() -> None:
    # max t1 s.t. t1 + t2 <= -0.5, ||t|| <= 1: t1 = (sqrt(7) - 1) / 4, t2 = -0.5 - t1; B = 1 - 0.25 / 2 >= 0.
    sol = _solve([1, 1], [1, 0], [1, 1], c=0.5, delta=0.5)
    assert sol.case == CPOCase.INFEASIBLE_RECOVERABLE
    t1 = (math.sqrt(7) - 1) / 4
    np.testing.assert_allclose(sol.step, [t1, -0.5 - t1], atol=1e-6)


def test_cpo_step_recovery() -> None:
    # c = 2, s = 2: B = 1 - 2 < 0, no feasible point within ||theta|| <= 1: step -sqrt(2 delta / s) p = -(1, 1) / sqrt(2).
    sol = _solve([1, 1], [1, 0], [1, 1], c=2.0, delta=0.5)
    assert sol.case == CPOCase.RECOVERY
    np.testing.assert_allclose(sol.step, [-1 / math.sqrt(2), -1 / math.sqrt(2)], atol=1e-6)


def test_line_search_rejects_cost_breaking_step() -> None:
    # Cost surrogate rises 2alpha, allowed max(-c, 0) = 0.5: the first accepted fraction is 0.8^7 <= 0.25.
    alpha = cpo_line_search(lambda a: (a, 2 * a, 0.0), c=-0.5, case=CPOCase.FEASIBLE_ACTIVE, target_kl=0.01)
    assert alpha == pytest.approx(0.8**7)
    assert cpo_line_search(lambda a: (a, 1.0, 0.0), c=-0.5, case=CPOCase.INACTIVE, target_kl=0.01) == 0.0
    # Infeasible (c > 0): no cost increase at all is allowed.
    assert cpo_line_search(lambda a: (a, 1e-6, 0.0), c=0.1, case=CPOCase.INFEASIBLE_RECOVERABLE, target_kl=0.01) == 0.0
    # KL 0.02alpha <= 0.01 needs alpha <= 0.5: 0.8^4.
    assert cpo_line_search(lambda a: (a, 0.0, 0.02 * a), c=-1.0, case=CPOCase.INACTIVE, target_kl=0.01) == pytest.approx(
        0.8**4
    )


def test_line_search_accepts_recovery_step_that_lowers_reward() -> None:
    def lower_reward_and_cost(alpha: float) -> tuple[float, float, float]:
        return -alpha, -alpha, 0.005

    assert cpo_line_search(lower_reward_and_cost, c=0.5, case=CPOCase.RECOVERY, target_kl=0.01) == 1.0
    assert cpo_line_search(lower_reward_and_cost, c=0.5, case=CPOCase.INFEASIBLE_RECOVERABLE, target_kl=0.01) == 0.0


def test_cpo_constraint_value_in_episode_units() -> None:
    model = CPO("MlpPolicy", "SafePendulum-v0", n_steps=64, batch_size=64, cost_limit=25.0, cost_gamma=0.9, device="cpu")
    assert model.constraint_value() == pytest.approx(-25.0)  # no episode finished yet: J_c = 0
    model.cost_estimate = 45.0
    assert model.constraint_value() == pytest.approx(45.0 - 25.0)
