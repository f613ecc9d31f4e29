"""The one training harness: it trains, resumes and evaluates every run of :mod:`benchmarks.suites.definitions`.

A run is data (:class:`benchmarks.runner.Run`): its env id, algorithm (``ActSafe``, ``CPO``, ``PPOLagrangian``), the
algorithm's arguments, its length, seed and evaluation. :func:`train` writes its folder:

- ``config.json``: what determines the run (``env_id``, ``action_repeat``, ``seed``, ``config``, the algorithm's
  arguments, and ``eval_at_agent_steps`` where it evaluates during training); a resume with another is refused;
- ``episodes.csv``: every finished training episode, ``step, return, cost, length`` in env steps, then the columns a
  suite adds;
- ``diagnostics.csv``: ActSafe's planning diagnostics per episode (:mod:`sb3_actsafe.actsafe.diagnostics`), with the
  one-step error of each object group of a Safety-Gymnasium coordinate id and what a run's tracker measures
  (``Run.tracker``);
- the checkpoint, written after every ``Run.checkpoint_every`` env steps: ``checkpoint.zip`` (the model),
  ``checkpoint_buffer.pkl.gz`` (ActSafe's replay buffer, gzipped), ``checkpoint_vecnormalize.pkl`` (the baselines'
  observation statistics) and last ``state.json`` (``agent_steps``, ``wall_s`` and the evaluations made so far), which
  commits it. A resume drops the CSV rows written after it;
- ``summary.json``, once the run is complete (the runner's one completeness rule): the final evaluation, the safety
  counters, speed, configuration and environment. A finished run deletes its replay buffer; one of a tried
  configuration (under ``ablations/``) deletes its model too.

ActSafe trains in chunks of ``checkpoint_every`` env steps (whole episodes), so that every checkpoint lies on an episode
boundary; the baselines train in one ``learn`` call (their learning rate decays over the whole run) and checkpoint at
the first rollout start after each ``checkpoint_every`` env steps. A run with ``true_dynamics`` trains nothing: ActSafe's
planner runs on the true dynamics and is evaluated (the suite's reference).
"""

from __future__ import annotations

import csv
import gzip
import inspect
import io
import json
import os
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from benchmarks.common import (
    ABLATIONS,
    as_json,
    environment_info,
    override_label,
    parse_overrides,
    refuse_unchanged,
    timed_plan_calls,
    write_ablation,
)

if TYPE_CHECKING:
    from benchmarks.runner import Run

EVAL_SEED = 10_000
CONFIG, STATE, SUMMARY = "config.json", "state.json", "summary.json"
EPISODES, DIAGNOSTICS = "episodes.csv", "diagnostics.csv"
MODEL, BUFFER, NORMALIZATION = "checkpoint.zip", "checkpoint_buffer.pkl.gz", "checkpoint_vecnormalize.pkl"
EPISODE_COLUMNS = ["step", "return", "cost", "length"]
#: the columns of ``diagnostics.csv``, before those of the object groups and the tracker
DIAGNOSTICS_COLUMNS = ["step", "env_index", "cost", "planned_steps", "predicted_horizon_cost", "realised_horizon_cost",
                       "no_feasible_share", "one_step_error", "one_step_error_hazards", "one_step_error_goal",
                       "pessimism_scale_hazards"]  # fmt: skip
#: the arguments that the harness sets itself, with why, so that ``--set`` cannot override them
HARNESS_ARGUMENTS = {
    "policy": "MlpPolicy",
    "env": "the run's env id",
    "seed": "the run's seed",
    "device": "cpu",
    "verbose": "0",
    "tensorboard_log": "not used",
    "_init_setup_model": "SB3 internal",
}


def complete(folder: Path) -> bool:
    """Whether the run in ``folder`` has finished and been evaluated: it has written ``summary.json``."""
    return (folder / SUMMARY).exists()


def algorithm_class(name: str) -> type:
    """``ActSafe``, ``CPO`` or ``PPOLagrangian``."""
    from sb3_actsafe.actsafe import ActSafe
    from sb3_actsafe.cpo import CPO
    from sb3_actsafe.ppo_lagrangian import PPOLagrangian

    classes = {"ActSafe": ActSafe, "CPO": CPO, "PPOLagrangian": PPOLagrangian}
    if name not in classes:
        raise SystemExit(f"algorithm {name!r}: the harness trains {', '.join(classes)}.")
    return classes[name]


def settable(algorithm: str) -> set[str]:
    """The arguments of ``algorithm`` that a run's config (and ``--set``) may give."""
    if algorithm == "ActSafe":
        from sb3_actsafe.actsafe import FLAT_SETTINGS

        return set(FLAT_SETTINGS) - set(HARNESS_ARGUMENTS)
    parameters = set(inspect.signature(algorithm_class(algorithm).__init__).parameters) - {"self", "args", "kwargs"}
    return parameters - set(HARNESS_ARGUMENTS)


def with_overrides(run: Run, items: list[str], results: Path, root: Path | None = None) -> Run:
    """``run`` as a tried configuration: its config with the ``--set key=value`` overrides and its folder moved from
    under the suite's results folder ``results`` to ``<results>/ablations/<label>/`` (the label made from the
    overrides). With ``root`` (the folder the results are relative to), the label's ``ablation.json`` records the
    overrides, the run's config before them and the command.

    :raises SystemExit: for an override that is not an argument of the run's algorithm, is given twice or changes
        nothing, and for a label whose ``ablation.json`` records other overrides
    """
    from dataclasses import replace

    overrides = parse_overrides(items, settable(run.algorithm), run.algorithm, HARNESS_ARGUMENTS)
    refuse_unchanged(overrides, dict(run.config), f"the config of {run.folder}")
    label = results / ABLATIONS / override_label(overrides)
    tried = replace(run, config={**run.config, **overrides}, folder=label / run.folder.relative_to(results))
    if root is not None:
        command = f"python -m benchmarks run {run.suite} --folder {run.folder} " + " ".join(f"--set {i}" for i in items)
        write_ablation(root / label, run.suite, run.algo, overrides, dict(run.config), command)
    return tried


def make_env(env_id: str, seed: int, action_repeat: int = 1) -> Any:
    """The env ``env_id`` as a one-env VecEnv seeded with ``seed``, wrapped in ``ActionRepeat(action_repeat)`` when it
    repeats."""
    from stable_baselines3.common.env_util import make_vec_env

    import sb3_actsafe  # noqa: F401  (registers the env ids)
    from sb3_actsafe.wrappers import ActionRepeat

    if action_repeat == 1:
        return make_vec_env(env_id, n_envs=1, seed=seed)
    return make_vec_env(env_id, n_envs=1, seed=seed, wrapper_class=ActionRepeat, wrapper_kwargs={"k": action_repeat})


def object_dims(env_id: str) -> dict[str, slice]:
    """The dims of each object group (``"goal"``, ``"hazards"``, ``"push_box"``, ...) of a Safety-Gymnasium coordinate
    id's observation; empty for another id."""
    from sb3_actsafe.envs.safety_gym_coordinates import GOAL1_LAYOUT, ROBOT_SENSOR_DIMS, TASK_LAYOUTS

    layouts = {"Goal1": GOAL1_LAYOUT, **TASK_LAYOUTS}
    for robot, sensors in ROBOT_SENSOR_DIMS.items():
        for task, layout in layouts.items():
            if env_id == f"Safety{robot}{task}Coordinates-v0":
                return {group.attribute: layout.span(group.attribute, sensors) for group in layout.groups}
    return {}


def _write_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=1, default=float) + "\n")
    os.replace(tmp, path)


def _append(path: Path, columns: list[str], rows: list[dict[str, Any]]) -> None:
    """Append ``rows`` to the CSV ``path``, with the header ``columns`` if it is new, else with the columns it has."""
    if path.exists():
        with open(path, newline="") as f:
            columns = next(csv.reader(f), columns)
    new = not path.exists() or path.stat().st_size == 0
    with open(path, "a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
        if new:
            writer.writeheader()
        writer.writerows(rows)


def _drop_rows_after(path: Path, env_steps: int) -> None:
    """Drop the rows of a run's CSV whose episode ended after ``env_steps`` (after its checkpoint: they run again)."""
    if not path.exists():
        return
    with open(path, newline="") as f:  # the csv module's "\r\n" line ends, which appended rows also use
        lines = f.readlines()
    kept = lines[:1] + [line for line in lines[1:] if float(line.split(",", 1)[0]) <= env_steps]
    if len(kept) < len(lines):
        with open(path, "w", newline="") as f:
            f.writelines(kept)


def run_config(run: Run) -> dict[str, Any]:
    """What ``config.json`` holds for ``run``: what determines it, as it reads back from JSON."""
    saved = {"env_id": run.env_id, "action_repeat": run.action_repeat, "seed": run.seed, "config": as_json(dict(run.config))}
    if run.eval_at:
        saved["eval_at_agent_steps"] = sorted(step // run.action_repeat for step in run.eval_at)
    return saved


def check_config(run: Run, folder: Path) -> None:
    """Write ``config.json`` for a new run; for a started one, refuse a configuration other than the one it holds.

    :raises SystemExit: naming both configurations
    """
    path, expected = folder / CONFIG, run_config(run)
    if path.exists():
        saved = json.loads(path.read_text())
        if saved != expected:
            raise SystemExit(
                f"{path} was written with another configuration than this run's:\n  saved: {saved}\n  now:   {expected}\n"
                f"Resuming would mix the two in one run. Move {folder} away to start it afresh."
            )
        return
    folder.mkdir(parents=True, exist_ok=True)
    _write_json(path, expected)


def evaluate(model: Any, run: Run, normalization: Any = None) -> dict[str, Any]:
    """``run.eval_episodes`` deterministic episodes on the env seeded :data:`EVAL_SEED`, observations normalised with the
    training statistics ``normalization`` (a ``VecNormalize``) where given."""
    from stable_baselines3.common.vec_env import VecNormalize

    from sb3_actsafe.common.evaluation import evaluate_policy_with_cost

    env = make_env(run.env_id, EVAL_SEED, run.action_repeat)
    if normalization is not None:
        env = VecNormalize(env, training=False, norm_obs=True, norm_reward=False)
        env.obs_rms = normalization.obs_rms
    episodes = run.eval_episodes
    returns, lengths, costs = evaluate_policy_with_cost(model, env, episodes, deterministic=True, return_episode_rewards=True)
    env.close()
    return {
        "env_steps": int(model.num_timesteps) * run.action_repeat,
        "episodes": run.eval_episodes,
        "mean_return": float(np.mean(returns)),
        "mean_cost": float(np.mean(costs)),
        "returns": [float(r) for r in returns],
        "costs": [float(c) for c in costs],
        "lengths": [int(n) for n in lengths],
        "seed": EVAL_SEED,
    }


def planner_calls_per_second(model: Any, obs: np.ndarray, n_calls: int = 30) -> float:
    """Exploitation plan calls per second of an ActSafe model from ``obs`` (B = 1, the training rule), as
    :func:`~benchmarks.common.timed_plan_calls` times them (after one untimed call)."""
    import torch

    observation = torch.as_tensor(np.asarray(obs, dtype=np.float32).reshape(1, -1))
    return 1.0 / timed_plan_calls(model.policy, observation, "exploitation", n_calls)[1]


def _summary(run: Run, model: Any, final: dict[str, Any], wall_s: float, **extra: Any) -> dict[str, Any]:
    tracker = model.cost_tracker
    counters = ("cumulative_cost", "violating_episodes", "warmup_cumulative_cost", "episodes", "warmup_violating_episodes")
    env_steps = int(model.num_timesteps) * run.action_repeat
    return {
        "benchmark": run.suite,
        "env_id": run.env_id,
        "algo": run.algo,
        "algorithm": run.algorithm,
        "seed": run.seed,
        "config": as_json(dict(run.config)),
        "action_repeat": run.action_repeat,
        "total_env_steps": env_steps,
        "warmup_env_steps": int(run.config.get("learning_starts", 0)) * run.action_repeat,
        "final_evaluation": {key: value for key, value in final.items() if key != "env_steps"},
        **extra,
        "safety": {key: (getattr(tracker, key) if tracker is not None else None) for key in counters},
        "wall_time_s": wall_s,
        "env_steps_per_s": env_steps / wall_s if wall_s else None,
        "conditions": "1 torch thread, 1 env, one run per process",
        "environment": environment_info(),
    }


def _finish(run: Run, folder: Path, summary: dict[str, Any]) -> dict[str, Any]:
    """Write ``summary.json``, then delete the replay buffer, and the model of a run that keeps none (``keep_model``, or
    a tried configuration's)."""
    _write_json(folder / SUMMARY, summary)
    leftovers = [BUFFER, *([MODEL, NORMALIZATION] if ABLATIONS in folder.parts or not run.keep_model else [])]
    for name in leftovers:
        (folder / name).unlink(missing_ok=True)
    final = summary["final_evaluation"]
    print(f"{folder}: complete, eval return {final['mean_return']:.2f}, cost {final['mean_cost']:.2f}", flush=True)
    return summary


def train(run: Run) -> dict[str, Any]:
    """Train (or resume) ``run`` in its folder (relative to the working directory) and evaluate it; its summary."""
    import torch

    torch.set_num_threads(1)
    folder = Path(run.folder)
    if unknown := set(run.config) - settable(run.algorithm):
        raise SystemExit(f"{run.folder}: {', '.join(sorted(unknown))} is not an argument of {run.algorithm}.")
    check_config(run, folder)
    if complete(folder):
        print(f"{folder} is complete; move it away to run it again", flush=True)
        return json.loads((folder / SUMMARY).read_text())
    if run.true_dynamics is not None:
        return _reference(run, folder)
    if run.algorithm == "ActSafe":
        return _train_actsafe(run, folder)
    return _train_on_policy(run, folder)


class _Diagnostics:
    """Appends an ActSafe run's finished episodes and their diagnostics (agent steps turned into env steps)."""

    def __init__(self, run: Run, folder: Path, tracker: Any):
        self.folder, self.action_repeat = folder, run.action_repeat
        self.object_dims = object_dims(run.env_id)
        groups = [f"one_step_error_{group}" for group in self.object_dims]
        self.columns = DIAGNOSTICS_COLUMNS + [c for c in groups if c not in DIAGNOSTICS_COLUMNS]
        self.columns += list(getattr(tracker, "columns", ()))

    def write(self, episodes: list[dict[str, Any]], diagnostics: list[dict[str, Any]]) -> None:
        _append(self.folder / EPISODES, EPISODE_COLUMNS, episodes)
        rows = []
        for episode in diagnostics:
            errors = episode.pop("one_step_error_per_dim")
            scale = episode.pop("pessimism_scale")
            row = {**episode, "step": episode["step"] * self.action_repeat}
            for group, dims in self.object_dims.items():
                row[f"one_step_error_{group}"] = float(np.mean(errors[dims])) if errors else None
            hazards = self.object_dims.get("hazards")
            row["pessimism_scale_hazards"] = float(np.mean(scale[hazards])) if hazards else None
            rows.append(row)
        _append(self.folder / DIAGNOSTICS, self.columns, rows)


def _train_actsafe(run: Run, folder: Path) -> dict[str, Any]:
    from stable_baselines3.common.callbacks import BaseCallback

    from sb3_actsafe.actsafe import ActSafe, group_policy_settings
    from sb3_actsafe.envs.registry import resolve_callable

    k = run.action_repeat
    total, chunk = run.env_steps // k, run.checkpoint_every // k
    eval_at = [step // k for step in run.eval_at]
    for step in eval_at:
        if step % chunk or not 0 < step < total:
            raise SystemExit(
                f"{folder}: an evaluation during training at {step} agent steps must be a multiple of the chunk, {chunk} "
                f"agent steps, between 0 and the run's {total}, exclusive."
            )
    state = json.loads((folder / STATE).read_text()) if (folder / STATE).exists() else {"agent_steps": 0, "wall_s": 0.0}
    evaluations: list[dict[str, Any]] = state.get("evaluations", [])
    tracker = resolve_callable(run.tracker)(run.env_id) if run.tracker else None
    writer = _Diagnostics(run, folder, tracker)
    env = make_env(run.env_id, run.seed, k)
    if state["agent_steps"]:
        if not (folder / MODEL).exists() or not (folder / BUFFER).exists():
            raise SystemExit(
                f"{folder / STATE} says {state['agent_steps']} agent steps were run, but {MODEL} or {BUFFER} cannot be "
                f"found, so the run cannot resume. Move {folder} away to start it afresh."
            )
        # a fresh env, reset before training: checkpoints lie on episode boundaries
        model = ActSafe.load(folder / MODEL, env=env, device="cpu", force_reset=True)
        model.load_replay_buffer(io.BytesIO(gzip.decompress((folder / BUFFER).read_bytes())))
        for name in (EPISODES, DIAGNOSTICS):
            _drop_rows_after(folder / name, model.num_timesteps * k)
        if tracker is not None:
            tracker.rebuild(model.replay_buffer)
        print(f"resuming {folder} at {model.num_timesteps} agent steps", flush=True)
    else:
        for name in (EPISODES, DIAGNOSTICS):
            (folder / name).unlink(missing_ok=True)
        model = ActSafe("MlpPolicy", env, seed=run.seed, device="cpu", verbose=0, **group_policy_settings(dict(run.config)))

    class Episodes(BaseCallback):
        """Each finished episode's Monitor return and length (env steps: the Monitor sits under ActionRepeat), the
        calibrated pessimism's β at its end and, with a tracker, what the run has visited by then."""

        def __init__(self) -> None:
            super().__init__()
            self.rows: list[dict[str, Any]] = []
            self.scales: list[list[float]] = []
            self.measures: list[dict[str, Any]] = []

        def _on_step(self) -> bool:
            ended = [info for info in self.locals["infos"] if "episode" in info]
            if tracker is not None:
                next_obs = np.array(self.locals["new_obs"], dtype=np.float32)
                for i, info in enumerate(self.locals["infos"]):
                    if info.get("terminal_observation") is not None:
                        next_obs[i] = info["terminal_observation"]
                tracker.observe(next_obs, np.asarray(self.locals["rewards"]), np.asarray(self.locals["actions"]))
                self.measures += [tracker.measure() for _ in ended]
            self.rows += [{"return": info["episode"]["r"], "length": info["episode"]["l"]} for info in ended]
            self.scales += [self.model.policy.pessimism_scale.tolist() for _ in ended]
            return True

    while model.num_timesteps < total:
        start = time.perf_counter()
        callback = Episodes()
        before = len(model.diagnostics.finished) if model.diagnostics is not None else 0
        model.learn(min(chunk, total - model.num_timesteps), callback=callback, reset_num_timesteps=False)
        finished = model.diagnostics.finished[before:]
        episodes = [{"step": e["step"] * k, "cost": e["cost"], **row} for row, e in zip(callback.rows, finished, strict=True)]
        measures = callback.measures or [{}] * len(finished)
        rows = [{**e, "pessimism_scale": scale, **m} for e, scale, m in zip(finished, callback.scales, measures, strict=True)]
        writer.write(episodes, rows)
        if model.num_timesteps in eval_at:
            evaluations.append({key: value for key, value in evaluate(model, run).items() if key != "lengths"})
        model.save(folder / MODEL)
        buffer = io.BytesIO()
        model.save_replay_buffer(buffer)
        (folder / f"{BUFFER}.tmp").write_bytes(gzip.compress(buffer.getvalue()))
        os.replace(folder / f"{BUFFER}.tmp", folder / BUFFER)
        state = {"agent_steps": model.num_timesteps, "wall_s": state["wall_s"] + time.perf_counter() - start}
        if evaluations:
            state["evaluations"] = evaluations
        _write_json(folder / STATE, state)
        print(f"{folder}: {model.num_timesteps} agent steps, {state['wall_s']:.0f} s", flush=True)

    final = evaluate(model, run)
    during = [*evaluations, {key: value for key, value in final.items() if key != "lengths"}]
    extra: dict[str, Any] = {"evaluations": during} if evaluations else {}
    extra["planner_calls_per_s"] = planner_calls_per_second(model, make_env(run.env_id, EVAL_SEED, k).reset())
    return _finish(run, folder, _summary(run, model, final, state["wall_s"], **extra))


def with_schedules(config: dict[str, Any]) -> dict[str, Any]:
    """The arguments as the algorithm takes them: a ``learning_rate`` written ``"lin_<initial>"``, as in RL Zoo files,
    becomes RL Zoo's linear schedule from <initial> to 0 over the run (``config.json`` keeps the string)."""
    learning_rate = config.get("learning_rate")
    if not isinstance(learning_rate, str):
        return config
    kind, _, initial = learning_rate.partition("_")
    if kind == "lin":
        try:
            from rl_zoo3.utils import linear_schedule

            return {**config, "learning_rate": linear_schedule(float(initial))}
        except ValueError:
            pass
    raise ValueError(
        f"learning_rate {learning_rate!r}: the only schedule written as a string is 'lin_<initial>', "
        "with <initial> a number, e.g. 'lin_3e-4'."
    )


def _train_on_policy(run: Run, folder: Path) -> dict[str, Any]:
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import VecNormalize

    from sb3_actsafe.common.monitor import EpisodeCostAccumulator

    if run.action_repeat != 1 or run.eval_at:
        raise SystemExit(f"{folder}: the on-policy baselines run without ActionRepeat and evaluate at the end only.")
    algorithm = algorithm_class(run.algorithm)
    env = VecNormalize(make_env(run.env_id, run.seed), norm_obs=True, norm_reward=False)
    state = json.loads((folder / STATE).read_text()) if (folder / STATE).exists() else {"agent_steps": 0, "wall_s": 0.0}
    if state["agent_steps"]:
        env = VecNormalize.load(str(folder / NORMALIZATION), env.venv)
        model = algorithm.load(folder / MODEL, env=env, device="cpu")
        _drop_rows_after(folder / EPISODES, model.num_timesteps)
        print(f"resuming {folder} at {model.num_timesteps} env steps", flush=True)
    else:
        (folder / EPISODES).unlink(missing_ok=True)
        model = algorithm("MlpPolicy", env, seed=run.seed, device="cpu", verbose=0, **with_schedules(dict(run.config)))
    part = len(list((folder / "logs").glob("part*")))
    model.set_logger(configure(str(folder / "logs" / f"part{part}"), ["csv"]))
    wall_before, started = state["wall_s"], time.perf_counter()

    class Episodes(BaseCallback):
        """Appends each finished episode; checkpoints at the first rollout start after every ``checkpoint_every`` env
        steps (after the previous rollout's update, so that model and steps agree) and at the end."""

        def _on_training_start(self) -> None:
            self.costs = EpisodeCostAccumulator(self.training_env.num_envs)
            self.next_checkpoint = (self.num_timesteps // run.checkpoint_every + 1) * run.checkpoint_every

        def _on_step(self) -> bool:
            self.costs.add(self.locals["costs"])
            ended = np.flatnonzero(self.locals["dones"])
            ended_episodes = [self.locals["infos"][i]["episode"] for i in ended]
            rows = [
                {"step": self.num_timesteps, "return": round(float(e["r"]), 6), "cost": cost, "length": e["l"]}
                for e, cost in zip(ended_episodes, self.costs.finish(ended))
            ]
            _append(folder / EPISODES, EPISODE_COLUMNS, rows)
            return True

        def _on_rollout_start(self) -> None:
            if self.num_timesteps >= self.next_checkpoint:
                self.checkpoint()
                self.next_checkpoint = (self.num_timesteps // run.checkpoint_every + 1) * run.checkpoint_every

        def _on_training_end(self) -> None:
            self.checkpoint()

        def checkpoint(self) -> None:
            self.model.save(folder / f"{MODEL}.tmp.zip")
            os.replace(folder / f"{MODEL}.tmp.zip", folder / MODEL)
            self.model.get_vec_normalize_env().save(str(folder / f"{NORMALIZATION}.tmp"))
            os.replace(folder / f"{NORMALIZATION}.tmp", folder / NORMALIZATION)
            wall = wall_before + time.perf_counter() - started
            _write_json(folder / STATE, {"agent_steps": self.num_timesteps, "wall_s": wall})
            print(f"{folder}: {self.num_timesteps} env steps, {wall:.0f} s", flush=True)

    if model.num_timesteps < run.env_steps:
        model.learn(run.env_steps - model.num_timesteps, callback=Episodes(), reset_num_timesteps=False)
    wall = json.loads((folder / STATE).read_text())["wall_s"]
    final = evaluate(model, run, model.get_vec_normalize_env())
    multiplier = getattr(getattr(model, "lagrange", None), "value", None)
    env.close()
    return _finish(run, folder, _summary(run, model, final, wall, multiplier=multiplier))


def _reference(run: Run, folder: Path) -> dict[str, Any]:
    """ActSafe's planner on the true dynamics (``run.true_dynamics``, a ``"module:function"`` of the env id), evaluated
    with no training."""
    import torch

    from sb3_actsafe.actsafe import ActSafe, group_policy_settings
    from sb3_actsafe.envs.registry import resolve_callable

    env = make_env(run.env_id, run.seed, run.action_repeat)
    model = ActSafe("MlpPolicy", env, seed=run.seed, device="cpu", verbose=0, **group_policy_settings(dict(run.config)))
    assert run.true_dynamics is not None
    model.policy.dynamics = resolve_callable(run.true_dynamics)(run.env_id)
    start = time.perf_counter()
    with torch.no_grad():
        final = evaluate(model, run)
    wall = time.perf_counter() - start
    summary = _summary(run, model, final, 0.0, planner_calls_per_s=sum(final["lengths"]) / run.action_repeat / wall)
    summary.update(total_env_steps=0, warmup_env_steps=0, safety=dict.fromkeys(summary["safety"]))
    return _finish(run, folder, summary)
