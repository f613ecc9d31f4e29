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
``<out>/eval_modes.md``; ``--runs`` splits the work between processes. ``--reward-head`` instead scores each final
checkpoint's learned reward on its own replay buffer (``reward_head.md``)::

    python -m benchmarks.diagnostics.cartpole_eval_modes
    python -m benchmarks.diagnostics.cartpole_eval_modes --reward-head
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


def reward_head(folder: Path) -> dict[str, float]:
    """The final checkpoint's learned reward (member means, deterministic) on the transitions of its replay buffer: the
    number of rewarded ones, the mean prediction on them and on the others, and the correlation with the reward."""
    import torch

    from benchmarks.harness import buffer_checkpoint, make_env
    from sb3_actsafe.actsafe import ActSafe

    torch.set_num_threads(1)
    model = ActSafe.load(folder / "checkpoint.zip", env=make_env(ENV_ID, 0, ACTION_REPEAT), device="cpu")
    model.load_replay_buffer(buffer_checkpoint(folder))
    buffer = model.replay_buffer
    assert buffer is not None
    n = buffer.buffer_size if buffer.full else buffer.pos
    dynamics = model.policy.dynamics
    obs, actions = (
        torch.as_tensor(x[:n, 0]).float().expand(dynamics.n_particles, n, -1) for x in (buffer.observations, buffer.actions)
    )
    with torch.no_grad():
        predicted = dynamics.step(obs, actions, deterministic=True).reward.mean(dim=0).numpy()
    rewards = buffer.rewards[:n, 0]
    rewarded = rewards > 0
    return {
        "transitions": int(n),
        "rewarded": int(rewarded.sum()),
        "mean_reward_when_rewarded": float(rewards[rewarded].mean()) if rewarded.any() else float("nan"),
        "mean_prediction_when_rewarded": float(predicted[rewarded].mean()) if rewarded.any() else float("nan"),
        "mean_prediction_otherwise": float(predicted[~rewarded].mean()),
        "correlation": float(np.corrcoef(predicted, rewards)[0, 1]) if rewards.std() > 0 < predicted.std() else float("nan"),
    }


def reward_heads(out: Path) -> str:
    """:func:`reward_head` of every complete run, as a markdown table in ``<out>/reward_head.md``."""
    from benchmarks.report import markdown_table

    header = ["run", "transitions", "rewarded", "their mean reward", "mean prediction on them",
              "mean prediction on the others", "correlation"]  # fmt: skip
    formats = dict(transitions="", rewarded="", mean_reward_when_rewarded=".2f", mean_prediction_when_rewarded=".3f",
                   mean_prediction_otherwise=".4f", correlation=".2f")  # fmt: skip
    rows = []
    for folder in final_checkpoints(out):
        head = reward_head(folder)
        rows.append([folder.name, *(f"{head[key]:{spec}}" for key, spec in formats.items())])
    intro = (
        "The final checkpoints' learned reward on their own replay buffers (`python -m "
        "benchmarks.diagnostics.cartpole_eval_modes --reward-head`; member means, reward per agent step, i.e. summed over "
        "the 8 env steps)."
    )
    text = "\n".join([intro, "", *markdown_table(header, rows)]) + "\n"
    (out / "reward_head.md").write_text(text)
    return text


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
    parser.add_argument("--reward-head", action="store_true", help="score the learned reward instead (reward_head.md)")
    args = parser.parse_args(argv)
    out = Path(args.out)
    if args.reward_head:
        print(reward_heads(out))
        return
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
