"""The one training harness (:mod:`benchmarks.harness`): every run writes one folder layout and resumes from its
checkpoint; a run killed mid-way completes with the episodes of both parts and none twice; a resume with another
configuration is refused; ``--set`` makes a tried configuration under ``ablations/``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pandas as pd
import pytest

from benchmarks import harness
from benchmarks.runner import ROOT, Run
from benchmarks.suites.baselines_pointgoal import ALGOS

#: a small ActSafe on SafePendulum-v0 (200-step episodes): warm-up for the first episode, a refit after each
TINY = dict(
    learning_starts=200,
    exploration_steps=300,
    train_freq=200,
    batch_size=32,
    population=8,
    horizon=3,
    iterations=1,
    n_members=2,
    model_epochs=2,
    policy_kwargs={"net_arch": [16]},
)
#: what every summary.json has, which the reports read
SUMMARY_KEYS = {"env_id", "algo", "seed", "total_env_steps", "warmup_env_steps", "final_evaluation", "safety"}


def tiny_actsafe(folder: str | Path, env_steps: int = 600, **changes: object) -> Run:
    """Three 200-step pendulum episodes by default, a checkpoint after each."""
    run = Run("toy", "actsafe", "SafePendulum-v0", 0, env_steps, Path(folder), config=TINY, checkpoint_every=200)
    return replace(run, eval_episodes=1, **changes)  # type: ignore[arg-type]


def tiny_cpo(folder: Path, env_steps: int = 1024) -> Run:
    config = {**ALGOS["cpo"][1], "n_steps": 256, "cost_limit": 25.0}
    return Run("toy", "cpo", "SafePendulum-v0", 0, env_steps, folder, "CPO", config, checkpoint_every=256, eval_episodes=1)


def _summary(folder: Path) -> dict:
    return json.loads((folder / "summary.json").read_text())


def test_an_actsafe_run_writes_the_layout_and_refuses_another_configuration(tmp_path: Path) -> None:
    run = tiny_actsafe(tmp_path / "actsafe_seed0")
    summary = harness.train(run)
    folder = run.folder
    assert {p.name for p in folder.iterdir()} == {
        "config.json",
        "episodes.csv",
        "diagnostics.csv",
        "state.json",
        "summary.json",
        "checkpoint.zip",
    }, "a finished run keeps its model, not its replay buffer"
    episodes, diagnostics = pd.read_csv(folder / "episodes.csv"), pd.read_csv(folder / "diagnostics.csv")
    assert episodes[["step", "length"]].values.tolist() == [[200, 200], [400, 200], [600, 200]]
    assert diagnostics["step"].tolist() == [200, 400, 600] and diagnostics["cost"].tolist() == episodes["cost"].tolist()
    assert SUMMARY_KEYS <= set(summary) and summary == _summary(folder)
    assert summary["total_env_steps"] == 600 and summary["warmup_env_steps"] == 200
    assert {"episodes", "mean_return", "mean_cost", "returns", "costs"} <= set(summary["final_evaluation"])
    assert set(summary["safety"]) >= {"cumulative_cost", "violating_episodes", "warmup_cumulative_cost"}
    assert summary["safety"]["cumulative_cost"] == pytest.approx(episodes["cost"].sum())
    assert json.loads((folder / "config.json").read_text()) == harness.run_config(run)
    with pytest.raises(SystemExit, match="another configuration"):
        harness.train(replace(run, config={**TINY, "horizon": 4}, env_steps=800))


def test_a_run_killed_after_its_first_checkpoint_resumes_with_both_parts_episodes_once(tmp_path: Path) -> None:
    code = (
        "from tests.test_benchmark_harness import tiny_actsafe; from benchmarks.harness import train; "
        "train(tiny_actsafe('actsafe_seed0'))"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    process = subprocess.Popen([sys.executable, "-c", code], cwd=tmp_path, env=env)
    folder = tmp_path / "actsafe_seed0"
    deadline = time.monotonic() + 240
    while not ((folder / "state.json").exists() and json.loads((folder / "state.json").read_text())["agent_steps"] >= 200):
        assert process.poll() is None and time.monotonic() < deadline, "the run ended before its first checkpoint"
        time.sleep(0.05)
    process.kill()
    process.wait()
    steps = json.loads((folder / "state.json").read_text())["agent_steps"]
    assert steps < 600 and not (folder / "summary.json").exists()
    # an episode written after the checkpoint (the kill between the CSV and state.json) is dropped on resume
    with open(folder / "episodes.csv", "a", newline="") as f:
        f.write(f"{steps + 200},-1.0,0.0,200\r\n")

    os.chdir(tmp_path)
    try:
        summary = harness.train(tiny_actsafe("actsafe_seed0"))
    finally:
        os.chdir(ROOT)
    episodes = pd.read_csv(folder / "episodes.csv")
    assert episodes["step"].tolist() == [200, 400, 600], "each episode once, those of both parts"
    assert pd.read_csv(folder / "diagnostics.csv")["step"].tolist() == [200, 400, 600]
    assert summary["total_env_steps"] == 600 and -1.0 not in episodes["return"].tolist()


def test_evaluations_during_training_are_kept_in_the_state_and_the_summary(tmp_path: Path) -> None:
    run = tiny_actsafe(tmp_path / "actsafe_seed0", eval_at=(400,))
    assert harness.run_config(run)["eval_at_agent_steps"] == [400]
    summary = harness.train(run)
    assert [evaluation["env_steps"] for evaluation in summary["evaluations"]] == [400, 600]
    with pytest.raises(SystemExit, match="multiple of the chunk"):
        harness.train(tiny_actsafe(tmp_path / "other", eval_at=(300,)))


def test_a_resume_needs_its_checkpoint(tmp_path: Path) -> None:
    run = tiny_actsafe(tmp_path / "actsafe_seed0")
    run.folder.mkdir()
    (run.folder / "config.json").write_text(json.dumps(harness.run_config(run)))
    (run.folder / "state.json").write_text(json.dumps({"agent_steps": 200, "wall_s": 1.0}))
    with pytest.raises(SystemExit, match=r"checkpoint.zip or checkpoint_buffer.pkl.gz cannot be found"):
        harness.train(run)


def test_a_run_that_keeps_no_model_deletes_it_when_complete(tmp_path: Path) -> None:
    run = tiny_actsafe(tmp_path / "actsafe-greedy_seed0", 200, keep_model=False)
    harness.train(run)
    assert {p.name for p in run.folder.iterdir()} == {
        "config.json",
        "episodes.csv",
        "diagnostics.csv",
        "state.json",
        "summary.json",
    }


def test_a_baseline_resumes_to_a_longer_run_with_one_line_ending(tmp_path: Path) -> None:
    folder = tmp_path / "cpo_seed0"
    first = harness.train(tiny_cpo(folder))
    assert SUMMARY_KEYS <= set(first) and first["total_env_steps"] == 1024 and first["warmup_env_steps"] == 0
    assert {"checkpoint.zip", "checkpoint_vecnormalize.pkl", "state.json"} <= {p.name for p in folder.iterdir()}
    (folder / "summary.json").unlink()  # the run made longer: it resumes from its checkpoint at 1024
    resumed = harness.train(tiny_cpo(folder, 1536))
    assert resumed["total_env_steps"] == 1536 and (folder / "logs" / "part1" / "progress.csv").exists()
    episodes = pd.read_csv(folder / "episodes.csv")
    # the episode running at the checkpoint starts again on the resume's fresh env
    assert episodes["step"].tolist() == [200, 400, 600, 800, 1000, 1224, 1424] and episodes["length"].eq(200).all()
    data = (folder / "episodes.csv").read_bytes()
    assert data.count(b"\n") == data.count(b"\r\n") == 8, "the resumed CSV keeps one line ending throughout"


def test_the_planner_on_the_true_dynamics_trains_nothing(tmp_path: Path) -> None:
    from benchmarks.suites.safe_pendulum import SUITE_DEFAULTS

    config = {**SUITE_DEFAULTS, **TINY, "cost_model": "known"}
    run = tiny_actsafe(
        tmp_path / "reference_seed0", 0, config=config, true_dynamics="benchmarks.suites.safe_pendulum:true_dynamics"
    )
    summary = harness.train(run)
    assert summary["total_env_steps"] == 0 and set(summary["safety"].values()) == {None}
    assert len(summary["final_evaluation"]["returns"]) == 1 and summary["planner_calls_per_s"] > 0


def test_set_makes_a_tried_configuration_with_its_ablation_json(tmp_path: Path) -> None:
    results = Path("benchmarks/results/toy")
    run = tiny_cpo(results / "cpo_seed0")
    tried = harness.with_overrides(run, ["critic_l2_coef=0.001", "cg_max_steps=5"], results, tmp_path)
    label = results / "ablations" / "cg_max_steps=5,critic_l2_coef=0.001"
    assert tried.folder == label / "cpo_seed0"
    assert tried.config == {**run.config, "critic_l2_coef": 0.001, "cg_max_steps": 5}
    ablation = json.loads((tmp_path / label / "ablation.json").read_text())
    assert ablation["runs"]["cpo"]["overrides"] == {"critic_l2_coef": 0.001, "cg_max_steps": 5}
    assert ablation["runs"]["cpo"]["base"] == json.loads(json.dumps(dict(run.config)))
    assert harness.with_overrides(run, ["learning_rate=lin_1e-4"], results).config["learning_rate"] == "lin_1e-4"


@pytest.mark.parametrize(
    ("item", "message"),
    [
        ("critic_l2=0.1", r"'critic_l2' is not an argument of CPO\. Its arguments: .*critic_l2_coef"),
        ("n_epochs=5", r"'n_epochs' is not an argument of CPO"),
        ("seed=3", r"'seed' is set by the harness \(the run's seed\)"),
        ("target_kl", r"expected key=value"),
        ("target_kl=[0.1", r"not a Python literal"),
        ("target_kl=0.01", r"target_kl=0.01 is already the value in the config of"),
    ],
)
def test_a_bad_override_is_refused_clearly(tmp_path: Path, item: str, message: str) -> None:
    with pytest.raises(SystemExit, match=message):
        harness.with_overrides(
            tiny_cpo(Path("benchmarks/results/toy/cpo_seed0")), [item], Path("benchmarks/results/toy"), tmp_path
        )
    assert not list(tmp_path.iterdir()), "a refused override writes nothing"


def test_an_override_given_twice_is_refused() -> None:
    with pytest.raises(SystemExit, match="'target_kl' is given twice"):
        harness.with_overrides(
            tiny_cpo(Path("benchmarks/results/toy/cpo_seed0")),
            ["target_kl=0.02", "target_kl=0.03"],
            Path("benchmarks/results/toy"),
        )


@pytest.mark.parametrize("algo", ["ppolag-gradient", "ppolag-pid"])
def test_ppolag_entries_decay_the_learning_rate_linearly(algo: str) -> None:
    algo_class, kwargs = ALGOS[algo]
    model = algo_class("MlpPolicy", harness.make_env("SafePendulum-v0", 0), **harness.with_schedules(kwargs))
    # SB3's progress_remaining runs from 1 to 0 over the run
    assert [model.lr_schedule(p) for p in (1.0, 0.25, 0.0)] == pytest.approx([3e-4, 7.5e-5, 0.0])


def test_a_learning_rate_string_must_be_a_linear_schedule() -> None:
    assert harness.with_schedules({"learning_rate": 1e-3}) == {"learning_rate": 1e-3}
    for bad in ("exp_1e-3", "lin_fast"):
        with pytest.raises(ValueError, match=rf"{bad!r}.*'lin_<initial>'"):
            harness.with_schedules({"learning_rate": bad})


def test_a_coordinate_id_has_the_error_of_each_object_group_and_a_lidar_id_none() -> None:
    from sb3_actsafe.envs.safety_gym_coordinates import ROBOT_SENSOR_DIMS

    sensors = ROBOT_SENSOR_DIMS["Point"]
    dims = harness.object_dims("SafetyPointGoal1Coordinates-v0")
    assert dims["goal"] == slice(sensors, sensors + 2) and dims["hazards"] == slice(sensors + 2, sensors + 18)
    assert {"push_box", "pillars"} <= set(harness.object_dims("SafetyPointPush1Coordinates-v0"))
    assert harness.object_dims("SafetyPointGoal1Gymnasium-v0") == {}


def test_timed_plan_calls_repeat_for_the_same_seed_and_not_for_another() -> None:
    import torch

    from benchmarks.common import timed_plan_calls
    from sb3_actsafe.actsafe import ActSafe
    from sb3_actsafe.common.type_aliases import Phase

    model = ActSafe(
        "MlpPolicy", "SafePendulum-v0", seed=0, policy_kwargs={"horizon": 4, "population": 8, "iterations": 1}, device="cpu"
    )
    obs = torch.tensor([[-1.0, 0.0, 0.0]])
    first, seconds = timed_plan_calls(model.policy, obs, Phase.EXPLOITATION, 3, seed=1)
    again, _ = timed_plan_calls(model.policy, obs, Phase.EXPLOITATION, 3, seed=1)
    other, _ = timed_plan_calls(model.policy, obs, Phase.EXPLOITATION, 3, seed=2)
    assert len(first) == 3 and seconds > 0
    assert all(torch.equal(a.plan, b.plan) for a, b in zip(first, again, strict=True))
    assert not all(torch.equal(a.plan, b.plan) for a, b in zip(first, other, strict=True))
