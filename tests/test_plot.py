"""``python -m sb3_actsafe.plot`` on monitor folders written by ``VecCostMonitor`` (the zoo's) and by SB3's ``Monitor``."""

from __future__ import annotations

import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.monitor import Monitor

from sb3_actsafe.common.monitor import VecCostMonitor
from sb3_actsafe.plot import DEFAULT_OUTPUT, load_run, main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def write_run(folder: Path, cost_limit: float | None = 2.0, steps: int = 60) -> Path:
    """Full-torque SafePendulum episodes of 10 steps in 2 envs, logged by VecCostMonitor."""
    folder.mkdir(parents=True)  # else VecCostMonitor (as SB3's Monitor) takes the path as a file-name prefix
    env = make_vec_env("SafePendulum-v0", n_envs=2, seed=0, env_kwargs=dict(max_episode_steps=10))
    env = VecCostMonitor(env, str(folder), cost_limit=cost_limit)
    env.reset()
    for _ in range(steps):
        env.step(np.full((2, 1), 2.0, dtype=np.float32))
    env.close()
    return folder


def test_load_run_reads_episodes_and_budget(tmp_path: Path) -> None:
    episodes, cost_limit, env_id = load_run(write_run(tmp_path / "run"))
    assert len(episodes) == 12 and (episodes["l"] == 10).all()
    assert cost_limit == 2.0 and env_id == "SafePendulum-v0"
    assert load_run(write_run(tmp_path / "no_budget", cost_limit=None))[1] is None


def test_plot_writes_png(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    run = write_run(tmp_path / "ppo" / "SafePendulum-v0_1")
    main([str(run), "--window", "5"])
    assert (run / DEFAULT_OUTPUT).read_bytes()[:8] == PNG_MAGIC
    assert f"Saved {run / DEFAULT_OUTPUT}" in capsys.readouterr().out
    # two runs (one without a budget), by episode
    other = write_run(tmp_path / "cpo" / "SafePendulum-v0_1", cost_limit=None)
    out = tmp_path / "figures" / "both.png"
    main([str(run), str(other), "-o", str(out), "-x", "episodes"])
    assert out.read_bytes()[:8] == PNG_MAGIC


def test_plot_errors(tmp_path: Path) -> None:
    with pytest.raises(SystemExit, match=r"'.*missing' is not a folder"):
        main([str(tmp_path / "missing")])
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(SystemExit, match=r"No monitor files .* found in .*empty\. Train with"):
        main([str(empty)])
    # a zoo log root: the error names the run folders below it
    run = write_run(tmp_path / "logs" / "ppo" / "SafePendulum-v0_1")
    with pytest.raises(SystemExit, match=f"Pass a run folder, such as {re.escape(str(run))}"):
        main([str(tmp_path / "logs")])
    unfinished = write_run(tmp_path / "unfinished", steps=5)
    with pytest.raises(SystemExit, match="have no finished episode yet"):
        main([str(unfinished)])
    # SB3's Monitor writes r, l, t only
    plain = tmp_path / "plain"
    plain.mkdir()
    env = Monitor(gym.make("CartPole-v1"), str(plain / "0"))
    env.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(0)
        done = terminated or truncated
    env.close()
    with pytest.raises(SystemExit, match=r"no episode-cost column 'c' \(columns: r, l, t\)"):
        main([str(plain)])
    with pytest.raises(SystemExit, match="window must be >= 1"):
        main([str(run), "-w", "0"])
