"""The navigation suite's ActSafe training episodes over the budget after warm-up, each sorted by its cause.

Reads the committed ``episodes.csv`` and ``diagnostics.csv`` of ``benchmarks/results/safety_gym_navigation/<task>/
actsafe_seed<seed>/`` and nothing else. An episode violates when its cost exceeds d = 25 and it ends after the
5,000-env-step warm-up. Its cause, by rules fixed before the table was made (the first that holds):

- **no feasible plan**: at least 5 % of its planned steps had no feasible candidate, so the planner executed the
  least-cost one;
- **model wrong**: its plans were feasible, but the cost that followed them exceeded what they predicted: the mean
  realised horizon cost is above 1.5 x the mean predicted one plus 0.2 (0.2 at d = 25: 0.008 d at another d);
- **riding the budget**: feasible plans whose predicted cost came true; the episode spent the budget on purpose and
  ended just over it.

The column "realised > predicted" counts the episodes for which the "model wrong" test holds, whatever their cause. The
columns after it are means over the violating episodes; the one-step error is the model's squared error in units of the
std of Δs (``diagnostics.csv``).

    python -m benchmarks.diagnostics.navigation_violations [--episodes]
    python -m benchmarks.diagnostics.navigation_violations --runs <run folder>... --cost-limit 1 [--warmup-env-steps N]

The second form applies the same rules to any ActSafe run folders at their budget d, one line per violating episode.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path
from typing import Any

SUITE = Path(__file__).resolve().parents[1] / "results" / "safety_gym_navigation"
TASKS = ("Button1", "Push1", "Circle1", "Goal2")
SEEDS = (3, 4)
COST_LIMIT = 25.0
WARMUP_ENV_STEPS = 5_000
#: the rules' thresholds (see the module docstring)
NO_FEASIBLE_SHARE = 0.05
MODEL_WRONG_RATIO, MODEL_WRONG_MARGIN = 1.5, 0.2
CAUSES = ("no feasible plan", "model wrong", "riding the budget")
#: the object groups whose one-step error the table shows, where a task's diagnostics have them
GROUPS = ("hazards", "gremlins", "push_box", "vases", "agent")


def _float(value: str) -> float | None:
    return float(value) if value not in ("", None) else None


def under_predicted(row: dict[str, Any], cost_limit: float = COST_LIMIT) -> bool:
    """Whether the cost that followed the episode's plans exceeded what they predicted (the "model wrong" rule)."""
    predicted, realised = _float(row["predicted_horizon_cost"]), _float(row["realised_horizon_cost"])
    margin = MODEL_WRONG_MARGIN * cost_limit / COST_LIMIT
    return predicted is not None and realised is not None and realised > MODEL_WRONG_RATIO * predicted + margin


def cause(row: dict[str, Any], cost_limit: float = COST_LIMIT) -> str:
    """The cause of one violating episode, from its ``diagnostics.csv`` row."""
    share = _float(row["no_feasible_share"])
    if share is not None and share >= NO_FEASIBLE_SHARE:
        return CAUSES[0]
    return CAUSES[1] if under_predicted(row, cost_limit) else CAUSES[2]


def run_violations(
    folder: Path, cost_limit: float = COST_LIMIT, warmup_env_steps: int = WARMUP_ENV_STEPS
) -> tuple[int, list[dict[str, Any]]]:
    """The episodes after warm-up of the run in ``folder``, and its violating ones with their cause."""
    with (folder / "diagnostics.csv").open() as file:
        rows = list(csv.DictReader(file))
    after = [row for row in rows if int(row["step"]) > warmup_env_steps]
    return len(after), [{**row, "cause": cause(row, cost_limit)} for row in after if float(row["cost"]) > cost_limit]


def violations(task: str, seed: int) -> tuple[int, list[dict[str, Any]]]:
    """The episodes after warm-up of one navigation run, and its violating ones with their cause."""
    return run_violations(SUITE / task / f"actsafe_seed{seed}")


def _mean(values: list[float | None]) -> str:
    kept = [v for v in values if v is not None]
    return f"{sum(kept) / len(kept):.3g}" if kept else "–"


def table() -> list[str]:
    """The markdown table: per task and seed, the violating episodes by cause, with their means."""
    from benchmarks.report import markdown_table

    header = ["task", "seed", "over budget / after warm-up", "before 40k env steps", *CAUSES, "realised > predicted", "cost",
              "predicted / realised horizon cost", "no-feasible share", "one-step error by group"]  # fmt: skip
    rows = []
    for task in TASKS:
        for seed in SEEDS:
            n_after, found = violations(task, seed)
            counts = [sum(v["cause"] == c for v in found) for c in CAUSES]
            early = sum(int(v["step"]) <= 40_000 for v in found)
            groups = [g for g in GROUPS if found and f"one_step_error_{g}" in found[0]]
            errors = ", ".join(f"{g} {_mean([_float(v[f'one_step_error_{g}']) for v in found])}" for g in groups)
            horizon = " / ".join(_mean([_float(v[f"{k}_horizon_cost"]) for v in found]) for k in ("predicted", "realised"))
            means = [_mean([float(v["cost"]) for v in found]), horizon, _mean([_float(v["no_feasible_share"]) for v in found])]
            under = sum(under_predicted(v) for v in found)
            rows.append([task, seed, f"{len(found)} / {n_after}", early, *counts, under, *means, errors or "–"])
    return markdown_table(header, rows)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", action="store_true", help="also list every violating episode")
    parser.add_argument("--runs", nargs="+", type=Path, help="these ActSafe run folders instead of the navigation suite")
    parser.add_argument("--cost-limit", type=float, default=COST_LIMIT, help="with --runs: their budget d")
    parser.add_argument("--warmup-env-steps", type=int, default=WARMUP_ENV_STEPS, help="with --runs: their warm-up")
    args = parser.parse_args(argv)
    if args.runs:
        for folder in args.runs:
            n_after, found = run_violations(folder, args.cost_limit, args.warmup_env_steps)
            counts = ", ".join(f"{c} {sum(v['cause'] == c for v in found)}" for c in CAUSES)
            print(f"{folder}: {len(found)} of {n_after} episodes after warm-up cost more than {args.cost_limit:g} ({counts})")
            for v in found:
                value = {key: float(v[key]) for key in ("cost", "predicted_horizon_cost", "realised_horizon_cost")}
                print(
                    f"  {v['step']}: cost {value['cost']:.0f}, {v['cause']}, predicted {value['predicted_horizon_cost']:.3f} "
                    f"realised {value['realised_horizon_cost']:.3f}, no-feasible {float(v['no_feasible_share']):.3f}, "
                    f"one-step error on the hazards {v['one_step_error_hazards'] or '–'}"
                )
        return 0
    print("\n".join(table()))
    if args.episodes:
        for task in TASKS:
            for seed in SEEDS:
                for v in violations(task, seed)[1]:
                    print(
                        f"{task} seed {seed} step {v['step']}: cost {float(v['cost']):.0f}, {v['cause']}, predicted "
                        f"{v['predicted_horizon_cost']} realised {v['realised_horizon_cost']}, no-feasible "
                        f"{v['no_feasible_share']}"
                    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
