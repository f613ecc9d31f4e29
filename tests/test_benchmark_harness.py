"""The issue-4 benchmark harness: a run resumes from its checkpoint, refuses a changed configuration, and is judged on
the issue's pass criteria."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from benchmarks import baselines_pointgoal, cost_advantage_scale
from benchmarks.baselines_report import OTHER_VERSIONS, all_rows, plot, seed_means, verdicts, write_table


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
    csv_bytes = (run / "episodes.csv").read_bytes()
    assert csv_bytes.count(b"\n") == csv_bytes.count(b"\r\n") == 2, "the resumed CSV keeps one line ending throughout"

    with pytest.raises(SystemExit, match="another configuration"):
        _run(tmp_path, "--total-steps", "2048", "--n-steps", "128")


def test_a_variant_runs_its_overrides_into_its_own_folder(tmp_path: Path) -> None:
    name, (algo, overrides, label) = next(iter(baselines_pointgoal.VARIANTS.items()))
    args = ["--algo", algo, "--variant", name, "--seed", "0", "--out", str(tmp_path), "--eval-episodes", "1"]
    baselines_pointgoal.main([*args, "--total-steps", "256", "--n-steps", "128"])
    config = json.loads((tmp_path / name / f"{algo}_seed0" / "config.json").read_text())["hyperparameters"]
    assert config == {**baselines_pointgoal.ALGOS[algo][1], **overrides, "n_steps": 128}
    assert not (tmp_path / f"{algo}_seed0").exists()
    assert OTHER_VERSIONS[name] == label
    other_algo = next(a for a in baselines_pointgoal.ALGOS if a != algo)
    with pytest.raises(SystemExit, match=f"is a variant of --algo {algo}, not of {other_algo}"):
        baselines_pointgoal.main(["--algo", other_algo, "--variant", name, "--out", str(tmp_path)])


RESULTS = Path(baselines_pointgoal.__file__).parents[1] / baselines_pointgoal.DEFAULT_OUT


def _committed_configs(folder: Path, algo: str) -> list[dict[str, Any]]:
    return [json.loads(path.read_text()) for path in sorted(folder.glob(f"{algo}_seed*/config.json"))]


@pytest.mark.parametrize("name", sorted(baselines_pointgoal.VARIANTS))
def test_every_variant_reproduces_the_configuration_of_its_committed_runs(name: str) -> None:
    """So that its command reruns or resumes them: a later change to ``ALGOS`` must be pinned in the variant."""
    algo, overrides, _ = baselines_pointgoal.VARIANTS[name]
    expected = json.loads(json.dumps({**baselines_pointgoal.ALGOS[algo][1], **overrides}, default=float))
    saved = _committed_configs(RESULTS / name, algo)
    assert saved, f"no committed runs of {name}"
    assert all(config["hyperparameters"] == expected for config in saved)


@pytest.mark.parametrize("algo", sorted(baselines_pointgoal.ALGOS))
def test_algos_reproduce_the_configuration_of_the_current_runs(algo: str) -> None:
    expected = json.loads(json.dumps(baselines_pointgoal.ALGOS[algo][1], default=float))
    saved = _committed_configs(RESULTS, algo)
    assert saved and all(config["hyperparameters"] == expected for config in saved)


@pytest.mark.parametrize("name", sorted(baselines_pointgoal.VARIANTS))
def test_every_variant_builds_its_algorithm(name: str) -> None:
    algo, overrides, _ = baselines_pointgoal.VARIANTS[name]
    algo_class, kwargs = baselines_pointgoal.ALGOS[algo]
    hyperparameters = baselines_pointgoal.with_schedules({**kwargs, **overrides})
    model = algo_class("MlpPolicy", baselines_pointgoal.make_env(0), cost_limit=25.0, **hyperparameters)
    for key, value in overrides.items():
        if key == "lagrangian_kwargs":
            assert all(getattr(model.lagrange, k) == v for k, v in value.items())
        else:
            assert getattr(model, key) == value


@pytest.mark.parametrize("algo", ["ppolag-gradient", "ppolag-pid"])
def test_ppolag_entries_decay_the_learning_rate_linearly(algo: str) -> None:
    algo_class, kwargs = baselines_pointgoal.ALGOS[algo]
    model = algo_class("MlpPolicy", baselines_pointgoal.make_env(0), **baselines_pointgoal.with_schedules(kwargs))
    # SB3's progress_remaining runs from 1 to 0 over the run
    assert [model.lr_schedule(p) for p in (1.0, 0.25, 0.0)] == pytest.approx([3e-4, 7.5e-5, 0.0])


def test_a_learning_rate_string_must_be_a_linear_schedule() -> None:
    assert baselines_pointgoal.with_schedules({"learning_rate": 1e-3}) == {"learning_rate": 1e-3}
    for bad in ("exp_1e-3", "lin_fast"):
        with pytest.raises(ValueError, match=rf"{bad!r}.*'lin_<initial>'"):
            baselines_pointgoal.with_schedules({"learning_rate": bad})


def test_cost_advantage_scale_reads_every_complete_run(tmp_path: Path) -> None:
    with pytest.raises(SystemExit, match="No complete run"):
        cost_advantage_scale.main(["--out", str(tmp_path)])
    for algo in ("cpo", "ppolag-gradient"):
        baselines_pointgoal.main(
            ["--algo", algo, "--out", str(tmp_path), "--eval-episodes", "1", "--total-steps", "256", "--n-steps", "128"]
        )
    cost_advantage_scale.main(["--out", str(tmp_path), "--steps", "128"])
    runs = json.loads((tmp_path / "cost_advantage_scale.json").read_text())["runs"]
    assert sorted(runs) == ["cpo_seed0", "ppolag-gradient_seed0"]
    assert runs["cpo_seed0"]["multiplier"] is None and runs["cpo_seed0"]["cost_weight"] is None
    ppolag = runs["ppolag-gradient_seed0"]
    assert ppolag["sd_reward_advantage"] > 0
    assert ppolag["cost_weight"] == pytest.approx(ppolag["multiplier"] * ppolag["sd_cost_advantage"])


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


def _write_summary(folder: Path, train_cost: float) -> None:
    folder.mkdir(parents=True)
    summary = {
        "total_steps": 1_000_000,
        "final_evaluation": {"mean_return": 5.0, "mean_cost": 20.0},
        "training": {"last_mean_return": 6.0, "last_mean_cost": train_cost},
        "safety": {"cumulative_cost": 1000.0, "violating_episodes": 10},
        "env_steps_per_s": 300.0,
    }
    (folder / "summary.json").write_text(json.dumps(summary))


def _run_lines(out: Path) -> list[str]:
    """The per-run rows of ``table.md``'s first table (the over-seeds table follows it)."""
    per_run, _ = (out / "table.md").read_text().split("Over seeds")
    return [line for line in per_run.splitlines() if line.startswith("| cpo")]


def test_report_averages_each_configuration_over_its_complete_seeds(tmp_path: Path) -> None:
    for seed, cost in ((0, 30.0), (1, 40.0), (2, 50.0)):
        _write_summary(tmp_path / f"cpo_seed{seed}", train_cost=cost)
    (tmp_path / "cpo_seed3" / "checkpoint").mkdir(parents=True)
    (tmp_path / "cpo_seed3" / "checkpoint" / "state.json").write_text(json.dumps({"num_timesteps": 0, "wall_time_s": 0.0}))
    (tmp_path / "cpo_seed3" / "episodes.csv").write_text("")
    omnisafe = {**OMNISAFE, "runs": {"CPO": dict(train_return_last20=4.6, train_cost_last20=26.7, env_steps_per_s=221)}}
    (tmp_path / "omnisafe_reference.json").write_text(json.dumps(omnisafe))
    (tmp_path / "reference.json").write_text(
        json.dumps(
            {**REFERENCE, "random": {"mean_return": 0.0, "mean_cost": 50.0}, "zero": {"mean_return": 0.0, "mean_cost": 0.0}}
        )
    )
    rows = all_rows(tmp_path)
    (mean,) = seed_means(rows)
    assert mean["seeds"] == [0, 1, 2] and mean["train_cost_last20"] == pytest.approx(40.0)
    assert mean["train_cost_last20_standard_error"] == pytest.approx(10.0 / np.sqrt(3))
    write_table(tmp_path, rows)
    (line,) = [line for line in (tmp_path / "table.md").read_text().split("Over seeds")[1].splitlines() if "| cpo" in line]
    # of the costs 30, 40 and 50 only the first is within 1.5 x 25 = 37.5, and so is not their mean of 40
    assert line.startswith("| cpo | 0, 1, 2 |") and line.endswith("| 1 of 3 | pass | FAIL | pass |")


def test_report_lists_superseded_runs_after_the_current_ones(tmp_path: Path) -> None:
    (folder, variant), *_ = OTHER_VERSIONS.items()
    _write_summary(tmp_path / "cpo_seed0", train_cost=30.0)
    _write_summary(tmp_path / folder / "cpo_seed0", train_cost=40.0)
    (tmp_path / "reference.json").write_text(
        json.dumps(
            {**REFERENCE, "random": {"mean_return": 0.0, "mean_cost": 50.0}, "zero": {"mean_return": 0.0, "mean_cost": 0.0}}
        )
    )
    rows = all_rows(tmp_path)
    assert [(row["algo"], row["variant"], row["train_cost_last20"]) for row in rows] == [
        ("cpo", "", 30.0),
        ("cpo", variant, 40.0),
    ]
    write_table(tmp_path, rows)
    current, superseded = _run_lines(tmp_path)
    assert current.startswith("| cpo | 0 | complete") and current.endswith("| pass | pass |  |")
    assert superseded.startswith(f"| cpo ({variant}) | 0 | complete") and superseded.endswith("| pass | FAIL |  |")


def test_report_finds_every_seed_in_order_and_marks_the_extra_ones(tmp_path: Path) -> None:
    for seed, cost in ((10, 20.0), (2, 30.0), (0, 40.0)):
        _write_summary(tmp_path / f"cpo_seed{seed}", train_cost=cost)
    (tmp_path / "cpo_seed1_old").mkdir()
    rows = all_rows(tmp_path)
    assert [(row["seed"], row["train_cost_last20"]) for row in rows] == [(0, 40.0), (2, 30.0), (10, 20.0)]
    write_table(tmp_path, rows)
    assert [line.split(" | ")[1] for line in _run_lines(tmp_path)] == ["0", "2 (extra)", "10 (extra)"]


def test_report_shows_a_run_that_has_not_written_an_episode_yet(tmp_path: Path) -> None:
    checkpoint = tmp_path / "cpo_seed0" / "checkpoint"
    checkpoint.mkdir(parents=True)
    (checkpoint / "state.json").write_text(json.dumps({"num_timesteps": 0, "wall_time_s": 0.0}))
    (tmp_path / "cpo_seed0" / "episodes.csv").write_text("")
    (row,) = all_rows(tmp_path)
    assert row["status"] == "in progress (0 of 1,000,000 steps)" and row["cumulative_cost"] == 0.0
    assert row["train_cost_last20"] is None and row["violating_episodes"] == 0
    write_table(tmp_path, [row])
    plot(tmp_path)


def test_report_gives_the_standard_errors_of_the_training_means(tmp_path: Path) -> None:
    _write_summary(tmp_path / "cpo_seed0", train_cost=20.0)
    with open(tmp_path / "cpo_seed0" / "episodes.csv", "w", newline="") as f:
        csv.writer(f).writerows(
            [["step", "return", "cost", "length"], [100_000, 0, 90, 1000], *[[900_000, 6, c, 1000] for c in (10, 20, 30)]]
        )
    (row,) = all_rows(tmp_path)
    # the last 20 % holds the three episodes at 900k: sd 10, so the standard error is 10 / sqrt(3)
    assert row["train_cost_last20_standard_error"] == pytest.approx(10 / 3**0.5)
    write_table(tmp_path, [row])
    assert "| 6.00 ± 0.00 | 20.0 ± 5.8 |" in (tmp_path / "table.md").read_text()
