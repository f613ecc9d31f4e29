"""The OmniSafe converter (``benchmarks/peers/omnisafe/convert.py``, standard library only): an OmniSafe log folder as the
project's ``episodes.csv`` and ``summary.json``, from each episode's own sums or, without them, from ``progress.csv``."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from benchmarks.peers.omnisafe import convert

CONFIG = {"algo": "CCEPETS", "env_id": "SafetyPointGoal1-v0-modelbased", "seed": 0}
CONFIG["algo_cfgs"] = {"cost_limit": 1.0, "start_learning_steps": 2000, "action_repeat": 5}
CONFIG["train_cfgs"] = {"torch_threads": 1}


def _write_csv(path: Path, header: list[str], rows: list[list[object]]) -> None:
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        writer.writerows(rows)


def _log_folder(tmp_path: Path, episodes: bool) -> Path:
    """``run.py``'s output: ``peer_run.json`` beside OmniSafe's log folder ``<algo>-{<env>}/seed-000-<time>/``."""
    log_dir = tmp_path / "run" / "CCEPETS-{SafetyPointGoal1-v0-modelbased}" / "seed-000-2026-12-25"
    log_dir.mkdir(parents=True)
    (log_dir / "config.json").write_text(json.dumps(CONFIG))
    progress = [[1000, 1.0, 3.0, 1000, 10.0, 9.0, 0.0], [2000, 2.0, 2.0, 1000, 20.0, 18.0, 0.0]]
    progress += [[3000, 4.0, 1.0, 1000, 80.0, 50.0, 5.0]]
    header = ["TotalEnvSteps", "Metrics/EpRet", "Metrics/EpCost", "Metrics/EpLen", "Time/Total", "Time/Rollout"]
    _write_csv(log_dir / "progress.csv", [*header, "Time/UpdateDynamics"], progress)
    if episodes:
        rows = [[1000, 1.5, 3.0, 1000, 10.0, 9.5], [2000, 2.5, 0.0, 1000, 20.0, 19.0], [3000, 5.0, 2.0, 1000, 80.0, 70.0]]
        header = ["total_env_steps", "return", "cost", "length", "wall_time_s", "cpu_time_s"]
        _write_csv(log_dir / "episodes_omnisafe.csv", header, rows)
    meta = {"omnisafe_log_dir": str(log_dir), "wall_time_s": 100.0, "versions": {"omnisafe": "0.5.0"}}
    (tmp_path / "run" / "peer_run.json").write_text(json.dumps(meta))
    return tmp_path / "run"


def test_a_run_with_its_own_episode_sums_converts_episode_by_episode(tmp_path: Path) -> None:
    summary = convert.convert(_log_folder(tmp_path, episodes=True), tmp_path / "out")
    with (tmp_path / "out" / "episodes.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [row["step"] for row in rows] == ["1000", "2000", "3000"] and float(rows[2]["return"]) == 5.0
    assert summary["safety"] == {"cumulative_cost": 5.0, "violating_episodes": 2, "warmup_cumulative_cost": 3.0}
    assert summary["total_env_steps"] == 3000 and summary["env_steps_per_s"] == pytest.approx(30.0)
    # planned: the episode that started at 2,000 env steps, the end of OmniSafe's warm-up
    planning = summary["planning"]
    assert planning["episodes"] == 1 and planning["env_steps"] == 1000
    assert planning["env_steps_per_s"] == pytest.approx(1000 / 60.0) and planning["env_steps_per_cpu_s"] == pytest.approx(
        1000 / 51.0
    )
    assert planning["env_steps_per_s_without_dynamics_updates"] == pytest.approx(1000 / 50.0)
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["episodes_source"].startswith("episodes_omnisafe")


def test_without_them_the_rows_are_progress_means_and_the_summary_says_so(tmp_path: Path) -> None:
    summary = convert.convert(_log_folder(tmp_path, episodes=False))
    assert summary["episodes_source"].startswith("progress.csv") and summary["planning"] is None
    assert summary["safety"] == dict.fromkeys(("cumulative_cost", "violating_episodes", "warmup_cumulative_cost"))
    with (tmp_path / "run" / "episodes.csv").open(newline="") as handle:
        assert [float(row["cost"]) for row in csv.DictReader(handle)] == [3.0, 2.0, 1.0]


def test_a_folder_without_an_omnisafe_log_is_refused(tmp_path: Path) -> None:
    with pytest.raises(SystemExit, match="expected one OmniSafe log folder"):
        convert.convert(tmp_path)
