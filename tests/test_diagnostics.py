"""ActSafe's per-episode planning diagnostics (issue 20, item 3)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from stable_baselines3.common.logger import configure

from sb3_actsafe import ActSafe
from sb3_actsafe.actsafe.diagnostics import EpisodeDiagnostics
from tests.test_actsafe import SMALL


def test_the_summary_compares_each_plan_with_the_cost_of_the_steps_it_covered() -> None:
    diagnostics = EpisodeDiagnostics(n_envs=1)
    diagnostics.stepped(np.array([1.0]), None, np.array([False]), step=1)  # a warm-up step: not planned
    costs = [0.0, 1.0, 1.0, 0.0]
    for t, cost in enumerate(costs):
        diagnostics.planned(np.array([0.5 * t]), np.array([t != 2]), np.array([min(2, len(costs) - t)]), np.array([t]))
        errors = np.array([[t, 2.0 * t]])
        diagnostics.stepped(np.array([cost]), errors, np.array([t == len(costs) - 1]), step=2 + t)
    (episode,) = diagnostics.finished
    assert episode["step"] == 5 and episode["planned_steps"] == 4
    assert episode["predicted_horizon_cost"] == pytest.approx(np.mean([0.0, 0.5, 1.0, 1.5]))
    # each plan covers min(2, steps left) steps from its own: 0 + 1, 1 + 1, 1 + 0, 0
    assert episode["realised_horizon_cost"] == pytest.approx(np.mean([1.0, 2.0, 1.0, 0.0]))
    assert episode["no_feasible_share"] == pytest.approx(0.25)
    assert episode["intrinsic_reward"] == pytest.approx(1.5)
    assert episode["one_step_error_per_dim"] == pytest.approx([1.5, 3.0])
    assert episode["one_step_error"] == pytest.approx(2.25)


def test_a_training_run_records_each_episode_and_logs_the_means(tmp_path: Path) -> None:
    model = ActSafe("MlpPolicy", "SafePendulum-v0", seed=0, **{**SMALL, "learning_starts": 100})
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(400, log_interval=1)
    first, second = model.diagnostics.finished
    assert (first["step"], second["step"]) == (200, 400)
    assert (first["planned_steps"], second["planned_steps"]) == (100, 200)
    assert all(0.0 <= episode["no_feasible_share"] <= 1.0 for episode in (first, second))
    assert len(first["one_step_error_per_dim"]) == 3 and first["one_step_error"] > 0
    # 100 planned steps of the first episode are expansion (to 200), whose plans seek the intrinsic reward
    assert first["intrinsic_reward"] > 0
    progress = pd.read_csv(tmp_path / "progress.csv")
    assert progress["diagnostics/realised_horizon_cost"].notna().sum() == 2
    assert progress["diagnostics/intrinsic_reward"].notna().sum() == 2
    assert progress["diagnostics/one_step_error"].dropna().iloc[-1] == pytest.approx(second["one_step_error"])
