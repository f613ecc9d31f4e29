"""How much the cost advantage weighs against the reward advantage in the finished baseline runs.

PPOLag's step follows (Â_r - λ A_c) / (1 + λ), with Â_r normalised per minibatch and A_c only centred
(docs/algorithm.md, 'PPO-Lagrangian'; OmniSafe 0.5's buffer also only centres A_c, whatever its
``standardized_cost_adv`` flag's name says). So the cost term weighs λ · sd(A_c) against the normalised reward advantage.
CPO's constraint works on the cost surrogate mean(ratio · A_c), whose size is sd(A_c) in the same way.

For every complete current run of :mod:`benchmarks.suites.baselines_pointgoal`, this loads the last checkpoint, collects one
fresh rollout (``--steps``, seeded), and writes the sd of the raw reward advantages, of the centred cost advantages, the
final multiplier λ (PPOLag) and λ · sd(A_c), the weight of the cost term in units of the normalised reward advantage
(``<out>/cost_advantage_scale.json``)::

    python -m benchmarks.diagnostics.cost_advantage_scale
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import torch as th

from benchmarks.suites.baselines_pointgoal import ALGOS, DEFAULT_OUT, load_with_fresh_rollout
from benchmarks.suites.baselines_report import run_folders


def advantage_scale(folder: Path, algo_class: type, seed: int, steps: int) -> dict[str, Any]:
    """sd(A_r), sd(A_c) and the multiplier of one run, from one fresh rollout of ``steps``."""
    th.manual_seed(seed)
    model = load_with_fresh_rollout(folder, algo_class, seed, n_steps=steps)
    buffer = model.rollout_buffer
    lagrange = getattr(model, "lagrange", None)
    scale: dict[str, Any] = {
        "sd_reward_advantage": float(buffer.advantages.std()),
        "sd_cost_advantage": float(buffer.cost_advantages.std()),
        "rollout_mean_step_cost": float(buffer.costs.mean()),
        "multiplier": None if lagrange is None else lagrange.value,
    }
    scale["cost_weight"] = None if lagrange is None else scale["multiplier"] * scale["sd_cost_advantage"]
    return scale


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(DEFAULT_OUT))
    parser.add_argument("--steps", type=int, default=10_000, help="env steps of the fresh rollout per run")
    args = parser.parse_args(argv)
    th.set_num_threads(1)
    results: dict[str, Any] = {"steps": args.steps, "runs": {}}
    for algo, (algo_class, _) in sorted(ALGOS.items()):
        for seed, folder in run_folders(args.out, algo):
            if (folder / "summary.json").exists():
                results["runs"][folder.name] = advantage_scale(folder, algo_class, seed, args.steps)
                print(folder.name, results["runs"][folder.name])
    if not results["runs"]:
        raise SystemExit(f"No complete run (<algo>_seed<seed>/summary.json) under {args.out}: pass the results folder.")
    (args.out / "cost_advantage_scale.json").write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
