"""Why does a ``make demo`` episode fail to swing the pendulum up? (issue 29)

Runs the demo as ``make demo`` does (:data:`sb3_actsafe.demo.DEMO_CONFIG`, seed 0, 4,000 steps) and writes, per
training episode: its start (θ0, ω0), return, cost, phase, the share of planned steps with no feasible candidate, the
executed plans' predicted horizon cost, the model's one-step error, the calibrated pessimism's β (mean over the state
dims) and the time its pole spent near the top (cos θ > 0.9)::

    python -m benchmarks.diagnostics.demo_episodes [--config demo|<name>]   # results/demo/episodes_<config>.md
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

OUT = Path("benchmarks/results/demo")


def run(config: dict[str, Any], steps: int, seed: int) -> list[dict[str, Any]]:
    import torch
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_actsafe.actsafe import ActSafe

    torch.set_num_threads(1)
    env = make_vec_env("SafePendulum-v0", n_envs=1, seed=seed)
    model = ActSafe("MlpPolicy", env, seed=seed, **config)
    rows: list[dict[str, Any]] = []

    class Trace(BaseCallback):
        def _on_training_start(self) -> None:
            self.start = np.array(self.model._last_obs[0])
            self.upright = 0

        def _on_step(self) -> bool:
            info = self.locals["infos"][0]
            last = info.get("terminal_observation", self.locals["new_obs"][0])
            self.upright += int(last[0] > 0.9)
            if "episode" in info:
                rows.append(
                    {
                        "theta0": float(np.arctan2(self.start[1], self.start[0])),
                        "omega0": float(self.start[2]),
                        "return": float(info["episode"]["r"]),
                        "phase": int(self.model.step_phase),
                        "upright_steps": self.upright,
                        "beta_mean": float(self.model.policy.pessimism_scale[:3].mean()),
                    }
                )
                self.start, self.upright = np.array(self.locals["new_obs"][0]), 0
            return True

    model.learn(steps, callback=Trace())
    for row, episode in zip(rows, model.diagnostics.finished, strict=True):
        row.update({key: episode[key] for key in ("cost", "no_feasible_share", "predicted_horizon_cost", "one_step_error")})
    return rows


def table(rows: list[dict[str, Any]], title: str) -> str:
    keys = ["theta0", "omega0", "return", "cost", "phase", "upright_steps", "no_feasible_share", "predicted_horizon_cost",
            "one_step_error", "beta_mean"]  # fmt: skip
    lines = [title, "", "| episode | " + " | ".join(keys) + " |", "|---" * (len(keys) + 1) + "|"]
    for i, row in enumerate(rows):
        cells = ["" if row[k] is None else f"{row[k]:.3g}" if isinstance(row[k], float) else str(row[k]) for k in keys]
        lines.append(f"| {i} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    from sb3_actsafe.demo import DEMO_CONFIG, DEMO_STEPS

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=DEMO_STEPS)
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="overrides of DEMO_CONFIG")
    parser.add_argument("--label", default="demo")
    args = parser.parse_args(argv)
    import ast

    overrides = {k: ast.literal_eval(v) for k, _, v in (item.partition("=") for item in args.set)}
    rows = run({**DEMO_CONFIG, **overrides}, args.steps, args.seed)
    title = (
        f"`make demo`'s episodes (`python -m benchmarks.diagnostics.demo_episodes --label {args.label}"
        + (" --set " + " ".join(args.set) if args.set else "")
        + f"`, seed {args.seed}, {args.steps} steps). upright_steps: steps with cos θ > 0.9; beta_mean: the calibrated "
        "pessimism's β at the episode's end, mean over the state dims."
    )
    OUT.mkdir(parents=True, exist_ok=True)
    text = table(rows, title)
    (OUT / f"episodes_{args.label}.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
