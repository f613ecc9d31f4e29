"""The Safety-Gymnasium suite's ActSafe harness: chunked, resumable, episodes and diagnostics in env steps."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from benchmarks.suites import safety_gym

TINY = ["learning_starts=100", "exploration_steps=150", "train_freq=100", "population=8", "horizon=2", "iterations=1"]


def _run(out: Path, *extra: str) -> None:
    safety_gym.main(
        ["--seed", "0", "--out", str(out), "--total-agent-steps", "200", "--chunk", "100", "--eval-episodes", "1", *extra]
    )


def test_a_run_checkpoints_per_chunk_and_writes_its_files_in_env_steps(tmp_path: Path) -> None:
    _run(tmp_path, "--set", *TINY)
    run = tmp_path / "actsafe_seed0"
    episodes, diagnostics = pd.read_csv(run / "episodes.csv"), pd.read_csv(run / "diagnostics.csv")
    # one 1,000-step episode: 200 agent steps of ActionRepeat 5, 100 of them planned
    assert episodes[["step", "length"]].values.tolist() == [[1000, 1000]]
    assert diagnostics["step"].tolist() == [1000] and diagnostics["planned_steps"].tolist() == [100]
    assert diagnostics["cost"].tolist() == episodes["cost"].tolist()
    assert diagnostics["one_step_error_hazards"].notna().all() and diagnostics["pessimism_scale_hazards"].notna().all()
    summary = json.loads((run / "summary.json").read_text())
    assert summary["warmup_env_steps"] == 500 and summary["total_env_steps"] == 1000
    assert json.loads((run / "state.json").read_text())["agent_steps"] == 200
    with pytest.raises(SystemExit, match="another configuration"):
        _run(tmp_path, "--set", *TINY, "horizon=3")


def test_a_killed_run_resumes_from_its_gzipped_buffer_and_a_finished_one_keeps_only_its_model(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from sb3_actsafe.common import evaluation

    def killed(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    with monkeypatch.context() as patch:
        patch.setattr(evaluation, "evaluate_policy_with_cost", killed)
        with pytest.raises(KeyboardInterrupt):
            _run(tmp_path, "--set", *TINY)
    run = tmp_path / "actsafe_seed0"
    assert (run / "checkpoint_buffer.pkl.gz").exists() and not (run / "checkpoint_buffer.pkl").exists()
    _run(tmp_path, "--set", *TINY)
    assert "resuming" in capsys.readouterr().out and (run / "summary.json").exists()
    assert (run / "checkpoint.zip").exists() and not (run / "checkpoint_buffer.pkl.gz").exists()


def test_a_setting_must_be_an_actsafe_argument() -> None:
    with pytest.raises(SystemExit, match="key an ActSafe or ActSafePolicy argument"):
        safety_gym.parse_settings(["planning_depth=3"])
    assert safety_gym.parse_settings(["horizon=5", "warmup=zero"]) == {"horizon": 5, "warmup": "zero"}


def test_a_lidar_run_has_no_coordinate_columns(tmp_path: Path) -> None:
    _run(tmp_path, "--env", "SafetyPointGoal1Gymnasium-v0", "--set", *TINY)
    diagnostics = pd.read_csv(tmp_path / "actsafe_seed0" / "diagnostics.csv")
    assert diagnostics["one_step_error"].notna().all()
    assert diagnostics[["one_step_error_hazards", "one_step_error_goal", "pessimism_scale_hazards"]].isna().all().all()
