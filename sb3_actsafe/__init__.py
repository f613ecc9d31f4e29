"""sb3_actsafe: ActSafe, PPO-Lagrangian and CPO for Stable-Baselines3, with a per-step cost read from ``info``."""

import os

# Headless MuJoCo (DESIGN §4): dm_control picks its GL backend at import; only helps if we are imported before gymnasium.
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"

from sb3_actsafe.envs import register_envs  # noqa: E402

__version__ = "0.1.0"

register_envs()

__all__ = ["__version__"]
