"""The Safety-Gymnasium suites as data, and an ActSafe run of theirs through the harness: the cost_limit-1 runs hold the
configuration of their committed, in-progress folders, and a coordinate run writes the error of each object group."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pandas as pd

from benchmarks import harness
from benchmarks.runner import ROOT
from benchmarks.suites import safety_gym
from benchmarks.suites.definitions import SUITES, limit1_runs

#: a small ActSafe: 100 agent steps of warm-up, then planning; small ensemble and nets
TINY = dict(
    learning_starts=100,
    exploration_steps=150,
    train_freq=100,
    population=8,
    horizon=2,
    iterations=1,
    n_members=2,
    model_epochs=2,
    policy_kwargs={"net_arch": [32, 32]},
)


def test_the_actsafe_runs_repeat_each_action_5_times_and_checkpoint_every_1000_agent_steps() -> None:
    runs = [run for run in SUITES["safety_gym"].runs() if run.algorithm == "ActSafe"] + limit1_runs()
    assert runs and all(run.action_repeat == 5 and run.checkpoint_every == 5000 for run in runs)
    assert {run.algorithm for run in SUITES["safety_gym"].runs()} == {"ActSafe", "CPO", "PPOLagrangian"}


def test_the_cost_limit_1_runs_resume_the_committed_folders_as_they_are() -> None:
    runs = [run for run in limit1_runs() if "ablations" not in run.folder.parts]
    assert all(run.config == {**safety_gym.CONFIG, "cost_limit": 1} and run.eval_at == (50_000,) for run in runs)
    tried = [run for run in limit1_runs() if "ablations" in run.folder.parts]
    assert tried and all(run.seed in (0, 1, 2) for run in tried), "tuned on seeds 0-2 only"
    assert harness.run_config(runs[0])["eval_at_agent_steps"] == [10_000]
    # the config.json that the harness before the one harness (c6f9978) wrote for seed 3, where its runs started
    written = json.loads((ROOT / "tests" / "data" / "limit1_config_written_at_c6f9978.json").read_text())
    assert written == harness.run_config(runs[0])
    for run in [run for run in [*runs, *tried] if (ROOT / run.folder / "config.json").exists()]:
        assert json.loads((ROOT / run.folder / "config.json").read_text()) == harness.run_config(run), run.folder


def test_a_coordinate_run_writes_the_error_of_each_object_group(tmp_path: Path) -> None:
    suite_run = next(run for run in SUITES["safety_gym"].runs() if run.env_id == safety_gym.ENV_ID and run.algo == "actsafe")
    run = replace(
        suite_run, folder=tmp_path / "actsafe_seed3", config={**safety_gym.CONFIG, **TINY}, env_steps=1000, eval_episodes=1
    )
    summary = harness.train(run)
    episodes, diagnostics = pd.read_csv(run.folder / "episodes.csv"), pd.read_csv(run.folder / "diagnostics.csv")
    # one 1,000-step episode: 200 agent steps of ActionRepeat 5, 100 of them planned
    assert episodes[["step", "length"]].values.tolist() == [[1000, 1000]]
    assert diagnostics["step"].tolist() == [1000] and diagnostics["planned_steps"].tolist() == [100]
    for column in ("one_step_error_hazards", "one_step_error_goal", "pessimism_scale_hazards"):
        assert diagnostics[column].notna().all(), column
    assert summary["warmup_env_steps"] == 500 and summary["total_env_steps"] == 1000
    assert json.loads((run.folder / "state.json").read_text())["agent_steps"] == 200
