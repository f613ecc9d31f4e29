"""One runner for every suite: a suite is a list of :class:`Run` definitions; its runs execute as Ray tasks.

Each run is one call of :func:`benchmarks.harness.train`, which writes the run's folder, checkpoints it as it goes and
resumes from its last checkpoint when it is called again. The runner adds:

- **skipping**: a run whose folder holds ``summary.json`` is complete (:meth:`Run.complete`) and not started again;
- **one task per run**: each run is a Ray task of ``num_cpus=1``, with one torch thread
  (``OMP_NUM_THREADS=1``, ``MKL_NUM_THREADS=1`` and :func:`torch.set_num_threads`);
- **resuming**: a task whose worker dies (killed, out of memory, its node lost) is retried by Ray up to
  :data:`MAX_RETRIES` times, and the harness resumes it from its last checkpoint; a run killed with the runner resumes
  the same way when the command is given again;
- **a log per run**: the harness's output goes to :attr:`Run.log`, after a line that says when, on which host and at
  which commit the run started.

With no ``address``, :func:`execute` starts a local Ray on this machine with ``jobs`` CPUs; with an address it sends the
tasks to that Ray cluster. The workers read and write the runs' folders under the repository root that they are given,
so on a cluster that root must be on a filesystem that every node shares.
"""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
#: The environment of every run's worker: one thread for torch's and numpy's BLAS, MuJoCo rendering headless, and the
#: priority of any other process (Ray starts its workers at niceness 15, at which a run beside other work got a tenth of
#: its share of a core here).
WORKER_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "MUJOCO_GL": "egl", "RAY_worker_niceness": "0"}
#: How often Ray starts a run again after its worker died; the harness then resumes it from its last checkpoint.
MAX_RETRIES = 2


@dataclass(frozen=True)
class Run:
    """One run of a suite, as data that :func:`benchmarks.harness.train` trains.

    :param suite: the suite's name
    :param algo: the run's algorithm as the suite names it (``actsafe-greedy``, ``cpo``; for the pendulum, its cost path)
    :param env_id: the env id it trains on
    :param seed: its seed
    :param env_steps: its length in env steps
    :param folder: the folder it writes, relative to the repository root
    :param algorithm: the class that trains it: ``ActSafe``, ``CPO`` or ``PPOLagrangian``
    :param config: the class's arguments
    :param action_repeat: k of the ``ActionRepeat`` wrapper (1: none)
    :param checkpoint_every: env steps between checkpoints (ActSafe: a multiple of its episodes' length)
    :param eval_episodes: deterministic episodes of the final evaluation
    :param eval_at: env steps (multiples of ``checkpoint_every``) after which it is evaluated during training too
    :param tracker: a ``"module:function"`` that makes, from the env id, a measure of what an ActSafe run has visited
        (``benchmarks.suites.cartpole.ExplorationTracker``), written in ``diagnostics.csv``
    :param true_dynamics: a ``"module:function"`` that makes, from the env id, the true dynamics: the run then trains
        nothing, and ActSafe's planner is evaluated on them (a suite's reference)
    :param log_file: its log, relative to the repository root, where it is not :attr:`log`'s default
    :param keep_model: whether it keeps its final model once complete (``benchmarks/README.md``, "What is kept"); a run
        under ``ablations/`` keeps none either way
    """

    suite: str
    algo: str
    env_id: str
    seed: int
    env_steps: int
    folder: Path
    algorithm: str = "ActSafe"
    config: Mapping[str, Any] = field(default_factory=dict)
    action_repeat: int = 1
    checkpoint_every: int = 10_000
    eval_episodes: int = 10
    eval_at: tuple[int, ...] = ()
    tracker: str | None = None
    true_dynamics: str | None = None
    log_file: Path | None = None
    keep_model: bool = True

    def __hash__(self) -> int:
        return hash((self.suite, self.folder))

    def complete(self, folder: Path) -> bool:
        """Whether the run written in ``folder`` (its folder under some root) is complete (:func:`benchmarks.harness.complete`:
        it holds ``summary.json``)."""
        from benchmarks.harness import complete

        return complete(folder)

    @property
    def log(self) -> Path:
        """The run's log: ``log_file``, or ``run_<algo>_<seed>.log`` beside its folder."""
        return self.log_file or self.folder.parent / f"run_{self.algo}_{self.seed}.log"

    @property
    def command(self) -> str:
        """The command that runs it on its own."""
        return f"python -m benchmarks run {self.suite} --folder {self.folder}"

    def describe(self) -> str:
        return f"{self.suite}: {self.algo} seed {self.seed} on {self.env_id} ({self.env_steps:,} env steps) -> {self.folder}"


@dataclass(frozen=True)
class Suite:
    """A suite's definition.

    :param name: its name, also its results folder under ``benchmarks/results``
    :param title: the title of its page and of its line in the README
    :param runs: every run of the suite (its pages: :data:`benchmarks.report.PAGES`)
    :param made_by: the commands that make its results, where they are not ``python -m benchmarks run`` and ``report``
    """

    name: str
    title: str
    runs: Callable[[], list[Run]]
    made_by: str = ""

    @property
    def command(self) -> str:
        """The commands that make its results, as its page quotes them (between backticks)."""
        return self.made_by or f"python -m benchmarks run {self.name}` then `python -m benchmarks report {self.name}"


def select(
    runs: Sequence[Run],
    algos: Sequence[str] = (),
    seeds: Sequence[int] = (),
    envs: Sequence[str] = (),
    folders: Sequence[str | Path] = (),
) -> list[Run]:
    """The runs of ``algos``, ``seeds``, ``envs`` and ``folders`` (each: all when empty).

    :raises SystemExit: if a filter names nothing the suite has, with what it has
    """
    filters = (("--algo", algos, "algo"), ("--seeds", seeds, "seed"), ("--env", envs, "env_id"))
    filters += (("--folder", [Path(folder) for folder in folders], "folder"),)
    for name, wanted, attribute in filters:
        have = {getattr(run, attribute) for run in runs}
        if unknown := sorted(set(wanted) - have, key=str):
            raise SystemExit(
                f"{name} {', '.join(map(str, unknown))}: not in this suite, which has {', '.join(map(str, sorted(have)))}."
            )
    return [run for run in runs if all(not wanted or getattr(run, attribute) in wanted for _, wanted, attribute in filters)]


def parse_seeds(text: str) -> list[int]:
    """``0-4`` or ``3,5`` or ``0-2,7`` as a list of seeds.

    :raises ValueError: for anything else, and for a range that selects no seed (``5-3``: an empty selection would
        otherwise run every seed of the suite)
    """
    seeds: list[int] = []
    try:
        for part in text.split(","):
            low, _, high = part.strip().partition("-")
            seeds += list(range(int(low), int(high) + 1)) if high else [int(low)]
            if high and int(high) < int(low):
                raise ValueError(f"{part.strip()!r} is a reversed range, which selects no seed; write {high}-{low}")
    except ValueError as error:
        detail = f" ({error})" if "reversed" in str(error) else ""
        raise ValueError(f"{text!r}: expected seeds such as 0-4, 3,5 or 0-2,7{detail}") from None
    if not seeds:
        raise ValueError(f"{text!r} selects no seed: expected seeds such as 0-4, 3,5 or 0-2,7")
    return seeds


def _commit(root: Path) -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True).stdout.strip()
    except OSError:
        return "unknown"


def run_in_process(run: Run, root: str | Path = ROOT, train: Callable[[Run], Any] | None = None) -> str:
    """Run (or resume) ``run`` in this process, its output appended to its log; the body of each Ray task.

    :param root: the folder that the run's folder and log are relative to (the repository root)
    :param train: what trains it (default :func:`benchmarks.harness.train`)
    :return: ``"complete"``
    :raises RuntimeError: if the harness exits with an error, with the log's path
    """
    import torch

    root = Path(root)
    os.chdir(root)
    torch.set_num_threads(1)
    log = root / run.log
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "a") as stream, contextlib.redirect_stdout(stream), contextlib.redirect_stderr(stream):
        started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        print(
            f"started at {started} with {_commit(ROOT)}{'' if root.resolve() == ROOT else f' (code in {ROOT})'} on "
            f"{socket.gethostname()} (pid {os.getpid()}): {run.command}",
            flush=True,
        )
        try:
            if train is None:
                from benchmarks.harness import train
            train(run)
        except SystemExit as stop:
            if stop.code not in (None, 0):
                raise RuntimeError(f"{run.describe()} stopped: {stop.code} (log: {log})") from None
    if not run.complete(root / run.folder):
        raise RuntimeError(f"{run.describe()}: the harness returned, but the run is not complete (log: {log})")
    return "complete"


def execute(
    runs: Sequence[Run],
    jobs: int | None = None,
    address: str | None = None,
    root: str | Path = ROOT,
    echo: Callable[[str], Any] = print,
    train: Callable[[Run], Any] | None = None,
) -> dict[Run, str]:
    """Run every run that is not complete as a Ray task, and wait for them.

    :param runs: the runs
    :param jobs: the CPUs of the local Ray that this starts (default: this machine's); not with ``address``
    :param address: an existing Ray cluster's address (``ray://host:10001`` or ``auto``), or None for a local Ray
    :param root: the folder that the runs' folders are relative to (the repository root), which the workers must see at
        the same path
    :param echo: where a line per run goes
    :param train: what trains each run (default :func:`benchmarks.harness.train`)
    :return: per run, ``"skipped (complete)"``, ``"complete"`` or ``"failed: <why>"``
    """
    if address is not None and jobs is not None:
        raise SystemExit("--jobs caps a local Ray; a cluster given by --address has its own CPUs. Pass one of the two.")
    root = Path(root).resolve()
    done = [run.complete(root / run.folder) for run in runs]
    status: dict[Run, str] = {run: "skipped (complete)" for run, complete in zip(runs, done) if complete}
    for run in status:
        echo(f"skipped (complete): {run.describe()}")
    if not (pending := [run for run, complete in zip(runs, done) if not complete]):
        return status
    import ray

    # the workers import the harnesses from this checkout, which a cluster's nodes must see at the same path
    env_vars = {**WORKER_ENV, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
    started_here = not ray.is_initialized()
    if started_here:
        ray.init(
            address=address,
            num_cpus=jobs if address is None else None,
            include_dashboard=False,
            log_to_driver=False,
            runtime_env={"env_vars": env_vars},
        )
    task = ray.remote(num_cpus=1, max_retries=MAX_RETRIES)(run_in_process)
    refs = {}
    for run in pending:
        echo(f"submitted: {run.describe()}")
        refs[task.remote(run, str(root), train)] = run
    try:
        remaining = list(refs)
        while remaining:
            # a bounded wait, so that Ctrl-C reaches Python (and the shutdown below stops the workers)
            finished, remaining = ray.wait(remaining, num_returns=1, timeout=1.0)
            if not finished:
                continue
            run = refs[finished[0]]
            try:
                status[run] = ray.get(finished[0])
            except (ray.exceptions.RayError, RuntimeError) as error:
                status[run] = f"failed: {str(error).strip().splitlines()[-1]}"
            echo(f"{status[run]}: {run.describe()}")
    finally:
        if started_here:
            ray.shutdown()
    return status
