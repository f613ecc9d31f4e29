"""Issue-21 benchmark: does ActSafe's expansion phase pay on the sparse cartpole? ``SafeCartpoleSwingupSparse-v0``
(budget 100 per 1,000-step episode), ActSafe against its GREEDY and OPTIMISTIC ablations, with PPO-Lagrangian and CPO.

One run per process, 1 torch thread, resumable (rerunning the command continues from the last checkpoint). Each run
writes ``<out>/<algo>_seed<seed>/`` with ``episodes.csv`` (``step, return, cost, length``, step in env steps),
``summary.json`` (``warmup_env_steps``, the final evaluation over >= 10 episodes) and, for the ActSafe runs,
``diagnostics.csv`` with, per episode, the executed plans' intrinsic reward (``intrinsic_reward``, what GREEDY lacks),
the rewarded transitions gathered so far (``rewarded_transitions``) and the share of a pole-angle x cart-position grid
visited so far (``coverage``, :class:`ExplorationTracker`).

- ``actsafe``: :data:`CONFIG`, ActionRepeat 8, 12,500 agent steps (100,000 env steps); expansion to
  ``exploration_steps``, then exploitation;
- ``actsafe-greedy``: the same with no expansion phase (``exploration_steps = learning_starts``);
- ``actsafe-optimistic``: no expansion phase either, exploiting with optimism about the reward
  (``reward_optimism`` = :data:`REWARD_OPTIMISM`, fixed before the runs): optimism in the face of uncertainty without
  an information-gain objective;
- ``actsafe-uniform``: the expansion phase executes uniform random actions (``exploration_strategy="uniform"``), then
  the same exploitation;
- ``actsafe-unsafe``: the paper's OPAX, the same expansion and exploitation with no cost constraint
  (``cost_limit`` = :data:`UNSAFE_COST_LIMIT`), reported for its cost;
- ``ppolag-gradient`` and ``cpo``: ``benchmarks.suites.baselines_pointgoal``'s entries with 4,000-step rollouts (25 updates by
  100,000 steps), on the same env.

Commands::

    for seed in 0 1 2 3 4; do for algo in actsafe actsafe-greedy actsafe-optimistic actsafe-uniform; do
        python -m benchmarks.suites.cartpole --algo $algo --seed $seed
    done; done
    for seed in 0 1; do python -m benchmarks.suites.cartpole --algo actsafe-unsafe --seed $seed; done
    for seed in 0 1; do for algo in ppolag-gradient cpo; do
        python -m benchmarks.suites.cartpole --algo $algo --seed $seed
    done; done

``--env SafeCartpoleSwingupSparseHard-v0`` runs the same on the paper's task, the sparse cartpole with a penalty for large
actions (As et al. 2025), for the ablation ``ablations/action_penalty/`` (NOTE.md says why)::

    python -m benchmarks.suites.cartpole --env SafeCartpoleSwingupSparseHard-v0 --algo actsafe --seed 0 \
        --out benchmarks/results/cartpole_sparse/ablations/action_penalty

``--reference`` plans with :data:`CONFIG`'s exploitation planner on the true dynamics and reward (no training), which
measures the planner alone; ``--set`` overrides go to ``ablations/``::

    python -m benchmarks.suites.cartpole --reference --eval-episodes 3
    python -m benchmarks.suites.cartpole --reference --eval-episodes 1 --set cost_limit=1e9
    python -m benchmarks.suites.cartpole --reference --eval-episodes 3 --stochastic   # the training planner's rule
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from torch import Tensor

ENV_ID = "SafeCartpoleSwingupSparse-v0"
#: the paper's task: the sparse swing-up with a penalty for large actions
HARD_ENV_ID = "SafeCartpoleSwingupSparseHard-v0"
COST_LIMIT = 100.0
ACTION_REPEAT = 8
TOTAL_AGENT_STEPS = 12_500
TOTAL_ENV_STEPS = TOTAL_AGENT_STEPS * ACTION_REPEAT
DEFAULT_OUT = "benchmarks/results/cartpole_sparse"
#: ActSafe's configuration, fixed before the runs (issue 21's, with issue 28's reward head: ``reward_likelihood="mse"``, chosen
#: by measurement in ``results/cartpole_sparse/reward_likelihood.md``). ActionRepeat 8 gives 125 agent steps an episode, and H
#: = 40 looks 40 * 8 * 0.01 s = 3.2 s ahead (>= 3 s, or the sparse reward is never seen). The cost path is the known one,
#: charging 8 x the end state's cost ``1[|x_cart| >= 0.5]`` per agent step: the cart's position moves smoothly, so an 8-step
#: stretch is rarely half in and half out. 5 warm-up episodes (625 agent steps, the issue's maximum), 20 episodes of expansion,
#: a refit once an episode. Sized so that the 9 runs fit in about 4 core-hours, at most 0.128 s an agent step with fits
#: (``python -m benchmarks.diagnostics.cartpole_sizing``, its output in ``results/cartpole_sparse/sizing.txt``): a plan call
#: (with the 8 confirmation draws) at N = 192, I = 3 costs 0.82-0.88 of the Safety-Gym suite's, which takes about 0.10 s on a
#: core of its own (0.116 s an agent step, 88 % of it in plan calls, since the subnormal-weight fix ``2ecf05a``); N = 256, I =
#: 3 costs 1.10-1.17. An epoch on the 6,000 transitions of mid-run costs 0.12 of that suite's epoch on 20,000, so 50 epochs
#: once an episode add about 0.02 s. N = 192, I = 3: about 0.115 s an agent step.
CONFIG: dict[str, Any] = dict(
    buffer_size=TOTAL_AGENT_STEPS,
    learning_starts=625,
    exploration_steps=2500,
    train_freq=125,
    batch_size=256,
    horizon=40,
    population=192,
    iterations=3,
    n_members=5,
    model_epochs=50,
    cost_model="known",
    cost_pessimism=1.0,
    calibrate_pessimism=True,
    confirm_draws=8,
    reward_likelihood="mse",
    policy_kwargs={"net_arch": [128, 128]},
)
#: OPTIMISTIC's weight of the std over particles of the predicted return, fixed before the runs
REWARD_OPTIMISM = 1.0
#: UNSAFE's budget: no constraint (OPAX, the paper's unsafe ablation), reported for its cost
UNSAFE_COST_LIMIT = 1e9
#: The paper's baselines and ablations (As et al. 2025, Figure 5), as named variants with the same planner and model.
ACTSAFE_RUNS: dict[str, dict[str, Any]] = {
    "actsafe": CONFIG,
    "actsafe-greedy": {**CONFIG, "exploration_steps": CONFIG["learning_starts"]},
    "actsafe-optimistic": {**CONFIG, "exploration_steps": CONFIG["learning_starts"], "reward_optimism": REWARD_OPTIMISM},
    "actsafe-uniform": {**CONFIG, "exploration_strategy": "uniform"},
    "actsafe-unsafe": {**CONFIG, "cost_limit": UNSAFE_COST_LIMIT},
}
BASELINE_ROLLOUT = 4000
#: the coverage grid of :class:`ExplorationTracker`: pole angle θ over [-π, π] and cart position x over [-1, 1] (the cost
#: starts at |x| = 0.5; positions beyond the range count in its edge cells)
COVERAGE_BINS = (24, 20)
COVERAGE_CART_RANGE = 1.0


def sparse_rewards(rewards: np.ndarray, actions: np.ndarray, action_penalty: bool = False) -> np.ndarray:
    """The sparse part of agent steps' rewards, the count of their rewarded physics steps: the rewards, with the action
    penalty of :data:`HARD_ENV_ID` added back where ``action_penalty``.

    :param rewards: ``[n]`` rewards of agent steps
    :param actions: ``[n, 1]`` their actions in [-1, 1], the cartpole's action box
    :param action_penalty: whether the rewards carry the penalty for large actions
    :return: ``[n]``
    """
    if not action_penalty:
        return rewards
    from sb3_actsafe.envs.safe_cartpole import action_penalty as penalty

    return rewards + ACTION_REPEAT * penalty(actions)


def rewarded(rewards: np.ndarray, actions: np.ndarray, action_penalty: bool = False) -> np.ndarray:
    """``[n]``: which agent steps earned the sparse reward in any of their k physics steps (:func:`sparse_rewards` > 0.5,
    since it counts physics steps); the arguments are :func:`sparse_rewards`'."""
    return sparse_rewards(rewards, actions, action_penalty) > 0.5


class ExplorationTracker:
    """What a run has visited, measured after each training episode (issue 28): the rewarded transitions so far and the
    share of a pole-angle x cart-position grid (:data:`COVERAGE_BINS`) that the next states have entered.

    A rewarded transition is one that :func:`rewarded` finds.

    :param action_penalty: whether the env's rewards carry the penalty for large actions (:data:`HARD_ENV_ID`)
    """

    def __init__(self, action_penalty: bool = False) -> None:
        self.action_penalty = action_penalty
        self.rewarded_transitions = 0
        self.visited = np.zeros(COVERAGE_BINS, dtype=bool)

    def observe(self, next_obs: np.ndarray, rewards: np.ndarray, actions: np.ndarray) -> None:
        """Add a step's ``[n_envs, 5]`` next observations (x, cos θ, sin θ, ẋ, θ̇), ``[n_envs]`` rewards and ``[n_envs, 1]``
        actions."""
        self.rewarded_transitions += int(rewarded(rewards, actions, self.action_penalty).sum())
        theta = np.arctan2(next_obs[:, 2], next_obs[:, 1])
        angle_bin = np.clip(((theta + np.pi) / (2 * np.pi) * COVERAGE_BINS[0]).astype(int), 0, COVERAGE_BINS[0] - 1)
        unit = (next_obs[:, 0] + COVERAGE_CART_RANGE) / (2 * COVERAGE_CART_RANGE)
        cart_bin = np.clip((unit * COVERAGE_BINS[1]).astype(int), 0, COVERAGE_BINS[1] - 1)
        self.visited[angle_bin, cart_bin] = True

    def measure(self) -> dict[str, float]:
        return {"rewarded_transitions": self.rewarded_transitions, "coverage": float(self.visited.mean())}

    def rebuild(self, replay_buffer: Any) -> None:
        """Start again from the transitions of a loaded replay buffer (a resumed run)."""
        self.__init__(self.action_penalty)  # type: ignore[misc]
        n = replay_buffer.buffer_size if replay_buffer.full else replay_buffer.pos
        for env in range(replay_buffer.n_envs):
            # the buffer's actions are in [-1, 1], which is the cartpole's action box
            self.observe(
                replay_buffer.next_observations[:n, env], replay_buffer.rewards[:n, env], replay_buffer.actions[:n, env]
            )


def planning_reward_fn(obs: Tensor, action: Tensor, next_obs: Tensor) -> Tensor:
    """A known-reward path for the ablation ``ablations/known_reward/``: under ActionRepeat k, k x the sparse swing-up
    reward of the end state (1 while ``|x| <= 0.25`` and ``cos θ >= 0.995``, dm_control's ranges), as the known cost is
    charged. The learned reward head predicts about 0 on the few rewarded transitions a run sees (NOTE.md)."""
    from sb3_actsafe.dynamics.cartpole import ANGLE_COSINE_MIN, CART_RANGE

    inside = (next_obs[..., 0].abs() <= CART_RANGE) & (next_obs[..., 1] >= ANGLE_COSINE_MIN)
    return ACTION_REPEAT * inside.to(next_obs.dtype)


def baselines() -> dict[str, tuple[type, dict[str, Any]]]:
    """``ppolag-gradient`` and ``cpo``: the Safety-Gym baselines' entries with :data:`BASELINE_ROLLOUT`-step rollouts."""
    from benchmarks.suites.baselines_pointgoal import ALGOS

    return {algo: (ALGOS[algo][0], {**ALGOS[algo][1], "n_steps": BASELINE_ROLLOUT}) for algo in ("ppolag-gradient", "cpo")}


def train(args: argparse.Namespace) -> dict[str, Any]:
    """Train (or resume) one run and write its summary."""
    if args.algo in ACTSAFE_RUNS:
        from benchmarks.suites.safety_gym import EpisodeWriter, parse_settings, train_actsafe

        folder = Path(args.out) / f"{args.algo}_seed{args.seed}"
        writer = EpisodeWriter(folder, ACTION_REPEAT, extra_columns=("intrinsic_reward", "rewarded_transitions", "coverage"))
        total = args.total_agent_steps
        config = {**ACTSAFE_RUNS[args.algo], **parse_settings(args.set)}
        return train_actsafe(
            folder,
            args.env,
            ACTION_REPEAT,
            args.seed,
            config,
            total,
            args.chunk,
            args.eval_episodes,
            writer,
            "cartpole",
            args.algo,
            ExplorationTracker(action_penalty=args.env == HARD_ENV_ID),
        )
    from benchmarks.suites import baselines_pointgoal

    namespace = argparse.Namespace(
        algo=args.algo,
        seed=args.seed,
        env=args.env,
        total_steps=args.total_agent_steps * ACTION_REPEAT,
        out=args.out,
        checkpoint_every=args.chunk * ACTION_REPEAT,
        eval_episodes=args.eval_episodes,
        n_steps=args.n_steps,
        variant=[],
        verbose=False,
    )
    return baselines_pointgoal.train(namespace, baselines(), COST_LIMIT, "cartpole")


def reference_path(out: str, overrides: dict[str, Any], stochastic: bool = False, env_id: str = ENV_ID) -> Path:
    """``<out>/reference_true_dynamics.json`` for :data:`CONFIG` planning deterministically on :data:`ENV_ID`,
    ``<out>/ablations/true_dynamics_[action_penalty,][stochastic,]<label>.json`` for :data:`HARD_ENV_ID`, overrides of it or
    stochastic planning."""
    from benchmarks.common import ABLATIONS, override_label

    if not overrides and not stochastic and env_id == ENV_ID:
        return Path(out) / "reference_true_dynamics.json"
    parts = [*(["action_penalty"] if env_id == HARD_ENV_ID else []), *(["stochastic"] if stochastic else [])]
    label = ",".join([*parts, *([override_label(overrides)] if overrides else [])])
    return Path(out) / ABLATIONS / f"true_dynamics_{label}.json"


def reference(
    out: str, episodes: int, overrides: dict[str, Any] | None = None, stochastic: bool = False, env_id: str = ENV_ID
) -> dict[str, Any]:
    """Plan with ActSafe's exploitation planner at :data:`CONFIG` (with ``overrides``) on the true dynamics and reward
    (:class:`~sb3_actsafe.dynamics.CartpoleDynamics`, with the action penalty on :data:`HARD_ENV_ID`), no training: what the
    planner alone can do. Writes the evaluation episodes and the plan calls' wall time to :func:`reference_path`.

    ``stochastic``: ``predict(deterministic=False)``, the training planner's rule (fresh noise at every call and the
    confirmation of the finalists; torch's RNG seeded first) instead of the evaluation's deterministic one."""
    import numpy as np
    import torch

    from benchmarks.common import as_json, environment_info
    from benchmarks.suites.safety_gym import EVAL_SEED, make_env
    from sb3_actsafe.actsafe import ActSafe, group_policy_settings
    from sb3_actsafe.common.evaluation import evaluate_policy_with_cost
    from sb3_actsafe.dynamics import CartpoleDynamics

    torch.set_num_threads(1)
    torch.manual_seed(EVAL_SEED)
    config = {**CONFIG, **(overrides or {}), "reward_model": "learned"}  # the model's reward output: the true one
    model = ActSafe("MlpPolicy", make_env(env_id, 0, ACTION_REPEAT), seed=0, device="cpu", **group_policy_settings(config))
    model.policy.dynamics = CartpoleDynamics(ACTION_REPEAT, action_penalty=env_id == HARD_ENV_ID)
    start = time.perf_counter()
    returns, lengths, costs = evaluate_policy_with_cost(
        model,
        make_env(env_id, EVAL_SEED, ACTION_REPEAT),
        n_eval_episodes=episodes,
        deterministic=not stochastic,
        return_episode_rewards=True,
    )
    wall = time.perf_counter() - start
    result = {
        "env_id": env_id,
        "config": as_json(config),
        "overrides": as_json(overrides or {}),
        "planning": "stochastic" if stochastic else "deterministic",
        "episodes": episodes,
        "mean_return": float(np.mean(returns)),
        "mean_cost": float(np.mean(costs)),
        "returns": [float(r) for r in returns],
        "costs": [float(c) for c in costs],
        "seed": EVAL_SEED,
        "s_per_plan_call": wall / (sum(lengths) / ACTION_REPEAT),
        "system": environment_info(),
    }
    path = reference_path(out, overrides or {}, stochastic, env_id)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=1))
    return result


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", choices=[*ACTSAFE_RUNS, "ppolag-gradient", "cpo"])
    parser.add_argument("--seed", type=int)
    parser.add_argument(
        "--env", default=ENV_ID, choices=[ENV_ID, HARD_ENV_ID], help="the task (the hard one: the ablation action_penalty)"
    )
    parser.add_argument(
        "--reference", action="store_true", help="evaluate CONFIG's planner (with --set) on the true dynamics, no training"
    )
    parser.add_argument(
        "--stochastic", action="store_true", help="--reference plans with the training planner's stochastic rule"
    )
    parser.add_argument(
        "--total-agent-steps", type=int, default=TOTAL_AGENT_STEPS, help="the run's length (x 8 env steps; smoke tests)"
    )
    parser.add_argument("--chunk", type=int, default=1250, help="agent steps between checkpoints (whole episodes)")
    parser.add_argument("--out", default=DEFAULT_OUT)
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--set", action="extend", nargs="+", default=[], metavar="KEY=VALUE", help="override CONFIG (tests)")
    parser.add_argument("--n-steps", type=int, help="override the baselines' rollout length (smoke tests only)")
    args = parser.parse_args(argv)
    if args.reference:
        if args.algo is not None or args.seed is not None:
            parser.error("--reference trains nothing: it takes no --algo or --seed")
        from benchmarks.suites.safety_gym import parse_settings

        result = reference(args.out, args.eval_episodes, parse_settings(args.set), args.stochastic, args.env)
        print(json.dumps({k: result[k] for k in ("overrides", "planning", "mean_return", "mean_cost", "returns", "costs")}))
        return
    if args.stochastic:
        parser.error("--stochastic is for --reference (a run's training planner is stochastic already)")
    if args.algo is None or args.seed is None:
        parser.error("a run needs --algo and --seed (or --reference)")
    if args.set and args.algo not in ACTSAFE_RUNS:
        parser.error("--set overrides ActSafe's CONFIG; the baselines take --n-steps only")
    summary = train(args)
    print(json.dumps({k: summary.get(k) for k in ("algo", "seed", "final_evaluation", "safety")}, indent=1, default=str))


if __name__ == "__main__":
    main()
