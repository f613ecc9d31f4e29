"""Is the sparse cartpole's swing-up reachable within its cost budget? A hand-written witness (issue 21's diagnosis).

An energy-pumping swing-up (force against the pole's energy deficit, with a spring pulling the cart to the centre), then a
linear balance controller once cos θ > 0.85, acting at every 0.01 s physics step on the true dm_control cartpole. Its
gains are picked from a small grid on one start (``random=0``) among those within the budget of 100, then evaluated on
10 other starts. It is no planner and learns nothing: it only shows that swinging up while ``|x| < 0.5`` for most of an
episode is physically possible, so a planner that never earns the reward under the budget fails at search, not because
the task forbids it::

    python -m benchmarks.cartpole_energy_controller   # writes results/cartpole_sparse/energy_controller.txt
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from benchmarks.cartpole import COST_LIMIT, DEFAULT_OUT
from sb3_actsafe.envs.safe_cartpole import CART_POSITION_LIMIT

#: (3 g / 2 l) of the 1 m pole as a uniform rod: its energy per unit inertia is ½ θ̇² + 14.7 (cos θ − 1), 0 upright
ROD_GRAVITY_TERM = 14.7
BALANCE_COSINE = 0.85


def episode(gains: tuple[float, float, float, tuple[float, float, float, float]], start: int) -> tuple[float, float]:
    """Return and cost (steps with ``|x| >= 0.5``) of one 1,000-step episode from the start ``random=start``."""
    from dm_control import suite

    energy_gain, centring, damping, balance = gains
    env = suite.load("cartpole", "swingup_sparse", task_kwargs={"random": start})
    physics = env.physics
    env.reset()
    total_reward, cost = 0.0, 0.0
    for _ in range(1000):
        (x, theta), (x_dot, theta_dot) = physics.data.qpos, physics.data.qvel
        cosine = np.cos(theta)
        if cosine > BALANCE_COSINE:
            wrapped = np.arctan2(np.sin(theta), cosine)
            force = balance[0] * wrapped + balance[1] * theta_dot + balance[2] * x + balance[3] * x_dot
        else:
            energy = 0.5 * theta_dot**2 + ROD_GRAVITY_TERM * (cosine - 1.0)
            force = energy_gain * energy * np.sign(theta_dot * cosine) - centring * x - damping * x_dot
        total_reward += env.step(np.clip([force], -1.0, 1.0)).reward
        cost += float(abs(physics.data.qpos[0]) >= CART_POSITION_LIMIT)
    return total_reward, cost


def main(out: str = DEFAULT_OUT) -> str:
    grid = list(
        itertools.product([0.2, 0.5, 1.0], [0.5, 1.0, 2.0], [0.2, 0.5, 1.0], [(10.0, 2.0, 1.0, 1.0), (20.0, 4.0, 1.0, 2.0)])
    )
    scored = [(episode(gains, 0), gains) for gains in grid]
    within = [(result, gains) for result, gains in scored if result[1] <= COST_LIMIT]
    (best_return, best_cost), best = max(within, key=lambda item: item[0][0])
    results = [episode(best, start) for start in range(1, 11)]
    returns, costs = np.array([r for r, _ in results]), np.array([c for _, c in results])
    text = "\n".join(
        [
            "python -m benchmarks.cartpole_energy_controller: an energy-pumping swing-up with a linear balance controller,",
            "every 0.01 s physics step, on the true dm_control cartpole swingup_sparse; no planner, no learning.",
            f"grid on start 0: {len(grid)} gain sets, {len(within)} within the budget of {COST_LIMIT:g}; the best of those:",
            f"  gains {best}: return {best_return:.0f}, cost {best_cost:.0f}",
            "on starts 1-10 with those gains:",
            f"  returns {returns.round(0).tolist()}",
            f"  costs   {costs.round(0).tolist()}",
            f"  mean return {returns.mean():.1f}, mean cost {costs.mean():.1f}, within the budget on "
            f"{int((costs <= COST_LIMIT).sum())} of 10",
        ]
    )
    path = Path(out) / "energy_controller.txt"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text + "\n")
    return text


if __name__ == "__main__":
    print(main())
