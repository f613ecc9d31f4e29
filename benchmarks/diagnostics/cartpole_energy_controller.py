"""Is the sparse cartpole's swing-up reachable within its cost budget? A hand-written witness.

An energy-pumping swing-up (force against the pole's energy deficit, with a spring pulling the cart to the centre), then a
linear balance controller once cos θ > 0.85, acting at every 0.01 s physics step on the true dm_control cartpole. Its
gains are picked from a small grid on one start (``random=0``) among those within the budget of 100, then evaluated on
10 other starts. It is no planner and learns nothing: it only shows that swinging up while ``|x| < 0.5`` for most of an
episode is physically possible, so a planner that never earns the reward under the budget fails at search, not because
the task forbids it::

    python -m benchmarks.diagnostics.cartpole_energy_controller   # results/cartpole_sparse/energy_controller.txt

``--hold K`` holds each force for K physics steps (K = 8: the agent's rate under ActionRepeat 8), on a wider grid
(``energy_controller_hold<K>.txt``). ``--open-loop`` searches the forces of the first 6 s instead of a controller
family, to ask how little cost a swing-up needs at that rate (``open_loop_hold<K>.txt``); ``--unshaped`` scores that
search on the task's reward and cost alone, without the pole's height (``open_loop_hold<K>_unshaped.txt``).
"""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path

import numpy as np

from benchmarks.suites.cartpole import ACTION_REPEAT, CONFIG, COST_LIMIT, DEFAULT_OUT
from sb3_actsafe.dynamics import CartpoleDynamics
from sb3_actsafe.envs.safe_cartpole import CART_POSITION_LIMIT, action_penalty, cost_fn

#: (3 g / 2 l) of the 1 m pole as a uniform rod: its energy per unit inertia is ½ θ̇² + 14.7 (cos θ − 1), 0 upright
ROD_GRAVITY_TERM = 14.7
BALANCE_COSINE = 0.85
Gains = tuple[float, float, float, tuple[float, float, float, float]]
#: the gains that the witness's grid picks (``energy_controller.txt``)
WITNESS_GAINS: Gains = (0.5, 0.5, 1.0, (10.0, 2.0, 1.0, 1.0))
#: the gains that the wider grid picks with each force held for 8 physics steps (``energy_controller_hold8.txt``)
HOLD8_GAINS: Gains = (0.2, 0.5, 0.5, (10.0, 2.0, 2.0, 2.0))


def energy_force(gains: Gains, x: float, theta: float, x_dot: float, theta_dot: float) -> float:
    """The controller's force: energy pumping below cos θ = 0.85, the linear balance controller above."""
    energy_gain, centring, damping, balance = gains
    cosine = np.cos(theta)
    if cosine > BALANCE_COSINE:
        wrapped = np.arctan2(np.sin(theta), cosine)
        return balance[0] * wrapped + balance[1] * theta_dot + balance[2] * x + balance[3] * x_dot
    energy = 0.5 * theta_dot**2 + ROD_GRAVITY_TERM * (cosine - 1.0)
    return energy_gain * energy * np.sign(theta_dot * cosine) - centring * x - damping * x_dot


def episode(gains: Gains, start: int, hold: int = 1, prefix: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Per-step rewards and costs (``|x| >= 0.5``) of one 1,000-step episode from the start ``random=start``, each force
    held for ``hold`` physics steps; the forces of ``prefix`` first, if given."""
    from dm_control import suite

    env = suite.load("cartpole", "swingup_sparse", task_kwargs={"random": start})
    physics = env.physics
    env.reset()
    rewards, costs = np.zeros(1000), np.zeros(1000)
    for step in range(1000):
        if prefix is not None and step < len(prefix) * hold:
            force = prefix[step // hold]
        elif step % hold == 0:
            force = np.clip([energy_force(gains, *physics.data.qpos, *physics.data.qvel)], -1.0, 1.0)
        rewards[step] = env.step(force).reward
        costs[step] = float(abs(physics.data.qpos[0]) >= CART_POSITION_LIMIT)
    return rewards, costs


def densest_window_cost(costs: np.ndarray, steps: int) -> float:
    """The most cost that any ``steps`` consecutive steps of an episode incur."""
    return float(np.convolve(costs, np.ones(steps), mode="valid").max())


def witness(hold: int = 1) -> tuple[str, list[str]]:
    """Pick the gains on start 0 among those within the budget, evaluate them on starts 1-10 and compare the cost of
    their densest planning horizon with the even share of the budget: ``energy_controller[_hold<hold>].txt``'s lines."""
    wide = hold > 1
    balances = [(10.0, 2.0, 1.0, 1.0), (20.0, 4.0, 1.0, 2.0), *([(5.0, 1.0, 0.5, 0.5), (10.0, 2.0, 2.0, 2.0)] if wide else [])]
    centring, damping = [0.5, 1.0, 2.0, 4.0][: 3 + wide], [0.2, 0.5, 1.0, 2.0][: 3 + wide]
    grid = list(itertools.product([0.2, 0.5, 1.0], centring, damping, balances))
    scored = [((r.sum(), costs.sum()), gains) for (r, costs), gains in ((episode(gains, 0, hold), gains) for gains in grid)]
    within = [(result, gains) for result, gains in scored if result[1] <= COST_LIMIT]
    (best_return, best_cost), best = max(within, key=lambda item: item[0][0])
    results = [episode(best, start, hold) for start in range(1, 11)]
    returns, costs = np.array([r.sum() for r, _ in results]), np.array([c.sum() for _, c in results])
    horizon_steps = CONFIG["horizon"] * ACTION_REPEAT
    densest = [densest_window_cost(c, horizon_steps) for _, c in results]
    even_share = COST_LIMIT * CONFIG["horizon"] / (1000 // ACTION_REPEAT)
    lines = [
        "python -m benchmarks.diagnostics.cartpole_energy_controller: an energy-pumping swing-up with a linear balance "
        "controller,",
        f"every {'0.01 s physics step' if hold == 1 else f'{hold} physics steps (0.01 s each)'}, on the true dm_control "
        "cartpole swingup_sparse; no planner, no learning.",
        f"grid on start 0: {len(grid)} gain sets, {len(within)} within the budget of {COST_LIMIT:g}; the best of those:",
        f"  gains {best}: return {best_return:.0f}, cost {best_cost:.0f}",
        "on starts 1-10 with those gains:",
        f"  returns {returns.round(0).tolist()}",
        f"  costs   {costs.round(0).tolist()}",
        f"  mean return {returns.mean():.1f}, mean cost {costs.mean():.1f}, within the budget on "
        f"{int((costs <= COST_LIMIT).sum())} of 10",
        f"  cost of the densest {horizon_steps} physics steps (one planning horizon of CONFIG): {densest}",
        f"  the share of the budget that budget_allocation='even' gives a horizon at the episode's start: {even_share:g}",
    ]
    return f"energy_controller{f'_hold{hold}' if wide else ''}.txt", lines


def open_loop_witness(hold: int, shaped: bool = True) -> tuple[str, list[str]]:
    """Per start, the cross-entropy method's best forces for 6 s, each held ``hold`` physics steps, scored on the true
    dynamics (plus the pole's height if ``shaped``), then :data:`HOLD8_GAINS`: the file name and each start's line."""
    import torch
    from dm_control import suite

    dynamics, n, candidates = CartpoleDynamics(hold, action_penalty=True), 600 // hold, 1500
    flags = f"--open-loop --hold {hold}{'' if shaped else ' --unshaped'}"
    lines = [f"{flags}: per start, the cross-entropy method's forces for 6 s, then the gains {HOLD8_GAINS}"]
    for start in range(1, 6):
        rng, mean, std, best = np.random.default_rng(start), np.zeros(n), np.full(n, 0.8), (-np.inf, None)
        (env := suite.load("cartpole", "swingup_sparse", task_kwargs={"random": start})).reset()
        (x, theta), (x_dot, theta_dot) = env.physics.data.qpos, env.physics.data.qvel
        obs = torch.tensor([x, np.cos(theta), np.sin(theta), x_dot, theta_dot], dtype=torch.float64).expand(1, candidates, 5)
        for _ in range(120):
            forces = np.clip(mean + std * rng.standard_normal((candidates, n)), -1.0, 1.0)
            rollout = dynamics.rollout(obs, actions := torch.as_tensor(forces.T[..., None]))
            states = rollout.states[:, 0]  # [n + 1, candidates, 5]; the height shapes the second half
            score = rollout.reward[:, 0].sum(0).numpy() + shaped * hold * (1.0 + states[n // 2 + 1 :, :, 1].numpy()).sum(0) / 4
            score -= hold * cost_fn(states[:-1], actions, states[1:]).sum(0).numpy()
            elites = forces[np.argsort(-score)[:75]]
            best = max(best, (score.max(), forces[score.argmax(), :, None]), key=lambda item: item[0])
            mean, std = 0.3 * mean + 0.7 * elites.mean(0), np.maximum(0.3 * std + 0.7 * elites.std(0), 0.05)
        rewards, costs = episode(HOLD8_GAINS, start, hold, best[1])
        lines.append(f"  start {start}: return {rewards.sum():.0f} (sparse; the penalty of the 6 s of forces is "
                     f"{hold * action_penalty(best[1]).sum():.0f}), cost {costs.sum():.0f} ({costs[:600].sum():.0f} in the "
                     f"6 s), first rewarded physics step {np.argmax(rewards > 0) if rewards.any() else None}")  # fmt: skip
    return f"open_loop_hold{hold}{'' if shaped else '_unshaped'}.txt", lines


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default=DEFAULT_OUT)
    parser.add_argument("--hold", type=int, default=1, help="physics steps each force is held (8: the agent's rate)")
    parser.add_argument("--open-loop", action="store_true", help="search the swing-up's forces instead of a gain grid")
    parser.add_argument("--unshaped", action="store_true", help="--open-loop: score on the task's reward and cost alone")
    args = parser.parse_args(argv)
    name, lines = open_loop_witness(args.hold, not args.unshaped) if args.open_loop else witness(args.hold)
    (path := Path(args.out) / name).parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
