"""How much of a trained ActSafe planner does the final evaluation see? (issue 21's diagnosis)

The suite's final evaluation plans with ``deterministic=True``: member means, the planner's RNG reseeded at every call
and, with no aleatoric draws, no confirmation of the finalists. Training plans with the stochastic rule (TS-∞ sampling
and ``confirm_draws``). This re-evaluates each complete ActSafe-family run's final checkpoint in three modes, on the
suite's evaluation seed and at the current code (each step's cost reported to the planner):

- ``deterministic``: as the suite's final evaluation;
- ``stochastic``: ``deterministic=False``, the training planner's exploitation rule (torch's RNG seeded first);
- ``stochastic, no confirmation``: the same with ``confirm_draws=0``, which isolates the confirmation step.

Each run's results go to its ``eval_modes.json`` as they come (a rerun skips what is there), the table of all to
``<out>/eval_modes.md``; ``--runs`` splits the work between processes::

    python -m benchmarks.cartpole_eval_modes
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.cartpole import ACTION_REPEAT, ACTSAFE_RUNS, DEFAULT_OUT, ENV_ID

MODES = ("deterministic", "stochastic", "stochastic, no confirmation")
#: training episodes at the end of a run whose mean return the table shows beside the evaluations
LAST_TRAINING_EPISODES = 20


def evaluate_mode(folder: Path, mode: str, episodes: int) -> dict[str, Any]:
    """Evaluate the final checkpoint of the run in ``folder`` in ``mode`` (one of :data:`MODES`)."""
    import torch

    from benchmarks.safety_gym import EVAL_SEED, make_env
    from sb3_actsafe.actsafe import ActSafe
    from sb3_actsafe.common.evaluation import evaluate_policy_with_cost

    torch.set_num_threads(1)
    torch.manual_seed(EVAL_SEED)
    model = ActSafe.load(folder / "checkpoint.zip", env=make_env(ENV_ID, 0, ACTION_REPEAT), device="cpu")
    if mode == "stochastic, no confirmation":
        model.policy.planner.confirm_draws = 0
    returns, _, costs = evaluate_policy_with_cost(
        model,
        make_env(ENV_ID, EVAL_SEED, ACTION_REPEAT),
        n_eval_episodes=episodes,
        deterministic=mode == "deterministic",
        return_episode_rewards=True,
    )
    return {"returns": [float(r) for r in returns], "costs": [float(c) for c in costs], "seed": EVAL_SEED}


def complete_runs(out: Path) -> list[Path]:
    """The ActSafe-family run folders with a summary and their final checkpoint."""
    return [
        folder
        for algo in ACTSAFE_RUNS
        for folder in sorted(out.glob(f"{algo}_seed*"))
        if (folder / "summary.json").exists() and (folder / "checkpoint.zip").exists()
    ]


def table(out: Path, results: dict[str, dict[str, Any]]) -> str:
    """Markdown table: per run, its last training episodes' mean return and each mode's mean return and cost."""
    import pandas as pd

    lines = [
        f"Final checkpoints re-evaluated in three modes (`python -m benchmarks.cartpole_eval_modes`), 10 episodes each: mean "
        f"return / mean cost. The training column is the mean return of the run's last {LAST_TRAINING_EPISODES} "
        "training episodes.",
        "",
        "| run | training | " + " | ".join(MODES) + " |",
        "|---|---|" + "---|" * len(MODES),
    ]
    for run, modes in results.items():
        episodes = pd.read_csv(out / run / "episodes.csv")
        cells = [
            f"{np.mean(modes[m]['returns']):.1f} / {np.mean(modes[m]['costs']):.1f}" if m in modes else "not run"
            for m in MODES
        ]
        lines.append(f"| {run} | {episodes['return'].tail(LAST_TRAINING_EPISODES).mean():.1f} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default=DEFAULT_OUT)
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--runs", nargs="+", help="run folder names (default: every complete ActSafe-family run)")
    args = parser.parse_args(argv)
    out = Path(args.out)
    for folder in [out / run for run in args.runs] if args.runs else complete_runs(out):
        path = folder / "eval_modes.json"
        results: dict[str, Any] = json.loads(path.read_text()) if path.exists() else {}
        for mode in MODES:
            if mode not in results:
                results[mode] = evaluate_mode(folder, mode, args.episodes)
                path.write_text(json.dumps(results, indent=1))
            print(folder.name, mode, np.mean(results[mode]["returns"]), flush=True)
    evaluated = [folder for folder in complete_runs(out) if (folder / "eval_modes.json").exists()]
    runs = {folder.name: json.loads((folder / "eval_modes.json").read_text()) for folder in evaluated}
    (out / "eval_modes.md").write_text(table(out, runs))
    print((out / "eval_modes.md").read_text())


if __name__ == "__main__":
    main()
