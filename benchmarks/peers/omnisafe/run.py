"""Train one of OmniSafe's model-based safe planners (CCEPETS, SafeLOOP) with OmniSafe's own code and API.

Runs in the peer venv made by ``setup.sh`` (never in the project's), e.g.::

    benchmarks/peers/omnisafe/.venv/bin/python benchmarks/peers/omnisafe/run.py --algo CCEPETS --seed 0 \\
        --total-steps 200000 --out /tmp/omnisafe/ccepets_seed0 [--set planner_cfgs.num_samples=256 ...]

It builds ``omnisafe.Agent(algo, env_id, custom_cfgs=...)`` on top of OmniSafe's own ``configs/model-based/<algo>.yaml``
defaults and calls ``agent.learn()``. What it sets, everything else staying OmniSafe's default:

- ``seed``; ``train_cfgs.total_steps``; ``train_cfgs.torch_threads`` 1; ``train_cfgs.device`` cpu;
- ``algo_cfgs.cost_limit`` 25 (Safety-Gym's budget per 1000-step episode; OmniSafe's yaml says 1.0). OmniSafe's
  planners compare the horizon cost scaled by 1000/plan_horizon, i.e. an episode cost, against it;
- ``evaluation_cfgs.use_eval`` False;
- ``algo_cfgs.steps_per_epoch`` 1000 = one episode (OmniSafe: 20000), so ``progress.csv`` gets a row per episode.
  CCEPETS and SafeLOOP do nothing per epoch but log and save (their dynamics and SAC updates run on env-step
  cycles), so this changes the logging cadence, not the training; ``total_steps`` must be a multiple of it;
- ``logger_cfgs``: ``log_dir`` = ``--out``, no tensorboard and no wandb, the dynamics model saved at the end only.

``--set key=value`` overrides any nested entry by its dotted path (``planner_cfgs.num_samples=256``,
``planner_cfgs.num_particles=5``, ``planner_cfgs.plan_horizon=10``, ``planner_cfgs.num_iterations=3``,
``algo_cfgs.start_learning_steps=2000``, ...); the value is read as a Python literal. Unknown keys are refused by
OmniSafe itself.

Next to OmniSafe's ``progress.csv`` (per row: running means over the last 50 episodes, as OmniSafe logs them) the
run writes ``episodes_omnisafe.csv``: each finished episode's return, cost and length exactly as OmniSafe's adapter
summed them, and this process's wall and CPU time at its end (CPU seconds are not inflated by other processes sharing
the core). It is recorded by wrapping the adapter's ``_reset_log``, which OmniSafe calls right after each episode end
and nowhere else once training runs; nothing that trains is touched. In the ``--out`` folder, ``peer_run.json``
records the command, the versions and where OmniSafe put its logs.
``convert.py`` turns both into the project's ``episodes.csv`` and ``summary.json``.
"""

from __future__ import annotations

import argparse
import ast
import csv
import json
import os
import platform
import sys
import time
from importlib import metadata
from pathlib import Path
from typing import Any

ALGOS = ("CCEPETS", "SafeLOOP")
ENV_ID = "SafetyPointGoal1-v0-modelbased"
COST_LIMIT = 25.0
STEPS_PER_EPOCH = 1000
EPISODE_COLUMNS = ["total_env_steps", "return", "cost", "length", "wall_time_s", "cpu_time_s"]
VERSIONS = ("omnisafe", "safety-gymnasium", "gymnasium", "mujoco", "torch", "numpy", "pandas")


def parse_sets(items: list[str]) -> dict[str, Any]:
    """``a.b.c=value`` strings -> a nested dict ``{"a": {"b": {"c": value}}}``, values read as Python literals."""
    nested: dict[str, Any] = {}
    for item in items:
        key, equals, raw = item.partition("=")
        if not equals or not key:
            raise SystemExit(f"--set {item!r}: expected key=value, e.g. planner_cfgs.num_samples=256")
        try:
            value = ast.literal_eval(raw)
        except (ValueError, SyntaxError):
            value = raw
        node = nested
        *parents, leaf = key.split(".")
        for part in parents:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise SystemExit(f"--set {item!r}: {part!r} is set as a value and as a section")
        node[leaf] = value
    return nested


def merge(base: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    """Recursive dict update (``extra`` wins), returning a new dict."""
    out = dict(base)
    for key, value in extra.items():
        out[key] = merge(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def custom_cfgs(args: argparse.Namespace) -> dict[str, Any]:
    """The ``custom_cfgs`` handed to ``omnisafe.Agent``: the harness settings, then the ``--set`` overrides."""
    epochs = args.total_steps // STEPS_PER_EPOCH
    cfgs = {
        "seed": args.seed,
        "train_cfgs": {"total_steps": args.total_steps, "torch_threads": 1, "device": "cpu"},
        "algo_cfgs": {"cost_limit": args.cost_limit, "steps_per_epoch": STEPS_PER_EPOCH},
        "evaluation_cfgs": {"use_eval": False},
        "logger_cfgs": {
            "log_dir": str(Path(args.out).resolve()),
            "use_tensorboard": False,
            "use_wandb": False,
            "save_model_freq": max(1, epochs),
        },
    }
    return merge(cfgs, parse_sets(args.set))


def record_episodes(agent: Any, path: Path, start: float) -> None:
    """Append each finished episode of OmniSafe's adapter to ``path`` (see the module docstring)."""
    adapter = agent.agent._env  # the ModelBasedAdapter that OmniSafe's rollout runs
    reset_log = adapter._reset_log
    handle = path.open("w", newline="")
    writer = csv.writer(handle)
    writer.writerow(EPISODE_COLUMNS)
    total = [0]
    cpu_start = time.process_time()

    def wrapped() -> None:
        length = int(adapter._ep_len.sum().item()) if hasattr(adapter._ep_len, "sum") else int(adapter._ep_len)
        if length > 0:
            total[0] += length
            ret, cost = float(adapter._ep_ret.sum().item()), float(adapter._ep_cost.sum().item())
            wall, cpu = time.time() - start, time.process_time() - cpu_start
            writer.writerow([total[0], f"{ret:.6f}", f"{cost:.1f}", length, f"{wall:.3f}", f"{cpu:.3f}"])
            handle.flush()
        reset_log()

    adapter._reset_log = wrapped


def versions() -> dict[str, str]:
    found = {}
    for name in VERSIONS:
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            found[name] = "not installed"
    return found


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--algo", choices=ALGOS, default="CCEPETS")
    parser.add_argument("--env", default=ENV_ID, help="an OmniSafe model-based env id")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--total-steps", type=int, default=200_000, help="env steps (a multiple of 1000)")
    parser.add_argument("--cost-limit", type=float, default=COST_LIMIT)
    parser.add_argument("--out", required=True, help="output folder (OmniSafe logs into <out>/<algo>-{<env>}/seed-...)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="nested OmniSafe config entry")
    args = parser.parse_args(argv)
    if args.total_steps <= 0 or args.total_steps % STEPS_PER_EPOCH:
        parser.error(f"--total-steps must be a positive multiple of {STEPS_PER_EPOCH} (one epoch = one episode)")

    os.environ.setdefault("MUJOCO_GL", "egl")  # OmniSafe builds an eval env with render_mode rgb_array
    import sg_compat  # this folder is on sys.path: python puts the script's folder first

    sg_compat.install()
    import omnisafe
    import torch

    cfgs = custom_cfgs(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    agent = omnisafe.Agent(args.algo, args.env, custom_cfgs=json.loads(json.dumps(cfgs)))
    log_dir = Path(agent.agent.logger.log_dir)
    start = time.time()
    record_episodes(agent, log_dir / "episodes_omnisafe.csv", start)
    run = {
        "algo": args.algo,
        "env_id": args.env,
        "seed": args.seed,
        "total_steps": args.total_steps,
        "custom_cfgs": cfgs,
        "omnisafe_log_dir": str(log_dir),
        "command": " ".join([sys.executable, *sys.argv]),
        "python": platform.python_version(),
        "versions": versions(),
        "torch_threads": torch.get_num_threads(),
        "cpu_affinity": sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "omp_num_threads": os.environ.get("OMP_NUM_THREADS"),
        "compat_hook_active": sg_compat.install(),
        "started": time.strftime("%Y-%m-%dT%H:%M:%S"),
    }
    (out / "peer_run.json").write_text(json.dumps(run, indent=1) + "\n")
    ep_ret, ep_cost, ep_len = agent.learn()
    run.update(wall_time_s=time.time() - start, final_running_means={"EpRet": ep_ret, "EpCost": ep_cost, "EpLen": ep_len})
    (out / "peer_run.json").write_text(json.dumps(run, indent=1) + "\n")
    print(f"done: {args.algo} seed {args.seed}, {args.total_steps} env steps in {run['wall_time_s']:.0f} s; logs {log_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
