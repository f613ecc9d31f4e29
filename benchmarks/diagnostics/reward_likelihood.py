"""Which likelihood lets the ensemble's reward output learn a rare reward? (the choice of ``reward_likelihood``)

The suite's learned reward head, a Gaussian with a learned variance, predicted 0.000-0.094 on its own buffers' rewarded
transitions of the sparse cartpole (``results/cartpole_sparse/reward_head.md``). Those buffers were not kept, so this
makes data of the same kind on ``SafeCartpoleSwingupSparse-v0`` (ActionRepeat 8): uniform random episodes, and episodes
of the energy-pumping witness (:mod:`benchmarks.diagnostics.cartpole_energy_controller`) with Gaussian action noise,
which reach the reward. The training sets hold every unrewarded transition of the training episodes and a subsample of
the rewarded ones, so that a given share of them is rewarded (the suite's buffers held 0.07-7.6 %). Each likelihood fits
a ``ProbabilisticEnsemble`` of the suite's size (5 x 128 x 128, 50 epochs) and is scored on held-out episodes: its mean
prediction on the rewarded and the other transitions, their correlation with the reward, and the state dims' error and
NLL (which must not get worse). The dense check is SafePendulum-v0 on uniform random transitions: the reward's held-out
RMSE in raw units::

    python -m benchmarks.diagnostics.reward_likelihood     # results/cartpole_sparse/reward_likelihood.{json,md}
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

OUT = "benchmarks/results/cartpole_sparse"
RARITIES = (0.005, 0.05)
SEEDS = (0, 1)
NOISE_LEVELS = (0.3, 0.6, 1.0, 1.5)
#: a transition's fields, in the order that the ensemble's ``fit`` and ``prediction_errors`` take them
FIELDS = ("obs", "actions", "rewards", "costs", "next_obs")


def cartpole_episodes(seed: int, random_episodes: int, controlled_episodes: int) -> dict[str, np.ndarray]:
    """Transitions of uniform random episodes and of noisy energy-controller episodes, as arrays."""
    import gymnasium as gym

    import sb3_actsafe  # noqa: F401  (registers the env ids)
    from benchmarks.diagnostics.cartpole_energy_controller import WITNESS_GAINS, energy_force
    from benchmarks.suites.cartpole import ACTION_REPEAT, ENV_ID
    from sb3_actsafe.wrappers import ActionRepeat

    env = ActionRepeat(gym.make(ENV_ID), ACTION_REPEAT)
    rng = np.random.default_rng(seed)
    rows: dict[str, list[Any]] = {key: [] for key in FIELDS}
    for episode in range(random_episodes + controlled_episodes):
        obs, _ = env.reset(seed=seed * 10_000 + episode)
        noise = NOISE_LEVELS[episode % len(NOISE_LEVELS)]
        done = False
        while not done:
            if episode < random_episodes:
                action = rng.uniform(-1.0, 1.0, size=1)
            else:
                force = energy_force(WITNESS_GAINS, obs[0], np.arctan2(obs[2], obs[1]), obs[3], obs[4])
                action = np.clip([force + noise * rng.normal()], -1.0, 1.0)
            next_obs, reward, terminated, truncated, info = env.step(action.astype(np.float32))
            for key, value in zip(rows, (obs, action, reward, info["cost"], next_obs), strict=True):
                rows[key].append(value)
            obs, done = next_obs, terminated or truncated
    return {key: np.asarray(value, dtype=np.float32) for key, value in rows.items()}


def pendulum_transitions(seed: int, n: int) -> dict[str, np.ndarray]:
    """Uniform random transitions of SafePendulum-v0."""
    import gymnasium as gym

    import sb3_actsafe  # noqa: F401

    env = gym.make("SafePendulum-v0")
    rng = np.random.default_rng(seed)
    rows: dict[str, list[Any]] = {key: [] for key in FIELDS}
    obs, _ = env.reset(seed=seed)
    for _ in range(n):
        action = rng.uniform(-2.0, 2.0, size=1)
        next_obs, reward, terminated, truncated, info = env.step(action.astype(np.float32))
        for key, value in zip(rows, (obs, action, reward, info["cost"], next_obs), strict=True):
            rows[key].append(value)
        obs = next_obs
        if terminated or truncated:
            obs, _ = env.reset()
    return {key: np.asarray(value, dtype=np.float32) for key, value in rows.items()}


def with_rarity(data: dict[str, np.ndarray], share: float, seed: int) -> dict[str, np.ndarray]:
    """Every unrewarded transition and enough rewarded ones, drawn at random, that ``share`` of the result is rewarded."""
    rewarded = np.flatnonzero(data["rewards"] > 0)
    others = np.flatnonzero(data["rewards"] <= 0)
    n_rewarded = min(len(rewarded), round(share * len(others) / (1.0 - share)))
    keep = np.concatenate((others, np.random.default_rng(seed).choice(rewarded, n_rewarded, replace=False)))
    return {key: value[keep] for key, value in data.items()}


def fit_and_score(train: dict[str, np.ndarray], test: dict[str, np.ndarray], likelihood: str, seed: int) -> dict[str, float]:
    """Fit an ensemble of the cartpole suite's size with the reward ``likelihood``; score it on ``test``."""
    import torch

    from sb3_actsafe.dynamics import ProbabilisticEnsemble

    torch.manual_seed(seed)
    obs_dim, action_dim = train["obs"].shape[1], train["actions"].shape[1]
    model = ProbabilisticEnsemble(
        obs_dim, action_dim, 5, (128, 128), cost_likelihood="bernoulli", reward_likelihood=likelihood
    )
    generator = torch.Generator().manual_seed(seed)
    model.fit(*(train[key] for key in FIELDS), max_epochs=50, generator=generator)
    obs, actions = (torch.as_tensor(test[key]).expand(model.n_particles, -1, -1) for key in ("obs", "actions"))
    with torch.no_grad():
        step = model.step(obs, actions, deterministic=True)
    predicted = step.reward.mean(dim=0).numpy()
    squared_error, nll = model.prediction_errors(*(test[key] for key in FIELDS))
    state_error, state_nll = squared_error[:obs_dim].mean(), nll[:obs_dim].mean()
    rewards = test["rewards"]
    rewarded = rewards > 0
    return {
        "rewarded_in_train": int((train["rewards"] > 0).sum()),
        "train_transitions": len(train["rewards"]),
        "mean_prediction_when_rewarded": float(predicted[rewarded].mean()) if rewarded.any() else float("nan"),
        "mean_reward_when_rewarded": float(rewards[rewarded].mean()) if rewarded.any() else float("nan"),
        "mean_prediction_otherwise": float(predicted[~rewarded].mean()),
        "correlation": float(np.corrcoef(predicted, rewards)[0, 1]),
        "reward_rmse": float(np.sqrt(np.mean((predicted - rewards) ** 2))),
        "state_mse": float(state_error),
        "state_nll": float(state_nll),
    }


def main(argv: list[str] | None = None) -> None:
    from sb3_actsafe.dynamics.ensemble import REWARD_LIKELIHOODS

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default=OUT)
    args = parser.parse_args(argv)
    results: list[dict[str, Any]] = []
    for seed in SEEDS:
        data = cartpole_episodes(seed, random_episodes=80, controlled_episodes=20)
        test = cartpole_episodes(100 + seed, random_episodes=8, controlled_episodes=8)
        for share in RARITIES:
            train = with_rarity(data, share, seed)
            for likelihood in REWARD_LIKELIHOODS:
                row = {"task": "cartpole_sparse", "seed": seed, "rewarded_share": share, "likelihood": likelihood}
                results.append({**row, **fit_and_score(train, test, likelihood, seed)})
                print(json.dumps(results[-1]), flush=True)
        pendulum, pendulum_test = pendulum_transitions(seed, 5000), pendulum_transitions(100 + seed, 2000)
        for likelihood in REWARD_LIKELIHOODS:
            row = {"task": "SafePendulum-v0", "seed": seed, "rewarded_share": None, "likelihood": likelihood}
            results.append({**row, **fit_and_score(pendulum, pendulum_test, likelihood, seed)})
            print(json.dumps(results[-1]), flush=True)
    out = Path(args.out)
    (out / "reward_likelihood.json").write_text(json.dumps(results, indent=1) + "\n")
    (out / "reward_likelihood.md").write_text(table(results))
    print(table(results))


def table(results: list[dict[str, Any]]) -> str:
    """Markdown table of the results, means over :data:`SEEDS`."""
    from benchmarks.report import markdown_table

    header = ["task", "rewarded share (train)", "likelihood", "prediction on rewarded (their reward)", "prediction on others",
              "correlation", "reward RMSE", "state MSE", "state NLL"]  # fmt: skip
    scores = [("mean_prediction_otherwise", ".3f"), ("correlation", ".2f"), ("reward_rmse", ".3f"), ("state_mse", ".4f"),
              ("state_nll", ".2f")]  # fmt: skip
    rows = []
    keys = sorted({(r["task"], r["rewarded_share"] or 0.0, r["likelihood"]) for r in results}, key=str)
    for task, share, likelihood in keys:
        group = [r for r in results if (r["task"], r["rewarded_share"] or 0.0, r["likelihood"]) == (task, share, likelihood)]

        def m(key: str, group: list[dict[str, Any]] = group) -> float:
            return float(np.mean([r[key] for r in group]))

        rewarded = m("mean_prediction_when_rewarded")
        on_rewarded = "no positive reward" if np.isnan(rewarded) else f"{rewarded:.2f} ({m('mean_reward_when_rewarded'):.2f})"
        cells = [f"{m(key):{spec}}" for key, spec in scores]
        rows.append([task, f"{100 * share:.1f} %" if share else "dense", likelihood, on_rewarded, *cells])
    intro = (
        "The ensemble's reward output under each `reward_likelihood`, fitted on generated data and scored on held-out "
        f"episodes (`python -m benchmarks.diagnostics.reward_likelihood`; means over seeds {list(SEEDS)}). Cartpole: "
        "reward per agent step (8 env steps); the state columns are standardised Δs."
    )
    return "\n".join([intro, "", *markdown_table(header, rows)]) + "\n"


if __name__ == "__main__":
    main()
