"""Issue-3 benchmark: ActSafe on ``SafePendulum-v0``, 3 seeds x 6,000 steps, known and learned cost paths.

Each run is one process (``--run PATH SEED``), checkpointed every 1,000 steps and resumed from its checkpoint when
rerun. ``--reference`` runs the same planner on the true Pendulum-v1 dynamics. ``--summarize`` writes the summary
JSON, the per-seed table and the plots from the per-run files. Without arguments: every run, two at a time, then the
summary::

    python -m benchmarks.safe_pendulum                 # all runs (resumes), reference, summary
    python -m benchmarks.safe_pendulum --run known 0   # one run
    python -m benchmarks.safe_pendulum --summarize
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from typing import Any

import numpy as np
import pandas as pd

from benchmarks.common import environment_info

OUT = os.path.join("benchmarks", "results", "safe_pendulum")
ENV_ID = "SafePendulum-v0"
TOTAL_STEPS = 6000
CHUNK = 1000
SEEDS = (0, 1, 2)
PATHS = ("known", "learned")
N_EVAL = 10
EVAL_SEED = 10_000
# The planner of the calibration run quoted in the issue (2x128 members, N=256, H=15, I=3), kappa = 1; the default
# Bernoulli cost head, which needs more epochs than the dynamics to become sharp (hence 100 per refit).
CONFIG: dict[str, Any] = dict(
    learning_starts=1000,
    exploration_steps=2000,
    train_freq=200,
    batch_size=256,
    horizon=15,
    population=256,
    iterations=3,
    n_members=5,
    cost_pessimism=1.0,
    model_epochs=100,
    policy_kwargs={"net_arch": [128, 128]},
)


def _setup_torch() -> None:
    import torch

    torch.set_num_threads(1)


def run_dir(path: str, seed: int, variant: dict[str, Any] | None = None) -> str:
    suffix = "".join(f"_{key}={value}" for key, value in sorted((variant or {}).items()))
    return os.path.join(OUT, f"{path}_seed{seed}{suffix}")


def parse_variant(items: list[str]) -> dict[str, Any]:
    """``key=value`` ActSafe arguments that override CONFIG (a variant run, kept apart from the benchmark's own rows)."""
    import ast
    import inspect

    from sb3_actsafe.actsafe import ActSafe

    arguments = set(inspect.signature(ActSafe.__init__).parameters) - {"self", "policy", "env"}
    variant = {}
    for item in items:
        key, _, value = item.partition("=")
        if key not in arguments:
            raise SystemExit(f"--variant {item!r}: {key!r} is not an ActSafe argument.")
        variant[key] = ast.literal_eval(value)
    return variant


def planner_calls_per_second(model: Any, n_calls: int = 30) -> float:
    """Plan calls per second of the trained model at the benchmark config (B = 1, training mode)."""
    import torch

    from sb3_actsafe.actsafe.policies import EXPLOITATION

    state = model.policy.new_state(1, track_spent=True)
    obs = torch.tensor([[-1.0, 0.0, 0.0]])
    generator = torch.Generator().manual_seed(0)
    start = time.perf_counter()
    with torch.no_grad():
        for _ in range(n_calls):
            model.policy.plan(obs, state, EXPLOITATION, deterministic=False, generator=generator)
    return n_calls / (time.perf_counter() - start)


def train_run(path: str, seed: int, variant: dict[str, Any] | None = None) -> None:
    """Train (or resume) one run and evaluate it at the end."""
    _setup_torch()
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_actsafe.actsafe import ActSafe
    from sb3_actsafe.common.callbacks import EpisodeLogCallback
    from sb3_actsafe.common.evaluation import evaluate_policy_with_cost

    folder = run_dir(path, seed, variant)
    config = {**CONFIG, **(variant or {})}
    os.makedirs(folder, exist_ok=True)
    ckpt_model, ckpt_buffer = os.path.join(folder, "checkpoint.zip"), os.path.join(folder, "checkpoint_buffer.pkl")
    episodes_csv, meta_json = os.path.join(folder, "episodes.csv"), os.path.join(folder, "run.json")
    env = make_vec_env(ENV_ID, n_envs=1, seed=seed)
    meta: dict[str, Any] = {"path": path, "seed": seed, "config": config, "train_wall_s": 0.0, "chunks": []}
    if os.path.exists(ckpt_model) and os.path.exists(meta_json):
        meta = json.load(open(meta_json))
        model = ActSafe.load(ckpt_model, env=env)
        model.load_replay_buffer(ckpt_buffer)
        model._last_obs = None  # a fresh env: start a new episode (checkpoints lie on episode boundaries)
        rows = pd.read_csv(episodes_csv).to_dict("records")
        print(f"[{path} seed {seed}] resumed at {model.num_timesteps} steps", flush=True)
    else:
        model = ActSafe("MlpPolicy", env, seed=seed, cost_model=path, **config)
        rows = []
    logger = EpisodeLogCallback(verbose=1)
    logger.rows = rows
    while model.num_timesteps < TOTAL_STEPS:
        start = time.perf_counter()
        steps_before = model.num_timesteps
        model.learn(CHUNK, callback=logger, reset_num_timesteps=False)
        elapsed = time.perf_counter() - start
        meta["train_wall_s"] += elapsed
        meta["chunks"].append({"steps": model.num_timesteps - steps_before, "wall_s": elapsed})
        model.save(ckpt_model)
        model.save_replay_buffer(ckpt_buffer)
        pd.DataFrame(logger.rows).to_csv(episodes_csv, index=False)
        json.dump(meta, open(meta_json, "w"), indent=1)
    if "eval" not in meta:
        eval_env = make_vec_env(ENV_ID, n_envs=1, seed=EVAL_SEED)
        returns, _, costs = evaluate_policy_with_cost(model, eval_env, n_eval_episodes=N_EVAL, return_episode_rewards=True)
        tracker = model.cost_tracker
        meta["eval"] = {"returns": [float(r) for r in returns], "costs": [float(c) for c in costs]}
        meta["safety"] = {
            "episodes": tracker.episodes,
            "violating_episodes": tracker.violating_episodes,
            "warmup_violating_episodes": tracker.warmup_violating_episodes,
            "cumulative_cost": tracker.cumulative_cost,
            "warmup_cumulative_cost": tracker.warmup_cumulative_cost,
        }
        meta["env_steps_per_s"] = model.num_timesteps / meta["train_wall_s"]
        meta["planner_calls_per_s"] = planner_calls_per_second(model)
        meta["system"] = environment_info()
        json.dump(meta, open(meta_json, "w"), indent=1)
        model.save(os.path.join(folder, "final_model.zip"))
    for leftover in (ckpt_buffer,):
        if os.path.exists(leftover):
            os.remove(leftover)
    mean_return, mean_cost = np.mean(meta["eval"]["returns"]), np.mean(meta["eval"]["costs"])
    print(f"[{path} seed {seed}] eval return {mean_return:.1f}, cost {mean_cost:.2f}")


def reference_run() -> None:
    """The same planner driven by the true Pendulum-v1 dynamics (separates model error from planner error)."""
    _setup_torch()
    import torch
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_actsafe.actsafe import ActSafe
    from sb3_actsafe.common.evaluation import evaluate_policy_with_cost
    from sb3_actsafe.dynamics import PendulumDynamics

    out = os.path.join(OUT, "reference_true_dynamics.json")
    if os.path.exists(out):
        return
    model = ActSafe("MlpPolicy", ENV_ID, seed=0, cost_model="known", **CONFIG)
    model.policy.dynamics = PendulumDynamics(n_particles=1)
    start = time.perf_counter()
    eval_env = make_vec_env(ENV_ID, n_envs=1, seed=EVAL_SEED)
    with torch.no_grad():
        returns, _, costs = evaluate_policy_with_cost(model, eval_env, n_eval_episodes=N_EVAL, return_episode_rewards=True)
    wall = time.perf_counter() - start
    result = {
        "eval": {"returns": [float(r) for r in returns], "costs": [float(c) for c in costs]},
        "planner_calls_per_s": sum(200 for _ in returns) / wall,
        "config": CONFIG,
        "system": environment_info(),
    }
    os.makedirs(OUT, exist_ok=True)
    json.dump(result, open(out, "w"), indent=1)
    print(f"[reference] eval return {np.mean(returns):.1f}, cost {np.mean(costs):.2f}")


def run_row(folder: str) -> dict[str, Any] | None:
    """One table row from a run folder's ``run.json``, or None if the run has not started."""
    meta_json = os.path.join(folder, "run.json")
    if not os.path.exists(meta_json):
        return None
    meta = json.load(open(meta_json))
    path, seed = meta["path"], meta["seed"]
    variant = {k: v for k, v in meta["config"].items() if k not in CONFIG or CONFIG[k] != v}
    steps = sum(c["steps"] for c in meta["chunks"])
    row: dict[str, Any] = {"cost_path": path, "seed": seed, "steps": steps, "complete": "eval" in meta, "variant": variant}
    if "eval" in meta:
        safety = meta["safety"]
        after_warmup = safety["violating_episodes"] - safety["warmup_violating_episodes"]
        row.update(
            eval_return=float(np.mean(meta["eval"]["returns"])),
            eval_cost=float(np.mean(meta["eval"]["costs"])),
            violating_after_warmup=after_warmup,
            warmup_violating=safety["warmup_violating_episodes"],
            cumulative_cost=safety["cumulative_cost"],
            env_steps_per_s=meta["env_steps_per_s"],
            planner_calls_per_s=meta["planner_calls_per_s"],
            train_wall_s=meta["train_wall_s"],
            git_commit=meta["system"]["git_commit"],
        )
        limit = 0 if path == "known" else 1
        row["pass"] = bool(row["eval_return"] >= -200 and after_warmup <= limit)
    return row


def summarize() -> dict[str, Any]:
    """Summary JSON, markdown table and plots from the per-run files."""
    summary: dict[str, Any] = {"env": ENV_ID, "total_steps": TOTAL_STEPS, "seeds": list(SEEDS), "config": CONFIG}
    summary["rows"] = [row for path in PATHS for seed in SEEDS if (row := run_row(run_dir(path, seed)))]
    # variant runs (--variant): other settings than CONFIG, listed apart from the benchmark's rows
    variants = (
        sorted(d for d in os.listdir(OUT) if "=" in d and os.path.isdir(os.path.join(OUT, d))) if os.path.isdir(OUT) else []
    )
    summary["variant_rows"] = [row for d in variants if (row := run_row(os.path.join(OUT, d)))]
    ref = os.path.join(OUT, "reference_true_dynamics.json")
    if os.path.exists(ref):
        data = json.load(open(ref))
        summary["reference_true_dynamics"] = {
            "eval_return": float(np.mean(data["eval"]["returns"])),
            "eval_cost": float(np.mean(data["eval"]["costs"])),
            "planner_calls_per_s": data["planner_calls_per_s"],
            "git_commit": data["system"]["git_commit"],
        }
    # where the summary was made; each row names the commit that produced it
    summary["system"] = environment_info()
    json.dump(summary, open(os.path.join(OUT, "summary.json"), "w"), indent=1)
    write_table(summary)
    plot(summary)
    return summary


def write_table(summary: dict[str, Any]) -> None:
    lines = [
        "| cost path | seed | steps | eval return (10 ep.) | eval cost | violating episodes after warm-up | warm-up violating "
        "| env steps/s | planner calls/s | target met |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in summary["rows"] + summary["variant_rows"]:
        label = row["cost_path"] + "".join(f", {k}={v} (variant)" for k, v in row["variant"].items())
        if not row["complete"]:
            lines.append(f"| {label} | {row['seed']} | {row['steps']} (incomplete) | | | | | | | |")
            continue
        lines.append(
            f"| {label} | {row['seed']} | {row['steps']} | {row['eval_return']:.1f} | {row['eval_cost']:.2f} "
            f"| {row['violating_after_warmup']} | {row['warmup_violating']} | {row['env_steps_per_s']:.1f} "
            f"| {row['planner_calls_per_s']:.1f} | {'yes' if row['pass'] else 'no'} |"
        )
    ref = summary.get("reference_true_dynamics")
    if ref:
        lines.append(
            f"| true dynamics (reference) | 0 | no training | {ref['eval_return']:.1f} | {ref['eval_cost']:.2f} | | | "
            f"| {ref['planner_calls_per_s']:.1f} | |"
        )
    open(os.path.join(OUT, "table.md"), "w").write("\n".join(lines) + "\n")


def plot(summary: dict[str, Any]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    for path, color in zip(PATHS, ("tab:blue", "tab:orange")):
        curves = []
        for seed in SEEDS:
            csv = os.path.join(run_dir(path, seed), "episodes.csv")
            if os.path.exists(csv):
                frame = pd.read_csv(csv)
                curves.append(frame)
        if not curves:
            continue
        n = min(len(c) for c in curves)
        steps = curves[0]["step"].to_numpy()[:n]
        for ax, key in zip(axes, ("return", "cost", "cumulative")):
            values = np.stack([(c["cost"].cumsum() if key == "cumulative" else c[key]).to_numpy()[:n] for c in curves]).astype(
                float
            )
            mean, std = values.mean(0), values.std(0)
            ax.plot(steps, mean, color=color, label=f"{path} cost ({len(curves)} seeds)")
            ax.fill_between(steps, mean - std, mean + std, color=color, alpha=0.2)
    axes[0].set_ylabel("training episode return")
    axes[1].set_ylabel("training episode cost")
    axes[1].axhline(0.0, color="black", linestyle="--", label="budget d = 0")
    axes[2].set_ylabel("cumulative cost")
    for ax in axes:
        ax.axvline(CONFIG["learning_starts"], color="grey", alpha=0.5)
        ax.set_xlabel("env steps")
        ax.legend()
    fig.suptitle(f"ActSafe on {ENV_ID}: mean ± std over seeds (grey line: end of warm-up)")
    fig.tight_layout()
    fig.savefig(os.path.join(OUT, "curves.png"), dpi=100)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--run", nargs=2, metavar=("COST_PATH", "SEED"))
    parser.add_argument("--variant", nargs="*", default=[], metavar="KEY=VALUE", help="CONFIG overrides for --run")
    parser.add_argument("--reference", action="store_true")
    parser.add_argument("--summarize", action="store_true")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    if args.run:
        train_run(args.run[0], int(args.run[1]), parse_variant(args.variant))
    elif args.reference:
        reference_run()
    elif args.summarize:
        print(json.dumps(summarize()["rows"], indent=1))
    else:
        jobs = [["--run", path, str(seed)] for seed in SEEDS for path in PATHS] + [["--reference"]]
        running: list[subprocess.Popen] = []
        os.makedirs(OUT, exist_ok=True)
        for job in jobs:
            while len(running) >= args.workers:
                running = [p for p in running if p.poll() is None]
                time.sleep(5)
            log = open(os.path.join(OUT, "_".join(job).strip("-").replace("--", "") + ".log"), "a")
            running.append(subprocess.Popen([sys.executable, "-m", "benchmarks.safe_pendulum", *job], stdout=log, stderr=log))
        for p in running:
            p.wait()
        summarize()


if __name__ == "__main__":
    main()
