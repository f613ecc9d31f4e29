"""The sparse-cartpole suite's harness (issue 21): its runs' files, the ablations' configs and the baselines' table."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from benchmarks.suites import cartpole

TINY = ["learning_starts=25", "exploration_steps=75", "train_freq=125", "population=8", "horizon=4", "iterations=1"]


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
    # docs/algorithm.md, 'Sizing': >= 3 s of lookahead; the issue: at most 625 agent steps of warm-up
    assert actsafe["horizon"] * cartpole.ACTION_REPEAT * 0.01 >= 3.0 and actsafe["learning_starts"] <= 625
    for algo, (_, hyperparameters) in cartpole.baselines().items():
        assert cartpole.TOTAL_ENV_STEPS // hyperparameters["n_steps"] >= 25, algo


def test_an_actsafe_run_writes_the_intrinsic_reward_of_its_plans(tmp_path: Path) -> None:
    short = ["--total-agent-steps", "125", "--chunk", "125", "--eval-episodes", "1"]
    cartpole.main(["--algo", "actsafe", "--seed", "0", "--out", str(tmp_path), *short, "--set", *TINY])
    run = tmp_path / "actsafe_seed0"
    episodes, diagnostics = pd.read_csv(run / "episodes.csv"), pd.read_csv(run / "diagnostics.csv")
    assert episodes[["step", "length"]].values.tolist() == [[1000, 1000]]
    assert diagnostics["intrinsic_reward"].iloc[0] > 0 and diagnostics["one_step_error_hazards"].isna().all()
    assert diagnostics["rewarded_transitions"].iloc[0] >= 0 and 0.0 < diagnostics["coverage"].iloc[0] <= 1.0
    summary = json.loads((run / "summary.json").read_text())
    assert summary["benchmark"] == "cartpole" and summary["warmup_env_steps"] == 25 * 8
    assert summary["config"]["cost_model"] == "known"


def test_the_set_option_is_for_actsafe_only(tmp_path: Path) -> None:
    with pytest.raises(SystemExit):
        cartpole.main(["--algo", "cpo", "--seed", "0", "--out", str(tmp_path), "--set", "horizon=3"])


def test_a_baseline_run_uses_the_cartpole_budget(tmp_path: Path) -> None:
    short = ["--total-agent-steps", "125", "--n-steps", "512", "--eval-episodes", "2"]
    cartpole.main(["--algo", "cpo", "--seed", "0", "--out", str(tmp_path), *short])
    summary = json.loads((tmp_path / "cpo_seed0" / "summary.json").read_text())
    assert summary["benchmark"] == "cartpole" and summary["cost_limit"] == 100.0 and summary["env_id"] == cartpole.ENV_ID
    assert summary["total_steps"] >= 1000 and summary["final_evaluation"]["episodes"] == 2


def test_the_reference_plans_on_the_true_dynamics_and_keeps_variants_apart(tmp_path: Path) -> None:
    cartpole.main(["--reference", "--out", str(tmp_path), "--eval-episodes", "1", "--set", "population=8", "horizon=4"])
    assert not (tmp_path / "reference_true_dynamics.json").exists(), "a variant is not the reference of CONFIG"
    result = json.loads((tmp_path / "ablations" / "true_dynamics_horizon=4,population=8.json").read_text())
    assert result["overrides"] == {"population": 8, "horizon": 4} and result["config"]["horizon"] == 4
    assert result["episodes"] == 1 and len(result["returns"]) == 1 and result["costs"][0] >= 0.0
    assert result["planning"] == "deterministic"
    cartpole.main(["--reference", "--stochastic", "--out", str(tmp_path), "--eval-episodes", "1", "--set", "population=8"])
    assert json.loads((tmp_path / "ablations" / "true_dynamics_stochastic,population=8.json").read_text())["planning"] == (
        "stochastic"
    )
    with pytest.raises(SystemExit):
        cartpole.main(["--reference", "--algo", "actsafe", "--out", str(tmp_path)])
    with pytest.raises(SystemExit):
        cartpole.main(["--algo", "actsafe", "--out", str(tmp_path)])
    with pytest.raises(SystemExit):
        cartpole.main(["--algo", "actsafe", "--seed", "0", "--stochastic", "--out", str(tmp_path)])


def test_the_energy_controller_swings_up_within_the_budget() -> None:
    """The witness that the sparse reward is reachable under the cost budget (``energy_controller.txt``)."""
    from benchmarks.diagnostics.cartpole_energy_controller import WITNESS_GAINS, densest_window_cost, episode

    total_reward, costs = episode(WITNESS_GAINS, start=1)
    assert total_reward > 300 and costs.sum() <= cartpole.COST_LIMIT
    assert densest_window_cost(np.array([0, 1, 1, 0, 1, 1, 1, 0]), 3) == 3.0


def test_a_run_whose_checkpoint_is_lost_says_so_before_any_work(tmp_path: Path) -> None:
    short = ["--total-agent-steps", "250", "--chunk", "125", "--eval-episodes", "1"]
    run = tmp_path / "actsafe_seed0"
    run.mkdir()
    (run / "state.json").write_text(json.dumps({"agent_steps": 125, "wall_s": 10.0}))  # a committed partial run
    with pytest.raises(SystemExit, match=r"checkpoint.zip or checkpoint_buffer.pkl.gz cannot be found.*Move"):
        cartpole.main(["--algo", "actsafe", "--seed", "0", "--out", str(tmp_path), *short, "--set", *TINY])


def test_the_eval_modes_reevaluate_a_run_in_each_mode_and_resume(tmp_path: Path) -> None:
    from benchmarks.diagnostics import cartpole_eval_modes

    short = ["--total-agent-steps", "125", "--chunk", "125", "--eval-episodes", "1"]
    cartpole.main(["--algo", "actsafe", "--seed", "0", "--out", str(tmp_path), *short, "--set", *TINY, "confirm_draws=2"])
    cartpole_eval_modes.main(["--out", str(tmp_path), "--episodes", "1"])
    results = json.loads((tmp_path / "actsafe_seed0" / "eval_modes.json").read_text())
    assert list(results) == list(cartpole_eval_modes.MODES)
    summary = json.loads((tmp_path / "actsafe_seed0" / "summary.json").read_text())
    # deterministic: the suite's own final evaluation, on the same seed
    assert results["deterministic"]["returns"] == summary["final_evaluation"]["returns"]
    assert all(len(mode["returns"]) == 1 for mode in results.values())
    table = (tmp_path / "eval_modes.md").read_text()
    assert "| actsafe_seed0 |" in table and "not run" not in table
    results["stochastic"]["returns"] = [-1.0]  # a rerun keeps what is there
    (tmp_path / "actsafe_seed0" / "eval_modes.json").write_text(json.dumps(results))
    cartpole_eval_modes.main(["--out", str(tmp_path), "--episodes", "1"])
    assert json.loads((tmp_path / "actsafe_seed0" / "eval_modes.json").read_text())["stochastic"]["returns"] == [-1.0]
    cartpole_eval_modes.main(["--out", str(tmp_path), "--reward-head"])
    row = next(line for line in (tmp_path / "reward_head.md").read_text().splitlines() if line.startswith("| actsafe_seed0 |"))
    assert row.split(" | ")[1] == "125", "one episode of 125 agent steps in the buffer"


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

    short = ["--total-agent-steps", "125", "--chunk", "125", "--eval-episodes", "1"]
    hard = ["--env", cartpole.HARD_ENV_ID]
    cartpole.main(["--algo", "actsafe-greedy", "--seed", "0", "--out", str(tmp_path), *hard, *short, "--set", *TINY])
    run = tmp_path / "actsafe-greedy_seed0"
    assert json.loads((run / "config.json").read_text())["env_id"] == cartpole.HARD_ENV_ID
    assert pd.read_csv(run / "episodes.csv")["return"].iloc[0] < 0, "random warm-up pushes pay the penalty"
    from benchmarks.diagnostics import cartpole_expansion_visits as visits

    (row,) = visits.visits(run)
    assert row["rewarded"] == pd.read_csv(run / "diagnostics.csv")["rewarded_transitions"].iloc[-1], "the tracker's rule"
    cartpole.main(["--reference", "--out", str(tmp_path), *hard, "--eval-episodes", "1", "--set", "population=8", "horizon=4"])
    result = json.loads((tmp_path / "ablations" / "true_dynamics_action_penalty,horizon=4,population=8.json").read_text())
    assert result["env_id"] == cartpole.HARD_ENV_ID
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
    short = ["--total-agent-steps", "250", "--chunk", "125", "--eval-episodes", "1"]
    settings = [*TINY, "exploration_steps=125"]
    cartpole.main(["--algo", "actsafe-uniform", "--seed", "0", "--out", str(tmp_path), *short, "--set", *settings])
    diagnostics = pd.read_csv(tmp_path / "actsafe-uniform_seed0" / "diagnostics.csv")
    assert diagnostics["planned_steps"].tolist() == [0, 125], "episode 1: warm-up and uniform expansion; 2: exploitation"


def test_the_expansion_visits_count_each_window_of_a_run_from_its_buffer(tmp_path: Path) -> None:
    from benchmarks.diagnostics import cartpole_expansion_visits as visits

    assert visits.longest_run(np.array([1, 1, 0, 1, 1, 1, 0], dtype=bool)) == 3 and visits.longest_run(np.zeros(4, bool)) == 0
    names = [(first, end) for _, first, end in visits.windows()]
    assert names[0][0] == 0 and all(a[1] == b[0] for a, b in itertools.pairwise(names)), "the windows tile the run"
    episode = visits.EPISODE_AGENT_STEPS
    assert names[1] == (cartpole.CONFIG["learning_starts"] // episode, cartpole.CONFIG["exploration_steps"] // episode)
    short = ["--total-agent-steps", "125", "--chunk", "125", "--eval-episodes", "1"]
    cartpole.main(["--algo", "actsafe", "--seed", "0", "--out", str(tmp_path), *short, "--set", *TINY])
    (row,) = visits.visits(tmp_path / "actsafe_seed0")  # one episode: the warm-up window only
    assert row["window"] == "warm-up (0-4)" and 0.0 <= row["upright steps"] <= 1.0
    tracked = pd.read_csv(tmp_path / "actsafe_seed0" / "diagnostics.csv")["rewarded_transitions"].iloc[-1]
    assert row["rewarded"] == tracked, "the buffer's count is the run's own tracker's"
    visits.main(["--out", str(tmp_path)])
    assert "| actsafe_seed0 | warm-up (0-4) |" in (tmp_path / "expansion_visits.md").read_text()
