"""The throughput benchmark: ActSafe's plan calls per second and where a run's time goes, at 1 torch thread.

For each of the pinned ``CONFIGS`` it measures, in one process:

- plan calls/s through the public ``predict`` (exploitation, sampling, a fresh episode at every call so that H' = H);
- the forward's achieved GFLOP/s inside a plan call, counted as 2 · Σ_layers in·out per forward row (the model's full
  layer sizes) times the rows a call evaluates, P · H · (N + (I - 1)(N + kept elites) + 1);
- in the same process, the GFLOP/s of a large float32 matmul (1536²) and of a standalone forward of the same shapes
  (all layers and SiLUs on one iteration's N rows per member), and the ratios between the three.

``--profile`` runs a short ActSafe training run of a config (its warm-up, refits and planned steps at the config's own
settings) and splits its wall time into planning, model fitting, env stepping, the replay buffer, logging and the rest;
each refit's time, data size and hold-out NLL are recorded. Each prints its JSON; ``--json-out`` also writes it with
the environment::

    python -m benchmarks.suites.throughput --measure pendulum
    python -m benchmarks.suites.throughput --profile pendulum --agent-steps 6000 --json-out profile_pendulum_6000.json

The committed ``plan_calls_*.json`` and ``profile.json`` compare this code with the commit before its throughput
changes, each measurement its own process, alternating; the A/B driver that made them is in commit ``5122e2d``
(``benchmarks/results/throughput/NOTE.md``). ``python -m benchmarks report throughput`` makes the pages from them.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

#: The configs it measures, pinned here. ``env_id`` None: no env with that observation is registered, so plan calls are
#: timed on a stand-in env of the same shapes and no run is profiled. ``run``: the profiled run's settings, in agent steps.
CONFIGS: dict[str, dict[str, Any]] = {
    "pendulum": dict(
        env_id="SafePendulum-v0",
        action_repeat=1,
        planner=dict(horizon=15, population=256, iterations=3, n_members=5, policy_kwargs={"net_arch": [128, 128]}),
        run=dict(total=3000, learning_starts=1000, exploration_steps=2000, train_freq=200, model_epochs=100, batch_size=256),
    ),
    "pointgoal1": dict(
        env_id="SafetyPointGoal1Gymnasium-v0",
        action_repeat=5,
        planner=dict(horizon=8, population=128, iterations=3, n_members=5, policy_kwargs={"net_arch": [128, 128]}),
        run=dict(total=3000, learning_starts=2000, exploration_steps=2500, train_freq=1000, model_epochs=25, batch_size=256),
    ),
    "pointgoal1_coordinates": dict(
        env_id=None,
        obs_dim=30,
        action_dim=2,
        episode_length=200,
        planner=dict(horizon=10, population=256, iterations=3, n_members=5, policy_kwargs={"net_arch": [200, 200]}),
    ),
    "cartpole": dict(
        env_id="SafeCartpoleSwingupSparse-v0",
        action_repeat=8,
        planner=dict(
            horizon=40, population=256, iterations=3, n_members=5, cost_model="learned", policy_kwargs={"net_arch": [128, 128]}
        ),
        run=dict(total=1375, learning_starts=625, exploration_steps=1000, train_freq=125, model_epochs=50, batch_size=256),
    ),
}


def make_env(config: dict[str, Any], seed: int = 0) -> Any:
    """The config's VecEnv: its id behind ActionRepeat (the harness's), or the stand-in of the same shapes."""
    from stable_baselines3.common.env_util import make_vec_env

    from benchmarks import harness

    if config["env_id"] is None:
        return make_vec_env(_stand_in, n_envs=1, seed=seed, env_kwargs=dict(obs_dim=config["obs_dim"]))
    return harness.make_env(config["env_id"], seed, config["action_repeat"])


def _stand_in(obs_dim: int) -> Any:
    """A Box env of the coordinate observation's shape for timing plan calls only; made lazily (gymnasium import)."""
    import gymnasium as gym

    class StandIn(gym.Env):
        observation_space = gym.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32)
        action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

        def reset(self, seed: int | None = None, options: Any = None) -> tuple[np.ndarray, dict]:
            super().reset(seed=seed)
            return self.np_random.normal(size=obs_dim).astype(np.float32), {}

        def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
            return self.np_random.normal(size=obs_dim).astype(np.float32), 0.0, False, False, {"cost": 0.0}

    return StandIn()


def build_model(config: dict[str, Any], env: Any, **overrides: Any) -> Any:
    from sb3_actsafe.actsafe import ActSafe, group_policy_settings

    extra = {"cost_limit": 25.0, "episode_length": config["episode_length"]} if config["env_id"] is None else {}
    # pinned as the first measured commit planned: the learned reward ("auto" takes SafePendulum-v0's known one), β = 1
    # and no confirmation draws
    pinned = {"reward_model": "learned", "calibrate_pessimism": False, "confirm_draws": 0}
    settings = {**config["planner"], **extra, **pinned, **overrides}
    return ActSafe("MlpPolicy", env, seed=0, device="cpu", **group_policy_settings(settings))


def forward_flops_per_row(model: Any) -> int:
    """2 · Σ in·out over the ensemble member's layers (the full layer sizes)."""
    return int(sum(2 * w.shape[1] * w.shape[2] for w in model.policy.dynamics.weights))


def rows_per_call(model: Any) -> int:
    """Forward rows of one plan call at H' = H: P · H · (N + (I - 1)(N + kept) + 1)."""
    planner = model.policy.planner.config
    candidates = planner.population + (planner.iterations - 1) * (planner.population + planner.n_keep) + 1
    return model.policy.dynamics.n_particles * planner.horizon * candidates


def _best_rate(run: Any, flops: float, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return flops / min(times) / 1e9


def matmul_gflops(size: int = 1536, repeats: int = 10) -> float:
    import torch

    a, b = torch.randn(size, size), torch.randn(size, size)
    a @ b
    return _best_rate(lambda: a @ b, 2.0 * size**3, repeats)


def standalone_forward_gflops(model: Any, repeats: int = 30) -> float:
    """The member MLPs on one iteration's N rows each, with nothing else."""
    import torch

    from sb3_actsafe.dynamics.ensemble import members_forward

    dynamics = model.policy.dynamics
    weights, biases = list(dynamics.weights), list(dynamics.biases)
    population = model.policy.planner.config.population
    x = torch.randn(weights[0].shape[0], population, weights[0].shape[1])

    def forward() -> None:
        with torch.no_grad():
            members_forward(weights, biases, x)

    forward()
    rows = weights[0].shape[0] * x.shape[1]
    return _best_rate(forward, rows * forward_flops_per_row(model), repeats)


def measure_plan_calls(name: str, n_calls: int) -> dict[str, Any]:
    """Plan calls/s of one config through ``predict``, with the reference rates of this process."""
    import torch

    import sb3_actsafe

    env = make_env(CONFIGS[name])
    model, obs, start_episode = build_model(CONFIGS[name], env), env.reset(), np.array([True])
    with torch.no_grad():
        for _ in range(3):
            model.predict(obs, episode_start=start_episode)
        start = time.perf_counter()
        for _ in range(n_calls):
            model.predict(obs, episode_start=start_episode)
        seconds = time.perf_counter() - start
    calls_per_s = n_calls / seconds
    plan_gflops = calls_per_s * rows_per_call(model) * forward_flops_per_row(model) / 1e9
    matmul, forward = matmul_gflops(), standalone_forward_gflops(model)
    env.close()
    return {
        "config": name,
        "calls": n_calls,
        "ms_per_call": 1000 * seconds / n_calls,
        "calls_per_s": calls_per_s,
        "plan_gflops": plan_gflops,
        "matmul_gflops": matmul,
        "standalone_forward_gflops": forward,
        "plan_over_matmul": plan_gflops / matmul,
        "forward_over_matmul": forward / matmul,
        "plan_over_forward": plan_gflops / forward,
        "rows_per_call": rows_per_call(model),
        "flops_per_row": forward_flops_per_row(model),
        "cost_path": "known" if model.uses_known_cost else "learned",
        "code": str(Path(sb3_actsafe.__file__).resolve().parents[1]),
    }


class _StageTimer:
    """Wall time spent in the wrapped methods, by stage."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    def wrap(self, owner: Any, method: str, stage: str) -> None:
        original = getattr(owner, method)

        def timed(*args: Any, **kwargs: Any) -> Any:
            start = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                self.seconds[stage] = self.seconds.get(stage, 0.0) + time.perf_counter() - start

        setattr(owner, method, timed)


def profile_run(name: str, agent_steps: int | None = None) -> dict[str, Any]:
    """A short training run of one config (``agent_steps`` instead of the config's own length, if given), its wall time
    split by stage, and each refit's time and hold-out NLL."""
    from stable_baselines3.common.logger import configure

    import sb3_actsafe

    config = CONFIGS[name]
    run = {key: value for key, value in config["run"].items() if key != "total"}
    total = config["run"]["total"] if agent_steps is None else agent_steps
    env = make_env(config)
    model = build_model(config, env, **run)
    timer = _StageTimer()
    fits: list[dict[str, float]] = []
    fit = model.policy.dynamics.fit

    def recorded_fit(*args: Any, **kwargs: Any) -> dict[str, float]:
        start = time.perf_counter()
        stats = fit(*args, **kwargs)
        fits.append({"seconds": time.perf_counter() - start, **stats})
        return stats

    model.policy.dynamics.fit = recorded_fit
    timer.wrap(model.policy, "plan", "planning")
    timer.wrap(model, "_fit_model", "model fitting")
    timer.wrap(model.env, "step", "env stepping")
    timer.wrap(model.replay_buffer, "add", "replay buffer")
    timer.wrap(model, "dump_logs", "logging")
    with tempfile.TemporaryDirectory() as folder:
        model.set_logger(configure(folder, ["csv"]))
        start = time.perf_counter()
        model.learn(total, log_interval=1)
        wall = time.perf_counter() - start
    stages = dict(timer.seconds)
    stages["other"] = wall - sum(stages.values())
    env.close()
    return {
        "config": name,
        "agent_steps": total,
        "settings": run,
        "wall_s": wall,
        "seconds": stages,
        "shares": {stage: seconds / wall for stage, seconds in stages.items()},
        "fits": fits,
        "code": str(Path(sb3_actsafe.__file__).resolve().parents[1]),
    }


#: the measurements' keys that :func:`summarize` gives the median of
MEDIANS = ("ms_per_call", "calls_per_s", "plan_gflops", "plan_over_matmul", "plan_over_forward", "matmul_gflops")
MEDIANS += ("standalone_forward_gflops",)


def summarize(measurements: list[dict[str, Any]]) -> dict[str, Any]:
    """Per config and condition, the median ms per call of each code and their ratio (reference / current)."""
    summary: dict[str, Any] = {}
    for name in dict.fromkeys(m["config"] for m in measurements):
        for condition, beside in (("alone", None), ("side_by_side", "a copy of itself")):
            rows = [m for m in measurements if m["config"] == name and m["beside"] == beside]
            entry: dict[str, Any] = {}
            for label in ("reference", "current"):
                own = [m for m in rows if m["code_label"] == label]
                if own:
                    entry[label] = {key: float(np.median([m[key] for m in own])) for key in MEDIANS} | {"runs": len(own)}
            if "reference" in entry and "current" in entry:
                entry["speedup"] = entry["reference"]["ms_per_call"] / entry["current"]["ms_per_call"]
            summary.setdefault(name, {})[condition] = entry
    return summary


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    what = parser.add_mutually_exclusive_group(required=True)
    what.add_argument("--measure", choices=sorted(CONFIGS), help="one config's plan calls")
    what.add_argument("--profile", choices=sorted(CONFIGS), help="one config's run profile")
    parser.add_argument("--calls", type=int, default=40, help="timed plan calls")
    parser.add_argument("--agent-steps", type=int, help="with --profile: the run's length instead of the config's")
    parser.add_argument("--json-out", help="also write the result (and the environment) to this file")
    args = parser.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    result = measure_plan_calls(args.measure, args.calls) if args.measure else profile_run(args.profile, args.agent_steps)
    if args.json_out:
        from benchmarks.common import environment_info

        data = {"run": result, "command": " ".join(sys.argv), "environment": environment_info()}
        Path(args.json_out).write_text(json.dumps(data, indent=1, default=float) + "\n")
    print(json.dumps(result, default=float))


if __name__ == "__main__":
    main()
