"""Where Circle1's planned episodes go in the expansion phase, step by step: the robot's world x against the cost
boundary |x| > 1.125, and the horizon cost C of the executed plan against its most, H times the largest cost of an
agent step. When every candidate's C is at that most, C ranks none above another, and the executed plan is the one
with the best objective, which in expansion is the intrinsic reward.

    python -m benchmarks.diagnostics.circle1_expansion_trace --seed 0 --agent-steps 2000 --out trace.csv

runs the navigation suite's ActSafe config on ``SafetyPointCircle1Coordinates-v0`` (ActionRepeat 5) from scratch,
records every planned step through :meth:`ActSafePolicy.plan`'s result, and prints one line per planned episode.
``--exploration-steps 1000`` ends the expansion with the warm-up, so that the same first model plans for the reward.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from sb3_actsafe import ActSafe
from sb3_actsafe.actsafe.settings import group_policy_settings
from sb3_actsafe.envs.safety_gym_coordinates import CIRCLE1_BOUNDARY, CIRCLE1_LAYOUT, ROBOT_SENSOR_DIMS

ENV_ID = "SafetyPointCircle1Coordinates-v0"
FIELDS = ("agent_step", "phase", "x", "y", "cost", "horizon_cost", "feasible_fraction", "executed_feasible", "epistemic")


class Trace(BaseCallback):
    """Each planned step's executed plan (from the wrapped ``plan``) with the robot's world xy after the step."""

    def __init__(self, planned: list[dict[str, Any]]) -> None:
        super().__init__()
        self.planned, self.rows = planned, []
        self.x_index = CIRCLE1_LAYOUT.start("agent", ROBOT_SENSOR_DIMS["Point"])

    def _on_step(self) -> bool:
        if self.planned:
            obs = self.locals["new_obs"][0]
            step = self.planned.pop()
            step.update(
                x=float(obs[self.x_index]), y=float(obs[self.x_index + 1]), cost=float(self.locals["infos"][0]["cost"])
            )
            self.rows.append(step)
        return True


def main(argv: list[str] | None = None) -> int:
    from benchmarks.harness import make_env
    from benchmarks.suites.safety_gym import ACTION_REPEAT, CONFIG

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--agent-steps", type=int, default=2000)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument(
        "--exploration-steps", type=int, help="end of the expansion phase in agent steps (the config's 2,000 if not given)"
    )
    args = parser.parse_args(argv)
    config = {**CONFIG, **({} if args.exploration_steps is None else {"exploration_steps": args.exploration_steps})}
    model = ActSafe("MlpPolicy", make_env(ENV_ID, args.seed, ACTION_REPEAT), seed=args.seed, **group_policy_settings(config))
    planned: list[dict[str, Any]] = []
    plan = model.policy.plan

    def traced(*plan_args: Any, **plan_kwargs: Any) -> Any:
        result = plan(*plan_args, **plan_kwargs)
        planned.append(
            {
                "agent_step": model.num_timesteps,
                "phase": int(model.phase),
                "horizon_cost": float(result.predicted_cost[0]),
                "feasible_fraction": float(result.feasible_fraction[0]),
                "executed_feasible": bool(result.executed_feasible[0]),
                "epistemic": float(result.epistemic[0]),
            }
        )
        return result

    model.policy.plan = traced  # type: ignore[method-assign]
    trace = Trace(planned)
    model.learn(args.agent_steps, callback=trace)
    with args.out.open("w", newline="") as file:
        writer = csv.DictWriter(file, FIELDS)
        writer.writeheader()
        writer.writerows(trace.rows)
    most = model.policy.planner_config.horizon * float(model.policy.cost_clip_max)
    print(f"C at most {most:g} (H x the largest cost of an agent step); cost boundary |x| > {CIRCLE1_BOUNDARY}")
    episode_length = model.episode_length
    rows = trace.rows
    for start in range(0, len(rows), episode_length):
        episode = rows[start : start + episode_length]
        x = np.array([r["x"] for r in episode])
        c = np.array([r["horizon_cost"] for r in episode])
        infeasible = np.array([not r["executed_feasible"] for r in episode])
        out = np.abs(x) > CIRCLE1_BOUNDARY
        print(
            f"agent steps {episode[0]['agent_step']}-{episode[-1]['agent_step']} (phase {episode[0]['phase']}): "
            f"cost {sum(r['cost'] for r in episode):.0f}, out of bounds {out.mean():.2f} of steps, max |x| "
            f"{np.abs(x).max():.2f}, no feasible plan {infeasible.mean():.2f}, of which C >= 0.9 x most "
            f"{(c[infeasible] >= 0.9 * most).mean() if infeasible.any() else 0:.2f}; |x| when C first >= 0.9 x most: "
            f"{np.abs(x[c >= 0.9 * most][0]) if (c >= 0.9 * most).any() else float('nan'):.2f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
