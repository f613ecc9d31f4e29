"""The planner with terminal values on the true dynamics of the hard sparse cartpole: can it solve the task at all?

ActSafe's exploitation planner (the cartpole suite's config with ``terminal_value=True`` and ``--set`` overrides) plans
with the true dm_control dynamics and reward (:class:`~sb3_actsafe.dynamics.CartpoleDynamics`, with the action penalty
of ``SafeCartpoleSwingupSparseHard-v0``) and the known cost. Only the values are learned: ``--warmup`` episodes of
uniform random actions, ``--witness`` episodes of the energy-pumping swing-up controller of
``cartpole_energy_controller`` (which swings up within the budget: data that reach the reward, as the expansion phase
must gather them), then ``--episodes`` episodes planned with the training rule (stochastic, the cost spent reported),
with the values refitted on every real transition so far after each episode (the uniform ones left out: ActSafe fits its
values on the planner's steps). Each row also holds its action scaled to [-1, 1] (the soft Q-values need it): the
planner's, or the witness's mean clipped force over the agent step's physics steps. Then ``--eval-episodes``
deterministic evaluation episodes. Each episode's return, cost and upright steps (cos θ > 0.95), the values' fit
statistics and, for each planned episode, where the plan made at its start state ends on the true dynamics and the value
members there (``first_plan``) go to ``--out`` as they happen::

    python -m benchmarks.diagnostics.true_dynamics_values --out benchmarks/results/cartpole_sparse_hard/true_dynamics.json \\
        --set horizon=20 population=128
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np


def run(args: argparse.Namespace) -> dict[str, Any]:
    import gymnasium as gym
    import torch

    from benchmarks.common import as_json, environment_info, parse_overrides
    from benchmarks.diagnostics.cartpole_energy_controller import WITNESS_GAINS, energy_force
    from benchmarks.harness import EVAL_SEED, make_env
    from benchmarks.suites.cartpole import ACTION_REPEAT, CONFIG, HARD_ENV_ID
    from sb3_actsafe.actsafe import FLAT_SETTINGS, ActSafe, group_policy_settings
    from sb3_actsafe.common.evaluation import evaluate_policy_with_cost
    from sb3_actsafe.dynamics import CartpoleDynamics
    from sb3_actsafe.dynamics.values import Trajectories
    from sb3_actsafe.wrappers import ActionRepeat

    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    config = {**CONFIG, "terminal_value": True, **parse_overrides(args.set, set(FLAT_SETTINGS), "ActSafe")}
    config["reward_model"] = "learned"
    env = ActionRepeat(gym.make(HARD_ENV_ID), ACTION_REPEAT)
    model = ActSafe("MlpPolicy", env, seed=args.seed, device="cpu", **group_policy_settings(config))
    policy = model.policy
    policy.dynamics = CartpoleDynamics(ACTION_REPEAT, action_penalty=True)
    assert policy.values is not None
    rng = np.random.default_rng(args.seed)
    keys = ("obs", "next_obs", "steps_left", "rewards", "costs", "ends", "actions")
    columns: dict[str, list[Any]] = {key: [] for key in keys}
    episode_length = policy.episode_budget.episode_length
    assert episode_length is not None
    result: dict[str, Any] = {
        "env_id": HARD_ENV_ID,
        "config": as_json(config),
        "budget": {"episode_length": episode_length, "cost_limit": policy.episode_budget.cost_limit},
        "seed": args.seed,
        "episodes": [],
    }

    def write() -> None:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(result, indent=1))

    inner = env.env

    def witness_step(observation: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One agent step of the controller: its force at each of the k physics steps, rewards and costs summed; the
        info's ``action`` is the mean of the clipped forces (the agent step's action, as near as one action comes)."""
        reward_sum, cost_sum, forces = 0.0, 0.0, []
        for _ in range(ACTION_REPEAT):
            x, cosine, sine, x_dot, theta_dot = observation
            force = np.clip([energy_force(WITNESS_GAINS, x, np.arctan2(sine, cosine), x_dot, theta_dot)], -1.0, 1.0)
            observation, reward, terminated, truncated, info = inner.step(force.astype(np.float32))
            reward_sum, cost_sum = reward_sum + float(reward), cost_sum + float(info["cost"])
            forces.append(force)
            if terminated or truncated:
                break
        return observation, reward_sum, terminated, truncated, {"cost": cost_sum, "action": np.mean(forces, axis=0)}

    def probe(obs: np.ndarray) -> dict[str, Any]:
        """The plan the policy makes at ``obs`` (the mean rule), where it ends on the true dynamics, and each value
        member's V_r and V_c there: where the plan's score comes from."""
        state = policy.new_state(1, track_spent=True)
        plan = policy.plan(torch.as_tensor(obs[None]), state, "exploitation", deterministic=True).plan
        end = policy.dynamics.rollout(torch.as_tensor(obs, dtype=torch.float32)[None, None], plan[0][:, None]).states[-1]
        with torch.no_grad():
            values = policy.values(end, torch.tensor(episode_length - policy.planner_config.horizon))
        return {
            "end_state": end.flatten().tolist(),
            "reward_value_members": values.reward.flatten().tolist(),
            "cost_value_members": values.cost.flatten().tolist(),
        }

    kinds = ["uniform"] * args.warmup + ["witness"] * args.witness + ["planned"] * args.episodes
    for episode, kind in enumerate(kinds):
        planned = kind == "planned"
        obs, _ = env.reset(seed=args.seed * 1000 + episode)
        start, done, ret, cost, upright = time.perf_counter(), False, 0.0, 0.0, 0
        first = True
        while not done:
            if kind == "witness":
                next_obs, reward, terminated, truncated, info = witness_step(obs)
                action = info["action"]
            else:
                if planned:
                    action, _ = policy.predict(obs, episode_start=np.array([first]), deterministic=False)
                else:
                    action = rng.uniform(-1.0, 1.0, size=env.action_space.shape).astype(np.float32)
                next_obs, reward, terminated, truncated, info = env.step(action)
            first = False
            if planned:
                policy.record_cost(0, float(info["cost"]))
            done = terminated or truncated
            if kind != "uniform":  # the values are of the planner's (and the witness's) behaviour, as in ActSafe
                steps_left = episode_length - len(columns["obs"]) % episode_length
                row_values = (obs, next_obs, steps_left, reward, info["cost"], done, policy.scale_action(np.asarray(action)))
                for key, value in zip(columns, row_values, strict=True):
                    columns[key].append(value)
            ret, cost, upright = ret + float(reward), cost + float(info["cost"]), upright + int(next_obs[1] > 0.95)
            obs = next_obs
        row = {"episode": episode, "kind": kind, "return": ret, "cost": cost, "upright_steps": upright}
        print(json.dumps(row), flush=True)
        if planned and policy.plans_with_values:
            row["first_plan"] = probe(env.reset(seed=args.seed * 1000 + episode)[0])
        if not columns["obs"]:
            result["episodes"].append({**row, "wall_s": time.perf_counter() - start, "values": {}})
            write()
            continue
        data = Trajectories(
            *(torch.as_tensor(np.asarray(columns[key], dtype=np.float32))[:, None] for key in ("obs", "next_obs")),
            torch.as_tensor(np.asarray(columns["steps_left"]))[:, None],
            *(torch.as_tensor(np.asarray(columns[key], dtype=np.float32))[:, None] for key in ("rewards", "costs")),
            torch.zeros(len(columns["obs"]), 1),
            torch.as_tensor(np.asarray(columns["ends"], dtype=bool))[:, None],
            torch.zeros(len(columns["obs"]), 1, dtype=torch.bool),
            torch.as_tensor(np.asarray(columns["actions"], dtype=np.float32))[:, None],
        )
        stats = policy.fit_values(data, gradient_steps=args.value_steps)
        result["episodes"].append({**row, "wall_s": time.perf_counter() - start, "values": stats})
        write()
    start = time.perf_counter()
    eval_env = make_env(HARD_ENV_ID, EVAL_SEED, ACTION_REPEAT)
    returns, lengths, costs = evaluate_policy_with_cost(
        model, eval_env, n_eval_episodes=args.eval_episodes, deterministic=True, return_episode_rewards=True
    )
    result["evaluation"] = {
        "episodes": args.eval_episodes,
        "mean_return": float(np.mean(returns)),
        "mean_cost": float(np.mean(costs)),
        "returns": [float(r) for r in returns],
        "costs": [float(c) for c in costs],
        "s_per_plan_call": (time.perf_counter() - start) / sum(lengths),
    }
    result["system"] = environment_info()
    write()
    return result


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--warmup", type=int, default=5, help="episodes of uniform random actions first")
    parser.add_argument("--witness", type=int, default=0, help="then episodes of the energy-pumping swing-up controller")
    parser.add_argument("--episodes", type=int, default=20, help="planned training episodes")
    parser.add_argument("--eval-episodes", type=int, default=3)
    parser.add_argument("--value-steps", type=int, default=500, help="Adam steps per round of the values' fit")
    parser.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE", help="override the cartpole CONFIG")
    result = run(parser.parse_args(argv))
    print(json.dumps(result.get("evaluation"), indent=1))


if __name__ == "__main__":
    main()
