"""``python -m benchmarks``: the suites' definitions name their committed runs, and the runner executes a suite on a local
Ray, skips what is complete, resumes a killed run from its checkpoint and reports a failed one."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

from benchmarks import __main__ as cli
from benchmarks.runner import ROOT, Run, execute, parse_seeds, select
from benchmarks.suites.definitions import SUITES
from tests.test_benchmark_safety_gym import TINY

ENV_ID = "SafetyPointGoal1Coordinates-v0"
# two episodes of 200 agent steps (ActionRepeat 5), a checkpoint after each
TOY = ("--total-agent-steps", "400", "--chunk", "200", "--eval-episodes", "1")


def _toy(seed: int, *settings: str) -> Run:
    argv = ("--seed", str(seed), "--out", "results", *TOY, "--set", *TINY, *settings)
    return Run(
        "toy", "actsafe", ENV_ID, seed, 2000, "benchmarks.suites.safety_gym", argv, Path("results") / f"actsafe_seed{seed}"
    )


def test_seeds_and_filters() -> None:
    assert parse_seeds("0-2,7") == [0, 1, 2, 7] and parse_seeds("3") == [3]
    with pytest.raises(ValueError, match="expected seeds"):
        parse_seeds("0..4")
    with pytest.raises(ValueError, match=r"'5-3' is a reversed range, which selects no seed; write 3-5"):
        parse_seeds("5-3")
    with pytest.raises(ValueError, match="expected seeds"):
        parse_seeds("")
    runs = SUITES["safety_gym"].runs()
    assert {(run.algo, run.seed) for run in select(runs, ["actsafe"], [4, 5])} == {("actsafe", 4), ("actsafe", 5)}
    assert {run.env_id for run in select(runs, envs=["SafetyCarGoal1Coordinates-v0"])} == {"SafetyCarGoal1Coordinates-v0"}
    with pytest.raises(SystemExit, match="--algo sac: not in this suite, which has actsafe, cpo"):
        select(runs, ["sac"])


def test_the_cli_names_what_is_wrong(capsys: pytest.CaptureFixture[str]) -> None:
    for argv, message in (
        (["run", "safety_gym", "--jobs", "0"], "--jobs 0: at least 1"),
        (["run", "no_such_suite"], "no suite 'no_such_suite'; the suites are safe_pendulum,"),
        (["run", "safety_gym", "--seeds", "x"], "expected seeds such as 0-4"),
        (["run", "safety_gym", "--root", "/no/such/checkout"], "no benchmarks/results under it"),
    ):
        with pytest.raises(SystemExit):
            cli.main(argv)
        assert message in capsys.readouterr().err


def test_jobs_and_an_address_are_refused_together() -> None:
    with pytest.raises(SystemExit, match="Pass one of the two"):
        execute(SUITES["safety_gym"].runs(), jobs=2, address="auto")


@pytest.mark.parametrize("name", ["safe_pendulum", "baselines_pointgoal", "safety_gym", "cartpole_sparse"])
def test_every_committed_run_is_a_run_of_its_suite(name: str) -> None:
    """Each run folder of the current configuration that is committed is defined, with a command that names its seed."""
    results = ROOT / "benchmarks" / "results" / name
    on_disk = {
        path.relative_to(ROOT)
        for path in [*results.glob("*_seed*"), *results.glob("*/*_seed*")]
        if path.is_dir() and "ablations" not in path.parts and "peers" not in path.parts
    }
    defined = {run.folder: run for run in SUITES[name].runs()}
    assert on_disk and on_disk <= set(defined), sorted(map(str, on_disk - set(defined)))
    for folder in on_disk:
        run = defined[folder]
        # what the harness recorded when the run started: its seed and, where it records one, its env id
        recorded = json.loads(
            next(ROOT / folder / file for file in ("config.json", "run.json") if (ROOT / folder / file).exists()).read_text()
        )
        assert recorded["seed"] == run.seed and recorded.get("env_id", run.env_id) == run.env_id, folder
    complete = [run for run in defined.values() if run.complete(ROOT / run.folder)]
    assert complete, f"{name}: no committed run is seen as complete"


def test_a_toy_suite_runs_on_local_ray_skips_when_rerun_and_resumes_a_killed_run(tmp_path: Path) -> None:
    ray = pytest.importorskip("ray", reason="ray is in the [benchmarks] extra that `make test` installs")
    runs = [_toy(0), _toy(1)]
    # run 0 is killed once its first chunk is checkpointed
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    process = subprocess.Popen([sys.executable, "-m", runs[0].module, *runs[0].argv], cwd=tmp_path, env=env)
    state = tmp_path / runs[0].folder / "state.json"
    deadline = time.monotonic() + 240
    while not (state.exists() and json.loads(state.read_text())["agent_steps"] == 200):
        assert process.poll() is None and time.monotonic() < deadline, "the run to kill ended before its first checkpoint"
        time.sleep(0.1)
    process.kill()
    process.wait()
    assert not (tmp_path / runs[0].folder / "summary.json").exists()

    broken = _toy(2, "no_such_setting=1")
    lines: list[str] = []
    status = execute([*runs, broken], jobs=2, root=tmp_path, echo=lines.append)
    assert [status[run] for run in runs] == ["complete", "complete"]
    assert status[broken].startswith("failed:") and "no_such_setting" in status[broken]
    assert "resuming" in (tmp_path / runs[0].log).read_text() and "resuming" not in (tmp_path / runs[1].log).read_text()
    for run in runs:
        episodes = pd.read_csv(tmp_path / run.folder / "episodes.csv")
        assert episodes["step"].tolist() == [1000, 2000]
        header = (tmp_path / run.log).read_text().splitlines()[0]
        # the runs wrote under tmp_path with the code of this checkout, and the log says so
        assert header.startswith("started at") and f"(code in {ROOT})" in header
    assert not ray.is_initialized()

    lines.clear()
    status = execute(runs, jobs=2, root=tmp_path, echo=lines.append)
    assert set(status.values()) == {"skipped (complete)"} and len(lines) == 2
    assert not ray.is_initialized()


def test_ctrl_c_stops_the_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A KeyboardInterrupt reaches the runner while it waits, and the local Ray it started goes down with its workers.

    Python's own SIGINT handler is set for the test: a process started as a background job of a non-interactive shell
    (``make test &``) inherits SIGINT ignored, and Python then installs none, so the test's signal would be lost."""
    ray = pytest.importorskip("ray", reason="ray is in the [benchmarks] extra that `make test` installs")
    (tmp_path / "sleeper.py").write_text(
        "import os, time\n\ndef main(argv):\n    open('pid', 'w').write(str(os.getpid()))\n    time.sleep(300)\n"
    )
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))
    run = Run("toy", "sleeper", ENV_ID, 0, 0, "sleeper", (), Path("sleeper_run"))

    def interrupt_once_running() -> None:
        deadline = time.monotonic() + 120
        while not (tmp_path / "pid").exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        os.kill(os.getpid(), signal.SIGINT)

    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        threading.Thread(target=interrupt_once_running, daemon=True).start()
        with pytest.raises(KeyboardInterrupt):
            execute([run], jobs=1, root=tmp_path, echo=lambda line: None)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert not ray.is_initialized()
    worker = int((tmp_path / "pid").read_text())
    deadline = time.monotonic() + 30
    while _alive(worker) and time.monotonic() < deadline:
        time.sleep(0.5)
    assert not _alive(worker), "the run's worker outlived the runner"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True
