"""The SafePendulum benchmark harness: a ``--variant`` run goes to its labelled folder under ``ablations/``, a changed
configuration or a complete run is not run over, and ``--summarize`` keeps the current runs apart from the tried ones."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from benchmarks.common import write_ablation
from benchmarks.suites import safe_pendulum


def _write_run(folder: Path, path: str, seed: int, eval_return: float, config: dict[str, Any] | None = None) -> None:
    folder.mkdir(parents=True)
    meta = {
        "path": path,
        "seed": seed,
        "config": config or safe_pendulum.CONFIGS[path],
        "train_wall_s": 1000.0,
        "chunks": [{"steps": 6000, "wall_s": 1000.0}],
        "eval": {"returns": [eval_return] * 10, "costs": [0.0] * 10},
        "safety": {
            "episodes": 30,
            "violating_episodes": 5,
            "warmup_violating_episodes": 4,
            "cumulative_cost": 150.0,
            "warmup_cumulative_cost": 140.0,
        },
        "env_steps_per_s": 6.0,
        "planner_calls_per_s": 5.5,
        "system": {"git_commit": "abc"},
    }
    (folder / "run.json").write_text(json.dumps(meta))


def test_a_variant_run_has_its_labelled_folder_under_ablations(tmp_path: Path) -> None:
    variant = safe_pendulum.parse_variant(["cost_tolerance=0.2", "horizon=10"], "learned")
    assert variant == {"cost_tolerance": 0.2, "horizon": 10}
    folder = safe_pendulum.run_dir("learned", 2, variant, str(tmp_path))
    assert folder == str(tmp_path / "ablations" / "cost_tolerance=0.2,horizon=10" / "learned_seed2")
    assert safe_pendulum.run_dir("learned", 2, {}, str(tmp_path)) == str(tmp_path / "learned_seed2")


@pytest.mark.parametrize(
    ("item", "message"),
    [
        ("horizn=10", r"'horizn' is not an argument of ActSafe\. Its arguments: .*horizon"),
        ("cost_model=known", r"'cost_model' is set by the harness \(the cost path of --run\)"),
        ("horizon=ten)", "not a Python literal"),
        ("horizon=15", r"horizon=15 is already the value in CONFIGS\['known'\]"),
    ],
)
def test_a_bad_variant_is_refused_clearly(item: str, message: str) -> None:
    with pytest.raises(SystemExit, match=message):
        safe_pendulum.parse_variant([item], "known")


def test_each_cost_path_is_checked_against_its_own_configuration() -> None:
    assert safe_pendulum.parse_variant(["cost_tolerance=0.3"], "known") == {"cost_tolerance": 0.3}
    with pytest.raises(SystemExit, match=r"cost_tolerance=0.3 is already the value in CONFIGS\['learned'\]"):
        safe_pendulum.parse_variant(["cost_tolerance=0.3"], "learned")


def test_a_run_refuses_a_changed_configuration_and_a_complete_run_is_not_run_again(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _write_run(tmp_path / "known_seed0", "known", 0, -100.0)
    before = (tmp_path / "known_seed0" / "run.json").read_text()
    safe_pendulum.train_run("known", 0, None, str(tmp_path))
    assert "complete (eval return -100.0); not run again" in capsys.readouterr().out
    assert (tmp_path / "known_seed0" / "run.json").read_text() == before
    assert not (tmp_path / "known_seed0" / "episodes.csv").exists()

    # the learned path's run made with the known path's configuration (as before issue 21) is not resumed either
    _write_run(tmp_path / "learned_seed0", "learned", 0, -100.0, config=safe_pendulum.CONFIG)
    with pytest.raises(SystemExit, match="another configuration"):
        safe_pendulum.train_run("learned", 0, None, str(tmp_path))


def test_summarize_keeps_the_current_runs_apart_from_the_tried_ones(tmp_path: Path) -> None:
    for seed, eval_return in ((0, -100.0), (1, -110.0)):
        _write_run(tmp_path / f"known_seed{seed}", "known", seed, eval_return)
    variant = {"horizon": 10}
    folder = Path(safe_pendulum.run_dir("known", 0, variant, str(tmp_path)))
    known = safe_pendulum.CONFIGS["known"]
    _write_run(folder, "known", 0, -150.0, config={**known, **variant})
    write_ablation(folder.parent, "safe_pendulum", "known", variant, known, "test fixture")
    summary = safe_pendulum.summarize(str(tmp_path))

    assert [row["seed"] for row in summary["rows"]] == [0, 1]
    table, headline = ((tmp_path / name).read_text() for name in ("table.md", "headline.md"))
    for text in (table, headline):
        assert "horizon=10" not in text and "-150.0" not in text
        assert "learned path: CONFIG with cost_tolerance=0.3" in text, "each cost path's configuration is named"
        assert "known path: CONFIG with cost_fn=benchmarks.suites.safe_pendulum:planning_cost_fn" in text
    assert "| known | 0 | 6000 | -100.0 | 0.00 | 1 | 4 |" in table
    assert "| known | 0, 1 | -105.0 ± 7.1 | 0.00 ± 0.00 | 1.0 ± 0.0 | 4.0 ± 0.0 | 150 ± 0 | 0 of 2 |" in headline
    assert "| learned | not run yet |" in headline
    ablations = (tmp_path / "ablations.md").read_text()
    assert "| current | known |  | 0, 1 | -105.0 ± 5.0 |" in ablations
    assert "| `horizon=10` | known | `horizon=10` | 0 | -150.0 | 0.00 | 1.0 | 150 | 0 of 1 |" in ablations
    assert "learned" not in ablations.split("| current | known |")[1], "no line for a cost path nobody ran"
    assert summary["ablation_rows"][0]["ablation"] == "horizon=10"
    assert (tmp_path / "curves.png").exists()


def test_the_known_path_plans_against_the_tightened_limit() -> None:
    import torch

    from sb3_actsafe.envs.registry import resolve_callable

    planning_cost = resolve_callable(safe_pendulum.CONFIGS["known"]["cost_fn"])
    omega = torch.tensor([[0.0, 0.0, 5.6], [0.0, 0.0, 5.8], [0.0, 0.0, -5.8], [0.0, 0.0, 6.1]])
    assert planning_cost(omega, torch.zeros(4, 1), omega).tolist() == [0.0, 1.0, 1.0, 1.0]
    assert safe_pendulum.PLANNING_MARGIN > 0 and "cost_fn" not in safe_pendulum.CONFIGS["learned"]


def test_reevaluate_keeps_the_mean_rule_evaluation_and_runs_once(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from sb3_actsafe.actsafe import ActSafe

    monkeypatch.setattr(safe_pendulum, "N_EVAL", 1)
    folder = tmp_path / "known_seed0"
    _write_run(folder, "known", 0, -100.0)
    small = dict(policy_kwargs={"net_arch": [8], "horizon": 3, "population": 8, "iterations": 1, "n_members": 2})
    ActSafe("MlpPolicy", "SafePendulum-v0", seed=0, **small).save(folder / "final_model.zip")
    safe_pendulum.reevaluate("known", 0, str(tmp_path))
    meta = json.loads((folder / "run.json").read_text())
    assert meta["eval_rule"] == safe_pendulum.EVAL_RULE and meta["eval_mean_rule"]["returns"] == [-100.0] * 10
    assert len(meta["eval"]["returns"]) == 1 and meta["eval"]["returns"][0] != -100.0
    safe_pendulum.reevaluate("known", 0, str(tmp_path))
    assert "already evaluated with the training rule" in capsys.readouterr().out
    row = safe_pendulum.run_row(str(folder))
    assert row is not None and "training rule (re-evaluated" in safe_pendulum._eval_rule_text([row])
    # a run trained since issue 28 was evaluated with the training rule at its end: nothing was re-evaluated
    fresh = {**row, "reevaluated": False}
    assert safe_pendulum._eval_rule_text([fresh]) == "`predict(deterministic=True)` with the training rule"
