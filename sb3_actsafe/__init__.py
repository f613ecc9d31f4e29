"""sb3_actsafe: ActSafe, PPO-Lagrangian and CPO for Stable-Baselines3, with a per-step cost read from ``info``.

The algorithms are imported lazily: ``import sb3_actsafe`` only registers the env ids (it is also gymnasium's
plugin, run on ``import gymnasium``), so it stays fast and loads no simulator.
"""

import importlib
import os
from typing import Any

# Headless MuJoCo (README.md, 'Install'): dm_control picks its GL backend at import; only helps if we are imported
# before gymnasium.
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"

from sb3_actsafe.third_party_notices import drop_adroit_notice

drop_adroit_notice()

from sb3_actsafe.envs import register_envs  # noqa: E402  (after the notice is dropped: this imports gymnasium)

__version__ = "0.2.0"

_LAZY = {
    "ActSafe": "sb3_actsafe.actsafe",
    "PPOLagrangian": "sb3_actsafe.ppo_lagrangian",
    "CPO": "sb3_actsafe.cpo",
    "CostWrapper": "sb3_actsafe.wrappers",
    "ActionRepeat": "sb3_actsafe.wrappers",
    "evaluate_policy_with_cost": "sb3_actsafe.common.evaluation",
    "CostEvalCallback": "sb3_actsafe.common.evaluation",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'sb3_actsafe' has no attribute {name!r}")


register_envs()

__all__ = ["__version__", "register_envs", *_LAZY]
