"""The sparse-cartpole suite: does ActSafe's expansion phase pay on ``SafeCartpoleSwingupSparse-v0`` (budget 100 per
1,000-step episode)? ActSafe against its GREEDY, OPTIMISTIC, UNIFORM and UNSAFE variants (:data:`ACTSAFE_RUNS`), with
PPO-Lagrangian and CPO (:func:`baselines`). Its runs are in :mod:`benchmarks.suites.definitions` and train with
:mod:`benchmarks.harness`; an ActSafe run's ``diagnostics.csv`` adds, per episode, the executed plans' intrinsic reward
(``intrinsic_reward``, what GREEDY lacks), the rewarded transitions gathered so far (``rewarded_transitions``) and the
share of a pole-angle x cart-position grid visited so far (``coverage``, :class:`ExplorationTracker`).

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
- ``ppolag-gradient`` and ``cpo``: ``benchmarks.suites.baselines_pointgoal``'s entries with 4,000-step rollouts (25
  updates by 100,000 steps), on the same env.

Commands::

    python -m benchmarks run cartpole_sparse --algo actsafe actsafe-greedy --seeds 0-4
    python -m benchmarks run cartpole_sparse --algo actsafe --seeds 0 --set horizon=60     # ablations/horizon=60/

The planner alone on the true dynamics (``reference_true_dynamics.json`` and ``ablations/true_dynamics_*.json``) was
measured by ``python -m benchmarks.suites.cartpole --reference`` at commit c6f9978.
"""

from __future__ import annotations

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
#: ActSafe's configuration, fixed before the runs: the reward head ``reward_likelihood="mse"``; ActionRepeat 8 (125 agent
#: steps an episode) and H = 40, 3.2 s ahead (>= 3 s, or the sparse reward is never seen); the known cost path, 8 x the end
#: state's ``1[|x_cart| >= 0.5]`` per agent step; 5 warm-up episodes, 20 of expansion, a refit once an episode; N = 192,
#: I = 3, sized for the 9 runs in about 4 core-hours. Why each: ``results/cartpole_sparse/NOTE.md`` and ``sizing.txt``.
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
    """What a run has visited, measured after each training episode: the rewarded transitions so far and the
    share of a pole-angle x cart-position grid (:data:`COVERAGE_BINS`) that the next states have entered.

    A rewarded transition is one that :func:`rewarded` finds.

    :param action_penalty: whether the env's rewards carry the penalty for large actions (:data:`HARD_ENV_ID`)
    """

    #: what :meth:`measure` returns, the columns it adds to ``diagnostics.csv`` (after the executed plans' intrinsic reward)
    columns = ("intrinsic_reward", "rewarded_transitions", "coverage")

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


def exploration_tracker(env_id: str) -> ExplorationTracker:
    """The :class:`ExplorationTracker` of a run on ``env_id`` (with the action penalty on :data:`HARD_ENV_ID`)."""
    return ExplorationTracker(action_penalty=env_id == HARD_ENV_ID)


def true_dynamics(env_id: str) -> Any:
    """The planner-alone reference's dynamics: the cartpole's own under ActionRepeat k, with the action penalty on
    :data:`HARD_ENV_ID`."""
    from sb3_actsafe.dynamics import CartpoleDynamics

    return CartpoleDynamics(ACTION_REPEAT, action_penalty=env_id == HARD_ENV_ID)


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
