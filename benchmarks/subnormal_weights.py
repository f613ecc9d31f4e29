"""Subnormal weights and the plan calls' speed: on an ActSafe checkpoint, count the ensemble's subnormal parameters,
then time consecutive stochastic plan calls with the rollout's zeroing of them and without it, from the same draws, and
check that both give the same actions, plans, predicted costs and returns::

    python -m benchmarks.subnormal_weights benchmarks/results/safety_gym/actsafe_seed5/checkpoint.zip

Timings are ratios within this one process (the machine is shared).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import torch


def plan_calls(policy: Any, obs: torch.Tensor, mode: str, n_calls: int) -> tuple[list[Any], float]:
    """``n_calls`` consecutive plan calls (their warm start carried over) from seed 1, and their mean seconds."""
    generator = torch.Generator().manual_seed(1)
    state = policy.new_state(1, track_spent=True)
    results = []
    start = time.perf_counter()
    with torch.no_grad():
        for _ in range(n_calls):
            results.append(policy.plan(obs, state, mode, deterministic=False, generator=generator))
    return results, (time.perf_counter() - start) / n_calls


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint")
    parser.add_argument("--env", default="SafetyPointGoal1Coordinates-v0")
    parser.add_argument("--action-repeat", type=int, default=5)
    parser.add_argument("--calls", type=int, default=10)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    from benchmarks.safety_gym import make_env
    from sb3_actsafe.actsafe import ActSafe
    from sb3_actsafe.actsafe.policies import EXPANSION, EXPLOITATION
    from sb3_actsafe.dynamics import ensemble

    env = make_env(args.env, 0, args.action_repeat)
    policy = ActSafe.load(args.checkpoint, env=env, device="cpu").policy
    tiny = torch.finfo(torch.float32).tiny
    for name, parameter in policy.dynamics.named_parameters():
        count = int(((parameter != 0) & (parameter.abs() < tiny)).sum())
        if count:
            print(f"{name} {tuple(parameter.shape)}: {count} subnormal")
    obs = torch.as_tensor(env.reset(), dtype=torch.float32)
    zeroing = ensemble._without_subnormals
    for mode in (EXPLOITATION, EXPANSION):
        try:
            ensemble._without_subnormals = lambda x: x
            kept, kept_s = plan_calls(policy, obs, mode, args.calls)
        finally:
            ensemble._without_subnormals = zeroing
        zeroed, zeroed_s = plan_calls(policy, obs, mode, args.calls)
        same = all(
            torch.equal(getattr(a, key), getattr(b, key))
            for a, b in zip(kept, zeroed, strict=True)
            for key in ("action", "plan", "predicted_cost", "predicted_return")
        )
        print(
            f"{mode}: {kept_s * 1e3:.0f} ms a call with the subnormal weights, {zeroed_s * 1e3:.0f} ms with them zeroed "
            f"({zeroed_s / kept_s:.2f}); identical actions, plans, predicted costs and returns: {same}"
        )


if __name__ == "__main__":
    main()
