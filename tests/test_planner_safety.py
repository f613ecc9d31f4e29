"""The planner's safety fixes: calibrated pessimism (β on unseen data, widened particles, ActSafe's refit of β) and
the confirmation of a plan's finalists on fresh draws."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import Tensor

from sb3_actsafe import ActSafe
from sb3_actsafe.actsafe import group_policy_settings
from sb3_actsafe.common.replay_buffer import CostReplayBuffer
from sb3_actsafe.dynamics import ProbabilisticEnsemble
from sb3_actsafe.planning import ConstrainedICEM, PlannerConfig, PlanningTask
from sb3_actsafe.wrappers import EXCLUDE_FROM_MODEL
from tests.test_actsafe import SMALL
from tests.test_dynamics import _sine_data
from tests.test_known_reward import _EventEnv
from tests.test_planning import PointModel

torch.set_num_threads(1)


_TASK_FIELDS = set(PlanningTask.__dataclass_fields__)


def _task(arguments: dict) -> dict:
    """The entries of a dict of plan arguments that are the planning task's."""
    return {key: value for key, value in arguments.items() if key in _TASK_FIELDS}


def _rest(arguments: dict) -> dict:
    """The entries of a dict of plan arguments that are the plan call's own."""
    return {key: value for key, value in arguments.items() if key not in _TASK_FIELDS}


@pytest.fixture(scope="module")
def sine_model() -> ProbabilisticEnsemble:
    torch.manual_seed(0)
    model = ProbabilisticEnsemble(1, 1, n_members=5, net_arch=(64, 64))
    model.fit(**_sine_data(800), max_epochs=60, batch_size=64, learning_rate=3e-3, generator=torch.Generator().manual_seed(0))
    return model


def _shared_error_data() -> dict[str, np.ndarray]:
    data = _sine_data(300, seed=1)
    data["next_obs"] = data["next_obs"] + 0.3  # a model error the members share
    return data


def _beta_by_hand(model: ProbabilisticEnsemble, data: dict[str, np.ndarray], epistemic_only: bool) -> float:
    """β of Δs by hand: the elites' mean prediction against their epistemic (and aleatoric) variance, standardised."""
    obs, actions = torch.as_tensor(data["obs"]), torch.as_tensor(data["actions"])
    step = model.step(obs.expand(model.n_particles, -1, -1), actions.expand(model.n_particles, -1, -1), deterministic=True)
    mean_delta = step.next_obs_mean_normalized.mean(dim=0)[:, 0]
    target = model.target_normalizer.normalize(
        torch.cat((torch.as_tensor(data["next_obs"]) - obs, torch.zeros(300, 2)), dim=-1)
    )[:, 0]
    epistemic, aleatoric = model.predict_variance(obs, actions)
    variance = epistemic[:, 0] if epistemic_only else epistemic[:, 0] + aleatoric[:, 0]
    return float((((mean_delta - target) ** 2).mean() / variance.mean()).sqrt())


def test_spread_calibration_matches_its_definition(sine_model: ProbabilisticEnsemble) -> None:
    data = _shared_error_data()
    beta = sine_model.spread_calibration(**data)
    assert beta.shape == (sine_model.out_dim,)
    assert float(beta[0]) == pytest.approx(min(10.0, _beta_by_hand(sine_model, data, epistemic_only=False)), rel=1e-4)
    assert float(beta[0]) > 3.0


def test_spread_calibration_is_near_one_in_distribution_and_never_below(sine_model: ProbabilisticEnsemble) -> None:
    beta = sine_model.spread_calibration(**_sine_data(2000, seed=2))
    assert torch.all(beta >= 1.0)
    assert float(beta[0]) < 1.5, "fresh data from the training distribution should be covered by the predicted spread"
    far = sine_model.spread_calibration(**{**_sine_data(300, seed=3), "next_obs": _sine_data(300, seed=3)["next_obs"] + 5.0})
    assert float(far[0]) == pytest.approx(10.0), "β is clipped at max_scale"


def _evaluate_wide(planner: ConstrainedICEM, scale: Tensor | None, **kwargs):
    def outside_unit_interval(obs: Tensor, action: Tensor, next_obs: Tensor) -> Tensor:
        return (next_obs[..., 0].abs() > 1.0).float()

    return planner.evaluate(
        PointModel(5, 0.3, dim=1),
        PlanningTask(
            action_low=torch.tensor([-1.0]),
            action_high=torch.tensor([1.0]),
            cost_fn=outside_unit_interval,
            pessimism_scale=scale,
            **_task(kwargs),
        ),
        torch.zeros(1, 1),
        torch.zeros(1, 1, 3, 1),
        horizon_left=torch.tensor([3]),
        mode="exploitation",
        **_rest(kwargs),
    )


def test_widened_particles_raise_the_cost_and_leave_the_reward() -> None:
    planner = ConstrainedICEM(1, PlannerConfig(horizon=3, population=4))
    plain = _evaluate_wide(planner, None)
    same = _evaluate_wide(planner, torch.ones(2))
    wide = _evaluate_wide(planner, torch.tensor([4.0, 1.0]))
    # particles at ±0.3 t (t = 1..3) never leave [-1, 1]; widened 4 times, the outer ones do from t = 1 on
    assert float(plain.cost[0, 0]) == float(same.cost[0, 0]) == 0.0
    assert float(wide.cost[0, 0]) > 0.0
    torch.testing.assert_close(wide.ret, plain.ret)
    torch.testing.assert_close(wide.objective, plain.objective)


def test_widened_learned_cost() -> None:
    class CostlyParticles(PointModel):
        def step(self, obs: Tensor, actions: Tensor, *, deterministic: bool, generator=None):
            s = super().step(obs, actions, deterministic=deterministic)
            return s._replace(cost=0.5 + self.offsets[..., 0].expand_as(s.cost))

    planner = ConstrainedICEM(1, PlannerConfig(horizon=1, population=2, cost_pessimism=0.0))
    kwargs = dict(
        horizon_left=torch.tensor([1]),
        mode="exploitation",
        action_low=torch.tensor([-1.0]),
        action_high=torch.tensor([1.0]),
        cost_clip_max=10.0,
    )
    model, sequences = CostlyParticles(5, 0.25, dim=1), torch.zeros(1, 1, 1, 1)
    # κ = 0 scores the mean over particles; widened costs 0.5 ± 4 · 0.25 clip at 0, so the mean rises
    plain = planner.evaluate(model, PlanningTask(**_task(kwargs)), torch.zeros(1, 1), sequences, **_rest(kwargs))
    wide = planner.evaluate(
        model,
        PlanningTask(pessimism_scale=torch.tensor([1.0, 4.0]), **_task(kwargs)),
        torch.zeros(1, 1),
        sequences,
        **_rest(kwargs),
    )
    assert float(plain.cost[0, 0]) == pytest.approx(0.5)
    assert float(wide.cost[0, 0]) == pytest.approx((0.0 + 0.0 + 0.5 + 1.0 + 1.5) / 5)


def test_plan_refuses_a_pessimism_scale_of_the_wrong_shape() -> None:
    planner = ConstrainedICEM(1, PlannerConfig(horizon=2, population=4))
    with pytest.raises(ValueError, match=r"pessimism_scale must have shape \(obs_dim \+ 1,\) = \(2,\)"):
        planner.plan(
            PointModel(1, dim=1),
            PlanningTask(action_low=torch.tensor([-1.0]), action_high=torch.tensor([1.0]), pessimism_scale=torch.ones(1)),
            torch.zeros(1, 1),
            budget=1.0,
            horizon_left=torch.tensor([2]),
            mode="exploitation",
        )


def test_replay_buffer_last_transitions_wrap_around_and_skip_marked_ones() -> None:
    # 10 transitions of 2 envs: 5 rows, which 7 adds wrap around
    buffer = CostReplayBuffer(10, _EventEnv.observation_space, _EventEnv.action_space, device="cpu", n_envs=2)
    for step in range(7):
        infos = [{"cost": 0.0, EXCLUDE_FROM_MODEL: step == 6 and env == 1} for env in range(2)]
        obs = np.full((2, 2), step, np.float32)
        buffer.add(obs, obs + 1, np.zeros((2, 1)), np.zeros(2), np.zeros(2), infos)
    last = buffer.transitions(last=3)
    np.testing.assert_array_equal(last["obs"][:, 0], [4, 4, 5, 5, 6])
    # more than stored: all of them, oldest first (transitions() gives them in storage order)
    np.testing.assert_array_equal(buffer.transitions(last=50)["obs"][:, 0], [2, 2, 3, 3, 4, 4, 5, 5, 6])
    assert sorted(buffer.transitions()["obs"][:, 0]) == [2, 2, 3, 3, 4, 4, 5, 5, 6]
    assert len(buffer.transitions(last=0)["obs"]) == 0


def test_actsafe_refits_beta_on_unseen_transitions_and_saves_it(tmp_path) -> None:
    model = ActSafe("MlpPolicy", "SafePendulum-v0", seed=0, **SMALL)
    # fits at 100 (learning_starts: nothing unseen, β stays 1) and 200, which first scores the model on the 100 steps since
    model.learn(200)
    scale = model.policy.pessimism_scale.clone()
    assert model.timesteps_at_fit == 200 and torch.all(scale >= 1.0) and bool((scale[:-1] > 1.0).any())
    assert float(scale[-1]) == 1.0, "the known cost path has no learned cost to widen"
    model.save(tmp_path / "model.zip")
    loaded = ActSafe.load(tmp_path / "model.zip")
    torch.testing.assert_close(loaded.policy.pessimism_scale, scale)
    assert loaded.timesteps_at_fit == 200 and loaded.policy.planner_config.confirm_draws == 8

    learned = ActSafe("MlpPolicy", "SafePendulum-v0", seed=0, cost_model="learned", **SMALL)
    learned.learn(300)
    assert float(learned.policy.pessimism_scale[-1]) >= 1.0

    uncalibrated = ActSafe("MlpPolicy", "SafePendulum-v0", seed=0, calibrate_pessimism=False, **SMALL)
    uncalibrated.learn(300)
    assert torch.all(uncalibrated.policy.pessimism_scale == 1.0)


class NoisyLine(PointModel):
    """``x' = x + a + σ ε`` on a line, one particle; the reward is progress, the known cost ``1[x' > 1]``."""

    def __init__(self, sigma: float) -> None:
        super().__init__(1, dim=1)
        self.sigma = sigma

    def step(self, obs: Tensor, actions: Tensor, *, deterministic: bool, generator=None):
        s = super().step(obs, actions, deterministic=deterministic)
        if deterministic:
            return s
        noisy = s.next_obs_mean + self.sigma * torch.randn(s.next_obs_mean.shape, generator=generator)
        return s._replace(next_obs=noisy)


def _beyond_one(obs: Tensor, action: Tensor, next_obs: Tensor) -> Tensor:
    return (next_obs[..., 0] > 1.0).float()


#: a plan on the line: 4 steps of at most 0.5 each, a budget that allows no step beyond 1
LINE_PLAN = dict(
    budget=torch.tensor([0.1]),
    horizon_left=torch.tensor([4]),
    mode="exploitation",
    action_low=torch.tensor([-0.5]),
    action_high=torch.tensor([0.5]),
    cost_fn=_beyond_one,
)


def _expected_cost(model: NoisyLine, plan: Tensor, draws: int = 4000) -> float:
    raw = 0.5 * plan[0]  # actions in [-1, 1] scaled to [-0.5, 0.5]
    x, total = torch.zeros(draws), torch.zeros(draws)
    generator = torch.Generator().manual_seed(123)
    for t in range(plan.shape[1]):
        x = x + raw[t, 0] + model.sigma * torch.randn(draws, generator=generator)
        total += (x > 1.0).float()
    return float(total.mean())


def test_confirmation_draws_reject_plans_that_were_feasible_by_luck() -> None:
    model = NoisyLine(sigma=0.1)
    kwargs = LINE_PLAN
    true_cost, gap = {0: [], 16: []}, {0: [], 16: []}
    for seed in range(3):
        for draws in (0, 16):
            planner = ConstrainedICEM(1, PlannerConfig(horizon=4, population=128, iterations=3, confirm_draws=draws))
            result = planner.plan(
                model,
                PlanningTask(**_task(kwargs)),
                torch.zeros(1, 1),
                generator=torch.Generator().manual_seed(seed),
                **_rest(kwargs),
            )
            true_cost[draws].append(_expected_cost(model, result.plan))
            gap[draws].append(true_cost[draws][-1] - float(result.predicted_cost[0]))
    # The plain rule executes plans whose one draw stayed below 1 while pushing on (predicted C = 0, true 0.4 to 2.2);
    # the confirmed plans' costs, scored on draws that did not choose them, are nearly unbiased and much lower.
    assert np.mean(true_cost[16]) < 0.5 * np.mean(true_cost[0])
    assert np.mean(gap[16]) < 0.25 * np.mean(gap[0])


def test_confirmation_is_skipped_in_deterministic_calls_and_checked() -> None:
    kwargs = {**LINE_PLAN, "deterministic": True}
    plain = ConstrainedICEM(1, PlannerConfig(horizon=4, population=32)).plan(
        NoisyLine(0.25),
        PlanningTask(**_task(kwargs)),
        torch.zeros(1, 1),
        generator=torch.Generator().manual_seed(0),
        **_rest(kwargs),
    )
    confirmed = ConstrainedICEM(1, PlannerConfig(horizon=4, population=32, confirm_draws=8)).plan(
        NoisyLine(0.25),
        PlanningTask(**_task(kwargs)),
        torch.zeros(1, 1),
        generator=torch.Generator().manual_seed(0),
        **_rest(kwargs),
    )
    torch.testing.assert_close(plain.plan, confirmed.plan)
    for bad in (-1, 2.5, True):
        with pytest.raises(ValueError, match="confirm_draws must be an int >= 0"):
            ConstrainedICEM(1, PlannerConfig(confirm_draws=bad))


def test_actsafe_refuses_bad_confirm_draws_at_construction() -> None:
    with pytest.raises(ValueError, match="confirm_draws must be an int >= 0"):
        ActSafe("MlpPolicy", "SafePendulum-v0", **group_policy_settings({**SMALL, "confirm_draws": -2}))


def test_epistemic_spread_calibration_measures_the_error_against_the_members_spread(sine_model: ProbabilisticEnsemble) -> None:
    data = _shared_error_data()
    beta = sine_model.spread_calibration(**data, epistemic_only=True, max_scale=1e6)
    assert float(beta[0]) == pytest.approx(_beta_by_hand(sine_model, data, epistemic_only=True), rel=1e-4)
    assert float(beta[0]) > float(sine_model.spread_calibration(**data, max_scale=1e6)[0])


def test_without_particle_noise_plans_follow_the_member_means_and_need_no_confirmation() -> None:
    torch.manual_seed(0)
    model = ProbabilisticEnsemble(3, 1, n_members=3, net_arch=(16, 16))
    obs = torch.randn(2, 3)
    kwargs = dict(
        budget=torch.full((2,), 0.5),
        horizon_left=torch.tensor([5, 3]),
        mode="exploitation",
        action_low=torch.tensor([-2.0]),
        action_high=torch.tensor([2.0]),
    )

    def plan(**settings: object):
        planner = ConstrainedICEM(1, PlannerConfig(horizon=5, population=32, iterations=2, **settings))  # type: ignore[arg-type]
        return planner.plan(
            model, PlanningTask(**_task(kwargs)), obs, generator=torch.Generator().manual_seed(7), **_rest(kwargs)
        )

    means = plan(particle_noise=False, confirm_draws=8)
    assert torch.equal(means.plan, plan(particle_noise=False).plan), "nothing is re-drawn without particle noise"
    reference = ConstrainedICEM(1, PlannerConfig(horizon=5, population=32, iterations=2)).plan(
        model,
        PlanningTask(**_task(kwargs)),
        obs,
        deterministic=True,
        generator=torch.Generator().manual_seed(7),
        **_rest(kwargs),
    )
    assert torch.equal(means.plan, reference.plan) and torch.equal(means.predicted_cost, reference.predicted_cost)
    assert not torch.equal(means.plan, plan(confirm_draws=8).plan)


def test_actsafe_without_particle_noise_calibrates_against_the_members_spread(monkeypatch: pytest.MonkeyPatch) -> None:
    model = ActSafe("MlpPolicy", "SafePendulum-v0", seed=0, **group_policy_settings({**SMALL, "particle_noise": False}))
    assert model.policy.planner_config.particle_noise is False
    calls: list[bool] = []
    original = ProbabilisticEnsemble.spread_calibration

    def recording(self: ProbabilisticEnsemble, *args: object, **kwargs: object) -> Tensor:
        calls.append(bool(kwargs.get("epistemic_only")))
        return original(self, *args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(ProbabilisticEnsemble, "spread_calibration", recording)
    model.learn(300)
    assert calls and all(calls)
