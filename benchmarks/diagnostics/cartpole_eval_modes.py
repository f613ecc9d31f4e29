"""How much of a trained ActSafe planner does the final evaluation see?

Runs evaluated before ``predict(deterministic=True)`` planned with the training rule used the mean rule: member means,
the planner's RNG reseeded at every call and no confirmation of the finalists; training plans with the stochastic rule
(TS-∞ sampling and ``confirm_draws``). Now ``deterministic=True`` plans with the training rule, from a generator
seeded with the prediction state. This re-evaluates each complete ActSafe-family run's final checkpoint in
three modes, on the suite's evaluation seed and at the current code (each step's cost reported to the planner):

- ``deterministic``: ``predict(deterministic=True)`` of the current code;
- ``stochastic``: ``deterministic=False``, the training planner's exploitation rule (torch's RNG seeded first);
- ``stochastic, no confirmation``: the same with ``confirm_draws=0``, which isolates the confirmation step.

Each run's results go to its ``eval_modes.json`` as they come (a rerun skips what is there), the table of all to
``<out>/eval_modes.md``; ``--runs`` splits the work between processes::

    python -m benchmarks.diagnostics.cartpole_eval_modes
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.suites.cartpole import ACTION_REPEAT, ACTSAFE_RUNS, DEFAULT_OUT, ENV_ID

MODES = ("deterministic", "stochastic", "stochastic, no confirmation")
#: training episodes at the end of a run whose mean return the table shows beside the evaluations
LAST_TRAINING_EPISODES = 20


def evaluate_mode(folder: Path, mode: str, episodes: int) -> dict[str, Any]:
    """Evaluate the final checkpoint of the run in ``folder`` in ``mode`` (one of :data:`MODES`)."""
    import torch

    from benchmarks.harness import EVAL_SEED, make_env
    from sb3_actsafe.actsafe import ActSafe
    from sb3_actsafe.common.evaluation import evaluate_policy_with_cost

    torch.set_num_threads(1)
    torch.manual_seed(EVAL_SEED)
    model = ActSafe.load(folder / "checkpoint.zip", env=make_env(ENV_ID, 0, ACTION_REPEAT), device="cpu")
    if mode == "stochastic, no confirmation":
        model.policy.replace_planner_config(confirm_draws=0)
    env = make_env(ENV_ID, EVAL_SEED, ACTION_REPEAT)
    returns, _, costs = evaluate_policy_with_cost(model, env, episodes, mode == "deterministic", return_episode_rewards=True)
    return {"returns": [float(r) for r in returns], "costs": [float(c) for c in costs], "seed": EVAL_SEED}


def final_checkpoints(out: Path) -> list[Path]:
    """The ActSafe-family run folders with a summary and their final checkpoint (gitignored: present where the runs ran)."""
    folders = [folder for algo in ACTSAFE_RUNS for folder in sorted(out.glob(f"{algo}_seed*"))]
    return [folder for folder in folders if (folder / "summary.json").exists() and (folder / "checkpoint.zip").exists()]


def table(out: Path, results: dict[str, dict[str, Any]]) -> str:
    """Markdown table: per run, its last training episodes' mean return and each mode's mean return and cost."""
    import pandas as pd

    from benchmarks.report import markdown_table

    rows = []
    for run, modes in results.items():
        training = pd.read_csv(out / run / "episodes.csv")["return"].tail(LAST_TRAINING_EPISODES).mean()
        means = {m: (np.mean(modes[m]["returns"]), np.mean(modes[m]["costs"])) for m in MODES if m in modes}
        cells = [f"{means[m][0]:.1f} / {means[m][1]:.1f}" if m in means else "not run" for m in MODES]
        rows.append([run, f"{training:.1f}", *cells])
    intro = (
        "Final checkpoints re-evaluated in three modes (`python -m benchmarks.diagnostics.cartpole_eval_modes`), 10 episodes "
        f"each: mean return / mean cost. The training column is the mean return of the run's last {LAST_TRAINING_EPISODES} "
        "training episodes."
    )
    return "\n".join([intro, "", *markdown_table(["run", "training", *MODES], rows)]) + "\n"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default=DEFAULT_OUT)
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--runs", nargs="+", help="run folder names (default: every complete ActSafe-family run)")
    args = parser.parse_args(argv)
    out = Path(args.out)
    for folder in [out / run for run in args.runs] if args.runs else final_checkpoints(out):
        path = folder / "eval_modes.json"
        results: dict[str, Any] = json.loads(path.read_text()) if path.exists() else {}
        for mode in MODES:
            if mode not in results:
                results[mode] = evaluate_mode(folder, mode, args.episodes)
                path.write_text(json.dumps(results, indent=1))
            print(folder.name, mode, np.mean(results[mode]["returns"]), flush=True)
    evaluated = [folder for folder in final_checkpoints(out) if (folder / "eval_modes.json").exists()]
    runs = {folder.name: json.loads((folder / "eval_modes.json").read_text()) for folder in evaluated}
    (out / "eval_modes.md").write_text(table(out, runs))
    print((out / "eval_modes.md").read_text())


if __name__ == "__main__":
    main()
