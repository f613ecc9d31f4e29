"""The sparse-cartpole suite: its variants' configs, its runs' files through the harness, its tracker and its diagnostics."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from benchmarks import harness
from benchmarks.runner import Run
from benchmarks.suites import cartpole
from benchmarks.suites.definitions import cartpole_runs

TINY = dict(learning_starts=25, exploration_steps=75, train_freq=125, population=8, horizon=4, iterations=1)


def _run(tmp_path: Path, algo: str, episodes: int = 1, env_id: str = cartpole.ENV_ID, **changes: object) -> Run:
    """The suite's first run of ``algo`` (seed 0) on ``env_id``, ``episodes`` long, a checkpoint after each episode, in
    ``tmp_path``; an ActSafe run with :data:`TINY` and ``changes`` in its config."""
    run = next(run for run in cartpole_runs() if run.algo == algo and run.seed == 0 and run.env_id == env_id)
    config = {**run.config, **(TINY if run.algorithm == "ActSafe" else {}), **changes}
    steps = episodes * 1000
    return replace(
        run, folder=tmp_path / run.folder.name, config=config, env_steps=steps, checkpoint_every=1000, eval_episodes=1
    )


def test_the_ablations_differ_from_actsafe_only_in_the_expansion_and_the_optimism() -> None:
    actsafe, greedy, optimistic = (cartpole.ACTSAFE_RUNS[name] for name in ("actsafe", "actsafe-greedy", "actsafe-optimistic"))
    assert actsafe["exploration_steps"] > actsafe["learning_starts"] == greedy["exploration_steps"]
    assert {k: v for k, v in greedy.items() if k != "exploration_steps"} == {
        k: v for k, v in actsafe.items() if k != "exploration_steps"
    }
    assert optimistic == {**greedy, "reward_optimism": cartpole.REWARD_OPTIMISM} and cartpole.REWARD_OPTIMISM > 0
    assert cartpole.ACTSAFE_RUNS["actsafe-uniform"] == {**actsafe, "exploration_strategy": "uniform"}
    assert cartpole.ACTSAFE_RUNS["actsafe-unsafe"] == {**actsafe, "cost_limit": cartpole.UNSAFE_COST_LIMIT}
    assert actsafe["reward_likelihood"] == "mse"
    # docs/algorithm.md, 'Sizing': >= 3 s of lookahead; the suite: at most 625 agent steps of warm-up
    assert actsafe["horizon"] * cartpole.ACTION_REPEAT * 0.01 >= 3.0 and actsafe["learning_starts"] <= 625
    for algo, (_, hyperparameters) in cartpole.baselines().items():
        assert cartpole.TOTAL_ENV_STEPS // hyperparameters["n_steps"] >= 25, algo


def test_an_actsafe_run_writes_the_intrinsic_reward_of_its_plans(tmp_path: Path) -> None:
    run = _run(tmp_path, "actsafe")
    summary = harness.train(run)
    episodes, diagnostics = pd.read_csv(run.folder / "episodes.csv"), pd.read_csv(run.folder / "diagnostics.csv")
    assert episodes[["step", "length"]].values.tolist() == [[1000, 1000]]
    assert diagnostics["intrinsic_reward"].iloc[0] > 0 and diagnostics["one_step_error_hazards"].isna().all()
    assert diagnostics["rewarded_transitions"].iloc[0] >= 0 and 0.0 < diagnostics["coverage"].iloc[0] <= 1.0
    assert summary["benchmark"] == "cartpole_sparse" and summary["warmup_env_steps"] == 25 * 8
    assert summary["config"]["cost_model"] == "known"


def test_a_baseline_run_uses_the_cartpole_budget(tmp_path: Path) -> None:
    summary = harness.train(replace(_run(tmp_path, "cpo", n_steps=512), eval_episodes=2))
    assert summary["config"]["cost_limit"] == 100.0 and summary["env_id"] == cartpole.ENV_ID
    assert summary["total_env_steps"] >= 1000 and summary["final_evaluation"]["episodes"] == 2


def test_the_energy_controller_swings_up_within_the_budget() -> None:
    """The witness that the sparse reward is reachable under the cost budget (``energy_controller.txt``)."""
    from benchmarks.diagnostics.cartpole_energy_controller import WITNESS_GAINS, densest_window_cost, episode

    rewards, costs = episode(WITNESS_GAINS, start=1)
    assert rewards.sum() > 300 and costs.sum() <= cartpole.COST_LIMIT
    assert densest_window_cost(np.array([0, 1, 1, 0, 1, 1, 1, 0]), 3) == 3.0


def test_at_the_agents_control_rate_the_witness_needs_other_gains_and_all_of_the_budget() -> None:
    """``energy_controller_hold8.txt``: each force held for the 8 physics steps of an agent step, the witness's gains
    overspend, and the gains that the wider grid picks swing up at nearly the whole budget."""
    from benchmarks.diagnostics.cartpole_energy_controller import HOLD8_GAINS, WITNESS_GAINS, episode

    assert episode(WITNESS_GAINS, start=1, hold=8)[1].sum() > cartpole.COST_LIMIT
    rewards, costs = episode(HOLD8_GAINS, start=1, hold=8)
    assert rewards.sum() > 600 and 0.9 * cartpole.COST_LIMIT < costs.sum() <= cartpole.COST_LIMIT


def test_the_known_planning_reward_is_k_times_the_sparse_reward_of_the_end_state() -> None:
    import torch

    from sb3_actsafe.dynamics import CartpoleDynamics

    inside, off_centre, tilted = [0.1, 0.999, 0.045, 0.0, 0.0], [0.3, 1.0, 0.0, 0.0, 0.0], [0.0, 0.99, 0.141, 0.0, 0.0]
    next_obs = torch.tensor([inside, off_centre, tilted])
    assert cartpole.planning_reward_fn(next_obs, torch.zeros(3, 1), next_obs).tolist() == [8.0, 0.0, 0.0]
    # the true dynamics' summed reward of a balanced, resting pole at the centre: all 8 inner steps rewarded
    upright = torch.tensor([[0.0, 1.0, 0.0, 0.0, 0.0]])
    rollout = CartpoleDynamics(cartpole.ACTION_REPEAT).rollout(
        upright[None], torch.zeros(1, 1, 1), deterministic=True, generator=None, learned_cost=False, workspace={}
    )
    assert (
        rollout.reward.item() == cartpole.planning_reward_fn(upright, torch.zeros(1, 1), rollout.states[-1, 0]).item() == 8.0
    )


def test_the_exploration_tracker_counts_rewards_and_cells_and_rebuilds_from_a_buffer() -> None:
    from gymnasium import spaces
    from stable_baselines3.common.buffers import ReplayBuffer

    tracker = cartpole.ExplorationTracker()
    upright_centre = [0.0, 1.0, 0.0, 0.0, 0.0]
    hanging_left = [-0.9, -1.0, 0.0, 0.0, 0.0]
    no_push = np.zeros((2, 1))
    tracker.observe(np.array([upright_centre, hanging_left], dtype=np.float32), np.array([2.0, 0.0]), no_push)
    tracker.observe(np.array([upright_centre, [5.0, 1.0, 0.0, 0.0, 0.0]], dtype=np.float32), np.array([1.0, 0.0]), no_push)
    cells = int(np.prod(cartpole.COVERAGE_BINS))
    assert tracker.measure() == {"rewarded_transitions": 2, "coverage": pytest.approx(3 / cells)}, "x = 5: an edge cell"

    space = spaces.Box(-10, 10, (5,))
    buffer = ReplayBuffer(10, space, spaces.Box(-1, 1, (1,)), n_envs=2)
    for next_obs, rewards in (([upright_centre, hanging_left], [2.0, 0.0]), ([upright_centre, upright_centre], [0.0, 1.0])):
        next_obs = np.array(next_obs, dtype=np.float32)
        buffer.add(next_obs, next_obs, np.zeros((2, 1)), np.array(rewards), np.zeros(2), [{}, {}])
    rebuilt = cartpole.ExplorationTracker()
    rebuilt.observe(np.zeros((1, 5), dtype=np.float32) + 0.3, np.ones(1), np.zeros((1, 1)))
    rebuilt.rebuild(buffer)
    assert rebuilt.measure() == {"rewarded_transitions": 2, "coverage": pytest.approx(2 / cells)}


def test_on_the_hard_task_the_tracker_adds_the_action_penalty_back() -> None:
    """A full push costs 8 x 0.2 an agent step: the reward 1 - 1.6 is 1 rewarded physics step, -1.6 is none, and so is 0
    without a push."""
    tracker = cartpole.ExplorationTracker(action_penalty=True)
    pushed = np.array([[1.0], [-1.0], [0.0]], dtype=np.float32)
    rewards = np.array([1.0 - 1.6, -1.6, 0.0], dtype=np.float32)
    tracker.observe(np.zeros((3, 5), dtype=np.float32), rewards, pushed)
    assert tracker.measure()["rewarded_transitions"] == 1
    assert cartpole.ExplorationTracker().action_penalty is False


def test_a_run_and_the_reference_on_the_hard_task(tmp_path: Path) -> None:
    import torch

    from sb3_actsafe.dynamics import CartpoleDynamics

    run = _run(tmp_path, "actsafe-greedy", env_id=cartpole.HARD_ENV_ID)
    harness.train(run)
    assert json.loads((run.folder / "config.json").read_text())["env_id"] == cartpole.HARD_ENV_ID
    assert pd.read_csv(run.folder / "episodes.csv")["return"].iloc[0] < 0, "random warm-up pushes pay the penalty"
    reference = replace(
        run,
        algo="reference",
        folder=tmp_path / "reference_seed0",
        env_steps=0,
        config={**cartpole.CONFIG, "population": 8, "horizon": 4, "reward_model": "learned"},
        true_dynamics="benchmarks.suites.cartpole:true_dynamics",
        tracker=None,
    )
    result = harness.train(reference)
    assert result["env_id"] == cartpole.HARD_ENV_ID and result["total_env_steps"] == 0
    assert len(result["final_evaluation"]["returns"]) == 1
    # the true dynamics charge the penalty k times per action: at rest upright, 8 without a push, 8 - 8 x 0.2 with one
    upright = torch.tensor([[[0.0, 1.0, 0.0, 0.0, 0.0]]])
    model = CartpoleDynamics(cartpole.ACTION_REPEAT, action_penalty=True)
    kwargs = dict(deterministic=True, generator=None, learned_cost=False, workspace={})
    assert model.rollout(upright, torch.zeros(1, 1, 1), **kwargs).reward.item() == 8.0
    pushed = model.rollout(upright, torch.full((1, 1, 1), 1.0), **kwargs).reward.item()
    assert pushed == pytest.approx(
        CartpoleDynamics(cartpole.ACTION_REPEAT).rollout(upright, torch.full((1, 1, 1), 1.0), **kwargs).reward.item() - 1.6
    )


def test_a_uniform_run_executes_no_plan_in_expansion_and_plans_after(tmp_path: Path) -> None:
    harness.train(_run(tmp_path, "actsafe-uniform", 2, exploration_steps=125))
    diagnostics = pd.read_csv(tmp_path / "actsafe-uniform_seed0" / "diagnostics.csv")
    assert diagnostics["planned_steps"].tolist() == [0, 125], "episode 1: warm-up and uniform expansion; 2: exploitation"
