import os

os.environ.setdefault("MUJOCO_GL", "egl")

import torch

import sb3_actsafe  # noqa: F401

torch.set_num_threads(1)
