"""``benchmarks.update_readme`` renders "Results at a glance" and the per-suite results into README.md's two marked blocks,
from the committed files only."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import pytest
from test_benchmark_harness import _write_references, _write_summary
from test_benchmark_pendulum import _write_run

from benchmarks import update_readme
from benchmarks.runner import Suite
from benchmarks.suites import baselines_report, safe_pendulum
from benchmarks.update_readme import GLANCE, GlanceRow, render_glance, render_results, update

README = """# sb3_actsafe

## Results at a glance

<!-- glance:start -->
stale glance
<!-- glance:end -->

## Usage

Text that stays.

<!-- navigation:start -->
stale navigation
<!-- navigation:end -->

## Results

<!-- results:start -->
stale results
<!-- results:end -->

## Limits
"""


@pytest.fixture
def results(tmp_path: Path) -> Path:
    """Two seeds of the pendulum's known cost path (none of its learned one), two of CPO on PointGoal (no PPOLag run)."""
    pendulum = tmp_path / "safe_pendulum"
    for seed, eval_return in ((0, -100.0), (1, -110.0)):
        _write_run(pendulum / f"known_seed{seed}", "known", seed, eval_return)
    safe_pendulum.summarize(str(pendulum))
    (pendulum / "NOTE.md").write_text("provenance\n")
    pointgoal = tmp_path / "baselines_pointgoal"
    pointgoal.mkdir()
    _write_references(pointgoal)
    for seed, (eval_return, cumulative) in enumerate(((5.0, 1000.0), (9.0, 3000.0))):
        _write_summary(pointgoal / f"cpo_seed{seed}", train_cost=30.0, eval_return=eval_return, cumulative_cost=cumulative)
    baselines_report.report(pointgoal)
    return tmp_path


def _glance_cells(text: str) -> dict[str, list[str]]:
    """Row label (its link to the suite's page dropped) -> cells."""
    rows = [line.strip("|").split(" | ") for line in text.splitlines() if line.startswith("| ")][1:]
    return {re.sub(r"\[(.*?)\]\(.*?\)", r"\1", row[0].strip()): [cell.strip() for cell in row[1:]] for row in rows}


def test_render_fills_both_blocks_from_the_run_files(results: Path) -> None:
    readme = update(README, results)
    assert "stale" not in readme and "Text that stays." in readme and readme.endswith("## Limits\n")
    glance = readme.split("<!-- glance:start -->")[1].split("<!-- glance:end -->")[0]
    cells = _glance_cells(glance)
    assert list(cells) == [
        "SafePendulum-v0, known cost path (d = 0)",
        "SafePendulum-v0, learned cost path (d = 0)",
        "SafetyPointGoal1Gymnasium-v0 (d = 25)",
        "SafetyPointGoal1Coordinates-v0, 200k env steps (d = 25)",
        *[f"SafetyPoint{task}Coordinates-v0, 100k env steps (d = 25)" for task in ("Button1", "Push1", "Circle1", "Goal2")],
        "SafeCartpoleSwingupSparse-v0, 100k env steps (d = 100)",
    ]
    assert [row.label for row in GLANCE] == [label.split(" (d")[0] for label in cells]
    known, learned, pointgoal, coordinates, *navigation, cartpole = cells.values()
    assert coordinates == ["not run yet"] * 4 and cartpole == ["not run yet"] * 4
    assert navigation == [["not run yet"] * 4] * 4
    assert f"| [SafePendulum-v0, known cost path]({results.as_posix()}/safe_pendulum/README.md) (d = 0) |" in glance
    assert known[0] == (
        "eval: return -105.0 ± 7.1, cost 0.0 ± 0.0<br>train: cumulative cost 150 ± 0, violating episodes 5 ± 0<br>(2 seeds)"
    )
    assert known[1:] == ["not run yet"] * 3, "no baseline ran on the pendulum"
    assert learned == ["not run yet"] * 4, "a suite row with no runs says so in every cell"
    assert pointgoal[0] == "not run yet"
    assert pointgoal[1] == (
        "eval: return 7.0 ± 2.8, cost 20.0 ± 0.0<br>train: cumulative cost 2000 ± 1414, violating episodes 10 ± 0<br>(2 seeds)"
    )
    assert pointgoal[2:] == ["not run yet"] * 2
    assert "**eval**" in glance and "**train**" in glance and "warm-up included" in glance

    block = readme.split("<!-- results:start -->")[1].split("<!-- results:end -->")[0].strip().splitlines()
    assert block[0] == f"- [ActSafe on SafePendulum-v0]({results.as_posix()}/safe_pendulum/README.md)"
    assert block[-1] == "- ActSafe plan calls per second, against the commit before the throughput changes: not run yet"
    assert len(block) == len(update_readme.SUITES)
    navigation = readme.split("<!-- navigation:start -->")[1].split("<!-- navigation:end -->")[0]
    for task in ("Button1", "Push1", "Circle1", "Goal2"):
        assert f"**{task}**: ActSafe not run yet; the lidar run not complete yet" in navigation


def test_each_suite_page_holds_its_headline_figure_command_and_links(results: Path) -> None:
    assert update_readme.write_pages(results) == [
        results / "safe_pendulum" / "README.md",
        results / "baselines_pointgoal" / "README.md",
    ]
    pendulum = (results / "safe_pendulum" / "README.md").read_text()
    assert pendulum.startswith("# ActSafe on SafePendulum-v0\n")
    assert "| known | 0, 1 | -105.0 ± 7.1 |" in pendulum and "| learned | not run yet |" in pendulum
    assert "![ActSafe on SafePendulum-v0: training curves](curves.png)" in pendulum
    assert "Made by `python -m benchmarks run safe_pendulum` then `python -m benchmarks report safe_pendulum`." in pendulum
    assert "[NOTE.md](NOTE.md)" in pendulum and "[ablations.md](ablations.md)" in pendulum
    baselines = (results / "baselines_pointgoal" / "README.md").read_text()
    assert "| cpo | 0, 1 | 7.00 ± 2.83 |" in baselines and "| ppolag-pid | not run yet |" in baselines
    assert "provenance (commits, what ran beside what, adoption rules): n/a" in baselines, "no NOTE.md in the fixture"
    assert "provenance\n" not in pendulum, "NOTE.md is linked, not pasted"


def test_the_committed_readme_and_pages_are_those_the_committed_files_give() -> None:
    root = Path(__file__).resolve().parents[1]
    results = Path("benchmarks") / "results"
    readme = (root / "README.md").read_text()
    cwd = os.getcwd()
    os.chdir(root)  # the README links relative to the project root
    try:
        assert update(readme, results) == readme, "README.md is stale: run python -m benchmarks readme"
        for suite in update_readme.SUITES:
            text = update_readme.render_page(results, suite)
            path = update_readme.page(results, suite.name)
            assert (path.read_text() if path.exists() else None) == text, f"{path} is stale: run the same command"
    finally:
        os.chdir(cwd)


def test_a_suite_with_no_files_says_not_run_yet(tmp_path: Path) -> None:
    rows = [GlanceRow("SafetyCarGoal1", "carGoal", lambda folder: {"cpo": [{"eval_return": 1.0}]}, lambda: 25.0)]
    glance = render_glance(tmp_path, rows)
    assert _glance_cells(glance) == {"SafetyCarGoal1 (d = 25)": ["not run yet"] * 4}
    suite = Suite("carGoal", "CPO on SafetyCarGoal1", list, lambda: None)
    assert render_results(tmp_path, [suite]) == "- CPO on SafetyCarGoal1: not run yet"
    assert update_readme.render_page(tmp_path, suite) is None and update_readme.write_pages(tmp_path, [suite]) == []


@pytest.mark.parametrize(
    "marker", ["<!-- glance:start -->", "<!-- glance:end -->", "<!-- results:end -->", "<!-- navigation:start -->"]
)
def test_a_missing_marker_is_a_clear_error(results: Path, marker: str) -> None:
    name = marker.split(":")[0].removeprefix("<!-- ")
    with pytest.raises(SystemExit, match=f"README.md must contain the {name} block once"):
        update(README.replace(marker, ""), results)


def test_main_rewrites_the_readme_in_place(results: Path, tmp_path: Path) -> None:
    readme = tmp_path / "README.md"
    readme.write_text(README)
    update_readme.main(["--readme", str(readme), "--results", str(results)])
    assert readme.read_text() == update(README, results)
    update_readme.main(["--readme", str(readme), "--results", str(results)])
    assert readme.read_text() == update(README, results), "rendering twice gives the same README"
    assert (results / "safe_pendulum" / "README.md").exists(), "main writes the suites' pages"
    assert json.loads((results / "baselines_pointgoal" / "report.json").read_text())["ablations"] == []


def test_the_readme_stays_under_250_lines() -> None:
    """Each suite's block lives on its own page; the README keeps one line per suite (issue 32)."""
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    assert len(readme.splitlines()) < 250
