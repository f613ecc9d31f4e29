"""Does ActSafe's expansion phase reach the sparse reward more often than GREEDY?

Reads each complete ActSafe-family run's replay buffer (every transition of the run, in order: the buffer holds the
whole run) and, per window of training episodes, counts what the pole and the cart did:

- ``rewarded``: transitions with reward, i.e. the pole upright (cos θ > 0.995) with the cart centred (|x| < 0.25);
- ``upright episodes``: the share of the window's episodes whose pole passes cos θ > 0.995 at some agent step;
- ``upright steps``: the share of the window's agent steps with cos θ > 0.995;
- ``longest balance``: the median over the window's episodes of the longest run of consecutive rewarded agent steps;
- ``intrinsic``: the mean intrinsic reward of the executed plans (``diagnostics.csv``; measured on every planned
  episode, whether or not the plan was made for it).

The windows are the same for every variant: warm-up (episodes 0-4), ActSafe's expansion phase (episodes 5-19; GREEDY
and OPTIMISTIC exploit there, UNIFORM acts at random), and two windows of exploitation. So a row of ``actsafe`` against a
row of ``actsafe-greedy`` in the second window compares what the expansion phase visits with what exploitation visits
over the same episodes.

``--objective`` asks why, on the ``actsafe`` runs: would the expansion phase's own objective have preferred the swing-up
that exploitation found later? It rebuilds the model that planned each expansion episode E (a fresh ensemble at the
run's settings, refitted once an episode on the buffer's first E episodes, as the run refits; the run's own weights at
E were not kept), and scores with it the intrinsic reward ``r_int`` (``sb3_actsafe.planning.intrinsic_reward``, one step
at a time on the true transitions) of two trajectories:

- ``executed``: expansion episode E as the run executed it;
- ``balanced``: the run's most rewarded training episode, which swings up and balances.

Per trajectory it gives the best sum of ``r_int`` over a window of H agent steps (the planner's horizon, which it
maximises in expansion, discounted by its ``gamma``), and the mean ``r_int`` on its upright steps
(cos θ > 0.995) and on the others. If ``balanced`` scores above ``executed``, the objective points at the reward and the
planner's search or horizon misses it; if below, the objective itself prefers other states. Each run's scores are
kept in its ``expansion_objective.json``, which a rerun with the same ``--episodes`` reuses::

    python -m benchmarks.diagnostics.cartpole_expansion_visits              # results/cartpole_sparse/expansion_visits.md
    python -m benchmarks.diagnostics.cartpole_expansion_visits --objective  # results/cartpole_sparse/expansion_objective.md
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.save_util import load_from_pkl

from benchmarks.harness import BUFFER, buffer_checkpoint
from benchmarks.suites.cartpole import (
    ACTION_REPEAT,
    ACTSAFE_RUNS,
    CONFIG,
    DEFAULT_OUT,
    HARD_ENV_ID,
    TOTAL_AGENT_STEPS,
    sparse_rewards,
)

#: agent steps an episode (1,000 physics steps under ActionRepeat 8)
EPISODE_AGENT_STEPS = 1000 // ACTION_REPEAT
#: dm_control's swingup_sparse: rewarded while cos θ is within (0.995, 1]
UPRIGHT_COSINE = 0.995


def windows() -> list[tuple[str, int, int]]:
    """The episode windows ``(name, first, end)``: warm-up, ActSafe's expansion phase, and exploitation."""
    warmup_end = CONFIG["learning_starts"] // EPISODE_AGENT_STEPS
    expansion_end = CONFIG["exploration_steps"] // EPISODE_AGENT_STEPS
    last = TOTAL_AGENT_STEPS // EPISODE_AGENT_STEPS
    return [
        ("warm-up", 0, warmup_end),
        ("expansion", warmup_end, expansion_end),
        ("exploitation I", expansion_end, 2 * expansion_end),
        ("exploitation II", 2 * expansion_end, last),
    ]


def complete_runs(out: Path, algo: str) -> list[Path]:
    """The folders of ``algo``'s complete runs under ``out`` that kept their replay buffer."""
    folders = sorted(out.glob(f"{algo}_seed*"))
    return [folder for folder in folders if (folder / "summary.json").exists() and (folder / BUFFER).exists()]


def longest_run(mask: np.ndarray) -> int:
    """The length of the longest run of True in a 1-D boolean array."""
    best = current = 0
    for value in mask:
        current = current + 1 if value else 0
        best = max(best, current)
    return best


def intrinsic_by_episode(folder: Path) -> dict[int, float]:
    """The executed plans' mean intrinsic reward per training episode, from ``diagnostics.csv`` (the planned episodes)."""
    values: dict[int, float] = {}
    with open(folder / "diagnostics.csv") as stream:
        for row in csv.DictReader(stream):
            if row.get("intrinsic_reward"):
                values[int(row["step"]) // (EPISODE_AGENT_STEPS * ACTION_REPEAT) - 1] = float(row["intrinsic_reward"])
    return values


def buffer_sparse_rewards(folder: Path, buffer: Any) -> np.ndarray:
    """``[n]``: the sparse reward of each of the buffer's agent steps (through the action penalty of a run on
    ``SafeCartpoleSwingupSparseHard-v0``); the run's tracker counts those > 0.5 as rewarded."""
    n = buffer.buffer_size if buffer.full else buffer.pos
    hard = json.loads((folder / "config.json").read_text())["env_id"] == HARD_ENV_ID
    return sparse_rewards(buffer.rewards[:n, 0], buffer.actions[:n, 0], hard)


def visits(folder: Path) -> list[dict[str, float | str]]:
    """The per-window counts of the run in ``folder`` (see the module docstring)."""
    buffer = load_from_pkl(buffer_checkpoint(folder))
    n = buffer.buffer_size if buffer.full else buffer.pos
    next_obs = buffer.next_observations[:n, 0]
    episode = np.arange(n) // EPISODE_AGENT_STEPS
    upright = next_obs[:, 1] > UPRIGHT_COSINE
    rewarded = buffer_sparse_rewards(folder, buffer) > 0.5
    intrinsic = intrinsic_by_episode(folder)
    rows = []
    for name, first, end in windows():
        in_window = (episode >= first) & (episode < end)
        episodes = range(first, min(end, int(episode.max()) + 1))
        if not episodes:  # a run stopped before the window
            continue
        planned = [intrinsic[e] for e in episodes if e in intrinsic]
        rows.append(
            {
                "window": f"{name} ({first}-{end - 1})",
                "rewarded": int(rewarded[in_window].sum()),
                "upright episodes": float(np.mean([upright[episode == e].any() for e in episodes])),
                "upright steps": float(upright[in_window].mean()),
                "longest balance": float(np.median([longest_run(rewarded[episode == e]) for e in episodes])),
                "intrinsic": float(np.mean(planned)) if planned else float("nan"),
            }
        )
    return rows


def objective(folder: Path, probe_episodes: tuple[int, ...]) -> list[dict[str, float | int]]:
    """The ``--objective`` scores of the run in ``folder`` at each expansion episode of ``probe_episodes``."""
    import torch
    from stable_baselines3.common.logger import configure

    from benchmarks.harness import make_env
    from sb3_actsafe.actsafe import ActSafe
    from sb3_actsafe.planning import intrinsic_reward

    torch.set_num_threads(1)
    torch.manual_seed(0)
    env_id = json.loads((folder / "config.json").read_text())["env_id"]
    model = ActSafe.load(folder / "checkpoint.zip", env=make_env(env_id, 0, ACTION_REPEAT), device="cpu")
    model.set_logger(configure(None, []))
    model.load_replay_buffer(buffer_checkpoint(folder))
    buffer = model.replay_buffer
    assert buffer is not None
    n = buffer.buffer_size if buffer.full else buffer.pos
    obs, next_obs = buffer.observations[:n, 0], buffer.next_observations[:n, 0]
    actions = model.policy.unscale_action(buffer.actions[:n, 0])
    episode_rewards = buffer_sparse_rewards(folder, buffer).reshape(-1, EPISODE_AGENT_STEPS).sum(axis=1)
    balanced = int(episode_rewards.argmax())
    dynamics = model.policy.dynamics
    dynamics.reset_parameters()
    model.calibrate_pessimism = False  # β widens the cost only; r_int does not see it
    discount = model.policy.planner_config.gamma ** np.arange(model.policy.planner_config.horizon)

    def scores(name: str, first: int) -> dict[str, float]:
        rows = slice(first * EPISODE_AGENT_STEPS, (first + 1) * EPISODE_AGENT_STEPS)
        with torch.no_grad():
            epistemic, _ = dynamics.predict_variance(obs[rows], actions[rows])
            r_int = intrinsic_reward(epistemic[:, : dynamics.state_dim], dynamics.aleatoric_variance).numpy()
        upright = next_obs[rows, 1] > UPRIGHT_COSINE
        window_sums = np.correlate(r_int, discount, mode="valid")
        return {
            f"{name} best window": float(window_sums.max()),
            f"{name} upright": float(r_int[upright].mean()) if upright.any() else float("nan"),
            f"{name} other": float(r_int[~upright].mean()),
        }

    warmup_end, expansion_end = windows()[1][1:]
    rows = []
    buffer.full = False
    for fitted_through in range(warmup_end, min(expansion_end, len(episode_rewards))):
        buffer.pos = fitted_through * EPISODE_AGENT_STEPS
        model.train(gradient_steps=0)  # the refit that learn() makes every train_freq steps
        if fitted_through in probe_episodes:
            executed, best = scores("executed", fitted_through), scores("balanced", balanced)
            rows.append({"episode": fitted_through, "balanced episode": balanced, **executed} | best)
    return rows


def write_objective(out: Path, probe_episodes: tuple[int, ...]) -> list[str]:
    """``--objective``: the scores of every complete ``actsafe`` run, as ``expansion_objective.md``'s lines."""
    from benchmarks.report import markdown_table

    columns = [f"{t} {c}" for t in ("executed", "balanced") for c in ("best window", "upright", "other")]
    intro = (
        "Would ActSafe's expansion objective have preferred the swing-up that exploitation found later? (`python -m "
        "benchmarks.diagnostics.cartpole_expansion_visits --objective`; the module docstring says how.) Per expansion "
        "episode E, the intrinsic reward under a model refitted on the run's first E episodes: `executed` is episode E as "
        "the run executed it, `balanced` the run's most rewarded training episode; `best window` is the best discounted "
        "sum over H agent steps (the planner's objective), `upright` and `other` the mean per step on and off cos θ > 0.995."
    )
    rows = []
    for folder in complete_runs(out, "actsafe"):
        cache = folder / "expansion_objective.json"
        cached = json.loads(cache.read_text()) if cache.exists() else {}
        if cached.get("episodes") != list(probe_episodes):
            cached = {"episodes": list(probe_episodes), "rows": objective(folder, probe_episodes)}
            cache.write_text(json.dumps(cached, indent=1) + "\n")
        rows += [[folder.name, r["episode"], r["balanced episode"], *(f"{r[c]:.2f}" for c in columns)] for r in cached["rows"]]
    lines = [intro, "", *markdown_table(["run", "E", "balanced episode", *columns], rows)]
    (out / "expansion_objective.md").write_text("\n".join(lines) + "\n")
    return lines


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default=DEFAULT_OUT)
    parser.add_argument("--objective", action="store_true", help="score the expansion objective (expansion_objective.md)")
    parser.add_argument("--episodes", type=int, nargs="+", default=[5, 10, 15, 19], help="--objective's expansion episodes")
    args = parser.parse_args(argv)
    out = Path(args.out)
    if args.objective:
        print("\n".join(write_objective(out, tuple(args.episodes))))
        return
    from benchmarks.report import markdown_table

    intro = (
        "What each complete run's buffer holds, per window of training episodes (`python -m "
        "benchmarks.diagnostics.cartpole_expansion_visits`; the columns are the module docstring's). Episodes 5-19 are "
        "ActSafe's expansion phase; GREEDY and OPTIMISTIC exploit there, UNIFORM acts at random."
    )
    header = ["run", "window", "rewarded", "upright episodes", "upright steps", "longest balance (median, agent steps)",
              "intrinsic"]  # fmt: skip
    rows = []
    for algo in ACTSAFE_RUNS:
        for folder in complete_runs(out, algo):
            for row in visits(folder):
                counts = [f"{row['upright episodes']:.2f}", f"{row['upright steps']:.3f}", f"{row['longest balance']:.0f}"]
                intrinsic = "" if np.isnan(row["intrinsic"]) else f"{row['intrinsic']:.2f}"
                rows.append([folder.name, row["window"], row["rewarded"], *counts, intrinsic])
    lines = [intro, "", *markdown_table(header, rows)]
    (out / "expansion_visits.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
