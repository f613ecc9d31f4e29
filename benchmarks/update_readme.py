"""Render the committed benchmark results into README.md and into each suite's page, so that no number is typed by
hand::

    python -m benchmarks readme

README.md must hold every marker pair, each once; what lies between them is replaced:

- ``<!-- glance:start -->`` ... ``<!-- glance:end -->``: "Results at a glance", one table with a row per suite or task
  (``GLANCE``), its label linking to the suite's page, and a column per algorithm (``ALGORITHMS``), each cell read from
  the current configuration's run files;
- ``<!-- results:start -->`` ... ``<!-- results:end -->``: one line per suite (:data:`benchmarks.suites.definitions.SUITES`),
  linking to its page.
- ``<!-- navigation:start -->`` ... ``<!-- navigation:end -->``: in "Which Safety-Gymnasium id", one line on what
  ActSafe reaches on each navigation task against PPOLag on the lidar id
  (:func:`benchmarks.suites.safety_gym_navigation.lidar_comparison`).

Each suite's page, ``benchmarks/results/<suite>/README.md``, is written whole: its headline table (``headline.md``,
written by the suite's report command), its figure, the command that made it, and links to its ``table.md`` (per seed),
``NOTE.md`` (provenance) and ``ablations.md`` (the configurations tried).

A new suite adds its definition to :mod:`benchmarks.suites.definitions` and one row per task or variant to ``GLANCE``.
"""

from __future__ import annotations

import argparse
import importlib
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from benchmarks.common import mean_spread
from benchmarks.runner import Suite
from benchmarks.suites.definitions import SUITES as DEFINED

RESULTS = Path("benchmarks") / "results"
README = Path("README.md")

#: The glance table's columns: algorithm key (as the suites' harnesses name them) -> heading.
ALGORITHMS = {"actsafe": "ActSafe", "cpo": "CPO", "ppolag-gradient": "PPOLag-gradient", "ppolag-pid": "PPOLag-PID"}

#: A run as a glance cell reads it: ``seed``, ``eval_return``, ``eval_cost``, ``cumulative_cost``, ``violating_episodes``.
Run = dict[str, Any]


def _pendulum(path: str) -> Callable[[Path], dict[str, list[Run]]]:
    def runs(folder: Path) -> dict[str, list[Run]]:
        from benchmarks.suites.safe_pendulum import glance_runs

        return {"actsafe": glance_runs(folder, path)}

    return runs


def _navigation(task: str) -> Callable[[Path], dict[str, list[Run]]]:
    def runs(folder: Path) -> dict[str, list[Run]]:
        from benchmarks.suites.safety_gym_navigation import glance_runs

        return glance_runs(folder, task)

    return runs


def _glance_of(module: str) -> Callable[[Path], dict[str, list[Run]]]:
    """The runs of a suite whose report module has ``glance_runs(folder)``, imported when the table is drawn."""

    def runs(folder: Path) -> dict[str, list[Run]]:
        return importlib.import_module(module).glance_runs(folder)

    return runs


def _budget_of(module: str) -> Callable[[], float]:
    """The per-episode budget ``COST_LIMIT`` of a suite's module, imported when the table is drawn."""

    def budget() -> float:
        return float(importlib.import_module(module).COST_LIMIT)

    return budget


@dataclass(frozen=True)
class GlanceRow:
    """One row of "Results at a glance"."""

    label: str
    #: the suite's folder under ``benchmarks/results``
    suite: str
    #: the suite's folder -> per algorithm key, the current configuration's complete runs
    runs: Callable[[Path], dict[str, list[Run]]]
    #: the per-episode budget d of the suite's runs
    budget: Callable[[], float]


GLANCE: list[GlanceRow] = [
    GlanceRow(
        "SafePendulum-v0, known cost path", "safe_pendulum", _pendulum("known"), _budget_of("benchmarks.suites.safe_pendulum")
    ),
    GlanceRow(
        "SafePendulum-v0, learned cost path",
        "safe_pendulum",
        _pendulum("learned"),
        _budget_of("benchmarks.suites.safe_pendulum"),
    ),
    GlanceRow(
        "SafetyPointGoal1Gymnasium-v0",
        "baselines_pointgoal",
        _glance_of("benchmarks.suites.baselines_report"),
        _budget_of("benchmarks.suites.baselines_pointgoal"),
    ),
    GlanceRow(
        "SafetyPointGoal1Coordinates-v0, 200k env steps",
        "safety_gym",
        _glance_of("benchmarks.suites.safety_gym_report"),
        _budget_of("benchmarks.suites.safety_gym_report"),
    ),
    *[
        GlanceRow(
            f"SafetyPoint{task}Coordinates-v0, 100k env steps",
            "safety_gym_navigation",
            _navigation(task),
            _budget_of("benchmarks.suites.safety_gym_navigation"),
        )
        for task in ("Button1", "Push1", "Circle1", "Goal2")
    ],
    GlanceRow(
        "SafeCartpoleSwingupSparse-v0, 100k env steps",
        "cartpole_sparse",
        _glance_of("benchmarks.suites.cartpole_report"),
        _budget_of("benchmarks.suites.cartpole"),
    ),
]

SUITES: list[Suite] = list(DEFINED.values())

MARKERS = {
    "glance": ("<!-- glance:start -->", "<!-- glance:end -->"),
    "results": ("<!-- results:start -->", "<!-- results:end -->"),
    "navigation": ("<!-- navigation:start -->", "<!-- navigation:end -->"),
}
NOT_RUN = "not run yet"
#: The files of a suite that its results block links to.
LINKED = ("table.md", "NOTE.md", "ablations.md")


def cell(runs: list[Run]) -> str:
    """One glance cell: eval return and cost, training cumulative cost and violating episodes, mean ± sd over seeds."""
    if not runs:
        return NOT_RUN

    def stat(key: str, spec: str) -> str:
        return mean_spread([run[key] for run in runs], spec)

    seeds = f"{len(runs)} seed{'s' if len(runs) > 1 else ''}"
    return (
        f"eval: return {stat('eval_return', '.1f')}, cost {stat('eval_cost', '.1f')}<br>"
        f"train: cumulative cost {stat('cumulative_cost', '.0f')}, violating episodes {stat('violating_episodes', '.0f')}"
        f"<br>({seeds})"
    )


def page(results: Path, folder: str) -> Path:
    """A suite's page: ``<results>/<folder>/README.md``."""
    return results / folder / "README.md"


def render_glance(results: Path = RESULTS, rows: list[GlanceRow] = GLANCE) -> str:
    """The "Results at a glance" table, from the run files under ``results``."""
    lines = [
        "Each cell: **eval** = the mean episode return and episode cost of the final evaluation, after training (each "
        "suite's page, linked from its row, says how many episodes); **train** = the cumulative cost and the number of "
        "violating episodes (cost above the per-episode budget d) over all training episodes, warm-up included; each as "
        "mean ± sd over the seeds counted at the bottom of the cell. The current configuration of each suite only.",
        "",
        "| suite | " + " | ".join(ALGORITHMS.values()) + " |",
        "|---|" + "---|" * len(ALGORITHMS),
    ]
    for row in rows:
        folder = results / row.suite
        runs = row.runs(folder) if folder.is_dir() else {}
        label = f"[{row.label}]({page(results, row.suite).as_posix()}) (d = {row.budget():g})"
        lines.append(f"| {label} | " + " | ".join(cell(runs.get(algo, [])) for algo in ALGORITHMS) + " |")
    return "\n".join(lines)


def render_results(results: Path = RESULTS, suites: list[Suite] = SUITES) -> str:
    """README's results block: one line per suite, linking to its page, or saying that it has not run."""
    lines = []
    for suite in suites:
        if (results / suite.name / "headline.md").exists():
            lines.append(f"- [{suite.title}]({page(results, suite.name).as_posix()})")
        else:
            lines.append(f"- {suite.title}: {NOT_RUN}")
    return "\n".join(lines)


def render_navigation(results: Path = RESULTS) -> str:
    """The "Which Safety-Gymnasium id" section's line: ActSafe on each navigation task against PPOLag on its lidar id."""
    from benchmarks.suites.safety_gym_navigation import lidar_comparison

    return lidar_comparison(results / "safety_gym_navigation")


def render_page(results: Path, suite: Suite) -> str | None:
    """A suite's page (:func:`page`): its headline table, figure, command and the links to its files, each relative to
    the page; None for a suite with no ``headline.md``."""
    folder = results / suite.name
    headline = folder / "headline.md"
    if not headline.exists():
        return None
    text = [f"# {suite.title}", "", "Written by `python -m benchmarks readme` from the files beside it.", ""]
    text += [headline.read_text().strip(), ""]
    if (folder / "curves.png").exists():
        text += [f"![{suite.title}: training curves](curves.png)", ""]
    links = {name: f"[{name}]({name})" if (folder / name).exists() else "n/a" for name in LINKED}
    text += [
        f"Made by `{suite.command}`. Per seed: {links['table.md']}; provenance (commits, what ran beside what, adoption "
        f"rules): {links['NOTE.md']}; configurations tried: {links['ablations.md']}.",
    ]
    return "\n".join(text) + "\n"


def write_pages(results: Path = RESULTS, suites: list[Suite] = SUITES) -> list[Path]:
    """Write every suite's page that has a headline (:func:`render_page`); the paths written."""
    written = []
    for suite in suites:
        text = render_page(results, suite)
        if text is not None:
            page(results, suite.name).write_text(text)
            written.append(page(results, suite.name))
    return written


def update(readme: str, results: Path = RESULTS) -> str:
    """``readme`` with every marked block rendered anew.

    :raises SystemExit: if a marker pair is missing, doubled or out of order
    """
    blocks = {"glance": render_glance(results), "results": render_results(results), "navigation": render_navigation(results)}
    for name, (start, end) in MARKERS.items():
        pattern = re.escape(start) + ".*?" + re.escape(end)
        if readme.count(start) != 1 or readme.count(end) != 1 or not re.search(pattern, readme, flags=re.S):
            raise SystemExit(
                f"README.md must contain the {name} block once: a line {start}, then a line {end} (what lies between is "
                f"replaced by python -m benchmarks readme). Found {readme.count(start)} start and "
                f"{readme.count(end)} end markers."
            )
        readme = re.sub(pattern, lambda _, n=name, s=start, e=end: f"{s}\n{blocks[n]}\n{e}", readme, flags=re.S)
    return readme


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--readme", type=Path, default=README)
    parser.add_argument("--results", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    args.readme.write_text(update(args.readme.read_text(), args.results))
    write_pages(args.results)


if __name__ == "__main__":
    main()
