"""Convert an OmniSafe run (``run.py``'s output, or any OmniSafe log folder) to the project's ``episodes.csv`` and
``summary.json``. Standard library only: runs with the project's python or the peer venv's.

    python benchmarks/peers/omnisafe/convert.py RUN [--dest FOLDER]

``RUN`` is ``run.py``'s ``--out`` folder (holding ``peer_run.json``) or OmniSafe's own log folder
(``.../<algo>-{<env>}/seed-XXX-<time>/`` holding ``progress.csv`` and ``config.json``); ``--dest`` defaults to
``RUN``. Written there:

- ``episodes.csv``, ``step,return,cost,length`` as in ``benchmarks/results/safety_gym/*/episodes.csv``: one row per
  training episode, ``step`` = env steps at its end. Taken from ``episodes_omnisafe.csv`` (each episode's own sums,
  recorded by ``run.py``) when present. Without it only ``progress.csv`` is there, whose ``Metrics/EpRet``,
  ``EpCost``, ``EpLen`` are running means over OmniSafe's last 50 episodes, one row per epoch: the rows are then those
  means at each epoch's end, and ``summary.json`` says so (``episodes_source``).
- ``summary.json``: ``algo``, ``seed``, ``env_id``, ``total_env_steps``, ``config`` (OmniSafe's ``config.json``, the
  configuration it actually ran), ``wall_time_s``, ``env_steps_per_s`` (all env steps over the whole wall time),
  the safety totals, and ``planning``: the speed over the planned episodes only (after OmniSafe's random-action
  warm-up of ``algo_cfgs.start_learning_steps``), in wall and in CPU seconds, with and without the dynamics updates.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path
from typing import Any

EPISODE_COLUMNS = ["step", "return", "cost", "length"]


def find_log_dir(run: Path) -> tuple[Path, dict[str, Any]]:
    """OmniSafe's log folder for ``run`` and ``run.py``'s ``peer_run.json`` (empty without one)."""
    meta_path = run / "peer_run.json"
    meta = json.loads(meta_path.read_text()) if meta_path.exists() else {}
    if (run / "progress.csv").exists():
        return run, meta
    if meta.get("omnisafe_log_dir") and (Path(meta["omnisafe_log_dir"]) / "progress.csv").exists():
        return Path(meta["omnisafe_log_dir"]), meta
    found = sorted(run.glob("*/seed-*/progress.csv"))
    if len(found) != 1:
        raise SystemExit(f"{run}: expected one OmniSafe log folder (*/seed-*/progress.csv), found {len(found)}")
    return found[0].parent, meta


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


def num(value: str | None) -> float:
    return float("nan") if value in (None, "") else float(value)


def episodes_from(log_dir: Path, progress: list[dict[str, str]]) -> tuple[list[dict[str, float]], str]:
    raw = log_dir / "episodes_omnisafe.csv"
    if raw.exists():
        rows = read_csv(raw)
        return [
            {
                "step": int(row["total_env_steps"]),
                "return": float(row["return"]),
                "cost": float(row["cost"]),
                "length": int(row["length"]),
                "wall_time_s": num(row.get("wall_time_s")),
                "cpu_time_s": num(row.get("cpu_time_s")),
            }
            for row in rows
        ], "episodes_omnisafe.csv (each episode's own return, cost and length, as OmniSafe's adapter summed them)"
    rows = [
        {
            "step": int(num(row["TotalEnvSteps"])),
            "return": num(row["Metrics/EpRet"]),
            "cost": num(row["Metrics/EpCost"]),
            "length": num(row["Metrics/EpLen"]),
            "wall_time_s": num(row.get("Time/Total")),
            "cpu_time_s": float("nan"),
        }
        for row in progress
    ]
    return rows, "progress.csv (running means over OmniSafe's last 50 episodes at each epoch's end, not single episodes)"


def rate(steps: float, seconds: float) -> float | None:
    return steps / seconds if seconds > 0 else None


def finite(value: Any) -> Any:
    """``value`` with every NaN or infinity replaced by None, so the JSON stays strict."""
    if isinstance(value, float):
        return value if value == value and abs(value) != float("inf") else None
    if isinstance(value, dict):
        return {key: finite(item) for key, item in value.items()}
    if isinstance(value, list):
        return [finite(item) for item in value]
    return value


def planning_speed(episodes: list[dict[str, float]], progress: list[dict[str, str]], warmup: int) -> dict[str, Any] | None:
    """Env steps per second over the episodes that started at or after ``warmup`` env steps (planner in charge)."""
    planned = [e for e in episodes if e["step"] - e["length"] >= warmup]
    if not planned:
        return None
    before = [e for e in episodes if e["step"] - e["length"] < warmup]
    t0_wall = before[-1]["wall_time_s"] if before else 0.0
    t0_cpu = before[-1]["cpu_time_s"] if before else 0.0
    steps = planned[-1]["step"] - (before[-1]["step"] if before else 0)
    wall = planned[-1]["wall_time_s"] - t0_wall
    cpu = planned[-1]["cpu_time_s"] - t0_cpu
    speed: dict[str, Any] = {
        "from_env_step": warmup,
        "env_steps": steps,
        "episodes": len(planned),
        "wall_s": wall,
        "cpu_s": cpu,
        "env_steps_per_s": rate(steps, wall),
        "env_steps_per_cpu_s": rate(steps, cpu),
    }
    # progress.csv's own timers of the epochs after the warm-up: Time/Rollout leaves out the dynamics updates
    first = next((i for i, r in enumerate(progress) if num(r.get("TotalEnvSteps")) > warmup), None)
    if first is not None and "Time/Rollout" in progress[first]:
        rows = progress[first:]
        epoch_steps = num(rows[-1]["TotalEnvSteps"]) - (num(progress[first - 1]["TotalEnvSteps"]) if first else 0.0)
        rollout = sum(num(r["Time/Rollout"]) for r in rows)
        speed.update(
            progress_env_steps=epoch_steps,
            progress_rollout_s=rollout,
            progress_update_dynamics_s=sum(num(r.get("Time/UpdateDynamics", "0")) for r in rows),
            env_steps_per_s_without_dynamics_updates=rate(epoch_steps, rollout),
        )
    return speed


def convert(run: Path, dest: Path | None = None) -> dict[str, Any]:
    log_dir, meta = find_log_dir(run)
    dest = dest or run
    progress = read_csv(log_dir / "progress.csv")
    if not progress:
        raise SystemExit(f"{log_dir / 'progress.csv'} has no rows yet (OmniSafe writes one per epoch)")
    config = json.loads((log_dir / "config.json").read_text())
    episodes, source = episodes_from(log_dir, progress)

    dest.mkdir(parents=True, exist_ok=True)
    with (dest / "episodes.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(EPISODE_COLUMNS)
        for e in episodes:
            writer.writerow([e["step"], f"{e['return']:.6f}", f"{e['cost']:.1f}", e["length"]])

    algo_cfgs = config.get("algo_cfgs", {})
    cost_limit = float(algo_cfgs.get("cost_limit", float("nan")))
    warmup = int(algo_cfgs.get("start_learning_steps", 0))
    total_env_steps = int(num(progress[-1]["TotalEnvSteps"]))
    wall = meta.get("wall_time_s", num(progress[-1].get("Time/Total")))
    single = source.startswith("episodes_omnisafe")
    summary = {
        "benchmark": "safety_gym_peer",
        "implementation": f"omnisafe {meta.get('versions', {}).get('omnisafe', '?')}, run from its own code",
        "env_id": config.get("env_id", meta.get("env_id")),
        "algo": config.get("algo", meta.get("algo")),
        "seed": config.get("seed", meta.get("seed")),
        "config": config,
        "action_repeat": algo_cfgs.get("action_repeat"),
        "cost_limit": cost_limit,
        "total_env_steps": total_env_steps,
        "warmup_env_steps": warmup,
        "episodes": len(episodes),
        "episodes_source": source,
        "safety": {
            "cumulative_cost": sum(e["cost"] for e in episodes) if single else None,
            "violating_episodes": sum(e["cost"] > cost_limit for e in episodes) if single else None,
            "warmup_cumulative_cost": sum(e["cost"] for e in episodes if e["step"] <= warmup) if single else None,
        },
        "final_running_means_50_episodes": {
            key: num(progress[-1].get(f"Metrics/{key}")) for key in ("EpRet", "EpCost", "EpLen")
        },
        "wall_time_s": wall,
        "env_steps_per_s": rate(total_env_steps, wall),
        "planning": planning_speed(episodes, progress, warmup) if single else None,
        "conditions": (
            f"{config.get('train_cfgs', {}).get('torch_threads')} torch thread(s), 1 env, one run per process; "
            f"CPU affinity {meta.get('cpu_affinity')}, OMP_NUM_THREADS={meta.get('omp_num_threads')}"
        ),
        "environment": {
            "versions": meta.get("versions"),
            "python": meta.get("python"),
            "command": meta.get("command"),
            "omnisafe_log_dir": str(log_dir),
        },
    }
    (dest / "summary.json").write_text(json.dumps(finite(summary), indent=1, allow_nan=False) + "\n")
    return summary


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run", type=Path, help="run.py's --out folder, or an OmniSafe log folder")
    parser.add_argument("--dest", type=Path, default=None, help="where episodes.csv and summary.json go (default: RUN)")
    args = parser.parse_args(argv)
    summary = convert(args.run, args.dest)
    speed = summary["planning"] or {}
    print(
        f"{summary['algo']} seed {summary['seed']}: {summary['episodes']} episodes, {summary['total_env_steps']} env steps, "
        f"{summary['env_steps_per_s']:.2f} env steps/s overall; planning: {speed.get('env_steps_per_s')} env steps/s wall, "
        f"{speed.get('env_steps_per_cpu_s')} per CPU-s"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
