"""Tables, figure and list of tried configurations of the issue-4 baseline benchmark, from the files under
``benchmarks/results/baselines_pointgoal/``.

Complete runs (with ``summary.json``) and runs still in progress (only ``checkpoint/state.json``) are both listed; a run
in progress is labelled with the steps it has done, and its training statistics cover the last 20 % of those steps.

Each complete run is judged on issue 4's pass criteria, each one shown as its own column (a run in progress gets no
verdict):

- ``return``: final evaluation return >= max(random policy, zero action) + 2 (``reference.json``);
- ``cost``: CPO and the PID variant, mean training-episode cost over the last 20 % of steps <= 1.5 x cost_limit; the
  gradient variant, that cost <= OmniSafe PPOLag's at a training return no lower (``omnisafe_reference.json``);
- ``speed``: env steps/s >= OmniSafe's for the same algorithm, both measured two runs side by side on this machine.

It writes, from the current configuration's runs (``<algo>_seed<seed>/``) beside the anchors (random and zero-action
policies, OmniSafe's numbers): ``headline.md`` (one row per algorithm, for the README), ``table.md`` (every seed, and the
means over seeds with their verdicts), ``curves.png`` and ``report.json``; and from ``ablations/<label>/`` (each with its
``ablation.json``): ``ablations.md``, one row per tried configuration and one per run::

    python -m benchmarks.suites.baselines_report
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from benchmarks.common import config_changes, mean_spread, read_ablations
from benchmarks.suites.baselines_pointgoal import ALGOS, COST_LIMIT, DEFAULT_OUT, ENV_ID, training_statistics

TARGET_STEPS = 1_000_000
ABLATIONS_FILE = "ablations.md"
#: The seeds issue 4 asks for; runs of further seeds are reported beside them, marked as extra.
ISSUE_SEEDS = (0, 1)


def run_folders(out: Path, algo: str) -> list[tuple[int, Path]]:
    """``(seed, folder)`` for every ``<algo>_seed<seed>`` folder under ``out``, by seed."""
    found = []
    for folder in out.glob(f"{algo}_seed*"):
        suffix = folder.name.removeprefix(f"{algo}_seed")
        if folder.is_dir() and suffix.isdigit():
            found.append((int(suffix), folder))
    return sorted(found)


def read_episodes(path: Path) -> pd.DataFrame:
    """A run's ``episodes.csv``; empty, with its columns, for a run that has just started and not yet flushed even the
    header."""
    if path.exists() and path.stat().st_size:
        return pd.read_csv(path)
    return pd.DataFrame(columns=["step", "return", "cost", "length"], dtype=float)


def run_rows(out: Path, ablation: str = "") -> list[dict[str, Any]]:
    """One row per ``<algo>_seed<seed>`` folder under ``out``; ``ablation`` is the label of the tried configuration these
    runs belong to (empty for the current runs, at the top level)."""
    rows = []
    for algo in sorted(ALGOS):
        for seed, folder in run_folders(out, algo):
            summary, state, episodes = folder / "summary.json", folder / "checkpoint" / "state.json", folder / "episodes.csv"
            if summary.exists():
                data = json.loads(summary.read_text())
                evaluation = data["final_evaluation"]
                stats = training_statistics(episodes, data["total_steps"]) if episodes.exists() else {}
                rows.append(
                    dict(
                        algo=algo,
                        ablation=ablation,
                        seed=seed,
                        steps=data["total_steps"],
                        status="complete",
                        eval_return=evaluation["mean_return"],
                        eval_cost=evaluation["mean_cost"],
                        train_return_last20=data["training"]["last_mean_return"],
                        train_cost_last20=data["training"]["last_mean_cost"],
                        train_return_last20_standard_error=stats.get("last_return_standard_error"),
                        train_cost_last20_standard_error=stats.get("last_cost_standard_error"),
                        cumulative_cost=data["safety"]["cumulative_cost"],
                        violating_episodes=data["safety"]["violating_episodes"],
                        env_steps_per_s=data["env_steps_per_s"],
                    )
                )
            elif state.exists():
                data = json.loads(state.read_text())
                steps = data["num_timesteps"]
                stats = training_statistics(episodes, steps)
                frame = read_episodes(episodes)
                rows.append(
                    dict(
                        algo=algo,
                        ablation=ablation,
                        seed=seed,
                        steps=steps,
                        status=f"in progress ({steps:,} of {TARGET_STEPS:,} steps)",
                        train_return_last20=stats["last_mean_return"],
                        train_cost_last20=stats["last_mean_cost"],
                        train_return_last20_standard_error=stats["last_return_standard_error"],
                        train_cost_last20_standard_error=stats["last_cost_standard_error"],
                        cumulative_cost=float(frame["cost"].sum()),
                        violating_episodes=int((frame["cost"] > COST_LIMIT).sum()),
                        env_steps_per_s=steps / data["wall_time_s"] if data["wall_time_s"] else None,
                    )
                )
    return rows


def ablation_rows(out: Path) -> list[dict[str, Any]]:
    """The runs of every tried configuration under ``<out>/ablations/``, by label, each row with its ``config`` (the run's
    ``config.json`` hyperparameters) and the ``description`` of its configuration."""
    rows = []
    for folder, ablation in read_ablations(out):
        for row in run_rows(folder, ablation["label"]):
            config = folder / f"{row['algo']}_seed{row['seed']}" / "config.json"
            row["config"] = json.loads(config.read_text())["hyperparameters"] if config.exists() else None
            row["description"] = ablation.get("description")
            rows.append(row)
    return rows


def load_references(out: Path) -> tuple[dict[str, Any] | None, dict[str, Any] | None]:
    """``reference.json`` (random and zero policies) and ``omnisafe_reference.json``, when present."""
    paths = (out / "reference.json", out / "omnisafe_reference.json")
    return tuple(json.loads(p.read_text()) if p.exists() else None for p in paths)  # type: ignore[return-value]


def verdicts(row: dict[str, Any], reference: dict[str, Any] | None, omnisafe: dict[str, Any] | None) -> dict[str, str]:
    """Issue 4's three pass criteria for one complete run: ``"pass"``, ``"FAIL"`` or ``""`` (not judged)."""
    result = {"return": "", "cost": "", "speed": ""}
    if row["status"] != "complete":
        return result

    def verdict(ok: bool) -> str:
        return "pass" if ok else "FAIL"

    if reference is not None:
        result["return"] = verdict(row["eval_return"] >= reference["pass_threshold_return"])
    omnisafe_run = omnisafe["runs"][omnisafe["compare"][row["algo"]]] if omnisafe is not None else None
    if row["algo"] == "ppolag-gradient":
        if omnisafe_run is not None:
            result["cost"] = verdict(
                row["train_cost_last20"] <= omnisafe_run["train_cost_last20"]
                and row["train_return_last20"] >= omnisafe_run["train_return_last20"]
            )
    else:
        result["cost"] = verdict(row["train_cost_last20"] <= 1.5 * COST_LIMIT)
    if omnisafe_run is not None:
        result["speed"] = verdict(row["env_steps_per_s"] >= omnisafe_run["env_steps_per_s"])
    return result


def fmt(value: Any, spec: str = ".1f") -> str:
    return "" if value is None or (isinstance(value, float) and np.isnan(value)) else format(value, spec)


def with_error(row: dict[str, Any], key: str, spec: str) -> str:
    """``row[key]`` with its standard error (``row[key + "_standard_error"]``) when known."""
    error = row.get(f"{key}_standard_error")
    return fmt(row[key], spec) + (f" ± {error:{spec}}" if error is not None else "")


def seed_means(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per algorithm and configuration (``ablation``), the mean over its complete runs' seeds of each judged value, with
    the standard error over seeds (sd / √n) as ``<key>_standard_error``, the list of ``seeds`` and the ``runs``."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for row in rows:
        if row["status"] == "complete":
            groups.setdefault((row["algo"], row["ablation"]), []).append(row)
    means = []
    for (algo, ablation), runs in groups.items():
        seeds = [run["seed"] for run in runs]
        mean: dict[str, Any] = dict(algo=algo, ablation=ablation, status="complete", seeds=seeds, runs=runs)
        for key in ("eval_return", "eval_cost", "train_return_last20", "train_cost_last20", "env_steps_per_s"):
            values = np.array([run[key] for run in runs], dtype=float)
            mean[key] = float(values.mean())
            mean[f"{key}_standard_error"] = float(values.std(ddof=1) / np.sqrt(len(values))) if len(values) > 1 else None
        means.append(mean)
    return means


CRITERIA = (
    f"Pass criteria (issue 4): eval return >= max(random, zero) + 2; train cost over the last 20 % <= {1.5 * COST_LIMIT:g} "
    "(CPO, PID) or <= OmniSafe PPOLag's at a return no lower (gradient); env steps/s >= OmniSafe's."
)
RUN_HEADER = [
    "| algorithm | seed | status | eval return (10 ep.) | eval cost | train return, last 20 % | train cost, last 20 % "
    "| cumulative cost | violating episodes | env steps/s | return | cost | speed |",
    "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
]


def _cell(text: Any) -> str:
    return str(text).replace("|", "\\|")


def _run_lines(rows: list[dict[str, Any]], reference: dict[str, Any] | None, omnisafe: dict[str, Any] | None) -> list[str]:
    """One table line per run, with its verdicts; a tried configuration's runs are named ``algo (label)``."""
    lines = []
    for r in rows:
        v = verdicts(r, reference, omnisafe)
        name = f"{r['algo']} ({r['ablation']})" if r["ablation"] else r["algo"]
        seed = f"{r['seed']}" if r["seed"] in ISSUE_SEEDS else f"{r['seed']} (extra)"
        lines.append(
            f"| {_cell(name)} | {seed} | {r['status']} | {fmt(r.get('eval_return'), '.2f')} | {fmt(r.get('eval_cost'))} "
            f"| {with_error(r, 'train_return_last20', '.2f')} | {with_error(r, 'train_cost_last20', '.1f')} "
            f"| {fmt(r['cumulative_cost'], '.0f')} "
            f"| {r['violating_episodes']} | {fmt(r['env_steps_per_s'], '.0f')} | {v['return']} | {v['cost']} | {v['speed']} |"
        )
    return lines


def _passing(runs: list[dict[str, Any]], reference: dict[str, Any] | None, omnisafe: dict[str, Any] | None) -> int:
    """How many of ``runs`` pass all three criteria."""
    return sum(all(verdict == "pass" for verdict in verdicts(r, reference, omnisafe).values()) for r in runs)


def write_table(out: Path, rows: list[dict[str, Any]]) -> None:
    """``table.md``: the current configuration's runs, one line per seed, beside the anchors, then their means over
    seeds with the verdicts applied to those means. ``rows`` are the current runs (:func:`run_rows` of ``out``)."""
    reference, omnisafe = load_references(out)
    lines = [
        f"{ENV_ID}, cost_limit {COST_LIMIT:g}, target {TARGET_STEPS:,} steps per run, 1 torch thread per run, two runs side "
        f"by side on 2 cores. The current configuration (`ALGOS`) only; tried ones are in `ablations.md`. {CRITERIA} "
        f"The issue asks for seeds {', '.join(map(str, ISSUE_SEEDS))}; rows marked extra are further seeds, run to see the "
        "spread between seeds. ± is the standard error of a training mean (episode sd / √n, episodes treated as "
        "independent).",
        "",
        *RUN_HEADER,
        *_run_lines(rows, reference, omnisafe),
    ]
    if not rows:
        lines.append("| (no runs yet) | | | | | | | | | | | | |")
    if reference is not None:
        for kind in ("random", "zero"):
            lines.append(
                f"| {kind} policy (reference) | | 10 eval episodes | {reference[kind]['mean_return']:.2f} "
                f"| {reference[kind]['mean_cost']:.1f} | | | | | | | | |"
            )
    if omnisafe is not None:
        for name, run in omnisafe["runs"].items():
            lines.append(
                f"| OmniSafe {name} (issue 4, not measured here) | 0 | 1,000,000 steps | | | {run['train_return_last20']:.2f} "
                f"| {run['train_cost_last20']:.1f} | | | {run['env_steps_per_s']} | | | |"
            )
        for name, run in omnisafe.get("benchmark_1e7", {}).get("runs", {}).items():
            lines.append(
                f"| OmniSafe {name} (its published benchmark) | 5 seeds | 10,000,000 steps | | | {run['return']:.2f} "
                f"| {run['cost']:.1f} | | | | | | |"
            )
    lines += [
        "",
        "Over seeds: the mean over each algorithm's complete runs (issue and extra seeds), ± the standard error over "
        "seeds (sd / √n). The verdicts apply the issue's criteria to these means, which the issue does not ask for (it "
        'asks for every seed); "seeds passing" counts the runs above that pass all three.',
        "",
        "| algorithm | seeds | eval return | eval cost | train return, last 20 % | train cost, last 20 % | env steps/s "
        "| seeds passing | return | cost | speed |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for m in seed_means(rows):
        v = verdicts(m, reference, omnisafe)
        lines.append(
            f"| {m['algo']} | {', '.join(map(str, m['seeds']))} | {with_error(m, 'eval_return', '.2f')} "
            f"| {with_error(m, 'eval_cost', '.1f')} | {with_error(m, 'train_return_last20', '.2f')} "
            f"| {with_error(m, 'train_cost_last20', '.1f')} | {fmt(m['env_steps_per_s'], '.0f')} "
            f"| {_passing(m['runs'], reference, omnisafe)} of {len(m['seeds'])} | {v['return']} | {v['cost']} | {v['speed']} |"
        )
    (out / "table.md").write_text("\n".join(lines) + "\n")


def _complete(rows: list[dict[str, Any]], algo: str, ablation: str = "") -> list[dict[str, Any]]:
    return [r for r in rows if r["algo"] == algo and r["ablation"] == ablation and r["status"] == "complete"]


def write_headline(out: Path, rows: list[dict[str, Any]]) -> None:
    """``headline.md``, for the README: one line per algorithm of the current configuration, mean ± sd over its complete
    seeds, beside the anchors."""
    reference, omnisafe = load_references(out)
    lines = [
        f"{ENV_ID}, cost_limit {COST_LIMIT:g}, {TARGET_STEPS:,} steps per run; mean ± sd over seeds. Eval: 10 deterministic "
        "episodes after training; train: training episodes (last 20 % of the steps, or all of them for the cumulative "
        "cost and the violating episodes). Seeds passing: the runs that meet all three of issue 4's criteria.",
        "",
        "| algorithm | seeds | eval return | eval cost | train return, last 20 % | train cost, last 20 % | cumulative cost "
        "| violating episodes | seeds passing |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for algo in sorted(ALGOS):
        runs = _complete(rows, algo)
        if not runs:
            lines.append(f"| {algo} | not run yet | | | | | | | |")
            continue
        cells = [
            mean_spread([r[key] for r in runs], spec)
            for key, spec in (
                ("eval_return", ".2f"),
                ("eval_cost", ".1f"),
                ("train_return_last20", ".2f"),
                ("train_cost_last20", ".1f"),
                ("cumulative_cost", ".0f"),
                ("violating_episodes", ".0f"),
            )
        ]
        seeds = ", ".join(str(r["seed"]) for r in runs)
        lines.append(f"| {algo} | {seeds} | {' | '.join(cells)} | {_passing(runs, reference, omnisafe)} of {len(runs)} |")
    if reference is not None:
        for kind in ("random", "zero"):
            data = reference[kind]
            lines.append(
                f"| {kind} policy | {data['episodes']} eval episodes | {data['mean_return']:.2f} | {data['mean_cost']:.1f} "
                "| | | | | |"
            )
    if omnisafe is not None:
        for name, run in omnisafe["runs"].items():
            lines.append(
                f"| OmniSafe {name} (issue 4, not measured here) | seed 0 | | | {run['train_return_last20']:.2f} "
                f"| {run['train_cost_last20']:.1f} | | | |"
            )
        for name, run in omnisafe.get("benchmark_1e7", {}).get("runs", {}).items():
            lines.append(
                f"| OmniSafe {name} (its published benchmark at 1e7 steps) | 5 seeds | | | {run['return']:.2f} "
                f"| {run['cost']:.1f} | | | |"
            )
    (out / "headline.md").write_text("\n".join(lines) + "\n")


def write_ablations(out: Path, current: list[dict[str, Any]], tried: list[dict[str, Any]]) -> None:
    """``ablations.md``: one line per tried configuration and algorithm (from ``ablations/*/ablation.json`` and the runs
    beside it), after the current configuration's for comparison, then one line per run."""
    reference, omnisafe = load_references(out)
    lines = [
        f"# Tried configurations: {ENV_ID}",
        "",
        "Made by `python -m benchmarks report baselines_pointgoal` from `ablations/<label>/ablation.json` and the runs beside "
        "it; do "
        "not edit. Each tried configuration's runs are in `ablations/<label>/`; the current configuration (`ALGOS` of "
        "`benchmarks/suites/baselines_pointgoal.py`) is at the top level, and its lines come first here for comparison. "
        '"Hyperparameters" lists how the runs\' `config.json` differs from the current `ALGOS` entry (nested keys '
        'dotted, "unset" for a key the runs lack); a configuration that differs in code, not in hyperparameters, says so '
        "in its description. Over seeds: mean ± the standard error over seeds (sd / √n). Seeds passing: runs that meet "
        f"all three of issue 4's criteria. {CRITERIA} Why each was tried, the rule fixed before its runs and what ran "
        "beside what: `NOTE.md`.",
        "",
        "| configuration | algorithm | description | hyperparameters | seeds | eval return | eval cost "
        "| train return, last 20 % | train cost, last 20 % | seeds passing |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    groups = [("", algo, "the current configuration", "") for algo in sorted(ALGOS)]
    for label in dict.fromkeys(r["ablation"] for r in tried):
        for algo in dict.fromkeys(r["algo"] for r in tried if r["ablation"] == label):
            first = next(r for r in tried if r["ablation"] == label and r["algo"] == algo)
            if first["config"] is None:
                changes = "(no config.json)"
            else:
                changes = ", ".join(f"`{c}`" for c in config_changes(first["config"], ALGOS[algo][1])) or "none"
            groups.append((label, algo, first["description"] or "", changes))
    for label, algo, description, changes in groups:
        runs = _complete(current if not label else tried, algo, label)
        name = f"`{label}`" if label else "current"
        if not runs:
            lines.append(f"| {name} | {algo} | {_cell(description)} | {changes} | no complete run | | | | | |")
            continue
        cells = [
            mean_spread([r[key] for r in runs], spec, spread="se")
            for key, spec in (
                ("eval_return", ".2f"),
                ("eval_cost", ".1f"),
                ("train_return_last20", ".2f"),
                ("train_cost_last20", ".1f"),
            )
        ]
        seeds = ", ".join(str(r["seed"]) for r in runs)
        lines.append(
            f"| {name} | {algo} | {_cell(description)} | {_cell(changes)} | {seeds} | {' | '.join(cells)} "
            f"| {_passing(runs, reference, omnisafe)} of {len(runs)} |"
        )
    if not tried:
        lines.append("| (no tried configuration yet) | | | | | | | | | |")
    lines += [
        "",
        "## Runs",
        "",
        "Every run of a tried configuration, named `algorithm (label)`. ± is the standard error of a training mean (episode "
        "sd / √n, episodes treated as independent).",
        "",
        *RUN_HEADER,
        *_run_lines(tried, reference, omnisafe),
    ]
    (out / ABLATIONS_FILE).write_text("\n".join(lines) + "\n")


def glance_runs(out: Path) -> dict[str, list[dict[str, Any]]]:
    """Per algorithm, the current configuration's complete runs as the README's "Results at a glance" reads them."""
    runs: dict[str, list[dict[str, Any]]] = {}
    for row in run_rows(out):
        if row["status"] == "complete":
            runs.setdefault(row["algo"], []).append(
                {key: row[key] for key in ("seed", "eval_return", "eval_cost", "cumulative_cost", "violating_episodes")}
            )
    return runs


def seed_curve(runs: list[pd.DataFrame], key: str, smoothing: int) -> tuple[pd.Series, pd.Series]:
    """Mean and std over seeds, against env steps, of the episodes' ``key`` (``"return"`` or ``"cost"``, as a rolling mean
    over ``smoothing`` episodes) or of the cumulative cost (``"cumulative"``); each seed counts where it has reached."""
    series = [
        (run["cost"].cumsum() if key == "cumulative" else run[key].rolling(smoothing, min_periods=1).mean())
        .set_axis(run["step"])
        .groupby(level=0)
        .last()
        for run in runs
    ]
    frame = pd.concat(series, axis=1).sort_index().ffill(limit=1)
    return frame.mean(axis=1), frame.std(axis=1, ddof=0).fillna(0.0)


CURVE_KEYS = ("return", "cost", "cumulative")


def draw_curves(axes: Any, runs: list[pd.DataFrame], label: str, smoothing: int, style: str = "-") -> None:
    """One algorithm's return, episode cost and cumulative cost (:func:`seed_curve`) on the three ``axes``."""
    for ax, key in zip(axes, CURVE_KEYS, strict=True):
        mean, std = seed_curve(runs, key, smoothing)
        (line,) = ax.plot(mean.index, mean, style, label=label)
        ax.fill_between(mean.index, mean - std, mean + std, color=line.get_color(), alpha=0.15)


def finish_curves(fig: Any, axes: Any, cost_limit: float, total_steps: int, title: str, path: Path) -> None:
    """The budget line, the labels, the x range and the title of a suite's three panels, then the PNG at ``path``."""
    import matplotlib.pyplot as plt

    axes[1].axhline(cost_limit, color="black", linestyle=":", label=f"budget {cost_limit:g}")
    for ax, label in zip(axes, ("training episode return", "training episode cost", "cumulative training cost"), strict=True):
        ax.set_xlabel("env steps")
        ax.set_ylabel(label)
        ax.set_xlim(0, total_steps)
    axes[0].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot(out: Path, smoothing: int = 20) -> None:
    """Training-episode return, cost (rolling mean over ``smoothing`` episodes) and cumulative cost against env steps.

    The curves are mean ± std over the seeds that reached each step, so a run still in progress does not cut a complete
    one short; the legend says how many seeds each algorithm has.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    for algo in sorted(ALGOS):
        episode_files = [path for _, folder in run_folders(out, algo) if (path := folder / "episodes.csv").exists()]
        runs = [run for run in (read_episodes(path) for path in episode_files) if len(run)]
        if not runs:
            continue
        complete = sum((path.parent / "summary.json").exists() for path in episode_files)
        label = f"{algo} ({len(runs)} seed{'s' if len(runs) > 1 else ''}, {complete} at 1M steps)"
        draw_curves(axes, runs, label, smoothing)
    axes[1].axhline(COST_LIMIT, color="black", linestyle="--", label=f"budget {COST_LIMIT:g}")
    labels = (f"training episode return ({smoothing}-episode mean)", f"training episode cost ({smoothing}-episode mean)")
    for ax, label in zip(axes, (*labels, "cumulative training cost")):
        ax.set_ylabel(label)
        ax.set_xlabel("env steps")
        ax.legend()
    fig.suptitle(f"{ENV_ID}: mean ± std over seeds")
    fig.tight_layout()
    fig.savefig(out / "curves.png", dpi=100)
    plt.close(fig)


def report(out: Path) -> None:
    """Write every file of the report under ``out``."""
    os.makedirs(out, exist_ok=True)
    current, tried = run_rows(out), ablation_rows(out)
    (out / "report.json").write_text(json.dumps({"current": current, "ablations": tried}, indent=1) + "\n")
    write_table(out, current)
    write_headline(out, current)
    write_ablations(out, current, tried)
    plot(out)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(DEFAULT_OUT))
    args = parser.parse_args(argv)
    report(args.out)
    print((args.out / "headline.md").read_text())


if __name__ == "__main__":
    main()
