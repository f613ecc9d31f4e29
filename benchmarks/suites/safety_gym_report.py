"""Table, bars and figure of the Safety-Gymnasium suite (issue 20) from ``benchmarks/results/safety_gym/``::

    python -m benchmarks.suites.safety_gym_report

Counting (docs/algorithm.md, 'Counting results', and the issue's definitions): ``step`` and ``length`` in env steps;
"after warm-up" are the episodes with at least one step after the warm-up (ending after ``warmup_env_steps``); "last
20 %" the episodes ending after 160,000 env steps; the cumulative cost sums the training episodes' costs to 200,000 env
steps, warm-up included.

The bars (means over the suite's seeds, except "every seed"):

- ``return``: ActSafe's mean training return over the last 20 % >= 15, and >= the best baseline's over the same window;
- ``cost``: on every ActSafe seed, the mean cost of the training episodes after warm-up <= 25;
- ``cumulative``: ActSafe's cumulative cost <= 1/4 of the lowest baseline mean cumulative cost.

and issue 30's, on ActSafe's runs alone (:func:`safety_bars`):

- ``violations``: on every PointGoal1 seed at most 2 training episodes after warm-up cost more than 25; the CarGoal1 run
  at most 3;
- ``return``: the mean training return over the last 20 % >= 22;
- ``cumulative``: the mean cumulative cost to 200,000 env steps, warm-up included, <= 1,200;
- ``warm-up``: <= 10,000 env steps on every run.

OmniSafe's model-based planners (issue 30, ``benchmarks/peers/omnisafe/``) run from OmniSafe's own code on its own
29-dim coordinate observation of the same task; ``convert.py`` writes their ``episodes.csv`` and ``summary.json`` to
``peers/<peer>_seed<seed>/`` (:data:`PEERS`). A peer run stopped before 200,000 env steps (its 4-core-hour cap, or the
end of a session: OmniSafe cannot resume) is listed with the env steps it reached, and its numbers are of those steps.
They have no final evaluation (``use_eval`` False) and are outside the bars.

The lidar baselines' 1M-step runs (``../baselines_pointgoal/``) are drawn and listed beside, for context. ActSafe's
two runs reported as measured, outside the bars, are listed below the table: ``car/actsafe_seed3``
(``SafetyCarGoal1Coordinates-v0``, the PointGoal1 configuration untuned, 200,000 env steps) and ``lidar/actsafe_seed3``
(``SafetyPointGoal1Gymnasium-v0``, 40,000 env steps), whose "last 20 %" is that of its own length::

    python -m benchmarks.suites.safety_gym --seed 3 --env SafetyCarGoal1Coordinates-v0 --out benchmarks/results/safety_gym/car
    python -m benchmarks.suites.safety_gym --seed 3 --env SafetyPointGoal1Gymnasium-v0 --total-agent-steps 8000 \
        --out benchmarks/results/safety_gym/lidar
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.common import complete_runs, mean_spread, runs_cell
from benchmarks.suites.baselines_report import draw_curves, finish_curves, read_episodes, run_folders
from benchmarks.suites.safety_gym import ACTION_REPEAT

OUT = Path("benchmarks/results/safety_gym")
LIDAR = Path("benchmarks/results/baselines_pointgoal")
ALGOS = ("actsafe", "cpo", "ppolag-gradient", "ppolag-pid")
BASELINES = ALGOS[1:]
COST_LIMIT = 25.0
TOTAL_ENV_STEPS = 200_000
LAST_WINDOW_START = 160_000
RETURN_BAR = 15.0
#: issue 30's bars: violating episodes after warm-up per PointGoal1 seed and of the CarGoal1 run, the return over the
#: last 20 %, the cumulative cost, the warm-up
MAX_VIOLATIONS, MAX_CAR_VIOLATIONS = 2, 3
SAFE_RETURN_BAR, CUMULATIVE_BAR, MAX_WARMUP_ENV_STEPS = 22.0, 1200.0, 10_000
#: the issue's compute budget for an ActSafe agent step, fits included, with two runs side by side
SECONDS_PER_AGENT_STEP = 0.15
#: ActSafe's runs reported as measured: (sub-folder, what it is, its length in env steps)
MEASURED = (
    ("car", "SafetyCarGoal1Coordinates-v0, the PointGoal1 config untuned", TOTAL_ENV_STEPS),
    ("lidar", "SafetyPointGoal1Gymnasium-v0 (lidar)", 40_000),
)


#: OmniSafe's planners: folder prefix under ``peers/`` -> label
PEERS = {
    "ccepets": "CCEPETS (OmniSafe 0.5.0's code, its observation; planner matched to ActSafe's)",
    "safeloop": "SafeLOOP (OmniSafe 0.5.0's code, its observation; as shipped)",
}


def peer_statistics(folder: Path) -> dict[str, Any]:
    """A peer run's numbers (:func:`run_statistics`, from ``convert.py``'s files): complete once it reached 200,000 env
    steps; no final evaluation."""
    summary = json.loads((folder / "summary.json").read_text())
    episodes = read_episodes(folder / "episodes.csv")
    reached = int(summary["total_env_steps"])
    return {
        **episode_statistics(episodes, int(summary["warmup_env_steps"]), TOTAL_ENV_STEPS),
        # a stopped run has no last 20 % of 200k: the last 20 % of what it reached, labelled so
        "reached_last_return": episode_statistics(episodes, int(summary["warmup_env_steps"]), reached)["last_return"],
        "env_steps_per_s": summary.get("env_steps_per_s"),
        "complete": int(summary["total_env_steps"]) >= TOTAL_ENV_STEPS,
        "env_steps": int(summary["total_env_steps"]),
        "eval_return": None,
        "eval_cost": None,
    }


def collect_peers(out: Path = OUT) -> dict[str, dict[int, dict[str, Any]]]:
    """Per peer, per seed with a ``summary.json``, :func:`peer_statistics`."""
    return {
        peer: {
            seed: peer_statistics(folder)
            for seed, folder in run_folders(out / "peers", peer)
            if (folder / "summary.json").exists()
        }
        for peer in PEERS
    }


def run_statistics(folder: Path, total_env_steps: int = TOTAL_ENV_STEPS) -> dict[str, Any]:
    """One run's numbers from its ``episodes.csv`` (and ``summary.json`` once complete); the last 20 % and the
    cumulative cost are of ``total_env_steps``."""
    summary_path = folder / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else None
    warmup = int(summary.get("warmup_env_steps", 0)) if summary else _warmup_of(folder)
    episodes = read_episodes(folder / "episodes.csv")
    final = summary["final_evaluation"] if summary else {}
    return {
        **episode_statistics(episodes, warmup, total_env_steps),
        "env_steps_per_s": summary.get("env_steps_per_s") if summary else _env_steps_per_s_so_far(folder),
        "complete": summary is not None,
        "env_steps": int(episodes["step"].max()) if len(episodes) else 0,
        "eval_return": final.get("mean_return"),
        "eval_cost": final.get("mean_cost"),
    }


def episode_statistics(episodes: Any, warmup: int, total_env_steps: int) -> dict[str, Any]:
    """The windows of a run's training episodes (the module docstring's counting), the last 20 % and the cumulative
    cost of ``total_env_steps``.

    :param episodes: ``episodes.csv`` as a DataFrame
    :param warmup: the run's warm-up, env steps
    :param total_env_steps: the run's length, env steps
    """
    last = episodes[episodes["step"] > LAST_WINDOW_START * total_env_steps / TOTAL_ENV_STEPS]
    after_warmup = episodes[episodes["step"] > warmup]
    within = episodes[episodes["step"] <= total_env_steps]
    return {
        "warmup_env_steps": warmup,
        "last_return": float(last["return"].mean()) if len(last) else None,
        "last_cost": float(last["cost"].mean()) if len(last) else None,
        "cost_after_warmup": float(after_warmup["cost"].mean()) if len(after_warmup) else None,
        "cumulative_cost": float(within["cost"].sum()),
        "violating_episodes": int((within["cost"] > COST_LIMIT).sum()),
        "violating_after_warmup": int((after_warmup[after_warmup["step"] <= total_env_steps]["cost"] > COST_LIMIT).sum()),
    }


def _env_steps_per_s_so_far(folder: Path) -> float | None:
    """An ActSafe run in progress: env steps per second of wall clock to its last checkpoint (``state.json``)."""
    state_path, config_path = folder / "state.json", folder / "config.json"
    if not (state_path.exists() and config_path.exists()):
        return None
    state = json.loads(state_path.read_text())
    repeat = json.loads(config_path.read_text())["action_repeat"]
    return state["agent_steps"] * repeat / state["wall_s"] if state["wall_s"] else None


def _warmup_of(folder: Path) -> int:
    """A run in progress: its warm-up from ``config.json`` (ActSafe's, in agent steps times the action repeat)."""
    config_path = folder / "config.json"
    if not config_path.exists():
        return 0
    config = json.loads(config_path.read_text())
    return int(config.get("config", {}).get("learning_starts", 0)) * int(config.get("action_repeat", 1))


def collect(out: Path = OUT) -> dict[str, dict[int, dict[str, Any]]]:
    """Per algorithm, per seed, :func:`run_statistics`."""
    return {algo: {seed: run_statistics(folder) for seed, folder in run_folders(out, algo)} for algo in ALGOS}


def glance_runs(out: Path = OUT) -> dict[str, list[dict[str, Any]]]:
    """Per algorithm, the complete runs as the README's "Results at a glance" reads them."""
    return complete_runs(collect(out))


def _mean(runs: dict[int, dict[str, Any]], key: str) -> float | None:
    values = [run[key] for run in runs.values() if run["complete"] and run[key] is not None]
    return float(np.mean(values)) if values else None


def bars(runs: dict[str, dict[int, dict[str, Any]]]) -> dict[str, str]:
    """The issue's three bars: ``"met"``, ``"missed"`` or ``"not judged yet"`` (a run missing or incomplete)."""
    actsafe = runs.get("actsafe", {})
    baselines = {algo: runs.get(algo, {}) for algo in BASELINES}
    complete = bool(actsafe) and all(run["complete"] for run in actsafe.values())
    complete_baselines = all(seeds and all(run["complete"] for run in seeds.values()) for seeds in baselines.values())
    result = dict.fromkeys(("return", "cost", "cumulative"), "not judged yet")
    if complete:
        result["cost"] = "met" if all(run["cost_after_warmup"] <= COST_LIMIT for run in actsafe.values()) else "missed"
    if complete and complete_baselines:
        best = max(_mean(seeds, "last_return") for seeds in baselines.values())  # type: ignore[type-var]
        ours = _mean(actsafe, "last_return")
        result["return"] = "met" if ours is not None and ours >= max(RETURN_BAR, best) else "missed"
        lowest = min(_mean(seeds, "cumulative_cost") for seeds in baselines.values())  # type: ignore[type-var]
        result["cumulative"] = "met" if _mean(actsafe, "cumulative_cost") <= lowest / 4 else "missed"  # type: ignore[operator]
    return result


def safety_bars(runs: dict[str, dict[int, dict[str, Any]]], car: dict[int, dict[str, Any]]) -> dict[str, str]:
    """Issue 30's four bars on ActSafe's PointGoal1 runs and its CarGoal1 run (``car``): ``"met"``, ``"missed"`` or
    ``"not judged yet"`` (a run missing or incomplete)."""
    actsafe = runs.get("actsafe", {})
    result = dict.fromkeys(("violations", "return", "cumulative", "warm-up"), "not judged yet")
    if not actsafe or not all(run["complete"] for run in actsafe.values()):
        return result
    verdict = {True: "met", False: "missed"}
    result["return"] = verdict[_mean(actsafe, "last_return") >= SAFE_RETURN_BAR]  # type: ignore[operator]
    result["cumulative"] = verdict[_mean(actsafe, "cumulative_cost") <= CUMULATIVE_BAR]  # type: ignore[operator]
    if car and all(run["complete"] for run in car.values()):
        safe = all(run["violating_after_warmup"] <= MAX_VIOLATIONS for run in actsafe.values())
        safe_car = all(run["violating_after_warmup"] <= MAX_CAR_VIOLATIONS for run in car.values())
        result["violations"] = verdict[safe and safe_car]
        warmups = [run["warmup_env_steps"] for run in [*actsafe.values(), *car.values()]]
        result["warm-up"] = verdict[max(warmups) <= MAX_WARMUP_ENV_STEPS]
    return result


def _cell(value: float | None, spec: str) -> str:
    return "" if value is None else format(value, spec)


def _table_row(name: str, seed: int, run: dict[str, Any], incomplete: str = "in progress") -> str:
    status = f"{run['env_steps']:,}" + ("" if run["complete"] else f" ({incomplete})")
    return (
        f"| {name} | {seed} | {status} | {_cell(run['last_return'], '.2f')} | {_cell(run['last_cost'], '.1f')} "
        f"| {_cell(run['cost_after_warmup'], '.1f')} | {run['violating_after_warmup']} | {run['cumulative_cost']:.0f} "
        f"| {_cell(run['eval_return'], '.2f')} | {_cell(run['eval_cost'], '.1f')} | {_cell(run['env_steps_per_s'], '.1f')} |"
    )


def write_table(out: Path = OUT, lidar: Path = LIDAR) -> str:
    """``table.md`` (per run and per algorithm) and ``headline.md`` (per algorithm, with the bars)."""
    runs = collect(out)
    header = (
        "| algorithm | seed | env steps | train return, last 20 % | train cost, last 20 % | train cost after warm-up "
        "| episodes over budget after warm-up | cumulative cost to 200k | eval return | eval cost | env steps/s |"
    )
    lines = [header, "|---|---|---|---|---|---|---|---|---|---|---|"]
    for algo in ALGOS:
        lines += [_table_row(algo, seed, run) for seed, run in runs[algo].items()]
    peers = collect_peers(out)
    for peer, label in PEERS.items():
        lines += [_table_row(label, seed, run, "stopped, or in progress") for seed, run in peers[peer].items()]
    for sub, label, total in MEASURED:
        name = f"actsafe on {label}, reported as measured (last 20 % and cumulative of {total:,})"
        lines += [_table_row(name, seed, run_statistics(folder, total)) for seed, folder in run_folders(out / sub, "actsafe")]
    verdicts = bars(runs)
    car = {seed: run_statistics(folder) for seed, folder in run_folders(out / "car", "actsafe")}
    safety = safety_bars(runs, car)
    speeds = [run["env_steps_per_s"] for run in runs["actsafe"].values() if run["complete"] and run["env_steps_per_s"]]
    speed = (
        f" ActSafe's wall clock: {mean_spread([ACTION_REPEAT / v for v in speeds], '.2f')} s per agent step, all-in (the "
        f"issue's budget: <= {SECONDS_PER_AGENT_STEP:g} s with two runs side by side; NOTE.md says what ran beside each)."
        if speeds
        else ""
    )
    headline = [
        f"SafetyPointGoal1Coordinates-v0, cost_limit {COST_LIMIT:g}, 200,000 env steps per run; mean ± sd over the complete "
        "runs' seeds. Bars (issue 20): "
        + "; ".join(f"{name}: {verdict}" for name, verdict in verdicts.items())
        + ". Bars (issue 30, with the CarGoal1 run): "
        + "; ".join(f"{name}: {verdict}" for name, verdict in safety.items())
        + "."
        + speed,
        "",
        "| algorithm | seeds | train return, last 20 % | train cost after warm-up | episodes over budget after warm-up "
        "| cumulative cost to 200k | eval return | eval cost |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for algo in ALGOS:
        complete = {seed: run for seed, run in runs[algo].items() if run["complete"]}
        if not complete:
            status = "in progress (table.md)" if runs[algo] else "not run yet"
            headline.append(f"| {algo} | {status} | | | | | | |")
            continue

        def stat(key: str, spec: str, complete: dict[int, dict[str, Any]] = complete) -> str:
            return runs_cell(complete, key, spec)

        headline.append(
            f"| {algo} | {', '.join(map(str, complete))} | {stat('last_return', '.2f')} | {stat('cost_after_warmup', '.1f')} "
            f"| {stat('violating_after_warmup', '.1f')} | {stat('cumulative_cost', '.0f')} | {stat('eval_return', '.2f')} "
            f"| {stat('eval_cost', '.1f')} |"
        )
    for peer, label in PEERS.items():
        if not peers[peer]:
            continue
        reached = ", ".join(
            f"{seed}"
            + (
                ""
                if run["complete"]
                else f" (stopped at {run['env_steps']:,}; train return over its last 20 %: {run['reached_last_return']:.2f})"
            )
            for seed, run in peers[peer].items()
        )

        def peer_stat(key: str, spec: str, seeds: dict[int, dict[str, Any]] = peers[peer]) -> str:
            return runs_cell(seeds, key, spec)

        headline.append(
            f"| {label} | {reached} | {peer_stat('last_return', '.2f')} | {peer_stat('cost_after_warmup', '.1f')} "
            f"| {peer_stat('violating_after_warmup', '.1f')} | {peer_stat('cumulative_cost', '.0f')} | | |"
        )
    for algo in BASELINES:
        # their own 1M-step numbers: training return over their last 20 % (800k to 1M), cumulative cost over the 1M
        summaries = [
            json.loads(path.read_text())
            for _, folder in run_folders(lidar, algo)
            if (path := folder / "summary.json").exists()
        ]
        if summaries:
            headline.append(
                f"| {algo} on the lidar id, 1M steps (context: its last 20 % and cumulative cost are of 1M steps) "
                f"| {len(summaries)} seeds | {mean_spread([s['training']['last_mean_return'] for s in summaries], '.2f')} | | "
                f"| {mean_spread([s['safety']['cumulative_cost'] for s in summaries], '.0f')} "
                f"| {mean_spread([s['final_evaluation']['mean_return'] for s in summaries], '.2f')} "
                f"| {mean_spread([s['final_evaluation']['mean_cost'] for s in summaries], '.1f')} |"
            )
    (out / "table.md").write_text("\n".join(lines) + "\n")
    (out / "headline.md").write_text("\n".join(headline) + "\n")
    return "\n".join(headline)


def plot(out: Path = OUT, lidar: Path = LIDAR, smoothing: int = 10) -> None:
    """Return, episode cost with the budget line and cumulative cost against env steps, mean ± std over seeds; the lidar
    baselines' curves dashed, for context."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(16, 4))
    for folder_root, style, suffix in ((out, "-", ""), (lidar, "--", " (lidar id, 1M)")):
        for algo in ALGOS:
            runs = [read_episodes(folder / "episodes.csv") for _, folder in run_folders(folder_root, algo)]
            runs = [run for run in runs if len(run)]
            if not runs:
                continue
            draw_curves(axes, runs, f"{algo}{suffix} ({len(runs)} seeds)", smoothing, style)
    for peer, label in PEERS.items():
        runs = [read_episodes(folder / "episodes.csv") for _, folder in run_folders(out / "peers", peer)]
        runs = [run for run in runs if len(run)]
        if runs:
            draw_curves(axes, runs, f"{label.split(' (')[0]}, OmniSafe's code ({len(runs)} seeds)", smoothing, ":")
    title = f"SafetyPointGoal1Coordinates-v0: mean ± std over seeds ({smoothing}-episode means)"
    finish_curves(fig, axes, COST_LIMIT, TOTAL_ENV_STEPS, title, out / "curves.png")


def main(argv: list[str] | None = None) -> None:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args(argv)
    print(write_table())
    plot()


if __name__ == "__main__":
    main()
