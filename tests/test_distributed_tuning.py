"""Distributed ``-optimize``: several ``python -m sb3_actsafe.train`` workers on one Optuna study (``--storage``).

Two worker processes share a journal file (``--storage <path>.log --study-name NAME``); the study then holds both
workers' trials, scored by the cost-penalised objective. The checks of :func:`sb3_actsafe.zoo.join_study` (a name is
needed, one ``--cost-penalty`` per study, a maximised study) run in-process.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import optuna
import pytest
import yaml

from sb3_actsafe import zoo
from sb3_actsafe.train import main as train_main

ENV = "SafePendulum-v0"
STUDY = "pendulum_ppolag"
PENALTY = 2.0
#: (seed, n_trials) of each worker: different counts, so the total tells the workers' trials apart
WORKERS = ((0, 2), (1, 1))
#: 200-step eval episodes of the untrained policy: each is over a budget of 0 with probability ~0.45
EVAL_EPISODES = 2


def tiny_conf(tmp_path: Path) -> Path:
    """A PPO-Lagrangian entry whose trials train one rollout (the sampler sets ``n_steps``) with a budget of 0."""
    path = tmp_path / "ppo_lagrangian.yml"
    entry = {"policy": "MlpPolicy", "n_envs": 1, "n_timesteps": 1024, "cost_limit": 0.0}
    path.write_text(yaml.safe_dump({ENV: entry}))
    return path


def journal(path: Path) -> optuna.storages.JournalStorage:
    return optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(path)))


def worker_command(conf: Path, storage: Path, seed: int, n_trials: int) -> list[str]:
    return [
        sys.executable,
        "-m",
        "sb3_actsafe.train",
        "--algo",
        "ppo_lagrangian",
        "--env",
        ENV,
        "-conf",
        str(conf),
        "-f",
        "logs",
        "--num-threads",
        "1",
        "--seed",
        str(seed),
        "-optimize",
        "--storage",
        str(storage),
        "--study-name",
        STUDY,
        "--n-trials",
        str(n_trials),
        "--n-evaluations",
        "1",
        "--eval-episodes",
        str(EVAL_EPISODES),
        "--sampler",
        "random",
        "--pruner",
        "median",
        "--no-optim-plots",
        "--cost-penalty",
        str(PENALTY),
    ]


def test_two_workers_share_one_journal_study(tmp_path: Path) -> None:
    conf = tiny_conf(tmp_path)
    storage = tmp_path / "tuning" / "study.log"  # the folder does not exist yet: the workers create it
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    logs = [tmp_path / f"worker{rank}.txt" for rank in range(len(WORKERS))]
    procs = []
    for (seed, n_trials), log in zip(WORKERS, logs):
        with log.open("w") as out:
            command = worker_command(conf, storage, seed, n_trials)
            procs.append(subprocess.Popen(command, cwd=tmp_path, env=env, stdout=out, stderr=subprocess.STDOUT))
    try:
        codes = [proc.wait(timeout=180) for proc in procs]
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
    outputs = [log.read_text() for log in logs]
    assert codes == [0] * len(WORKERS), "\n\n".join(output[-3000:] for output in outputs)

    # each worker's own trials, from its log: disjoint trial numbers, as many as its --n-trials
    numbers = [{int(n) for n in re.findall(r"Trial (\d+) finished", output)} for output in outputs]
    assert [len(mine) for mine in numbers] == [n_trials for _, n_trials in WORKERS]
    assert not numbers[0] & numbers[1]

    study = optuna.load_study(storage=journal(storage), study_name=STUDY)
    assert study.directions == [optuna.study.StudyDirection.MAXIMIZE]
    assert study.user_attrs[zoo.COST_PENALTY_ATTR] == PENALTY
    complete = study.get_trials(states=[optuna.trial.TrialState.COMPLETE])
    assert len(study.trials) == len(complete) == sum(n_trials for _, n_trials in WORKERS)
    assert {trial.number for trial in complete} == numbers[0] | numbers[1]

    for trial in complete:
        attrs = trial.user_attrs
        assert attrs["cost_limit"] == 0.0 and attrs["cost_penalty"] == PENALTY
        expected = attrs["mean_return"] - PENALTY * max(0.0, attrs["mean_cost"] - attrs["cost_limit"])
        assert trial.value == pytest.approx(expected, rel=1e-6)
    # the penalty bites: an untrained pendulum policy spends some cost (each trial: 6 episodes, p ~ 0.45 each)
    assert any(trial.value < trial.user_attrs["mean_return"] for trial in complete)
    assert np.isfinite([trial.value for trial in complete]).all()
    # every worker wrote rl_zoo3's report of the whole study
    assert list((tmp_path / "logs" / "ppo_lagrangian").glob("report_*.csv"))


def test_join_study_refuses_an_unshareable_study(tmp_path: Path) -> None:
    path = str(tmp_path / "study.log")
    with pytest.raises(zoo.TuningSetupError, match="needs --study-name"):
        zoo.join_study(path, None, PENALTY)
    with pytest.raises(zoo.TuningSetupError, match="neither a journal file"):
        zoo.join_study(str(tmp_path / "study.db"), STUDY, PENALTY)

    study = zoo.join_study(path, STUDY, PENALTY)
    assert study.user_attrs[zoo.COST_PENALTY_ATTR] == PENALTY
    assert zoo.join_study(path, STUDY, PENALTY).study_name == STUDY  # a second worker, same objective
    assert zoo.join_study(path, STUDY, None).study_name == STUDY  # another algorithm: rl_zoo3's own objective
    with pytest.raises(zoo.TuningSetupError, match=r"--cost-penalty 2, this worker with 100: pass --cost-penalty 2"):
        zoo.join_study(path, STUDY, 100.0)

    optuna.create_study(storage=journal(Path(path)), study_name="minimised", direction="minimize")
    with pytest.raises(zoo.TuningSetupError, match="direction"):
        zoo.join_study(path, "minimised", PENALTY)


def test_sqlite_url_opens_an_rdb_storage(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'study.sqlite3'}"
    assert isinstance(zoo.optuna_storage(url), optuna.storages.RDBStorage)
    assert zoo.join_study(url, STUDY, PENALTY).user_attrs[zoo.COST_PENALTY_ATTR] == PENALTY
    with pytest.raises(zoo.TuningSetupError, match=r"cannot open the database"):
        zoo.optuna_storage("nosuchdialect://host/db", attempts=1)


def test_cli_storage_without_study_name_exits(tmp_path: Path) -> None:
    argv = ["--algo", "ppo_lagrangian", "--env", ENV, "-conf", str(tiny_conf(tmp_path)), "-f", str(tmp_path / "logs")]
    storage = ["-optimize", "--storage", str(tmp_path / "study.log"), "--n-trials", "1", "--num-threads", "1"]
    with pytest.raises(SystemExit, match="needs --study-name NAME"):
        train_main([*argv, *storage])
    assert not (tmp_path / "study.log").exists()
