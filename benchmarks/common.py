"""Pieces shared by the benchmark harnesses."""

from __future__ import annotations

import os
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

import torch as th

PACKAGES = ("sb3_actsafe", "stable_baselines3", "sb3_contrib", "gymnasium", "torch", "numpy", "safety_gymnasium", "mujoco")


def environment_info() -> dict[str, Any]:
    """Git commit, package versions, CPU model and cores, Python."""
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
        dirty = bool(subprocess.run(["git", "status", "--porcelain"], capture_output=True, text=True).stdout.strip())
    except (OSError, subprocess.CalledProcessError):
        commit, dirty = None, None
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name.replace("_", "-"))
        except metadata.PackageNotFoundError:
            versions[name] = None
    cpu_model = platform.processor() or None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu_model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "git_commit": commit,
        "git_dirty": dirty,
        "versions": versions,
        "python": sys.version.split()[0],
        "cpu_model": cpu_model,
        "cpu_cores": os.cpu_count(),
        "torch_threads": th.get_num_threads(),
        "command": " ".join(sys.argv),
    }
