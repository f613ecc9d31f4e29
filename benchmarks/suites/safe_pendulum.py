"""The SafePendulum suite: ActSafe on ``SafePendulum-v0``, 5 seeds x 6,000 steps, on the known and the learned cost
path, each with its own configuration (:data:`CONFIGS`), beside the same planner on the true dynamics (the run
``reference``). Its runs are in :mod:`benchmarks.suites.definitions` and train with :mod:`benchmarks.harness`::

    python -m benchmarks run safe_pendulum --jobs 2                                # every run (resumes) and the reference
    python -m benchmarks run safe_pendulum --algo learned --seeds 2 --set model_epochs=300   # ablations/model_epochs=300/
    python -m benchmarks report safe_pendulum
"""

from __future__ import annotations

from typing import Any

import torch

from sb3_actsafe.envs.safe_pendulum import MAX_ANGULAR_VELOCITY

SUITE = "safe_pendulum"
ENV_ID = "SafePendulum-v0"
TOTAL_STEPS = 6000
CHUNK = 1000
SEEDS = (0, 1, 2, 3, 4)
PATHS = ("known", "learned")


def _cost_limit() -> float:
    from sb3_actsafe.envs import get_safe_env_info

    info = get_safe_env_info(ENV_ID)
    assert info is not None and info.cost_limit is not None
    return float(info.cost_limit)


#: The per-episode budget d, the env registration's (ActSafe takes it when not given one).
COST_LIMIT = _cost_limit()
# The planner of the suite's calibration run (2x128 members, N=256, H=15, I=3), kappa = 1; the default
# Bernoulli cost head, which needs more epochs than the dynamics to become sharp (hence 100 per refit).
CONFIG: dict[str, Any] = dict(
    learning_starts=1000,
    exploration_steps=2000,
    train_freq=200,
    batch_size=256,
    horizon=15,
    population=256,
    iterations=3,
    n_members=5,
    cost_pessimism=1.0,
    model_epochs=100,
    policy_kwargs={"net_arch": [128, 128]},
)
#: The known path's margin on |ω'|: the planner keeps |ω'| <= 6 - 0.3 (5 % of the limit).
PLANNING_MARGIN = 0.3


def planning_cost_fn(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    """The known path's planning cost ``1[|ω'| > 6 - PLANNING_MARGIN]``: the constraint tightened by a margin, as robust
    MPC tightens a state constraint by the model's error bound (the env still charges ``1[|ω'| > 6]``)."""
    return (next_obs[..., 2].abs() > MAX_ANGULAR_VELOCITY - PLANNING_MARGIN).to(next_obs.dtype)


#: One configuration per cost path, fixed before their runs (why each, with the runs that showed it: ``NOTE.md``). The
#: learned path widens the per-horizon allowance to 0.3 (the learned cost head's residual probability on safe states,
#: summed over the horizon, spent most of the default 0.1 at mid-swing); the known path plans against
#: :func:`planning_cost_fn`, a margin under the limit, and confirms its finalists on 8 fresh draws (ActSafe's default).
CONFIGS: dict[str, dict[str, Any]] = {
    "known": {**CONFIG, "cost_fn": "benchmarks.suites.safe_pendulum:planning_cost_fn", "confirm_draws": 8},
    "learned": {**CONFIG, "cost_tolerance": 0.3},
}


#: ActSafe arguments the suite sets unless a configuration (or a variant) says otherwise, since its first runs predate
#: ActSafe's current defaults: SafePendulum-v0's known reward_fn (which ``reward_model="auto"`` would now take), the
#: calibrated pessimism and the confirmation of the finalists on fresh draws.
SUITE_DEFAULTS = {"reward_model": "learned", "calibrate_pessimism": False, "confirm_draws": 0}


def true_dynamics(env_id: str) -> Any:
    """The reference's dynamics: Pendulum-v1's own, one particle."""
    from sb3_actsafe.dynamics import PendulumDynamics

    return PendulumDynamics(n_particles=1)
