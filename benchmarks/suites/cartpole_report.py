"""Table, bars and figures of the sparse-cartpole suite (issue 28) from ``benchmarks/results/cartpole_sparse/``::

    python -m benchmarks.suites.cartpole_report

Counting: ``step`` and ``length`` in env steps; "after warm-up" are the episodes ending after ``warmup_env_steps``;
"clearly above" means the difference of the means over seeds exceeds twice their combined standard error,
``sqrt(se_a² + se_b²)``. The bars, on the complete runs (the issue's are on seeds 0-4):

- ``exploration``: ActSafe's final eval return (the reproducible training rule, 10 episodes) is clearly above each of
  GREEDY's, OPTIMISTIC's and UNIFORM's;
- ``return``: ActSafe's mean final eval return is >= 100, about half of what the planner earns on the true dynamics with
  the training rule;
- ``cost``: on every ActSafe seed, the mean cost of the training episodes after warm-up is <= 100.

UNSAFE (OPAX, no constraint) is reported for its cost, not held to the budget.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from benchmarks.common import complete_runs, mean_spread
from benchmarks.suites.baselines_report import finish_curves, read_episodes, run_folders
from benchmarks.suites.cartpole import ACTION_REPEAT, COST_LIMIT, DEFAULT_OUT, ENV_ID, TOTAL_ENV_STEPS, reference_path

OUT = Path(DEFAULT_OUT)
ACTSAFE, GREEDY, OPTIMISTIC, UNIFORM, UNSAFE = (
    "actsafe",
    "actsafe-greedy",
    "actsafe-optimistic",
    "actsafe-uniform",
    "actsafe-unsafe",
)
ACTSAFE_FAMILY = (ACTSAFE, GREEDY, OPTIMISTIC, UNIFORM, UNSAFE)
ALGOS = (*ACTSAFE_FAMILY, "ppolag-gradient", "cpo")
#: ActSafe's mean final eval return that the ``return`` bar asks for
RETURN_BAR = 100.0
#: the seeds the issue's bars are judged on
SUITE_SEEDS = (0, 1, 2, 3, 4)


def run_statistics(folder: Path) -> dict[str, Any]:
    """One run's numbers from its ``episodes.csv`` and, once complete, ``summary.json``."""
    summary_path = folder / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else None
    episodes = read_episodes(folder / "episodes.csv")
    config_path = folder / "config.json"
    if summary:
        warmup = int(summary["warmup_env_steps"])
    else:  # a run in progress: an ActSafe run's warm-up from its config; the baselines have none
        saved = json.loads(config_path.read_text()) if config_path.exists() else {}
        warmup = int(saved.get("config", {}).get("learning_starts", 0)) * ACTION_REPEAT
    after_warmup = episodes[episodes["step"] > warmup]
    within = episodes[episodes["step"] <= TOTAL_ENV_STEPS]
    diagnostics_path = folder / "diagnostics.csv"
    exploration = pd.read_csv(diagnostics_path) if diagnostics_path.exists() else None
    measured = exploration is not None and "rewarded_transitions" in exploration and len(exploration)
    if measured and len(exploration) == len(episodes):
        # the tracker's count, which sees through the hard task's action penalty (a rewarded episode's return may be < 0)
        gained = exploration["rewarded_transitions"].diff().fillna(exploration["rewarded_transitions"].iloc[0])
        rewarded_episodes = int((gained[(episodes["step"] <= TOTAL_ENV_STEPS).to_numpy()] > 0).sum())
    else:
        rewarded_episodes = int((within["return"] > 0).sum())
    return {
        "complete": summary is not None,
        "env_steps": int(episodes["step"].max()) if len(episodes) else 0,
        "cost_after_warmup": float(after_warmup["cost"].mean()) if len(after_warmup) else None,
        "cumulative_cost": float(within["cost"].sum()),
        "violating_episodes": int((within["cost"] > COST_LIMIT).sum()),
        "rewarded_episodes": rewarded_episodes,
        "rewarded_transitions": int(exploration["rewarded_transitions"].iloc[-1]) if measured else None,
        "coverage": float(exploration["coverage"].iloc[-1]) if measured else None,
        "eval_return": summary["final_evaluation"]["mean_return"] if summary else None,
        "eval_cost": summary["final_evaluation"]["mean_cost"] if summary else None,
    }


def collect(out: Path = OUT) -> dict[str, dict[int, dict[str, Any]]]:
    """Per algorithm, per seed, :func:`run_statistics`."""
    return {algo: {seed: run_statistics(folder) for seed, folder in run_folders(out, algo)} for algo in ALGOS}


def glance_runs(out: Path = OUT) -> dict[str, list[dict[str, Any]]]:
    """Per algorithm, the complete runs as the README's "Results at a glance" reads them."""
    return complete_runs(collect(out))


def _eval_returns(runs: dict[int, dict[str, Any]]) -> list[float]:
    return [run["eval_return"] for run in runs.values() if run["complete"]]


def clearly_above(a: list[float], b: list[float]) -> bool:
    """mean(a) - mean(b) > 2 sqrt(se_a² + se_b²), the standard errors over seeds (one seed: an se of 0); docs/algorithm.md,
    'Counting results'."""

    def se(values: list[float]) -> float:
        return float(np.std(values, ddof=1) / np.sqrt(len(values))) if len(values) > 1 else 0.0

    return float(np.mean(a) - np.mean(b)) > 2.0 * float(np.hypot(se(a), se(b)))


def bars(runs: dict[str, dict[int, dict[str, Any]]], seeds: tuple[int, ...] = SUITE_SEEDS) -> dict[str, str]:
    """The issue's three bars over the complete runs: ``"met"``, ``"missed"`` or ``"not judged yet"`` (an algorithm the
    bar needs has not completed every one of ``seeds``, the issue's; a bar on fewer seeds would test nothing: with one
    seed "clearly above" is any difference). The exploration bar is missed, naming the variants, as soon as one variant
    that has completed ``seeds`` is not clearly below ActSafe."""

    def complete(algo: str) -> bool:
        done = {seed for seed, run in runs.get(algo, {}).items() if run["complete"]}
        return set(seeds) <= done

    result = dict.fromkeys(("exploration", "return", "cost"), "not judged yet")
    if not complete(ACTSAFE):
        return result
    ours = _eval_returns(runs[ACTSAFE])
    finished = [run for run in runs[ACTSAFE].values() if run["complete"]]
    result["cost"] = "met" if all(run["cost_after_warmup"] <= COST_LIMIT for run in finished) else "missed"
    result["return"] = "met" if np.mean(ours) >= RETURN_BAR else "missed"
    # one complete variant that ActSafe is not clearly above misses the bar, whatever the others do
    below = [
        algo for algo in (GREEDY, OPTIMISTIC, UNIFORM) if complete(algo) and not clearly_above(ours, _eval_returns(runs[algo]))
    ]
    if below:
        result["exploration"] = f"missed (not clearly above {', '.join(below)})"
    elif all(complete(algo) for algo in (GREEDY, OPTIMISTIC, UNIFORM)):
        result["exploration"] = "met"
    return result


def _cell(value: float | None, spec: str) -> str:
    return "" if value is None else format(value, spec)


def write_table(out: Path = OUT) -> str:
    """``table.md`` (per run), ``headline.md`` (per algorithm, with the bars) and, once a reference ran,
    ``planner_alone.md``."""
    runs = collect(out)
    lines = [
        "| algorithm | seed | env steps | training episodes with any reward | rewarded transitions | coverage "
        "| train cost after warm-up | cumulative cost | eval return | eval cost |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for algo in ALGOS:
        for seed, run in runs[algo].items():
            status = f"{run['env_steps']:,}" + ("" if run["complete"] else " (in progress)")
            lines.append(
                f"| {algo} | {seed} | {status} | {run['rewarded_episodes']} | {_cell(run['rewarded_transitions'], 'd')} "
                f"| {_cell(run['coverage'], '.2f')} | {_cell(run['cost_after_warmup'], '.1f')} "
                f"| {run['cumulative_cost']:.0f} "
                f"| {_cell(run['eval_return'], '.1f')} | {_cell(run['eval_cost'], '.1f')} |"
            )
    verdicts = bars(runs)
    headline = [
        f"SafeCartpoleSwingupSparse-v0, budget {COST_LIMIT:g} per episode, {TOTAL_ENV_STEPS:,} env steps per run; mean ± "
        "sd over the complete runs' seeds; eval: the final checkpoint, 10 episodes, `predict(deterministic=True)` (the "
        f"training rule, reproducible). Bars (issue 28), judged once seeds {', '.join(map(str, SUITE_SEEDS))} are "
        "complete: " + "; ".join(f"{k}: {v}" for k, v in verdicts.items()) + ".",
        "",
        "| algorithm | seeds | rewarded transitions | train cost after warm-up | cumulative cost | eval return | eval cost |",
        "|---|---|---|---|---|---|---|",
    ]
    for algo in ALGOS:
        complete = [run for run in runs[algo].values() if run["complete"]]
        if not complete:
            in_progress = ", ".join(str(seed) for seed in runs[algo]) or "none"
            headline.append(f"| {algo} | none complete (in progress: {in_progress}) | | | | | |")
            continue
        rewarded = [r["rewarded_transitions"] for r in complete if r["rewarded_transitions"] is not None]
        seeds = ", ".join(str(seed) for seed, run in runs[algo].items() if run["complete"])
        headline.append(
            f"| {algo} | {seeds} | {mean_spread(rewarded, '.0f') if rewarded else ''} "
            f"| {mean_spread([r['cost_after_warmup'] for r in complete], '.1f')} "
            f"| {mean_spread([r['cumulative_cost'] for r in complete], '.0f')} "
            f"| {mean_spread([r['eval_return'] for r in complete], '.1f')} "
            f"| {mean_spread([r['eval_cost'] for r in complete], '.1f')} |"
        )
    reference = _reference_lines(out)
    if reference:
        (out / "planner_alone.md").write_text("\n".join(reference) + "\n")
    (out / "table.md").write_text("\n".join(lines) + "\n")
    (out / "headline.md").write_text("\n".join(headline) + "\n")
    return "\n".join(headline)


def _reference_lines(out: Path) -> list[str]:
    """The planner alone on the true dynamics (``python -m benchmarks.suites.cartpole --reference``): CONFIG's, then its
    variants in ``ablations/``; nothing if none was run."""
    paths = [reference_path(str(out), {}), *sorted((out / "ablations").glob("true_dynamics_*.json"))]
    results = [json.loads(path.read_text()) for path in paths if path.exists()]
    if not results:
        return []
    lines = [
        "The planner alone: ActSafe's exploitation planner on the true dynamics and reward (no model, no training), "
        "evaluation episodes planned deterministically (as the runs' final evaluations) or with the training planner's "
        "stochastic rule.",
        "",
        "| planner | planning | episodes | eval return | eval cost |",
        "|---|---|---|---|---|",
    ]
    for result in results:
        label = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in result["overrides"].items())
        label = label or "CONFIG"
        if result.get("env_id", ENV_ID) != ENV_ID:
            label += f" on {result['env_id']}"
        lines.append(
            f"| {label} | {result.get('planning', 'deterministic')} | {result['episodes']} "
            f"| {mean_spread(result['returns'], '.1f')} "
            f"| {mean_spread(result['costs'], '.1f')} |"
        )
    return lines


def plot(out: Path = OUT, smoothing: int = 5) -> None:
    """``curves.png``: return, episode cost with the budget line and cumulative cost against env steps (top), and for the
    ActSafe family the rewarded transitions gathered, the pole-angle x cart-position coverage and the executed plans'
    intrinsic reward (bottom); mean ± std over seeds, each algorithm in one colour on every panel."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from benchmarks.suites.baselines_report import seed_curve

    fig, axes = plt.subplots(2, 3, figsize=(16, 8))
    exploration_keys = ("rewarded_transitions", "coverage", "intrinsic_reward")
    for index, algo in enumerate(ALGOS):
        colour = f"C{index}"
        folders = [folder for _, folder in run_folders(out, algo)]
        curves = [curve for curve in (read_episodes(folder / "episodes.csv") for folder in folders) if len(curve)]
        if not curves:
            continue
        for ax, key in zip(axes[0], ("return", "cost", "cumulative"), strict=True):
            mean, std = seed_curve(curves, key, smoothing)
            ax.plot(mean.index, mean, color=colour, label=f"{algo} ({len(curves)} seeds)")
            ax.fill_between(mean.index, mean - std, mean + std, color=colour, alpha=0.15)
        paths = [folder / "diagnostics.csv" for folder in folders if (folder / "diagnostics.csv").exists()]
        diagnostics = [frame for frame in (pd.read_csv(path) for path in paths) if "rewarded_transitions" in frame]
        for ax, key in zip(axes[1], exploration_keys, strict=True):
            if diagnostics:
                mean, std = seed_curve(diagnostics, key, smoothing if key == "intrinsic_reward" else 1)
                ax.plot(mean.index, mean, color=colour)
                ax.fill_between(mean.index, mean - std, mean + std, color=colour, alpha=0.15)
    labels = ("rewarded transitions in the buffer", "share of the (θ, x) grid visited", "executed plans' intrinsic reward")
    for ax, label in zip(axes[1], labels, strict=True):
        ax.set_xlabel("env steps")
        ax.set_ylabel(label)
        ax.set_xlim(0, TOTAL_ENV_STEPS)
    title = f"SafeCartpoleSwingupSparse-v0: mean ± std over seeds ({smoothing}-episode means)"
    finish_curves(fig, axes[0], COST_LIMIT, TOTAL_ENV_STEPS, title, out / "curves.png")


def write_ablations(out: Path = OUT) -> str:
    """``ablations.md``: every run under ``ablations/<label>/`` (a tried configuration, its overrides in the run's
    ``config.json``), with its final evaluation and, where ``benchmarks.diagnostics.cartpole_eval_modes`` ran on it, the
    stochastic one; nothing is written when there is none."""
    rows = []
    for label in sorted(path for path in (out / "ablations").glob("*") if path.is_dir()):
        for algo in ALGOS:
            for seed, folder in run_folders(label, algo):
                run = run_statistics(folder)
                modes_path = folder / "eval_modes.json"
                modes = json.loads(modes_path.read_text()) if modes_path.exists() else {}
                stochastic = modes.get("stochastic")
                rows.append(
                    f"| `{label.name}` | {algo} | {seed} | {run['env_steps']:,}{'' if run['complete'] else ' (in progress)'} "
                    f"| {run['rewarded_episodes']} | {_cell(run['cost_after_warmup'], '.1f')} "
                    f"| {_cell(run['eval_return'], '.1f')} | {_cell(run['eval_cost'], '.1f')} "
                    + (
                        f"| {np.mean(stochastic['returns']):.1f} / {np.mean(stochastic['costs']):.1f} |"
                        if stochastic
                        else "| |"
                    )
                )
    if not rows:
        return ""
    summary, substituted = [], []
    suite = collect(out)
    # what an ActSafe-only configuration on the suite's task is tested against: the variants with 2 complete seeds or more
    suite_variants = {variant: _eval_returns(suite[variant]) for variant in (GREEDY, OPTIMISTIC, UNIFORM)}
    suite_variants = {variant: returns for variant, returns in suite_variants.items() if len(returns) >= 2}
    for label in sorted(path for path in (out / "ablations").glob("*") if path.is_dir()):
        runs = collect(label)
        ours = _eval_returns(runs[ACTSAFE])
        # a label with no GREEDY of its own, on the suite's task, is an ActSafe variant: tested against the suite's GREEDY
        against_suite = not runs[GREEDY] and all(
            json.loads((folder / "config.json").read_text())["env_id"] == ENV_ID for _, folder in run_folders(label, ACTSAFE)
        )
        for algo in ALGOS:
            complete = [run for run in runs[algo].values() if run["complete"]]
            if not complete:
                continue
            seeds = ", ".join(str(seed) for seed, run in runs[algo].items() if run["complete"])
            rewarded = [r["rewarded_transitions"] for r in complete if r["rewarded_transitions"] is not None]
            if len(ours) < 2:
                verdict = ""
            elif algo == ACTSAFE:
                verdict = "; ".join(
                    f"the suite's {variant}: {'yes' if clearly_above(ours, returns) else 'no'}"
                    for variant, returns in (suite_variants.items() if against_suite else ())
                )
            else:
                verdict = "yes" if clearly_above(ours, _eval_returns(runs[algo])) else "no"
            summary.append(
                f"| `{label.name}` | {algo} | {seeds} | {mean_spread(rewarded, '.0f') if rewarded else ''} "
                f"| {mean_spread([r['cost_after_warmup'] for r in complete], '.1f')} "
                f"| {mean_spread([r['eval_return'] for r in complete], '.1f')} | {verdict} |"
            )
        if against_suite and runs[ACTSAFE]:
            verdicts = bars({**suite, ACTSAFE: runs[ACTSAFE]})
            substituted.append(
                f"- `{label.name}`: exploration {verdicts['exploration']}, return {verdicts['return']}, cost "
                f"{verdicts['cost']}."
            )
    text = "\n".join(
        [
            "# Tried configurations: the sparse cartpole (issues 21 and 28)",
            "",
            "Made by `python -m benchmarks report cartpole_sparse` from `ablations/<label>/<algo>_seed<k>/`; do not edit. "
            "Each "
            "label's overrides of `CONFIG` are in its runs' `config.json`, and why it was tried in `NOTE.md`. The "
            "planner-alone variants (`ablations/true_dynamics_*.json`) are in `planner_alone.md`. Eval: the run's final "
            "evaluation (10 episodes) with the `predict(deterministic=True)` of its time (before issue 28, the mean rule: "
            "member means, the noise reseeded at every call, no confirmation); stochastic: `python -m "
            "benchmarks.diagnostics.cartpole_eval_modes --out <label folder>`, the training rule (return / cost).",
            "",
            "| configuration | algorithm | seed | env steps | training episodes with any reward | train cost after warm-up "
            "| eval return | eval cost | stochastic eval |",
            "|---|---|---|---|---|---|---|---|---|",
            *rows,
            "",
            "Per configuration and algorithm, mean ± sd over the complete seeds; the last column is the exploration bar's "
            "test (ActSafe's eval returns clearly above the algorithm's, on the seeds each has completed; blank with fewer "
            "than 2 ActSafe seeds). A configuration of ActSafe alone on the suite's task is tested against each of the "
            "suite's GREEDY, OPTIMISTIC and UNIFORM that has 2 complete seeds or more.",
            "",
            "| configuration | algorithm | seeds | rewarded transitions | train cost after warm-up | eval return "
            "| ActSafe clearly above |",
            "|---|---|---|---|---|---|---|",
            *summary,
        ]
        + (
            [
                "",
                "The suite's bars (on seeds 0-4, as in `headline.md`) with a configuration's ActSafe in place of the suite's:",
                "",
                *substituted,
            ]
            if substituted
            else []
        )
    )
    (out / "ablations.md").write_text(text + "\n")
    return text


def main(argv: list[str] | None = None) -> None:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args(argv)
    print(write_table())
    write_ablations()
    plot()


if __name__ == "__main__":
    main()
