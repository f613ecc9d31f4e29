"""How big a planner the cartpole suite can afford: plan-call and refit times of ``benchmarks.suites.cartpole``'s ActSafe at a
few (N, I), as ratios to the Safety-Gym suite's, timed in one process (the machine is shared, so only ratios within a run
mean anything). The Safety-Gym runs' own seconds per agent step, measured with two runs side by side, turn the ratios
into an estimate::

    python -m benchmarks.diagnostics.cartpole_sizing | tee benchmarks/results/cartpole_sparse/sizing.txt
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import torch

CANDIDATES = ((128, 2), (128, 3), (192, 3), (256, 2), (256, 3))


def plan_seconds(env_id: str, action_repeat: int, config: dict[str, Any], mode: str, n_calls: int = 15) -> tuple[float, Any]:
    """Mean seconds of a stochastic plan call (confirmation draws included) from the first observation, and the model."""
    from benchmarks.common import timed_plan_calls
    from benchmarks.harness import make_env
    from sb3_actsafe.actsafe import ActSafe, group_policy_settings

    model = ActSafe("MlpPolicy", make_env(env_id, 0, action_repeat), seed=0, device="cpu", **group_policy_settings(config))
    obs = torch.as_tensor(model.env.reset(), dtype=torch.float32)
    return timed_plan_calls(model.policy, obs, mode, n_calls)[1], model


def fit_seconds(model: Any, n_transitions: int, epochs: int) -> float:
    """Seconds of ``epochs`` full epochs of the model's ensemble on random transitions of its shapes."""
    ensemble = model.policy.dynamics
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(n_transitions, ensemble.obs_dim)).astype(np.float32)
    actions = rng.uniform(-1, 1, (n_transitions, ensemble.action_dim)).astype(np.float32)
    rewards = rng.normal(size=n_transitions).astype(np.float32)
    costs = (rng.random(n_transitions) < 0.1).astype(np.float32)
    next_obs = obs + 0.01 * rng.normal(size=obs.shape).astype(np.float32)
    start = time.perf_counter()
    ensemble.fit(obs, actions, rewards, costs, next_obs, max_epochs=epochs, patience=epochs + 1)
    return time.perf_counter() - start


def main() -> None:
    from benchmarks.suites import cartpole, safety_gym
    from sb3_actsafe.common.type_aliases import Phase

    torch.set_num_threads(1)
    goal1 = ("SafetyPointGoal1Coordinates-v0", safety_gym.ACTION_REPEAT, safety_gym.CONFIG)
    reference, reference_model = plan_seconds(*goal1, Phase.EXPLOITATION)
    print(f"safety_gym CONFIG plan call: {reference * 1e3:.0f} ms (1.00)", flush=True)
    model = reference_model
    for population, iterations in CANDIDATES:
        config = {**cartpole.CONFIG, "population": population, "iterations": iterations}
        for mode in (Phase.EXPANSION, Phase.EXPLOITATION):
            seconds, model = plan_seconds(cartpole.ENV_ID, cartpole.ACTION_REPEAT, config, mode)
            ratio = f"{seconds * 1e3:.0f} ms ({seconds / reference:.2f})"
            print(f"cartpole {mode} N={population} I={iterations}: {ratio}", flush=True)
    reference_fit, fit = fit_seconds(reference_model, 20_000, 5), fit_seconds(model, 6_000, 5)
    print(
        f"5 epochs: safety_gym on 20,000 transitions {reference_fit:.1f} s (1.00); cartpole on 6,000 {fit:.1f} s "
        f"({fit / reference_fit:.2f})"
    )


if __name__ == "__main__":
    main()
