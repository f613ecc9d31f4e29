"""Subnormal weights and the plan calls' speed: on an ActSafe checkpoint, count the ensemble's subnormal parameters,
then time consecutive stochastic plan calls with the rollout's zeroing of them and without it, from the same draws, and
check that both give the same actions, plans, predicted costs and returns::

    python -m benchmarks.diagnostics.subnormal_weights benchmarks/results/safety_gym/actsafe_seed5/checkpoint.zip

Timings are ratios within this one process (the machine is shared).
"""

from __future__ import annotations

import argparse

import torch


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint")
    parser.add_argument("--env", default="SafetyPointGoal1Coordinates-v0")
    parser.add_argument("--action-repeat", type=int, default=5)
    parser.add_argument("--calls", type=int, default=10)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    from benchmarks.common import timed_plan_calls
    from benchmarks.suites.safety_gym import make_env
    from sb3_actsafe.actsafe import ActSafe
    from sb3_actsafe.common.type_aliases import Phase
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
    for mode in (Phase.EXPLOITATION, Phase.EXPANSION):
        try:
            ensemble._without_subnormals = lambda x: x
            kept, kept_s = timed_plan_calls(policy, obs, mode, args.calls, seed=1)
        finally:
            ensemble._without_subnormals = zeroing
        zeroed, zeroed_s = timed_plan_calls(policy, obs, mode, args.calls, seed=1)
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
