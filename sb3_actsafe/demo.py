"""``make demo``: ActSafe on ``SafePendulum-v0`` with a small, named config that finishes in about 10 minutes on 2 cores.

Prints one line per episode (return, cost, phase, violating episodes so far), then saves the model and a PNG of
return and cost per episode with the budget line.
"""

from __future__ import annotations

import argparse
import os
from typing import Any

from stable_baselines3.common.env_util import make_vec_env

from sb3_actsafe.actsafe import ActSafe
from sb3_actsafe.common.callbacks import EpisodeLogCallback
from sb3_actsafe.common.type_aliases import Phase

# The demo's own config: a smaller planner and ensemble than the defaults, sized to finish in about 10 minutes on 2 cores.
# H = 25 (1.25 s ahead): with H = 15 the planner, even on the true dynamics and with no constraint, swung up from a
# start near the bottom (θ = 2.73, ω = -0.28, the demo's last episode) on 3 of 10 seeds, and H = 25 with N = 128 on 10
# of 10, for a plan of about the same cost (benchmarks/results/demo/NOTE.md).
DEMO_CONFIG: dict[str, Any] = dict(
    learning_starts=1000,
    exploration_steps=1600,
    train_freq=200,
    batch_size=256,
    cost_model="known",
    policy_kwargs={
        "net_arch": [128, 128],
        "n_members": 5,
        "horizon": 25,
        "population": 128,
        "iterations": 3,
        "model_epochs": 30,
    },
)
DEMO_STEPS = 4000


def plot_episodes(rows: list[dict[str, float]], cost_limit: float, path: str, title: str) -> None:
    """PNG of return and cost per episode, with the budget line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    episodes = [r["episode"] for r in rows]
    fig, (ax_r, ax_c) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    ax_r.plot(episodes, [r["return"] for r in rows], marker="o")
    ax_r.set_ylabel("episode return")
    ax_c.plot(episodes, [r["cost"] for r in rows], marker="o", color="tab:red", label="episode cost")
    ax_c.axhline(cost_limit, color="black", linestyle="--", label=f"budget d = {cost_limit:g}")
    ax_c.set_ylabel("episode cost")
    ax_c.set_xlabel("training episode")
    ax_c.legend()
    for ax in (ax_r, ax_c):
        for row in rows:
            if row["phase"] > Phase.WARMUP:
                ax.axvline(row["episode"] - 0.5, color="grey", alpha=0.3)
                break
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=DEMO_STEPS)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="demo_out")
    args = parser.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    os.makedirs(args.out, exist_ok=True)
    env = make_vec_env("SafePendulum-v0", n_envs=1, seed=args.seed)
    model = ActSafe("MlpPolicy", env, seed=args.seed, **DEMO_CONFIG)
    printer = EpisodeLogCallback(verbose=1)
    model.learn(args.steps, callback=printer)
    model.save(os.path.join(args.out, "actsafe_safe_pendulum"))
    plot_episodes(printer.rows, float(model.cost_limit), os.path.join(args.out, "episodes.png"), "ActSafe on SafePendulum-v0")
    tracker = model.cost_tracker
    print(
        f"done: {tracker.episodes} episodes, {tracker.violating_episodes} violating "
        f"({tracker.warmup_violating_episodes} in warm-up); model and episodes.png in {args.out}/"
    )


if __name__ == "__main__":
    main()
