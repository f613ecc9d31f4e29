"""The issue-4 benchmark harness: a run resumes from its checkpoint, refuses a changed configuration, and is judged on
the issue's pass criteria."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from benchmarks import baselines_pointgoal
from benchmarks.baselines_report import verdicts


def _run(out: Path, *extra: str) -> None:
    baselines_pointgoal.main(["--algo", "cpo", "--seed", "0", "--out", str(out), "--eval-episodes", "1", *extra])


def test_harness_resumes_and_refuses_a_changed_configuration(tmp_path: Path) -> None:
    _run(tmp_path, "--total-steps", "1024", "--n-steps", "256")
    run = tmp_path / "cpo_seed0"
    first = json.loads((run / "summary.json").read_text())
    assert first["total_steps"] == 1024 and first["resumes"] == 0
    assert first["hyperparameters"]["n_steps"] == 256
    assert len(first["final_evaluation"]["returns"]) == 1

    _run(tmp_path, "--total-steps", "1536", "--n-steps", "256")
    resumed = json.loads((run / "summary.json").read_text())
    assert resumed["total_steps"] == 1536 and resumed["resumes"] == 1
    assert (run / "logs" / "part1" / "progress.csv").exists()
    with open(run / "episodes.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    # SafetyPointGoal1 episodes last 1000 steps: one finished before the checkpoint at 1024, none in 1024..1536
    assert [float(row["step"]) for row in rows] == [1000.0]

    with pytest.raises(SystemExit, match="another configuration"):
        _run(tmp_path, "--total-steps", "2048", "--n-steps", "128")


REFERENCE = {"pass_threshold_return": 2.0}
OMNISAFE = {
    "runs": {
        "PPOLag": dict(train_return_last20=15.1, train_cost_last20=53.3, env_steps_per_s=146),
        "CPO": dict(env_steps_per_s=221),
    },
    "compare": {"cpo": "CPO", "ppolag-gradient": "PPOLag", "ppolag-pid": "PPOLag"},
}


def _row(algo: str, **values: float) -> dict:
    base = dict(status="complete", eval_return=5.0, train_return_last20=16.0, train_cost_last20=30.0, env_steps_per_s=300)
    return {"algo": algo, **base, **values}


def test_verdicts_follow_the_issue_criteria() -> None:
    assert verdicts(_row("cpo"), REFERENCE, OMNISAFE) == {"return": "pass", "cost": "pass", "speed": "pass"}
    assert verdicts(_row("cpo", eval_return=1.9, train_cost_last20=37.6, env_steps_per_s=220), REFERENCE, OMNISAFE) == {
        "return": "FAIL",
        "cost": "FAIL",
        "speed": "FAIL",
    }
    assert verdicts(_row("ppolag-pid", train_cost_last20=37.5, env_steps_per_s=146), REFERENCE, OMNISAFE)["cost"] == "pass"
    # the gradient variant is held to OmniSafe PPOLag's cost, at a return no lower
    assert verdicts(_row("ppolag-gradient", train_cost_last20=50.0), REFERENCE, OMNISAFE)["cost"] == "pass"
    low_return = _row("ppolag-gradient", train_cost_last20=50.0, train_return_last20=15.0)
    assert verdicts(low_return, REFERENCE, OMNISAFE)["cost"] == "FAIL"
    assert verdicts(_row("ppolag-gradient", train_cost_last20=53.4), REFERENCE, OMNISAFE)["cost"] == "FAIL"
    assert verdicts(_row("cpo", status="in progress"), REFERENCE, OMNISAFE) == {"return": "", "cost": "", "speed": ""}
