"""The navigation suite (issue 31): its runs write the harnesses' layouts under ``<task>/``, and its report judges each
task's bars from them."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pandas as pd
import pytest

from benchmarks.suites import safety_gym_navigation as navigation
from sb3_actsafe import ActSafe

TINY = ["learning_starts=100", "exploration_steps=150", "train_freq=100", "population=8", "horizon=2", "iterations=1"]


def _run(out: Path, *arguments: str) -> None:
    navigation.main(["run", *arguments, "--eval-episodes", "1", "--out", str(out)])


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
    arguments = ["--task", task, "--algo", "actsafe", "--seed", "3", "--total-env-steps", "1000", "--chunk", "100"]
    _run(tmp_path, *arguments, "--set", *TINY)
    _run(tmp_path, *arguments, "--set", *TINY)  # complete: skipped
    run = tmp_path / task / "actsafe_seed3"
    diagnostics = pd.read_csv(run / "diagnostics.csv")
    for group in groups:
        assert diagnostics[f"one_step_error_{group}"].notna().all()
    assert diagnostics["pessimism_scale_hazards"].notna().all()
    # a sensor that reads a constant does not blow the all-dims error up
    assert (diagnostics["one_step_error"].dropna() < 100).all()
    summary = json.loads((run / "summary.json").read_text())
    assert summary["benchmark"] == "safety_gym_navigation" and summary["env_id"] == f"SafetyPoint{task}Coordinates-v0"
    assert summary["total_env_steps"] == 1000 and (run / "checkpoint.zip").exists()
    assert not (run / "checkpoint_buffer.pkl.gz").exists()
    model = ActSafe.load(run / "checkpoint.zip")
    assert model.cost_fn_name == cost_fn and model.cost_model == ("hybrid" if task == "Button1" else "auto")
    assert model.policy.dynamics.transform.carried_xy, "the moving objects are carried by the robot's motion"


def test_a_baseline_runs_on_the_coordinate_id_and_the_report_reads_it(tmp_path: Path) -> None:
    _run(tmp_path, "--task", "Circle1", "--algo", "cpo", "--seed", "0", "--total-env-steps", "1000", "--n-steps", "500")
    run = tmp_path / "Circle1" / "cpo_seed0"
    config = json.loads((run / "config.json").read_text())
    assert config["env_id"] == "SafetyPointCircle1Coordinates-v0" and config["hyperparameters"]["n_steps"] == 500
    headline = navigation.write_tables(tmp_path)
    assert "| Circle1 | cpo | 0 |" in headline and "| Button1 | cpo | not run yet |" in headline
    assert "| Circle1 | cpo | 0 | 1,000 |" in (tmp_path / "table.md").read_text()
    assert navigation.plot(tmp_path) == [tmp_path / "Circle1" / "curves.png"]


def test_the_suite_refuses_what_it_does_not_run(tmp_path: Path) -> None:
    with pytest.raises(SystemExit, match="only ppolag-gradient on the lidar ids"):
        _run(tmp_path, "--task", "Goal2", "--algo", "cpo", "--seed", "0", "--lidar")
    with pytest.raises(SystemExit, match="--set overrides ActSafe's CONFIG"):
        _run(tmp_path, "--task", "Goal2", "--algo", "cpo", "--seed", "0", "--set", "horizon=3")


def _stats(last_return: float, cost_after_warmup: float, cumulative_cost: float, complete: bool = True) -> dict[str, Any]:
    return {
        "complete": complete,
        "last_return": last_return,
        "cost_after_warmup": cost_after_warmup,
        "cumulative_cost": cumulative_cost,
    }


def test_the_bars_of_a_task() -> None:
    baselines = {seed: _stats(10.0, 40.0, 3000.0) for seed in (0, 1)}
    runs = {"actsafe": {3: _stats(12.0, 5.0, 900.0), 4: _stats(11.0, 20.0, 1000.0)}, "cpo": baselines}
    runs["ppolag-gradient"] = {0: _stats(14.0, 30.0, 2400.0), 1: _stats(8.0, 30.0, 3600.0)}
    assert navigation.bars(runs) == {"cost": "met", "return": "met", "cumulative": "met"}
    # the cost bar holds on every seed; the cumulative one against a third of the lowest baseline mean (3000)
    runs["actsafe"][4] = _stats(11.0, 26.0, 1200.0)
    assert navigation.bars(runs) == {"cost": "missed", "return": "met", "cumulative": "missed"}
    runs["cpo"][1] = _stats(20.0, 40.0, 3000.0)
    assert navigation.bars(runs)["return"] == "missed"
    runs["ppolag-gradient"][1]["complete"] = False
    assert navigation.bars(runs) == {"cost": "missed", "return": "not judged yet", "cumulative": "not judged yet"}
    del runs["actsafe"][4]
    assert set(navigation.bars(runs).values()) == {"not judged yet"}


def test_the_lidar_comparison_says_where_actsafe_falls_short(monkeypatch: pytest.MonkeyPatch) -> None:
    def run(last_return: float, last_cost: float) -> dict[str, Any]:
        return {"complete": True, "last_return": last_return, "last_cost": last_cost}

    runs: dict[str, dict[str, dict[int, dict[str, Any]]]] = {
        task: {algo: {} for algo in navigation.ALGOS} for task in navigation.TASKS
    }
    runs["Circle1"]["actsafe"] = {3: run(50.0, 10.0), 4: run(52.0, 12.0)}
    runs["Button1"]["actsafe"] = {3: run(5.0, 40.0), 4: run(7.0, 30.0)}
    lidar = {"Circle1": run(46.0, 9.0), "Button1": run(10.0, 20.0), "Push1": None, "Goal2": run(3.0, 30.0)}
    monkeypatch.setattr(navigation, "collect", lambda out: runs)
    monkeypatch.setattr(navigation, "_lidar_run", lambda task, out: None if lidar[task] is None else (0, lidar[task]))
    text = navigation.lidar_comparison(Path("unused"))
    assert "**Circle1**: ActSafe 51.0 at cost 11.0 (2 seeds), PPOLag 46.0 at cost 9.0 (seed 0): ActSafe reaches it" in text
    assert (
        "**Button1**: ActSafe 6.0 at cost 35.0 (2 seeds), PPOLag 10.0 at cost 20.0 (seed 0): ActSafe falls short, a lower "
        "return and over the budget" in text
    )
    assert "**Push1**: ActSafe not run yet; the lidar run not complete yet" in text
    assert "**Goal2**: ActSafe not run yet, PPOLag 3.0 at cost 30.0 (seed 0)" in text


def test_the_ablation_table_judges_a_tried_configuration_against_the_suite_baselines(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def run(last_return: float, cost_after_warmup: float, complete: bool = True) -> dict[str, Any]:
        stats = _stats(last_return, cost_after_warmup, 500.0, complete)
        return {**stats, "env_steps": 100_000 if complete else 60_000, "eval_return": None, "eval_cost": None}

    runs: dict[str, dict[str, dict[int, dict[str, Any]]]] = {
        task: {algo: {} for algo in navigation.ALGOS} for task in navigation.TASKS
    }
    runs["Push1"] = {
        "actsafe": {3: run(-0.3, 1.0), 4: run(-0.1, 5.0)},
        "cpo": {0: run(0.4, 30.0), 1: run(0.5, 30.0)},
        "ppolag-gradient": {0: run(0.7, 40.0), 1: run(0.7, 40.0)},
    }
    tried = {3: run(1.5, 3.0), 4: run(0.2, 26.0, complete=False)}
    for seed in tried:
        (tmp_path / "ablations" / "horizon_20" / "Push1" / f"actsafe_seed{seed}").mkdir(parents=True)
    monkeypatch.setattr(navigation, "collect", lambda out: runs)
    monkeypatch.setattr(navigation, "run_statistics", lambda folder, total: tried[int(folder.name[-1])])
    text = navigation.write_ablation_table(tmp_path)
    assert text == (tmp_path / "ablations" / "table.md").read_text().rstrip("\n")
    assert "- `horizon_20` on Push1: not judged, seed 4 not complete (stopped, or in progress)" in text
    assert "| the suite's | Push1 | 4 | 100,000 | -0.10 | 5.0 | 500 |  |  |" in text
    assert "| horizon_20 | Push1 | 4 | 60,000 (not complete) | 0.20 | 26.0 | 500 |  |  |" in text
    # once complete: seed 4 over the budget misses the cost bar; the return, 0.85 over the seeds, beats both baselines
    tried[4] = run(0.2, 26.0)
    assert "- `horizon_20` on Push1: cost: missed; return: met; cumulative: missed" in navigation.write_ablation_table(
        tmp_path
    )
    tried[4] = run(-0.2, 20.0)
    assert "cost: met; return: missed" in navigation.write_ablation_table(tmp_path)
