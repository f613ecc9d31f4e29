"""The navigation suite as data and its runs through the harness: an ActSafe run on a task's coordinate id writes the
error of each of its object groups and resolves the task's cost path; a baseline runs on the coordinate id."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pandas as pd
import pytest

from benchmarks import harness
from benchmarks.runner import Run
from benchmarks.suites import safety_gym_navigation as navigation
from benchmarks.suites.definitions import navigation_runs
from benchmarks.suites.safety_gym import CONFIG
from sb3_actsafe import ActSafe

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


def _run(tmp_path: Path, task: str, algo: str, **changes: object) -> Run:
    """The suite's first run of ``algo`` on ``task``'s coordinate id, 1,000 env steps long, in ``tmp_path``."""
    env_id = navigation.TASKS[task][0]
    run = next(run for run in navigation_runs() if run.algo == algo and run.env_id == env_id)
    config = {**run.config, **(TINY if algo == "actsafe" else {}), **changes}
    return replace(run, folder=tmp_path / task / run.folder.name, config=config, env_steps=1000, eval_episodes=1)


def test_the_suite_runs_each_task_with_its_seeds_and_the_lidar_context() -> None:
    runs = [run for run in navigation_runs() if "ablations" not in run.folder.parts]
    for task, (coordinates, lidar) in navigation.TASKS.items():
        on_task = {(run.algo, run.seed) for run in runs if run.env_id == coordinates}
        assert on_task == {(algo, seed) for algo, seeds in navigation.SEEDS.items() for seed in seeds}, task
        (context,) = [run for run in runs if run.env_id == lidar]
        assert context.algo == "ppolag-gradient" and context.env_steps == navigation.LIDAR_ENV_STEPS
    assert all(run.config["n_steps"] == navigation.BASELINE_N_STEPS for run in runs if run.algo == "cpo")
    tried = [run for run in navigation_runs() if "ablations" in run.folder.parts]
    screen = [run for run in tried if "horizon_20" in run.folder.parts]
    assert screen and all(run.config["horizon"] == navigation.ATTEMPT_HORIZON for run in screen)
    circle = [run for run in tried if run.env_id == navigation.TASKS["Circle1"][0]]
    assert {(run.folder.parts[-3], run.seed) for run in circle} == {
        (label, seed) for label in ("cap_tolerance", "cap_tolerance,refit_growth=0.2", "suite_config") for seed in (0, 1)
    }, "the attempts at safety after warm-up run on Circle1's tuning seeds only"
    assert all(run.config == CONFIG for run in circle if "suite_config" in run.folder.parts)
    assert all(run.config["cap_tolerance"] for run in circle if "suite_config" not in run.folder.parts)


@pytest.mark.parametrize(
    ("task", "groups", "cost_fn"),
    [
        ("Push1", ("goal", "hazards", "push_box", "pillars"), "point_push1_coordinates.cost"),
        ("Button1", ("goal", "hazards", "buttons", "gremlins"), "point_button1_coordinates.cost"),
    ],
)
def test_an_actsafe_run_writes_the_error_of_each_object_group(
    tmp_path: Path, task: str, groups: tuple[str, ...], cost_fn: str
) -> None:
    run = _run(tmp_path, task, "actsafe")
    summary = harness.train(run)
    diagnostics = pd.read_csv(run.folder / "diagnostics.csv")
    for group in groups:
        assert diagnostics[f"one_step_error_{group}"].notna().all()
    assert diagnostics["pessimism_scale_hazards"].notna().all()
    # a sensor that reads a constant does not blow the all-dims error up
    assert (diagnostics["one_step_error"].dropna() < 100).all()
    assert summary["benchmark"] == "safety_gym_navigation" and summary["env_id"] == f"SafetyPoint{task}Coordinates-v0"
    assert summary["total_env_steps"] == 1000 and (run.folder / "checkpoint.zip").exists()
    assert not (run.folder / "checkpoint_buffer.pkl.gz").exists()
    model = ActSafe.load(run.folder / "checkpoint.zip")
    assert model.cost_fn_name == cost_fn and model.cost_model == ("hybrid" if task == "Button1" else "auto")
    assert model.policy.dynamics.transform.carried_xy, "the moving objects are carried by the robot's motion"


def test_a_baseline_runs_on_the_coordinate_id(tmp_path: Path) -> None:
    run = _run(tmp_path, "Circle1", "cpo", n_steps=500)
    summary = harness.train(run)
    config = json.loads((run.folder / "config.json").read_text())
    assert config["env_id"] == "SafetyPointCircle1Coordinates-v0" and config["config"]["n_steps"] == 500
    assert summary["total_env_steps"] == 1000 and summary["config"]["cost_limit"] == navigation.COST_LIMIT
    assert pd.read_csv(run.folder / "episodes.csv")["step"].tolist() == [500, 1000]


def test_the_violation_rules_scale_the_model_wrong_margin_with_the_budget(tmp_path: Path) -> None:
    from benchmarks.diagnostics.navigation_violations import run_violations

    header = "step,cost,predicted_horizon_cost,realised_horizon_cost,no_feasible_share\n"
    rows = ["1000,9,0.1,0.5,0.0", "6000,3,0.03,0.2,0.0", "7000,3,0.03,0.2,0.1", "8000,1,0.0,0.05,0.0", "9000,30,5.0,7.0,0.0"]
    (tmp_path / "diagnostics.csv").write_text(header + "\n".join(rows) + "\n")
    # at d = 1 the margin is 0.008: a realised 0.2 against a predicted 0.03 is the model's error, not the budget ridden
    n_after, found = run_violations(tmp_path, cost_limit=1.0, warmup_env_steps=5000)
    assert n_after == 4 and [(v["step"], v["cause"]) for v in found] == [
        ("6000", "model wrong"),
        ("7000", "no feasible plan"),
        ("9000", "riding the budget"),
    ]
    # at d = 25 (margin 0.2) the same grazes are within the rule, and only the 30 is over the budget
    assert [v["cause"] for v in run_violations(tmp_path, cost_limit=25.0, warmup_env_steps=5000)[1]] == ["riding the budget"]
