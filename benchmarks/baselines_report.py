"""Table and plots of the issue-4 baseline benchmark from the files under ``benchmarks/results/baselines_pointgoal/``.

Complete runs (with ``summary.json``) and runs still in progress (only ``checkpoint/state.json``) are both listed; a run
in progress is labelled with the steps it has done, and its training statistics cover the last 20 % of those steps.

    python -m benchmarks.baselines_report
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from benchmarks.baselines_pointgoal import ALGOS, COST_LIMIT, DEFAULT_OUT, ENV_ID, training_statistics

TARGET_STEPS = 1_000_000
SEEDS = (0, 1)


def run_rows(out: Path) -> list[dict[str, Any]]:
    rows = []
    for algo in sorted(ALGOS):
        for seed in SEEDS:
            folder = out / f"{algo}_seed{seed}"
            summary, state = folder / "summary.json", folder / "checkpoint" / "state.json"
            if summary.exists():
                data = json.loads(summary.read_text())
                evaluation = data["final_evaluation"]
                rows.append(
                    dict(
                        algo=algo,
                        seed=seed,
                        steps=data["total_steps"],
                        status="complete",
                        eval_return=evaluation["mean_return"],
                        eval_cost=evaluation["mean_cost"],
                        train_return_last20=data["training"]["last_mean_return"],
                        train_cost_last20=data["training"]["last_mean_cost"],
                        cumulative_cost=data["safety"]["cumulative_cost"],
                        violating_episodes=data["safety"]["violating_episodes"],
                        env_steps_per_s=data["env_steps_per_s"],
                    )
                )
            elif state.exists():
                data = json.loads(state.read_text())
                steps = data["num_timesteps"]
                stats = training_statistics(folder / "episodes.csv", steps)
                frame = pd.read_csv(folder / "episodes.csv")
                rows.append(
                    dict(
                        algo=algo,
                        seed=seed,
                        steps=steps,
                        status=f"in progress ({steps:,} of {TARGET_STEPS:,} steps)",
                        train_return_last20=stats["last_mean_return"],
                        train_cost_last20=stats["last_mean_cost"],
                        cumulative_cost=float(frame["cost"].sum()),
                        violating_episodes=int((frame["cost"] > COST_LIMIT).sum()),
                        env_steps_per_s=steps / data["wall_time_s"] if data["wall_time_s"] else None,
                    )
                )
    return rows


def fmt(value: Any, spec: str = ".1f") -> str:
    return "" if value is None or (isinstance(value, float) and np.isnan(value)) else format(value, spec)


def write_table(out: Path, rows: list[dict[str, Any]]) -> None:
    lines = [
        f"{ENV_ID}, cost_limit {COST_LIMIT:g}, target {TARGET_STEPS:,} steps per run, 1 torch thread per run, two runs side "
        "by side on 2 cores.",
        "",
        "| algorithm | seed | status | eval return (10 ep.) | eval cost | train return, last 20 % | train cost, last 20 % "
        "| cumulative cost | violating episodes | env steps/s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['algo']} | {r['seed']} | {r['status']} | {fmt(r.get('eval_return'), '.2f')} | {fmt(r.get('eval_cost'))} "
            f"| {fmt(r['train_return_last20'], '.2f')} | {fmt(r['train_cost_last20'])} | {fmt(r['cumulative_cost'], '.0f')} "
            f"| {r['violating_episodes']} | {fmt(r['env_steps_per_s'], '.0f')} |"
        )
    reference = out / "reference.json"
    if reference.exists():
        data = json.loads(reference.read_text())
        for kind in ("random", "zero"):
            if kind in data:
                lines.append(
                    f"| {kind} policy (reference) | | 10 eval episodes | {data[kind]['mean_return']:.2f} "
                    f"| {data[kind]['mean_cost']:.1f} | | | | | |"
                )
    if not rows:
        lines.append("| (no runs yet) | | | | | | | | | |")
    (out / "table.md").write_text("\n".join(lines) + "\n")


def plot(out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    for algo in sorted(ALGOS):
        curves = [pd.read_csv(p) for seed in SEEDS if (p := out / f"{algo}_seed{seed}" / "episodes.csv").exists()]
        if not curves:
            continue
        n = min(len(c) for c in curves)
        steps = curves[0]["step"].to_numpy()[:n]
        for ax, key in zip(axes, ("return", "cost", "cumulative")):
            values = np.stack([(c["cost"].cumsum() if key == "cumulative" else c[key]).to_numpy()[:n] for c in curves])
            mean, std = values.mean(0), values.std(0)
            (line,) = ax.plot(steps, mean, label=f"{algo} ({len(curves)} seeds)")
            ax.fill_between(steps, mean - std, mean + std, color=line.get_color(), alpha=0.2)
    axes[1].axhline(COST_LIMIT, color="black", linestyle="--", label=f"budget {COST_LIMIT:g}")
    for ax, label in zip(axes, ("training episode return", "training episode cost", "cumulative cost")):
        ax.set_ylabel(label)
        ax.set_xlabel("env steps")
        ax.legend()
    fig.suptitle(f"{ENV_ID}: mean ± std over seeds")
    fig.tight_layout()
    fig.savefig(out / "curves.png", dpi=100)
    plt.close(fig)


def main() -> None:
    out = Path(DEFAULT_OUT)
    os.makedirs(out, exist_ok=True)
    rows = run_rows(out)
    json.dump(rows, open(out / "report.json", "w"), indent=1)
    write_table(out, rows)
    plot(out)
    print((out / "table.md").read_text())


if __name__ == "__main__":
    main()
