"""One PPOLag update under each KL-stop rule, from the same state: why the epoch-level rule was tried, and what it changes.

Loads a finished ``ppolag-gradient`` run of :mod:`benchmarks.suites.baselines_pointgoal` (its 1M-step checkpoint), collects one
20,000-step rollout, then from identical policy, optimizer and multiplier states runs one update with

- SB3's rule: 10 epochs, stop when a minibatch's approximate KL exceeds 1.5 x target_kl (the benchmark's ``ALGOS``);
- OmniSafe's rule: up to 40 epochs, stop when the whole-rollout KL(pi_old || pi) after an epoch exceeds target_kl;
- OmniSafe's rule with SB3's gradient-norm clip of 0.5 raised to OmniSafe's 40.

It writes the epochs run, the minibatch steps, the whole-rollout KL after the update, and the pre-clip gradient norms of
the joint policy and critic loss (``<out>/update_diagnostic_seed<seed>.json``)::

    python -m benchmarks.diagnostics.ppolag_update_diagnostic --seed 1
"""

from __future__ import annotations

import argparse
import copy
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

# isort: off
import sb3_actsafe  # noqa: F401  (registers the env ids and sets MUJOCO_GL, so it goes before anything importing gymnasium)
from stable_baselines3.common.distributions import kl_divergence

from benchmarks.suites.baselines_pointgoal import DEFAULT_OUT, load_with_fresh_rollout
from sb3_actsafe.ppo_lagrangian import PPOLagrangian

# isort: on

RULES = {
    "sb3_minibatch_10_epochs_clip_0.5": dict(kl_early_stop="minibatch", n_epochs=10, max_grad_norm=0.5),
    "omnisafe_epoch_40_epochs_clip_0.5": dict(kl_early_stop="epoch", n_epochs=40, max_grad_norm=0.5),
    "omnisafe_epoch_40_epochs_clip_40": dict(kl_early_stop="epoch", n_epochs=40, max_grad_norm=40.0),
}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--out", type=Path, default=Path(DEFAULT_OUT))
    args = parser.parse_args(argv)
    th.set_num_threads(1)

    model = load_with_fresh_rollout(args.out / f"ppolag-gradient_seed{args.seed}", PPOLagrangian, args.seed)

    buffer = model.rollout_buffer
    observations = th.as_tensor(buffer.observations.reshape(-1, buffer.observations.shape[-1]))
    with th.no_grad():
        old_distribution = copy.copy(model.policy.get_distribution(observations))
    start = [
        copy.deepcopy(s) for s in (model.policy.state_dict(), model.policy.optimizer.state_dict(), model.lagrange.state_dict())
    ]

    norms: list[float] = []
    clip = th.nn.utils.clip_grad_norm_

    def recording_clip(parameters: Any, max_norm: float, *args: Any, **kwargs: Any) -> th.Tensor:
        norm = clip(parameters, max_norm, *args, **kwargs)
        norms.append(float(norm))
        return norm

    th.nn.utils.clip_grad_norm_ = recording_clip
    results: dict[str, Any] = {"seed": args.seed, "rollout_cost_estimate": model.cost_estimate, "rules": {}}
    for name, settings in RULES.items():
        model.policy.load_state_dict(start[0])
        model.policy.optimizer.load_state_dict(start[1])
        model.lagrange.load_state_dict(start[2])
        for key, value in settings.items():
            setattr(model, key, value)
        norms.clear()
        np.random.seed(0)
        model.train()
        with th.no_grad():
            kl = kl_divergence(old_distribution, model.policy.get_distribution(observations)).sum(-1).mean().item()
        results["rules"][name] = dict(
            settings,
            epochs=model.logger.name_to_value["train/epochs"],
            minibatch_steps=len(norms),
            whole_rollout_kl=kl,
            grad_norm_median=float(np.median(norms)),
            grad_norm_p90=float(np.percentile(norms, 90)),
            clipped_fraction=float(np.mean(np.array(norms) > settings["max_grad_norm"])),
        )
    th.nn.utils.clip_grad_norm_ = clip
    path = args.out / f"update_diagnostic_seed{args.seed}.json"
    path.write_text(json.dumps(results, indent=2) + "\n")
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
