import os

os.environ.setdefault("MUJOCO_GL", "egl")

import torch  # noqa: E402

import sb3_actsafe  # noqa: E402, F401

torch.set_num_threads(1)
