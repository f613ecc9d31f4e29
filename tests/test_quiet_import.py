"""``import sb3_actsafe`` and making its envs print no third-party notice (issue 18, item 7)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from sb3_actsafe.third_party_notices import drop_adroit_notice


def _stderr_of(code: str) -> str:
    env = {**os.environ, "MUJOCO_GL": "egl"}
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert result.returncode == 0, result.stderr
    return result.stderr


@pytest.mark.parametrize(
    "code",
    [
        "import sb3_actsafe",
        "import sb3_actsafe, gymnasium; gymnasium.make('SafePendulum-v0').reset(seed=0)",
        "import sb3_actsafe, gymnasium; gymnasium.make('SafetyPointGoal1Gymnasium-v0').reset(seed=0)",
        "from sb3_actsafe import ActSafe, PPOLagrangian, CPO",
    ],
)
def test_import_and_make_print_nothing(code: str) -> None:
    assert _stderr_of(code) == ""


def test_only_the_adroit_notice_is_dropped() -> None:
    """The notice is in the table until sb3_actsafe drops it (so the test above checks something); others stay."""
    table = "from importlib import metadata; from farama_notifications import notifications as n; "
    version = "metadata.version('gymnasium-robotics')"
    assert "AdroitHand" in _stderr_of(f"{table}import sys; print(n['gymnasium_robotics'][{version}], file=sys.stderr)")
    assert _stderr_of(f"{table}import sb3_actsafe; assert {version} not in n['gymnasium_robotics']") == ""
    from farama_notifications import notifications

    notifications.setdefault("some_project", {})["1.0"] = "a notice that matters"
    assert drop_adroit_notice() is False, "already dropped on import sb3_actsafe"
    assert notifications["some_project"]["1.0"] == "a notice that matters"
