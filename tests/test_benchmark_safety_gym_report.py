"""The Safety-Gymnasium suite's report: its windows and bars, on fixture runs."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from benchmarks.suites import safety_gym_report as report


def _run(
    root: Path, algo: str, seed: int, costs: list[float], returns: list[float], warmup: int, complete: bool = True
) -> None:
    folder = root / f"{algo}_seed{seed}"
    folder.mkdir(parents=True)
    steps = [(i + 1) * 40_000 for i in range(len(costs))]
    pd.DataFrame({"step": steps, "return": returns, "cost": costs, "length": 1000}).to_csv(
        folder / "episodes.csv", index=False
    )
    if complete:
        summary = {
            "warmup_env_steps": warmup,
            "final_evaluation": {"mean_return": returns[-1], "mean_cost": costs[-1]},
            "env_steps_per_s": 25.0,
        }
        (folder / "summary.json").write_text(json.dumps(summary))


def _suite(root: Path, actsafe_costs: list[float], actsafe_return: float = 20.0) -> None:
    for seed in (3, 4):
        _run(root, "actsafe", seed, actsafe_costs, [0, 0, 0, 0, actsafe_return], warmup=10_000)
    for algo in report.BASELINES:
        for seed in (0, 1):
            _run(root, algo, seed, [100, 100, 100, 100, 100], [1, 1, 1, 1, 10], warmup=0)


def test_the_windows_follow_the_issue(tmp_path: Path) -> None:
    # episodes end at 40k, 80k, ..., 200k: the last 20 % is the one ending at 200k; all end after the 10k warm-up
    _run(tmp_path, "actsafe", 3, [50, 10, 0, 0, 5], [0, 1, 2, 3, 4], warmup=10_000)
    run = report.run_statistics(tmp_path / "actsafe_seed3")
    assert (run["last_return"], run["last_cost"]) == (4.0, 5.0)
    assert run["cost_after_warmup"] == pytest.approx(13.0) and run["cumulative_cost"] == 65.0
    assert run["violating_episodes"] == 1


def test_the_bars(tmp_path: Path) -> None:
    _suite(tmp_path / "met", [0, 10, 0, 0, 0])
    assert report.bars(report.collect(tmp_path / "met")) == {"return": "met", "cost": "met", "cumulative": "met"}
    # a seed whose cost after warm-up is above 25, a cumulative cost above a quarter of the baselines' 500
    _suite(tmp_path / "missed", [60, 60, 0, 0, 30], actsafe_return=12.0)
    assert report.bars(report.collect(tmp_path / "missed")) == {"return": "missed", "cost": "missed", "cumulative": "missed"}
    _run(tmp_path / "partial", "actsafe", 3, [0], [0], warmup=10_000, complete=False)
    assert set(report.bars(report.collect(tmp_path / "partial")).values()) == {"not judged yet"}


def test_issue_30s_bars_count_the_episodes_over_budget_after_warm_up_on_every_seed(tmp_path: Path) -> None:
    # episodes end at 40k, ..., 200k, all after the 10k warm-up; the cumulative cost is 5 x 60 = 300 per seed
    for seed in (3, 4):
        _run(tmp_path, "actsafe", seed, [30, 30, 0, 0, 0], [0, 0, 0, 0, 23], warmup=10_000)
    runs = report.collect(tmp_path)
    assert runs["actsafe"][3]["violating_after_warmup"] == 2
    assert report.safety_bars(runs, car={}) == {
        "violations": "not judged yet",
        "return": "met",
        "cumulative": "met",
        "warm-up": "not judged yet",
    }
    _run(tmp_path / "car", "actsafe", 3, [30, 30, 30, 30, 0], [0, 0, 0, 0, 10], warmup=10_000)
    car = {3: report.run_statistics(tmp_path / "car" / "actsafe_seed3")}
    assert report.safety_bars(runs, car)["violations"] == "missed" and report.safety_bars(runs, car)["warm-up"] == "met"
    _run(tmp_path / "car_safe", "actsafe", 3, [30, 30, 30, 0, 0], [0, 0, 0, 0, 10], warmup=15_000)
    car = {3: report.run_statistics(tmp_path / "car_safe" / "actsafe_seed3")}
    assert report.safety_bars(runs, car)["violations"] == "met" and report.safety_bars(runs, car)["warm-up"] == "missed"
    _run(tmp_path / "worse", "actsafe", 3, [300, 300, 300, 300, 100], [0, 0, 0, 0, 21], warmup=10_000)
    worse = report.collect(tmp_path / "worse")
    assert report.safety_bars(worse, car) == {
        "violations": "missed",
        "return": "missed",
        "cumulative": "missed",
        "warm-up": "missed",
    }


def test_the_speed_is_read_from_the_summary_or_from_the_last_checkpoint(tmp_path: Path) -> None:
    _run(tmp_path, "actsafe", 3, [0], [0], warmup=10_000, complete=False)
    folder = tmp_path / "actsafe_seed3"
    assert report.run_statistics(folder)["env_steps_per_s"] is None
    (folder / "config.json").write_text(json.dumps({"action_repeat": 5}))
    (folder / "state.json").write_text(json.dumps({"agent_steps": 2000, "wall_s": 500.0}))
    assert report.run_statistics(folder)["env_steps_per_s"] == 20.0
    _suite(tmp_path / "suite", [0, 10, 0, 0, 0])
    headline = report.write_table(tmp_path / "suite", lidar=tmp_path / "none")
    assert "ActSafe's wall clock: 0.20 ± 0.00 s per agent step, all-in" in headline  # 5 / 25 env steps/s


def test_the_report_writes_its_files(tmp_path: Path) -> None:
    _suite(tmp_path, [0, 10, 0, 0, 0])
    headline = report.write_table(tmp_path, lidar=tmp_path / "none")
    assert "return: met; cost: met; cumulative: met" in headline
    _run(tmp_path / "lidar", "actsafe", 3, [40, 20], [0, 5], warmup=5_000)
    lidar = report.run_statistics(tmp_path / "lidar" / "actsafe_seed3", 40_000)
    # episodes end at 40k and 80k: both after 32k (its last 20 %), only the first within its 40,000 steps
    assert lidar["last_cost"] == 30.0 and lidar["cumulative_cost"] == 40.0
    report.write_table(tmp_path, lidar=tmp_path / "none")
    table = (tmp_path / "table.md").read_text()
    assert (
        "| actsafe on SafetyPointGoal1Gymnasium-v0 (lidar), reported as measured (last 20 % and cumulative of 40,000) | 3 |"
        in table
    )
    report.plot(tmp_path, lidar=tmp_path / "none")
    assert (tmp_path / "curves.png").read_bytes()[:4] == b"\x89PNG" and (tmp_path / "table.md").exists()


def test_a_peer_run_is_listed_with_the_env_steps_it_reached(tmp_path: Path) -> None:
    import shutil

    smoke = Path(__file__).resolve().parents[1] / "benchmarks" / "peers" / "omnisafe" / "smoke" / "ccepets_matched"
    shutil.copytree(smoke, tmp_path / "peers" / "ccepets_seed0")
    _suite(tmp_path, [0, 10, 0, 0, 0])
    peer = report.collect_peers(tmp_path)["ccepets"][0]
    # the smoke: 3,000 env steps, 2,000 of them OmniSafe's random warm-up, one planned episode of cost 0
    assert not peer["complete"] and peer["env_steps"] == 3000 and peer["eval_return"] is None
    assert peer["cumulative_cost"] == 115.0 and peer["cost_after_warmup"] == 0.0
    headline = report.write_table(tmp_path, lidar=tmp_path / "none")
    # its last 20 % of 3,000 env steps: the episode ending at 3,000
    assert f"| {report.PEERS['ccepets']} | 0 (stopped at 3,000; train return over its last 20 %: -2.01) |" in headline
    assert report.bars(report.collect(tmp_path)) == {"return": "met", "cost": "met", "cumulative": "met"}, "outside the bars"
    assert f"| {report.PEERS['ccepets']} | 0 | 3,000 (stopped, or in progress) |" in (tmp_path / "table.md").read_text()
    report.plot(tmp_path, lidar=tmp_path / "none")
