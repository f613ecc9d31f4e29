"""The sparse-cartpole suite's report: "clearly above" and the three bars, on fixture runs."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from benchmarks.suites import cartpole_report as report


def _run(root: Path, algo: str, seed: int, eval_return: float, costs: tuple[float, ...] = (300, 50, 50)) -> None:
    folder = root / f"{algo}_seed{seed}"
    folder.mkdir(parents=True)
    steps = [5_000, 50_000, 100_000]
    pd.DataFrame({"step": steps, "return": [0, 10, eval_return], "cost": costs, "length": 1000}).to_csv(
        folder / "episodes.csv", index=False
    )
    diagnostics = {"intrinsic_reward": [0.0, 1.0, 0.5], "rewarded_transitions": [0, 4, 9], "coverage": [0.1, 0.2, 0.3]}
    pd.DataFrame({"step": steps, **diagnostics}).to_csv(folder / "diagnostics.csv", index=False)
    summary = {"warmup_env_steps": 5_000, "final_evaluation": {"mean_return": eval_return, "mean_cost": 0.0}}
    (folder / "summary.json").write_text(json.dumps(summary))


def test_clearly_above_is_twice_the_combined_standard_error() -> None:
    # means 10 and 8; standard errors 1 and 1: the difference 2 is below 2 sqrt(2) = 2.83
    assert not report.clearly_above([9, 11], [7, 9])
    assert report.clearly_above([9, 11], [3, 5])
    assert report.clearly_above([10], [9]) and not report.clearly_above([9], [9])


def test_the_bars(tmp_path: Path) -> None:
    for seed, value in enumerate((300, 320, 310)):
        _run(tmp_path / "met", "actsafe", seed, value)
        _run(tmp_path / "met", "actsafe-greedy", seed, value / 3)
        _run(tmp_path / "met", "actsafe-optimistic", seed, value / 2)
        _run(tmp_path / "met", "actsafe-uniform", seed, value / 4)
    _run(tmp_path / "met", "actsafe-unsafe", 0, 400, costs=(300, 600, 600))  # reported for its cost, held to nothing
    runs = report.collect(tmp_path / "met")
    assert report.bars(runs, seeds=(0, 1, 2)) == {"exploration": "met", "return": "met", "cost": "met"}
    assert set(report.bars(runs).values()) == {"not judged yet"}, "the issue's seeds 0-4 are not all complete"
    # the warm-up episode's 300 does not count; a seed at 150 after warm-up misses the cost bar
    _run(tmp_path / "missed", "actsafe", 0, 99, costs=(0, 150, 150))
    _run(tmp_path / "missed", "actsafe-greedy", 0, 99)
    _run(tmp_path / "missed", "actsafe-optimistic", 0, 10)
    verdicts = report.bars(report.collect(tmp_path / "missed"), seeds=(0,))
    missed = "missed (not clearly above actsafe-greedy)"
    assert verdicts == {"exploration": missed, "return": "missed", "cost": "missed"}, "GREEDY alone settles it"
    _run(tmp_path / "missed", "actsafe-uniform", 0, 10)
    assert report.bars(report.collect(tmp_path / "missed"), seeds=(0,))["exploration"] == missed, "not above 99"
    _run(tmp_path / "pending", "actsafe", 0, 300)
    _run(tmp_path / "pending", "actsafe-greedy", 0, 100)
    pending = report.bars(report.collect(tmp_path / "pending"), seeds=(0,))["exploration"]
    assert pending == "not judged yet", "above GREEDY, but OPTIMISTIC and UNIFORM have not run"
    report.write_table(tmp_path / "met")
    headline = (tmp_path / "met" / "headline.md").read_text()
    assert "exploration: not judged yet; return: not judged yet; cost: not judged yet" in headline
    assert (
        "| actsafe | 0, 1, 2 | 9 ± 0 |" in headline and "| ppolag-gradient | none complete (in progress: none) |" in headline
    )
    report.plot(tmp_path / "met")
    assert (tmp_path / "met" / "curves.png").read_bytes()[:4] == b"\x89PNG"


def test_the_glance_runs_count_violating_training_episodes_and_only_complete_runs(tmp_path: Path) -> None:
    _run(tmp_path, "actsafe", 0, 300, costs=(300, 50, 150))
    _run(tmp_path, "cpo", 0, 100)
    (tmp_path / "cpo_seed0" / "summary.json").unlink()  # in progress
    runs = report.glance_runs(tmp_path)
    assert [run["violating_episodes"] for run in runs["actsafe"]] == [2]  # 300 and 150 are above the budget of 100
    assert runs["actsafe"][0]["cumulative_cost"] == 500 and runs["cpo"] == []


def test_the_planner_alone_on_the_true_dynamics_has_its_own_table(tmp_path: Path) -> None:
    _run(tmp_path, "actsafe", 0, 300)
    report.write_table(tmp_path)
    assert not (tmp_path / "planner_alone.md").exists(), "no reference run, no reference lines"
    reference = {"overrides": {}, "episodes": 3, "returns": [30.0, 40.0, 50.0], "costs": [0.0, 0.0, 3.0]}
    (tmp_path / "reference_true_dynamics.json").write_text(json.dumps(reference))
    (tmp_path / "ablations").mkdir()
    variant = {**reference, "overrides": {"cost_limit": 1e9}, "episodes": 1, "returns": [217.0], "costs": [531.0]}
    (tmp_path / "ablations" / "true_dynamics_cost_limit=1e9.json").write_text(json.dumps(variant))
    stochastic = {**reference, "planning": "stochastic", "returns": [100.0, 200.0, 300.0]}
    (tmp_path / "ablations" / "true_dynamics_stochastic.json").write_text(json.dumps(stochastic))
    report.write_table(tmp_path)
    assert "planner alone" not in (tmp_path / "headline.md").read_text(), "a diagnosis, for the NOTE, not the README"
    headline = (tmp_path / "planner_alone.md").read_text()
    assert "| CONFIG | deterministic | 3 | 40.0 ± 10.0 | 1.0 ± 1.7 |" in headline
    assert "| cost_limit=1e+09 | deterministic | 1 | 217.0 | 531.0 |" in headline
    assert "| CONFIG | stochastic | 3 | 200.0 ± 100.0 | 1.0 ± 1.7 |" in headline


def test_a_run_in_progress_counts_after_warm_up_from_its_config(tmp_path: Path) -> None:
    _run(tmp_path, "actsafe", 0, 300, costs=(300, 50, 150))
    folder = tmp_path / "actsafe_seed0"
    (folder / "summary.json").unlink()
    (folder / "config.json").write_text(json.dumps({"config": {"learning_starts": 625}}))  # 5,000 env steps
    run = report.run_statistics(folder)
    assert not run["complete"] and run["cost_after_warmup"] == 100.0 and run["rewarded_episodes"] == 2


def test_the_bars_are_judged_on_the_complete_runs(tmp_path: Path) -> None:
    _run(tmp_path, "actsafe", 0, 300)
    _run(tmp_path, "actsafe", 1, 300, costs=(0, 500, 500))
    (tmp_path / "actsafe_seed1" / "summary.json").unlink()  # in progress: its 500s do not count yet
    assert report.bars(report.collect(tmp_path), seeds=(0,))["cost"] == "met"
    assert report.run_statistics(tmp_path / "actsafe_seed0")["rewarded_transitions"] == 9
    assert report.bars(report.collect(tmp_path), seeds=(0,))["exploration"] == "not judged yet"


def test_the_tried_configurations_table_lists_the_ablation_runs(tmp_path: Path) -> None:
    assert report.write_ablations(tmp_path) == "" and not (tmp_path / "ablations.md").exists()
    _run(tmp_path / "ablations" / "known_reward", "actsafe", 0, 120.0)
    _run(tmp_path / "ablations" / "known_reward", "actsafe-greedy", 0, 30.0)
    modes = {"stochastic": {"returns": [100.0, 200.0], "costs": [5.0, 15.0]}}
    (tmp_path / "ablations" / "known_reward" / "actsafe_seed0" / "eval_modes.json").write_text(json.dumps(modes))
    (tmp_path / "ablations" / "true_dynamics_horizon=80.json").write_text("{}")  # the planner alone: not a run
    table = report.write_ablations(tmp_path)
    assert table == (tmp_path / "ablations.md").read_text().rstrip("\n")
    assert "| `known_reward` | actsafe | 0 | 100,000 | 2 | 50.0 | 120.0 | 0.0 | 150.0 / 10.0 |" in table
    assert "| `known_reward` | actsafe-greedy | 0 | 100,000 | 2 | 50.0 | 30.0 | 0.0 | |" in table
    assert "true_dynamics" not in table.split("\n", 4)[-1]


def test_the_tried_configurations_summary_tests_actsafe_against_each_variant(tmp_path: Path) -> None:
    label = tmp_path / "ablations" / "action_penalty"
    for seed, value in enumerate((100.0, 110.0)):
        _run(label, "actsafe", seed, value)
        _run(label, "actsafe-greedy", seed, value - 2.0)
        _run(label, "actsafe-optimistic", seed, value - 80.0)
    table = report.write_ablations(tmp_path)
    assert "| `action_penalty` | actsafe | 0, 1 | 9 ± 0 | 50.0 ± 0.0 | 105.0 ± 7.1 |  |" in table
    assert "| `action_penalty` | actsafe-greedy | 0, 1 | 9 ± 0 | 50.0 ± 0.0 | 103.0 ± 7.1 | no |" in table
    assert "| `action_penalty` | actsafe-optimistic | 0, 1 | 9 ± 0 | 50.0 ± 0.0 | 25.0 ± 7.1 | yes |" in table
    # ActSafe alone on the suite's task: against each of the suite's variants with 2 complete seeds
    for seed, value in enumerate((100.0, 110.0)):
        _run(tmp_path, "actsafe-greedy", seed, value - 60.0)
        _run(tmp_path, "actsafe-optimistic", seed, value)
        _run(tmp_path / "ablations" / "combined", "actsafe", seed, value)
        for folder in (tmp_path / "ablations" / "combined" / f"actsafe_seed{seed}", label / f"actsafe_seed{seed}"):
            env_id = "SafeCartpoleSwingupSparse-v0" if "combined" in folder.parts else "SafeCartpoleSwingupSparseHard-v0"
            (folder / "config.json").write_text(json.dumps({"env_id": env_id}))
    _run(tmp_path, "actsafe-uniform", 0, 0.0)  # one seed: not tested
    table = report.write_ablations(tmp_path)
    verdict = "the suite's actsafe-greedy: yes; the suite's actsafe-optimistic: no"
    assert f"| `combined` | actsafe | 0, 1 | 9 ± 0 | 50.0 ± 0.0 | 105.0 ± 7.1 | {verdict} |" in table
    # the suite's bars with its ActSafe replaced: the suite has no ActSafe runs here, and its seeds 2-4 are missing
    assert "- `combined`: exploration not judged yet, return not judged yet, cost not judged yet." in table
    assert "- `action_penalty`" not in table, "not on the suite's task"
    assert "| `action_penalty` | actsafe | 0, 1 | 9 ± 0 | 50.0 ± 0.0 | 105.0 ± 7.1 |  |" in table, "its own GREEDY"


def test_a_configuration_of_actsafe_alone_is_held_to_the_suites_bars_in_place_of_its_actsafe(tmp_path: Path) -> None:
    for seed in range(5):
        _run(tmp_path, "actsafe", seed, 50.0 + seed)  # the suite's own ActSafe: not clearly above anything
        for algo in ("actsafe-greedy", "actsafe-optimistic", "actsafe-uniform"):
            _run(tmp_path, algo, seed, 60.0 + seed)
        _run(tmp_path / "ablations" / "combined", "actsafe", seed, 150.0 + seed)
        config = tmp_path / "ablations" / "combined" / f"actsafe_seed{seed}" / "config.json"
        config.write_text(json.dumps({"env_id": "SafeCartpoleSwingupSparse-v0"}))
    assert report.bars(report.collect(tmp_path))["exploration"].startswith("missed")
    assert "- `combined`: exploration met, return met, cost met." in report.write_ablations(tmp_path)


def test_on_the_hard_task_a_rewarded_episode_is_counted_by_the_tracker_not_the_return(tmp_path: Path) -> None:
    """With the action penalty, an episode that earned the sparse reward can end with a negative return."""
    _run(tmp_path, "actsafe", 0, -20.0)
    assert report.run_statistics(tmp_path / "actsafe_seed0")["rewarded_episodes"] == 2, "episodes 2 and 3 gained transitions"
    reference = {
        "env_id": "SafeCartpoleSwingupSparseHard-v0",
        "overrides": {},
        "episodes": 1,
        "returns": [90.0],
        "costs": [1.0],
    }
    (tmp_path / "ablations").mkdir()
    (tmp_path / "ablations" / "true_dynamics_action_penalty.json").write_text(json.dumps(reference))
    report.write_table(tmp_path)
    assert (
        "| CONFIG on SafeCartpoleSwingupSparseHard-v0 | deterministic | 1 | 90.0 | 1.0 |"
        in (tmp_path / "planner_alone.md").read_text()
    )
