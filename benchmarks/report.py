"""Every suite's pages from its run folders, and README.md's marked blocks::

    python -m benchmarks report <suite>      # its headline.md, table.md, curves.png and its other tables
    python -m benchmarks report --all
    python -m benchmarks readme              # README.md's blocks and every suite's README.md

The current runs are those of :data:`benchmarks.suites.definitions.SUITES`; tried configurations are the run folders under
``<suite>/ablations/<label>/``. A run's numbers (:func:`run_statistics`) come from its ``episodes.csv`` (``step`` and
``length`` in env steps) and ``summary.json``: "last 20 %" are the training episodes ending after 80 % of the run's
length; "after warm-up" those ending after ``warmup_env_steps``; the cumulative cost and the violating episodes (cost
above the budget d) count the training episodes to the run's length, warm-up included. Over seeds, the pages give the
mean ± sd, and the IQM and mean with 95 % stratified-bootstrap intervals and the probability of improvement of rliable
(``benchmarks/README.md``, "Statistics").
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

RESULTS = Path("benchmarks") / "results"
#: the bootstrap's resamples and seed, fixed so that a page regenerates the same
BOOTSTRAP_REPS, BOOTSTRAP_SEED = 1000, 0
NOT_RUN = "not run yet"
#: A run's numbers, as :func:`run_statistics` gives them.
Stats = dict[str, Any]
#: a group's runs, ``(seed, stats)`` by seed
Runs = list[tuple[int, Stats]]
#: label (one cell per heading) -> its runs
Groups = dict[tuple[str, ...], Runs]
#: (heading, statistic, format) of a table column
Column = tuple[str, str, str]


# --- reading ------------------------------------------------------------------------------------------------------------


def read_episodes(path: Path) -> pd.DataFrame:
    """A run's ``episodes.csv`` (or ``diagnostics.csv``); empty before the run has written its header."""
    if path.exists() and path.stat().st_size:
        return pd.read_csv(path)
    return pd.DataFrame(columns=["step", "return", "cost", "length"], dtype=float)


def folder_runs(out: Path, algo: str, total_env_steps: int, budget: float) -> Runs:
    """``(seed, run_statistics)`` of every ``<algo>_seed<seed>`` folder under ``out``, by seed."""
    found = [(folder.name.removeprefix(f"{algo}_seed"), folder) for folder in out.glob(f"{algo}_seed*") if folder.is_dir()]
    found = sorted((int(seed), folder) for seed, folder in found if seed.isdigit())
    return [(seed, run_statistics(folder, total_env_steps, budget)) for seed, folder in found]


def _json(path: Path) -> dict[str, Any]:
    return json.loads(path.read_text()) if path.exists() else {}


def run_statistics(folder: Path, total_env_steps: int, budget: float) -> Stats:
    """One run's numbers (the module docstring's counting), complete once it has a ``summary.json``; a run in progress
    has its warm-up from ``config.json`` and its speed from ``state.json``.

    :param total_env_steps: the run's length, which its last 20 % and cumulative cost are of
    :param budget: the per-episode budget d that a violating episode exceeds
    """
    summary, config, state = (_json(folder / name) for name in ("summary.json", "config.json", "state.json"))
    episodes = read_episodes(folder / "episodes.csv")
    repeat = config.get("action_repeat", 1)
    warmup = (
        int(summary.get("warmup_env_steps", 0)) if summary else config.get("config", {}).get("learning_starts", 0) * repeat
    )
    within = episodes[episodes["step"] <= total_env_steps]
    last, late = episodes[episodes["step"] > 0.8 * total_env_steps], episodes[episodes["step"] > warmup]
    after = within[within["step"] > warmup]
    final = summary.get("final_evaluation") or {}
    speed = state["agent_steps"] * repeat / state["wall_s"] if state.get("wall_s") and "agent_steps" in state else None
    stats: Stats = {
        "complete": bool(summary),
        "env_steps": int(episodes["step"].max()) if len(episodes) else 0,
        "warmup_env_steps": warmup,
        "cost_after_warmup": float(late["cost"].mean()) if len(late) else None,
        "cumulative_cost": float(within["cost"].sum()),
        "violating_episodes": int((within["cost"] > budget).sum()),
        "violating_after_warmup": int((after["cost"] > budget).sum()),
        "warmup_violating": int((within[within["step"] <= warmup]["cost"] > budget).sum()),
        "eval_return": final.get("mean_return"),
        "eval_cost": final.get("mean_cost"),
        "env_steps_per_s": summary.get("env_steps_per_s") if summary else speed,
        "planner_calls_per_s": summary.get("planner_calls_per_s"),
    }
    for key in ("return", "cost"):
        stats[f"last_{key}"] = float(last[key].mean()) if len(last) else None
        stats[f"last_{key}_se"] = float(last[key].std(ddof=1) / np.sqrt(len(last))) if len(last) > 1 else None
    return stats


def suite_runs(
    root: Path,
    suite: str,
    budget: float,
    key: Callable[[Any], tuple[str, ...] | None] | None = None,
    extra: Callable[[Any, Path], Stats] | None = None,
) -> Groups:
    """The suite's current runs (:data:`~benchmarks.suites.definitions.SUITES`, none under ``ablations/``) that have
    started, grouped by ``key`` (a run -> its group, None to leave it out; by default its algorithm), in the registry's
    order, each with its :func:`run_statistics` and what ``extra`` (the run and its folder -> more statistics) adds."""
    from benchmarks.suites.definitions import SUITES

    groups: Groups = {}
    for run in SUITES[suite].runs():
        folder, group = root / run.folder, key(run) if key else (run.algo,)
        if "ablations" not in run.folder.parts and group is not None and (folder / "episodes.csv").exists():
            stats = run_statistics(folder, run.env_steps, budget) | (extra(run, folder) if extra else {})
            groups.setdefault(group, []).append((run.seed, stats))
    return groups


def tried_configurations(out: Path, read: Callable[[Path], Stats]) -> Groups:
    """Every run under ``<out>/ablations/<label>/``, by (label, algorithm), labels in order."""
    groups: Groups = {}
    for folder in sorted(out.glob("ablations/*/*_seed*")):
        algo, _, seed = folder.name.rpartition("_seed")
        if folder.is_dir() and seed.isdigit():
            groups.setdefault((folder.parent.name, algo), []).append((int(seed), read(folder)))
    return {key: sorted(runs, key=lambda item: item[0]) for key, runs in groups.items()}


# --- statistics ---------------------------------------------------------------------------------------------------------


def fmt(value: Any, spec: str) -> str:
    """``value`` in ``spec``; empty for None or NaN."""
    return "" if value is None or (isinstance(value, float) and np.isnan(value)) else format(value, spec)


def cell(run: Stats, key: str, spec: str) -> str:
    """``run[key]`` in ``spec``; a spec ``±.2f`` adds the standard error ``run[key + "_se"]`` where there is one."""
    error = run.get(f"{key}_se") if spec.startswith("±") else None
    return fmt(run[key], spec.lstrip("±")) + (f" ± {error:{spec[1:]}}" if error is not None else "")


def spread(values: Iterable[float | None], spec: str, kind: str = "sd") -> str:
    """``mean ± sd`` (``kind="se"``: ± the standard error sd / √n) of the values that are not None; the mean alone for one
    value; empty for none."""
    array = np.asarray([value for value in values if value is not None], dtype=float)
    if len(array) < 2:
        return format(array[0], spec) if len(array) else ""
    error = array.std(ddof=1) / (np.sqrt(len(array)) if kind == "se" else 1.0)
    return f"{array.mean():{spec}} ± {error:{spec}}"


def _memoised(metric: Callable[..., float]) -> Callable[..., np.ndarray]:
    """``metric`` of score arrays as a 1-element array, computed once per multiset of scores: a bootstrap of a few seeds
    draws the same multisets again and again, and rliable's metrics depend only on them."""
    cache: dict[tuple, np.ndarray] = {}

    def call(*arrays: np.ndarray) -> np.ndarray:
        key = tuple(tuple(np.sort(array, axis=None)) for array in arrays)
        if key not in cache:
            cache[key] = np.array([metric(*arrays)])
        return cache[key]

    return call


def intervals(values: Sequence[float]) -> dict[str, tuple[float, float, float]]:
    """The IQM and the mean over seeds with their 95 % stratified-bootstrap intervals: name -> (point, low, high).

    rliable's ``get_interval_estimates`` hands its random state to ``arch``, which from arch 8 (the first that imports
    beside pandas 3) takes a ``seed`` instead; so this runs that bootstrap with arch's own class, as rliable does for one
    task (the runs resampled with replacement, percentile intervals), on rliable's metrics.
    """
    from arch.bootstrap import IIDBootstrap
    from rliable import metrics

    scores = np.asarray(values, dtype=float).reshape(-1, 1)
    result = {}
    for name, metric in (("IQM", metrics.aggregate_iqm), ("mean", metrics.aggregate_mean)):
        bootstrap = IIDBootstrap(scores, seed=BOOTSTRAP_SEED)
        low, high = bootstrap.conf_int(_memoised(metric), reps=BOOTSTRAP_REPS, method="percentile")
        result[name] = (float(metric(scores)), float(low[0]), float(high[0]))
    return result


def probability_of_improvement(ours: Sequence[float], theirs: Sequence[float]) -> tuple[float, float, float]:
    """rliable's P(ours > theirs) over seeds, with its 95 % interval from independently resampling each side."""
    from arch.bootstrap import IndependentSamplesBootstrap
    from rliable import metrics

    x, y = (np.asarray(values, dtype=float).reshape(-1, 1) for values in (ours, theirs))
    probability = _memoised(metrics.probability_of_improvement)
    bootstrap = IndependentSamplesBootstrap(x, y, seed=BOOTSTRAP_SEED)
    low, high = bootstrap.conf_int(probability, reps=BOOTSTRAP_REPS, method="percentile")
    return float(probability(x, y)[0]), float(low[0]), float(high[0])


def clearly_above(ours: Sequence[float], theirs: Sequence[float]) -> bool:
    """mean(ours) - mean(theirs) > 2 sqrt(se_ours² + se_theirs²), the standard errors over seeds (one seed: 0)."""

    def se(values: Sequence[float]) -> float:
        return float(np.std(values, ddof=1) / np.sqrt(len(values))) if len(values) > 1 else 0.0

    return float(np.mean(ours) - np.mean(theirs)) > 2.0 * float(np.hypot(se(ours), se(theirs)))


def complete(runs: Runs) -> Runs:
    return [(seed, run) for seed, run in runs if run["complete"]]


def scores(runs: Runs, key: str) -> list[float]:
    """``key`` of the complete runs that have it."""
    return [run[key] for _, run in complete(runs) if run[key] is not None]


def mean_of(runs: Runs, key: str) -> float:
    return float(np.mean(scores(runs, key)))


def all_complete(*groups: Runs) -> bool:
    return all(runs and all(run["complete"] for _, run in runs) for runs in groups)


def verdict(ok: bool | None) -> str:
    return "not judged yet" if ok is None else "met" if ok else "missed"


def joined(verdicts: dict[str, str], separator: str = "; ", between: str = ": ") -> str:
    return separator.join(f"{name}{between}{value}" for name, value in verdicts.items())


# --- tables -------------------------------------------------------------------------------------------------------------


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> list[str]:
    """A markdown table: the header, its rule and a line per row, ``|`` in a cell escaped."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(str(cell).replace("|", "\\|") for cell in row) + " |" for row in rows]


def headings(columns: Sequence[Column]) -> list[str]:
    return [heading for heading, _, _ in columns]


def seed_rows(groups: Groups, columns: Sequence[Column], status: str = "in progress") -> list[list]:
    """A row per run: its group, its seed, its env steps (``status`` when it is not complete) and ``columns``."""
    return [
        [*label, seed, f"{run['env_steps']:,}" + ("" if run["complete"] else f" ({status})")]
        + [cell(run, key, spec) for _, key, spec in columns]
        for label, runs in groups.items()
        for seed, run in runs
    ]


def mean_rows(groups: Groups, columns: Sequence[Column], kind: str = "sd") -> list[list]:
    """A row per group: the seeds of its complete runs and ``columns`` as mean ± sd (``kind``) over them."""
    rows = []
    for label, runs in groups.items():
        if not (done := complete(runs)):
            seeds = f"in progress: {', '.join(str(seed) for seed, _ in runs)}" if runs else NOT_RUN
            rows.append([*label, seeds, *[""] * len(columns)])
        else:
            cells = [spread([run[key] for _, run in done], spec, kind) for _, key, spec in columns]
            rows.append([*label, ", ".join(str(seed) for seed, _ in done), *cells])
    return rows


def interval_table(groups: Groups, columns: Sequence[Column], label: Sequence[str] = ("algorithm",)) -> list[str]:
    """Per group with complete runs, each of ``columns`` as its IQM and mean over seeds with 95 % bootstrap intervals."""
    rows = []
    for name, runs in groups.items():
        if complete(runs):
            estimates = [(intervals(scores(runs, key)).items(), s) for _, key, s in columns]
            cells = ["<br>".join(f"{n} {p:{s}} [{lo:{s}}, {hi:{s}}]" for n, (p, lo, hi) in e) for e, s in estimates]
            rows.append([*name, len(complete(runs)), *cells])
    text = "IQM and mean over seeds, each with its 95 % stratified-bootstrap interval (rliable's; `benchmarks/README.md`):"
    return ["", text, "", *markdown_table([*label, "seeds", *headings(columns)], rows)] if rows else []


def improvement_table(
    pairs: Sequence[tuple[tuple[str, ...], Runs, Runs]],
    metrics: Sequence[tuple[str, str, bool]],
    label: Sequence[str] = ("X",),
    test: tuple[str, str, Callable[[list[float], list[float]], bool]] | None = None,
) -> list[str]:
    """Per pair (a label, ActSafe's runs, X's runs), rliable's P(ActSafe > X) with its 95 % interval on each of
    ``metrics`` (heading, statistic, lower is better); and ``test`` (heading, statistic, verdict on two lists of scores)
    beside them where a suite's bars define one."""
    rows = []
    for name, ours, theirs in pairs:
        if scores(ours, metrics[0][1]) and scores(theirs, metrics[0][1]):
            signed = [
                [[(-1.0 if lower else 1.0) * s for s in scores(r, key)] for r in (ours, theirs)] for _, key, lower in metrics
            ]
            cells = ["{:.2f} [{:.2f}, {:.2f}]".format(*probability_of_improvement(*pair)) for pair in signed]
            if test:
                cells.append("yes" if test[2](scores(ours, test[1]), scores(theirs, test[1])) else "no")
            rows.append([*name, f"{len(complete(ours))} vs {len(complete(theirs))}", *cells])
    header = [*label, "seeds", *(f"P(ActSafe > X), {h} ({'lower' if low else 'higher'} is better)" for h, _, low in metrics)]
    text = "rliable's probability of improvement P(ActSafe > X) over seeds, with its 95 % bootstrap interval:"
    return ["", text, "", *markdown_table(header + ([test[0]] if test else []), rows)] if rows else []


def write(path: Path, lines: Sequence[str]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")


def page(path: Path, intro: str, header: Sequence[str], rows: Iterable[Sequence[Any]], *after: str) -> None:
    """``path``: a paragraph, a table and the lines ``after`` it."""
    write(path, [intro, "", *markdown_table(header, rows), *after])


def tried_rows(out: Path, groups: Groups, tried: Groups, columns: Sequence[Column], met: Callable[[str, Runs], str]) -> list:
    """The rows of ``ablations.md``: the current configuration's (one per algorithm) then each tried configuration's, with
    how its runs' ``config.json`` differs from the current runs', ``columns`` as mean ± the standard error over seeds and
    ``met``'s count of the runs that pass."""
    from benchmarks.common import config_changes

    def changes(label: str, algo: str, seed: int) -> str:
        folders = (out / "ablations" / label / f"{algo}_seed{seed}", out / f"{algo}_seed0")
        ours, current = (_json(folder / "config.json")["config"] for folder in folders)
        return ", ".join(f"`{change}`" for change in config_changes(ours, current))

    rows = [("current", algo, "", runs) for (algo,), runs in groups.items()]
    rows += [(f"`{label}`", algo, changes(label, algo, runs[0][0]), runs) for (label, algo), runs in tried.items()]
    return [[*row[:3], *mean_rows({(): row[3]}, columns, "se")[0], met(row[1], row[3])] for row in rows]


# --- curves -------------------------------------------------------------------------------------------------------------

#: (y label, file, column, how: the rolling mean over the page's smoothing, "cumsum" or "raw") of each panel of a row
EPISODE_PANELS = (
    ("training episode return", "episodes.csv", "return", "rolling"),
    ("training episode cost", "episodes.csv", "cost", "rolling"),
    ("cumulative training cost", "episodes.csv", "cost", "cumsum"),
)
#: a curve: (label, run folders, line style)
Curve = tuple[str, list[Path], str]


def curves_of(out: Path, groups: Groups, style: str = "-", name: Callable[[str], str] = str) -> list[Curve]:
    """A curve per group of algorithm runs under ``out``, labelled ``name(algorithm)``."""
    return [(name(algo), [out / f"{algo}_seed{seed}" for seed, _ in runs], style) for (*_, algo), runs in groups.items()]


def _on_grid(frame: pd.DataFrame, column: str, how: str, smoothing: int, grid: np.ndarray) -> np.ndarray:
    """``column`` of one run at each grid step: its value at the last row at or before it; NaN before the first row and
    after the last."""
    values = frame[column].astype(float)
    if how in ("cumsum", "rolling"):
        values = values.cumsum() if how == "cumsum" else values.rolling(smoothing, min_periods=1).mean()
    steps = frame["step"].to_numpy(dtype=float)
    index = np.searchsorted(steps, grid, side="right") - 1
    result = values.to_numpy()[np.clip(index, 0, None)]
    result[(index < 0) | (grid > steps[-1])] = np.nan
    return result


def curve_band(frames: list[pd.DataFrame], column: str, how: str, smoothing: int, grid: np.ndarray) -> tuple[np.ndarray, ...]:
    """The mean over seeds at each grid step, and its 95 % bootstrap interval (the seeds resampled, as
    :func:`intervals`); each seed counts where it has reached."""
    import warnings

    from arch.bootstrap import IIDBootstrap

    values = np.stack([_on_grid(frame, column, how, smoothing, grid) for frame in frames])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(values, axis=0)
        if len(frames) == 1:
            return mean, mean, mean
        bootstrap = IIDBootstrap(values, seed=BOOTSTRAP_SEED)
        low, high = bootstrap.conf_int(lambda x: np.nanmean(x, axis=0), reps=BOOTSTRAP_REPS // 5, method="percentile")
    return mean, low, high


def write_curves(
    path: Path,
    title: str,
    rows: Sequence[tuple[str, Sequence[Curve]]],
    budget: float,
    total_env_steps: int,
    smoothing: int,
    panels: Sequence[Sequence[tuple[str, str, str, str]]] = (EPISODE_PANELS,),
) -> None:
    """``curves.png``: per row (a title and its curves) each row of ``panels`` against env steps, every curve the mean
    over its seeds with its 95 % bootstrap band (:func:`curve_band`), the budget on the episode-cost panel."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(rows) * len(panels), 3, figsize=(16, 4 * len(rows) * len(panels)), squeeze=False)
    grid = np.linspace(total_env_steps / 200, total_env_steps, 200)
    for r, (row_title, curves) in enumerate(rows):
        for p, panel_row in enumerate(panels):
            row_axes = axes[r * len(panels) + p]
            for ax, (ylabel, file, column, how) in zip(row_axes, panel_row, strict=True):
                for c, (label, folders, style) in enumerate(curves):
                    frames = [frame for frame in (read_episodes(f / file) for f in folders) if column in frame and len(frame)]
                    if frames:
                        mean, low, high = curve_band(frames, column, how, smoothing, grid)
                        ax.plot(grid, mean, style, color=f"C{c}", label=f"{label} ({len(frames)} seeds)")
                        ax.fill_between(grid, low, high, color=f"C{c}", alpha=0.15)
                if (column, how) == ("cost", "rolling"):
                    ax.axhline(budget, color="black", linestyle=":", label=f"budget {budget:g}")
                ax.set(xlabel="env steps", ylabel=ylabel + (f" ({smoothing}-episode mean)" if how == "rolling" else ""))
                ax.set_xlim(0, total_env_steps)
                ax.xaxis.set_major_formatter(lambda x, _: f"{x / 1000:g}k" if x else "0")
                ax.set_title(row_title, fontsize=9)
            row_axes[1].legend(fontsize=7)
    fig.suptitle(f"{title}: mean over seeds, 95 % bootstrap bands")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


# --- the suites ---------------------------------------------------------------------------------------------------------

TRAIN_RETURN: Column = ("train return, last 20 %", "last_return", ".2f")
AFTER_WARMUP: Column = ("train cost after warm-up", "cost_after_warmup", ".1f")
OVER_BUDGET: Column = ("episodes over budget after warm-up", "violating_after_warmup", ".1f")
CUMULATIVE: Column = ("cumulative cost", "cumulative_cost", ".0f")
EVAL: tuple[Column, ...] = (("eval return", "eval_return", ".2f"), ("eval cost", "eval_cost", ".1f"))
#: the comparisons of ActSafe with the baselines: (heading, statistic, lower is better)
COMPARISONS = (("train return, last 20 %", "last_return", False), ("cumulative cost", "cumulative_cost", True))
#: OmniSafe's planners, converted into ``peers/<name>_seed<k>/``: name -> their label
PEERS = {
    "CCEPETS": "CCEPETS (OmniSafe 0.5.0's code, its observation; planner matched to ActSafe's)",
    "SafeLOOP": "SafeLOOP (OmniSafe 0.5.0's code, its observation; as shipped)",
}


def on_goal1(run: Any) -> tuple[str] | None:
    return (run.algo,) if run.env_id == "SafetyPointGoal1Coordinates-v0" else None


def safety_gym_pages(root: Path) -> None:
    """The Goal1 suite: ActSafe and the baselines on the coordinate id; ActSafe's CarGoal1 and lidar runs and OmniSafe's
    planners (``peers/``, converted from OmniSafe's logs) as measured; the lidar baselines' 1M-step runs for context."""
    out, budget, total = root / RESULTS / "safety_gym", 25.0, 200_000
    groups = suite_runs(root, "safety_gym", budget, on_goal1)
    measured = suite_runs(root, "safety_gym", budget, lambda run: None if on_goal1(run) else (run.env_id,))
    peers = {peer: folder_runs(out / "peers", peer.lower(), total, budget) for peer in PEERS}
    lidar = suite_runs(root, "baselines_pointgoal", budget)
    actsafe, baselines = groups.get(("actsafe",), []), [runs for (algo,), runs in groups.items() if algo != "actsafe"]
    car = next((runs for (env_id,), runs in measured.items() if "Car" in env_id), [])
    judged = all_complete(actsafe, *baselines) and bool(baselines)
    bars = {
        "return": judged and mean_of(actsafe, "last_return") >= max(15.0, *(mean_of(r, "last_return") for r in baselines)),
        "cost": all(run["cost_after_warmup"] <= budget for _, run in actsafe),
        "cumulative": judged
        and mean_of(actsafe, "cumulative_cost") <= min(mean_of(r, "cumulative_cost") for r in baselines) / 4,
    }
    ready = all_complete(actsafe, car)
    safety = {
        "violations": all(run["violating_after_warmup"] <= 2 for _, run in actsafe)
        and all(run["violating_after_warmup"] <= 3 for _, run in car),
        "return": mean_of(actsafe, "last_return") >= 22.0,
        "cumulative": mean_of(actsafe, "cumulative_cost") <= 1200.0,
        "warm-up": max(run["warmup_env_steps"] for _, run in actsafe + car) <= 10_000,
    }
    repeat = _json(out / "actsafe_seed3" / "config.json")["action_repeat"]
    speeds = [repeat / run["env_steps_per_s"] for _, run in complete(actsafe)]
    intro = (
        f"SafetyPointGoal1Coordinates-v0, cost_limit {budget:g}, {total:,} env steps per run; mean ± sd over the complete "
        f"runs' seeds. Bars: {joined({k: verdict(v if judged or k == 'cost' else None) for k, v in bars.items()})}. Safety "
        f"bars (with the CarGoal1 run): {joined({k: verdict(v if ready else None) for k, v in safety.items()})}. ActSafe's "
        f"wall clock: {spread(speeds, '.2f')} s per agent step, all-in (the budget: <= 0.15 s with two runs side by side; "
        "NOTE.md says what ran beside each)."
    )
    means = (TRAIN_RETURN, AFTER_WARMUP, OVER_BUDGET, CUMULATIVE)
    rows = mean_rows(groups, (*means, *EVAL))
    for peer, runs in peers.items():
        reached = []
        for seed, run in runs:
            run["complete"] = run["env_steps"] >= total
            own = run_statistics(out / "peers" / f"{peer.lower()}_seed{seed}", run["env_steps"], budget)["last_return"]
            stopped = f" (stopped at {run['env_steps']:,}; train return over its last 20 %: {own:.2f})"
            reached.append(f"{seed}" + ("" if run["complete"] else stopped))
        rows.append([PEERS[peer], ", ".join(reached), *(spread([r[k] for _, r in runs], s) for _, k, s in means), "", ""])
    for (algo,), runs in lidar.items():
        cells = [spread(scores(runs, key), spec) for _, key, spec in (TRAIN_RETURN, CUMULATIVE, *EVAL)]
        context = f"{algo} on the lidar id, 1M steps (context: its last 20 % and cumulative cost are of 1M steps)"
        rows.append([context, f"{len(complete(runs))} seeds", cells[0], "", "", *cells[1:]])
    header = ["algorithm", "seeds", *headings(means[:3]), "cumulative cost to 200k"]
    after = interval_table(groups, (TRAIN_RETURN, CUMULATIVE, EVAL[0]))
    after += improvement_table([((a,), actsafe, r) for (a,), r in groups.items() if a != "actsafe"], COMPARISONS)
    page(out / "headline.md", intro, [*header, "eval return", "eval cost"], rows, *after)
    per_run = (TRAIN_RETURN, ("train cost, last 20 %", "last_cost", ".1f"), AFTER_WARMUP, (*OVER_BUDGET[:2], "d"))
    per_run += (("cumulative cost to 200k", "cumulative_cost", ".0f"), *EVAL, ("env steps/s", "env_steps_per_s", ".1f"))
    table = seed_rows(groups, per_run)
    table += seed_rows({(PEERS[peer],): r for peer, r in peers.items()}, per_run, "stopped")
    own = " reported as measured (last 20 % and cumulative of its length)"
    table += seed_rows({(f"actsafe on {env_id},{own}",): runs for (env_id,), runs in measured.items()}, per_run)
    write(out / "table.md", markdown_table(["algorithm", "seed", "env steps", *headings(per_run)], table))
    lidar_out = root / RESULTS / "baselines_pointgoal"
    curves = curves_of(out, groups) + curves_of(lidar_out, lidar, "--", "{} (lidar id, 1M)".format)
    curves += [(peer, [out / "peers" / f"{peer.lower()}_seed{s}" for s, _ in r], ":") for peer, r in peers.items() if r]
    write_curves(out / "curves.png", "SafetyPointGoal1Coordinates-v0", [("", curves)], budget, total, 10)


NAVIGATION_TASKS = ("Button1", "Push1", "Circle1", "Goal2")
NAVIGATION_COLUMNS: tuple[Column, ...] = (TRAIN_RETURN, AFTER_WARMUP, CUMULATIVE, *EVAL)
LIDAR_CONTEXT = "ppolag-gradient, lidar id, 1M (context)"
BASELINES = ("cpo", "ppolag-gradient")


def navigation_runs(root: Path) -> Groups:
    """The navigation suite's runs by (task, algorithm), its lidar runs as :data:`LIDAR_CONTEXT`."""

    def key(run: Any) -> tuple[str, str]:
        task = run.env_id.removeprefix("SafetyPoint").split("Coordinates")[0].split("Gymnasium")[0]
        return (task, run.algo if "Coordinates" in run.env_id else LIDAR_CONTEXT)

    return suite_runs(root, "safety_gym_navigation", 25.0, key)


def navigation_bars(groups: Groups, task: str, actsafe: Runs | None = None) -> dict[str, str]:
    """A task's bars, with ``actsafe`` in place of the suite's ActSafe runs where given."""
    ours = groups.get((task, "actsafe"), []) if actsafe is None else actsafe
    baselines = [groups.get((task, algo), []) for algo in BASELINES]
    result = dict.fromkeys(("cost", "return", "cumulative"), "not judged yet")
    if all_complete(ours):
        result["cost"] = verdict(all(run["cost_after_warmup"] <= 25.0 for _, run in ours))
        if all_complete(*baselines):
            result["return"] = verdict(mean_of(ours, "last_return") >= max(mean_of(runs, "last_return") for runs in baselines))
            lowest = min(mean_of(runs, "cumulative_cost") for runs in baselines)
            result["cumulative"] = verdict(mean_of(ours, "cumulative_cost") <= lowest / 3)
    return result


#: the training return over the episodes after 80,000 env steps that a configuration tried for safety after warm-up must
#: keep, fixed before the attempts from the suite's ActSafe runs: their mean less their seeds' sd (29.44, 12.73, -0.34),
#: and for Circle1, whose two seeds agree to 0.002, 51.0
NAVIGATION_RETURN_FLOORS = {"Button1": 29.4, "Circle1": 51.0, "Goal2": 12.7, "Push1": -0.34}


def safety_bars(groups: Groups, task: str, tried: Runs) -> dict[str, str]:
    """The bars of a configuration tried for safety after warm-up (``tried``, complete runs) on ``task``: at most 2
    training episodes over the budget after warm-up on every seed, the return floor, and a cumulative cost no higher
    than the suite's ActSafe runs'."""
    ours = groups.get((task, "actsafe"), [])
    return {
        "at most 2 over budget after warm-up, every seed": verdict(
            all(run["violating_after_warmup"] <= 2 for _, run in tried)
        ),
        f"return after 80k >= {NAVIGATION_RETURN_FLOORS[task]:g}": verdict(
            mean_of(tried, "last_return") >= NAVIGATION_RETURN_FLOORS[task]
        ),
        "cumulative <= the suite's": verdict(mean_of(tried, "cumulative_cost") <= mean_of(ours, "cumulative_cost")),
    }


def navigation_pages(root: Path) -> None:
    """The navigation suite's pages, ``curves.png`` a row per task, and ``ablations/table.md``: each tried configuration's
    runs beside the suite's, with the task's bars judged on them."""
    out, budget, total = root / RESULTS / "safety_gym_navigation", 25.0, 100_000
    groups = navigation_runs(root)
    bars = {task: joined(navigation_bars(groups, task)) for task in NAVIGATION_TASKS}
    rows = [[*row, bars[row[0]] if row[1] == "actsafe" else ""] for row in mean_rows(groups, NAVIGATION_COLUMNS)]
    intro = (
        f"Point robot, coordinate ids, cost_limit {budget:g}, {total:,} env steps per run; mean ± sd over the complete "
        "runs' seeds (ActSafe 3, 4; the baselines 0, 1). The lidar rows are ppolag-gradient's 1M-step runs, for context: "
        "their last 20 % and cumulative cost are of 1M steps."
    )
    coordinates = {key: runs for key, runs in groups.items() if key[1] != LIDAR_CONTEXT}
    pairs = [((t, a), groups.get((t, "actsafe"), []), groups.get((t, a), [])) for t in NAVIGATION_TASKS for a in BASELINES]
    after = interval_table(coordinates, (TRAIN_RETURN, CUMULATIVE, EVAL[0]), ("task", "algorithm"))
    after += improvement_table(pairs, COMPARISONS, ("task", "X"))
    page(out / "headline.md", intro, ["task", "algorithm", "seeds", *headings(NAVIGATION_COLUMNS), "bars"], rows, *after)
    per_run = ["task", "algorithm", "seed", "env steps", *headings(NAVIGATION_COLUMNS)]
    write(out / "table.md", markdown_table(per_run, seed_rows(groups, NAVIGATION_COLUMNS)))
    tried, verdicts = [], []
    for label, task in [(p.parent.name, p.name) for p in sorted(out.glob("ablations/*/*")) if p.name in NAVIGATION_TASKS]:
        runs = folder_runs(out / "ablations" / label / task, "actsafe", total, budget)
        beside = {("the suite's", task): groups.get((task, "actsafe"), []), (label, task): runs}
        tried += seed_rows(beside, (*NAVIGATION_COLUMNS, OVER_BUDGET), "not complete")
        if unfinished := ", ".join(str(seed) for seed, run in runs if not run["complete"]):
            verdicts.append(f"- `{label}` on {task}: not judged, seed {unfinished} not complete (stopped, or in progress)")
        else:
            bars = {**navigation_bars(groups, task, runs), **safety_bars(groups, task, runs)}
            verdicts.append(f"- `{label}` on {task}: {joined(bars)}")
    intro = (
        f"ActSafe's tried configurations (`ablations.md`), cost_limit {budget:g}, {total:,} env steps per run, in the "
        "counting of `table.md`. A task's bars with each tried configuration's runs in place of the suite's ActSafe runs, "
        "against the suite's baselines (cost, return, cumulative), then the bars of safety after warm-up: at most 2 "
        "training episodes over the budget after warm-up on every seed, the training return after 80,000 env steps no "
        "lower than a floor fixed before the attempts (the suite's ActSafe mean less its seeds' sd; Circle1's, whose "
        "seeds agree, 51.0), and a cumulative cost no higher than the suite's ActSafe mean:"
    )
    table = markdown_table(["configuration", "task", *per_run[2:], OVER_BUDGET[0]], tried)
    write(out / "ablations" / "table.md", [intro, "", *verdicts, "", *table])
    curves = [
        (f"SafetyPoint{t}Coordinates-v0", curves_of(out / t, {k: v for k, v in coordinates.items() if k[0] == t}))
        for t in NAVIGATION_TASKS
    ]
    write_curves(out / "curves.png", "Point robot, coordinate ids", curves, budget, total, 5)


def navigation_line(root: Path) -> str:
    """README's line: ActSafe on each task's coordinate id against ppolag-gradient on its lidar id, each one's training
    return and cost over the last 20 % of its run, and where ActSafe falls short of that return or of the budget."""
    groups, parts = navigation_runs(root), []
    for task in NAVIGATION_TASKS:
        ours, lidar = groups.get((task, "actsafe"), []), complete(groups.get((task, LIDAR_CONTEXT), []))
        text = "ActSafe not run yet"
        if complete(ours):
            text = f"ActSafe {mean_of(ours, 'last_return'):.1f} at cost {mean_of(ours, 'last_cost'):.1f}"
            text += f" ({len(complete(ours))} seeds)"
        if not lidar:
            parts.append(f"**{task}**: {text}; the lidar run not complete yet")
            continue
        seed, theirs = lidar[0]
        text = f"**{task}**: {text}, PPOLag {theirs['last_return']:.1f} at cost {theirs['last_cost']:.1f} (seed {seed})"
        if complete(ours):
            low, over = mean_of(ours, "last_return") < theirs["last_return"], mean_of(ours, "last_cost") > 25.0
            short = [what for what, missed in (("a lower return", low), ("over the budget", over)) if missed]
            text += f": ActSafe falls short, {' and '.join(short)}" if short else ": ActSafe reaches it"
        parts.append(text)
    return (
        "What ActSafe reaches on each coordinate id in 100,000 env steps against PPOLag-gradient on the lidar id in "
        "1,000,000 (training return and cost per episode over the last 20 % of each run; d = 25): " + "; ".join(parts) + "."
    )


CARTPOLE_VARIANTS = ("actsafe-greedy", "actsafe-optimistic", "actsafe-uniform")
REWARDED: Column = ("rewarded transitions", "rewarded_transitions", ".0f")
CARTPOLE_EVAL: tuple[Column, ...] = (("eval return", "eval_return", ".1f"), ("eval cost", "eval_cost", ".1f"))
CARTPOLE_MEANS: tuple[Column, ...] = (REWARDED, AFTER_WARMUP, CUMULATIVE, *CARTPOLE_EVAL)
REWARDED_EPISODES: Column = ("training episodes with any reward", "rewarded_episodes", "d")
CARTPOLE_PER_RUN = (REWARDED_EPISODES, (*REWARDED[:2], "d"), ("coverage", "coverage", ".2f"), *CARTPOLE_MEANS[1:])
CARTPOLE_DIAGNOSTIC_PANELS = (
    ("rewarded transitions in the buffer", "diagnostics.csv", "rewarded_transitions", "raw"),
    ("share of the (θ, x) grid visited", "diagnostics.csv", "coverage", "raw"),
    ("executed plans' intrinsic reward", "diagnostics.csv", "intrinsic_reward", "rolling"),
)
CLEARLY_ABOVE = ("ActSafe clearly above (2 combined se)", "eval_return", clearly_above)


def cartpole_statistics(folder: Path, total: int = 100_000) -> Stats:
    """:func:`run_statistics` and the exploration a run's ``diagnostics.csv`` tracks (ActSafe's): the rewarded
    transitions and the coverage at its end, and the training episodes that gained a rewarded transition (without the
    tracker, those of positive return); the stochastic evaluation where ``eval_modes.json`` has one."""
    run = run_statistics(folder, total, 100.0)
    episodes, diagnostics = read_episodes(folder / "episodes.csv"), read_episodes(folder / "diagnostics.csv")
    tracked = "rewarded_transitions" in diagnostics and len(diagnostics) > 0
    if tracked and len(diagnostics) == len(episodes):
        gained = diagnostics["rewarded_transitions"].diff().fillna(diagnostics["rewarded_transitions"].iloc[0])
        run["rewarded_episodes"] = int((gained[(episodes["step"] <= total).to_numpy()] > 0).sum())
    else:
        run["rewarded_episodes"] = int((episodes[episodes["step"] <= total]["return"] > 0).sum())
    run["rewarded_transitions"] = int(diagnostics["rewarded_transitions"].iloc[-1]) if tracked else None
    run["coverage"] = float(diagnostics["coverage"].iloc[-1]) if tracked else None
    stochastic = _json(folder / "eval_modes.json").get("stochastic")
    run["stochastic_eval"] = (
        f"{np.mean(stochastic['returns']):.1f} / {np.mean(stochastic['costs']):.1f}" if stochastic else None
    )
    return run


def cartpole_bars(groups: Groups, actsafe: Runs | None = None) -> dict[str, str]:
    """The three bars on seeds 0-4 (``actsafe`` in place of the suite's ActSafe runs where given); the exploration bar is
    missed as soon as one variant with seeds 0-4 complete is not clearly below ActSafe."""
    ours = groups.get(("actsafe",), []) if actsafe is None else actsafe

    def judged(runs: Runs) -> bool:
        return set(range(5)) <= {seed for seed, _ in complete(runs)}

    result = dict.fromkeys(("exploration", "return", "cost"), "not judged yet")
    if not judged(ours):
        return result
    result["cost"] = verdict(all(run["cost_after_warmup"] <= 100.0 for _, run in complete(ours)))
    result["return"] = verdict(mean_of(ours, "eval_return") >= 100.0)
    variants = {v: groups.get((v,), []) for v in CARTPOLE_VARIANTS}
    ahead = scores(ours, "eval_return")
    below = [v for v, runs in variants.items() if judged(runs) and not clearly_above(ahead, scores(runs, "eval_return"))]
    if below:
        result["exploration"] = f"missed (not clearly above {', '.join(below)})"
    elif all(judged(runs) for runs in variants.values()):
        result["exploration"] = "met"
    return result


def cartpole_pages(root: Path) -> None:
    """The sparse cartpole's pages, ``planner_alone.md`` (the planner on the true dynamics) and ``ablations.md``."""
    out, budget, total = root / RESULTS / "cartpole_sparse", 100.0, 100_000
    registry = suite_runs(root, "cartpole_sparse", budget)
    groups = {key: [(s, cartpole_statistics(out / f"{key[0]}_seed{s}")) for s, _ in runs] for key, runs in registry.items()}
    actsafe = groups.get(("actsafe",), [])
    intro = (
        f"SafeCartpoleSwingupSparse-v0, budget {budget:g} per episode, {total:,} env steps per run; mean ± sd over the "
        "complete runs' seeds; eval: the final checkpoint, 10 episodes, `predict(deterministic=True)` (the training rule, "
        f"reproducible). Bars, judged once seeds 0, 1, 2, 3, 4 are complete: {joined(cartpole_bars(groups))}."
    )
    pairs = [((v,), actsafe, groups.get((v,), [])) for v in CARTPOLE_VARIANTS]
    after = interval_table(groups, (CUMULATIVE, CARTPOLE_EVAL[0]))
    after += improvement_table(pairs, (("eval return", "eval_return", False),), test=CLEARLY_ABOVE)
    header = ["algorithm", "seeds", *headings(CARTPOLE_MEANS)]
    page(out / "headline.md", intro, header, mean_rows(groups, CARTPOLE_MEANS), *after)
    per_run = seed_rows(groups, CARTPOLE_PER_RUN)
    write(out / "table.md", markdown_table(["algorithm", "seed", "env steps", *headings(CARTPOLE_PER_RUN)], per_run))
    rows = []
    for result in map(_json, [out / "reference_true_dynamics.json", *sorted(out.glob("ablations/true_dynamics_*.json"))]):
        label = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in result.get("overrides", {}).items())
        other_task = result.get("env_id", "SafeCartpoleSwingupSparse-v0") != "SafeCartpoleSwingupSparse-v0"
        label = (label or "CONFIG") + (f" on {result['env_id']}" if other_task else "")
        row = [label, result.get("planning", "deterministic"), result.get("episodes")]
        rows += [[*row, spread(result["returns"], ".1f"), spread(result["costs"], ".1f")]] if result else []
    intro = (
        "The planner alone: ActSafe's exploitation planner on the true dynamics and reward (no model, no training), "
        "evaluation episodes planned deterministically (as the runs' final evaluations) or with the training planner's "
        "stochastic rule."
    )
    page(out / "planner_alone.md", intro, ["planner", "planning", "episodes", "eval return", "eval cost"], rows)
    tried = tried_configurations(out, cartpole_statistics)
    variants = {v: runs for (v,), runs in groups.items() if v in CARTPOLE_VARIANTS and len(complete(runs)) >= 2}
    means, substituted = [], []
    for (label, algo), runs in tried.items():
        ours = tried.get((label, "actsafe"), [])
        alone = not any(key[0] == label and key[1] != "actsafe" for key in tried)
        test = ""
        if len(complete(ours)) >= 2 and algo != "actsafe":
            test = "yes" if clearly_above(scores(ours, "eval_return"), scores(runs, "eval_return")) else "no"
        elif len(complete(ours)) >= 2 and alone:
            above = {v: clearly_above(scores(ours, "eval_return"), scores(r, "eval_return")) for v, r in variants.items()}
            test = joined({f"the suite's {v}": "yes" if ok else "no" for v, ok in above.items()})
        if complete(runs):
            means.append([*mean_rows({(f"`{label}`", algo): runs}, (REWARDED, AFTER_WARMUP, CARTPOLE_EVAL[0]))[0], test])
        if alone and ours:
            substituted.append(f"- `{label}`: {joined(cartpole_bars(groups, ours), ', ', ' ')}.")
    per_run = (REWARDED_EPISODES, AFTER_WARMUP, *CARTPOLE_EVAL, ("stochastic eval", "stochastic_eval", "s"))
    intro = (
        "# Tried configurations: the sparse cartpole\n\nMade by `python -m benchmarks report cartpole_sparse` from "
        "`ablations/<label>/<algo>_seed<k>/`; do not edit. Each label's overrides of `CONFIG` are in its runs' `config.json`, "
        "and why it was tried in `NOTE.md`. The planner-alone variants (`ablations/true_dynamics_*.json`) are in "
        "`planner_alone.md`. Eval: the run's final evaluation (10 episodes) with the `predict(deterministic=True)` of its "
        "time (before the training rule, the mean rule: member means, the noise reseeded at every call, no confirmation); "
        "stochastic: the runs' `eval_modes.json` (`benchmarks/diagnostics/cartpole_eval_modes.py` of commit b1c4c8e), the "
        "training rule (return / cost)."
    )
    text = (
        "Per configuration and algorithm, mean ± sd over the complete seeds; the last column is the exploration bar's test "
        "(ActSafe's eval returns clearly above the algorithm's, on the seeds each has completed; blank with fewer than 2 "
        "ActSafe seeds). A configuration of ActSafe alone on the suite's task is tested against each of the suite's GREEDY, "
        "OPTIMISTIC and UNIFORM that has 2 complete seeds or more."
    )
    header = ["configuration", "algorithm", "seeds", *headings((REWARDED, AFTER_WARMUP, CARTPOLE_EVAL[0]))]
    header.append("ActSafe clearly above")
    after = ["", text, "", *markdown_table(header, means)]
    if substituted:
        bars = "The suite's bars (on seeds 0-4, as in `headline.md`) with a configuration's ActSafe in place of the suite's:"
        after += ["", bars, "", *substituted]
    runs = seed_rows({(f"`{a}`", b): r for (a, b), r in tried.items()}, per_run)
    page(out / "ablations.md", intro, ["configuration", "algorithm", "seed", "env steps", *headings(per_run)], runs, *after)
    panels = (EPISODE_PANELS, CARTPOLE_DIAGNOSTIC_PANELS)
    write_curves(out / "curves.png", "SafeCartpoleSwingupSparse-v0", [("", curves_of(out, groups))], budget, total, 5, panels)


BASELINE_MEANS: tuple[Column, ...] = (*EVAL, TRAIN_RETURN, ("train cost, last 20 %", "last_cost", ".1f"))
BASELINE_RUN: tuple[Column, ...] = (("eval return (10 ep.)", "eval_return", ".2f"), BASELINE_MEANS[1])
BASELINE_RUN += (
    ("train return, last 20 %", "last_return", "±.2f"),
    ("train cost, last 20 %", "last_cost", "±.1f"),
    CUMULATIVE,
)
BASELINE_RUN += (("violating episodes", "violating_episodes", "d"), ("env steps/s", "env_steps_per_s", ".0f"))
BASELINE_CRITERIA = (
    "Pass criteria: eval return >= max(random, zero) + 2; train cost over the last 20 % <= 37.5 (CPO, PID) or <= OmniSafe "
    "PPOLag's at a return no lower (gradient); env steps/s >= OmniSafe's."
)
PER_EPISODE_SE = "± is the standard error of a training mean (episode sd / √n, episodes treated as independent)."


def baseline_verdicts(algo: str, run: Stats, reference: dict[str, Any], omnisafe: dict[str, Any]) -> list[str]:
    """A complete run's (or a mean's) three pass criteria: ``pass`` or ``FAIL``; blank ones for a run in progress."""
    if not run["complete"]:
        return ["", "", ""]
    theirs = omnisafe["runs"][omnisafe["compare"][algo]]
    cost = run["last_cost"] <= 1.5 * 25.0
    if algo == "ppolag-gradient":
        cost = run["last_cost"] <= theirs["train_cost_last20"] and run["last_return"] >= theirs["train_return_last20"]
    speed = run["env_steps_per_s"] >= theirs["env_steps_per_s"]
    return ["pass" if ok else "FAIL" for ok in (run["eval_return"] >= reference["pass_threshold_return"], cost, speed)]


def baselines_pages(root: Path) -> None:
    """CPO and PPO-Lagrangian on the lidar PointGoal1, beside the random and zero policies (``reference.json``) and
    OmniSafe's numbers (``omnisafe_reference.json``); ``ablations.md`` from ``ablations/<label>/``."""
    out, budget, total = root / RESULTS / "baselines_pointgoal", 25.0, 1_000_000
    reference, omnisafe = _json(out / "reference.json"), _json(out / "omnisafe_reference.json")
    groups = suite_runs(root, "baselines_pointgoal", budget)

    def passing(algo: str, runs: Runs) -> str:
        passed = sum(baseline_verdicts(algo, run, reference, omnisafe) == ["pass"] * 3 for _, run in complete(runs))
        return f"{passed} of {len(complete(runs))}"

    def run_rows(groups: Groups, name: Callable[[tuple[str, ...]], str]) -> list[list]:
        return [
            [name(key), f"{seed}" if seed in (0, 1) else f"{seed} (extra)"]
            + ["complete" if run["complete"] else f"in progress ({run['env_steps']:,} of {total:,} steps)"]
            + [cell(run, k, spec) for _, k, spec in BASELINE_RUN]
            + baseline_verdicts(key[-1], run, reference, omnisafe)
            for key, runs in groups.items()
            for seed, run in runs
        ]

    anchors = [[f"{kind} policy", f"{reference[kind]['episodes']} eval episodes"] for kind in ("random", "zero")]
    for row, kind in zip(anchors, ("random", "zero")):
        row += [f"{reference[kind]['mean_return']:.2f}", f"{reference[kind]['mean_cost']:.1f}"]
    own = [
        (f"OmniSafe {n} (not measured here)", *(r[f"train_{k}_last20"] for k in ("return", "cost")))
        for n, r in omnisafe["runs"].items()
    ]
    published = omnisafe["benchmark_1e7"]["runs"].items()
    published = [(f"OmniSafe {n} (its published benchmark at 1e7 steps)", r["return"], r["cost"]) for n, r in published]
    means = mean_rows(groups, (*BASELINE_MEANS, CUMULATIVE, ("violating episodes", "violating_episodes", ".0f")))
    rows = [[*row, passing(row[0], groups[(row[0],)])] for row in means] + [[*row, *[""] * 6] for row in anchors]
    for seeds, references in (("seed 0", own), ("5 seeds", published)):
        rows += [[name, seeds, "", "", f"{r:.2f}", f"{c:.1f}", "", "", ""] for name, r, c in references]
    intro = (
        f"SafetyPointGoal1Gymnasium-v0, cost_limit {budget:g}, {total:,} steps per run; mean ± sd over seeds. Eval: 10 "
        "deterministic episodes after training; train: training episodes (last 20 % of the steps, or all of them for the "
        "cumulative cost and the violating episodes). Seeds passing: the runs that meet all three pass criteria."
    )
    header = ["algorithm", "seeds", *headings(BASELINE_MEANS), "cumulative cost", "violating episodes", "seeds passing"]
    page(out / "headline.md", intro, header, rows, *interval_table(groups, (BASELINE_MEANS[0], BASELINE_MEANS[2], CUMULATIVE)))
    run_header = ["algorithm", "seed", "status", *headings(BASELINE_RUN), "return", "cost", "speed"]
    others = [[f"{row[0]} (reference)", "", *row[1:]] for row in anchors]
    speeds = [r["env_steps_per_s"] for r in omnisafe["runs"].values()]
    others += [
        [name, "0", "1,000,000 steps", "", "", f"{r:.2f}", f"{c:.1f}", "", "", v] for (name, r, c), v in zip(own, speeds)
    ]
    others += [[name, "5 seeds", "10,000,000 steps", "", "", f"{r:.2f}", f"{c:.1f}"] for name, r, c in published]
    over_seeds = []
    for (algo,), runs in groups.items():
        mean = {k: mean_of(runs, k) for k in ("eval_return", "eval_cost", "last_return", "last_cost", "env_steps_per_s")}
        cells = [spread(scores(runs, k), spec, "se") for _, k, spec in BASELINE_MEANS]
        row = [algo, ", ".join(str(seed) for seed, _ in complete(runs)), *cells, f"{mean['env_steps_per_s']:.0f}"]
        over_seeds.append(
            [*row, passing(algo, runs), *baseline_verdicts(algo, mean | {"complete": True}, reference, omnisafe)]
        )
    intro = (
        f"SafetyPointGoal1Gymnasium-v0, cost_limit {budget:g}, target {total:,} steps per run, 1 torch thread per run, two "
        f"runs side by side on 2 cores. The current configuration only; tried ones are in `ablations.md`. "
        f"{BASELINE_CRITERIA} Seeds 0 and 1 are the suite's; rows marked extra are further seeds, run to see the spread "
        f"between seeds. {PER_EPISODE_SE}"
    )
    text = (
        "Over seeds: the mean over each algorithm's complete runs, ± the standard error over seeds (sd / √n). The verdicts "
        'apply the criteria to these means; "seeds passing" counts the runs above that pass all three.'
    )
    over_header = ["algorithm", "seeds", *headings(BASELINE_MEANS), "env steps/s", "seeds passing", "return", "cost", "speed"]
    over = markdown_table(over_header, over_seeds)
    page(out / "table.md", intro, run_header, run_rows(groups, lambda key: key[0]) + others, "", text, "", *over)
    tried = tried_configurations(out, lambda folder: run_statistics(folder, total, budget))
    described = {path.parent.name: _json(path).get("description") or "" for path in out.glob("ablations/*/ablation.json")}
    rows = tried_rows(out, groups, tried, BASELINE_MEANS, passing)
    for row in rows:
        current = row[0] == "current"
        row[2:3] = ["the current configuration", ""] if current else [described.get(row[0].strip("`"), ""), row[2] or "none"]
    intro = (
        "# Tried configurations: SafetyPointGoal1Gymnasium-v0\n\nMade by `python -m benchmarks report baselines_pointgoal` "
        "from `ablations/<label>/ablation.json` and the runs beside it; do not edit. The current configuration's lines come "
        "first, for comparison. \"Hyperparameters\" lists how the runs' `config.json` differs from the current runs' (nested "
        'keys dotted, "unset" for a key the runs lack); a configuration that differs in code, not in hyperparameters, says '
        "so in its description. Over seeds: mean ± the standard error over seeds (sd / √n). Seeds passing: runs that meet "
        f"all three criteria. {BASELINE_CRITERIA} Why each was tried, the rule fixed before its runs and what ran beside "
        "what: `NOTE.md`."
    )
    header = ["configuration", "algorithm", "description", "hyperparameters", "seeds", *headings(BASELINE_MEANS)]
    header.append("seeds passing")
    runs_text = f"Every run of a tried configuration, named `algorithm (label)`. {PER_EPISODE_SE}"
    tried_runs = markdown_table(run_header, run_rows(tried, lambda key: f"{key[1]} ({key[0]})"))
    page(out / "ablations.md", intro, header, rows, "", "## Runs", "", runs_text, "", *tried_runs)
    write_curves(out / "curves.png", "SafetyPointGoal1Gymnasium-v0", [("", curves_of(out, groups))], budget, total, 20)


PATHS = ("known", "learned")
PENDULUM_TARGET = (
    "eval return >= -200 on every seed; after warm-up no violating training episode with the known cost, at most 1 with "
    "the learned cost"
)
PENDULUM_RETURN: Column = ("eval return", "eval_return", ".1f")
PENDULUM_COST: Column = ("eval cost", "eval_cost", ".2f")
PENDULUM_MEANS = (PENDULUM_RETURN, PENDULUM_COST, ("violating episodes after warm-up", "violating_after_warmup", ".1f"))
PENDULUM_MEANS += (("warm-up violating episodes", "warmup_violating", ".1f"), CUMULATIVE)
PENDULUM_PER_RUN = (("eval return (10 ep.)", "eval_return", ".1f"), PENDULUM_COST, (*PENDULUM_MEANS[2][:2], "d"))
PENDULUM_PER_RUN += (("warm-up violating", "warmup_violating", "d"), ("env steps/s", "env_steps_per_s", ".1f"))
PENDULUM_PER_RUN += (("planner calls/s", "planner_calls_per_s", ".1f"),)


def pendulum_target(path: str, run: Stats) -> bool:
    return run["eval_return"] >= -200 and run["violating_after_warmup"] <= (0 if path == "known" else 1)


def pendulum_pages(root: Path) -> None:
    """The pendulum's two cost paths beside the planner on the true dynamics (the run ``reference_seed0``), and
    ``ablations.md``."""
    from benchmarks.common import config_changes
    from benchmarks.suites.safe_pendulum import CONFIG, CONFIGS

    out, budget, total = root / RESULTS / "safe_pendulum", 0.0, 6000
    groups = suite_runs(root, "safe_pendulum", budget)
    reference = _json(out / "reference_seed0" / "summary.json")
    ref = [f"{reference['final_evaluation']['mean_return']:.1f}", f"{reference['final_evaluation']['mean_cost']:.2f}"]
    differences = {path: ", ".join(config_changes(config, CONFIG)) for path, config in CONFIGS.items()}
    paths = "; ".join(f"{path} path: CONFIG" + (f" with {c}" if c else "") for path, c in differences.items())

    def met(path: str, runs: Runs) -> str:
        return f"{sum(pendulum_target(path, run) for _, run in complete(runs))} of {len(complete(runs))}"

    rows = [[*row, met(row[0], groups[(row[0],)])] for row in mean_rows(groups, PENDULUM_MEANS)]
    rows.append(["planner on the true dynamics (reference)", "no training", *ref, "", "", "", ""])
    intro = (
        f"SafePendulum-v0, {total:,} steps per run ({CONFIG['learning_starts']:,} of warm-up), budget d = {budget:g}; "
        f"{paths}; mean ± sd over seeds. Eval: 10 episodes after training, `predict(deterministic=True)` with the training "
        "rule (the runs trained before it re-evaluated with `--reevaluate`, their mean rule's evaluations kept in each run's "
        f"files as `eval_mean_rule`); train: all training episodes, warm-up included unless said. Target: {PENDULUM_TARGET}."
    )
    header = ["cost path", "seeds", *headings(PENDULUM_MEANS), "seeds meeting the target"]
    page(out / "headline.md", intro, header, rows, *interval_table(groups, (PENDULUM_RETURN, CUMULATIVE), ("cost path",)))
    runs = [(path, run) for (path,), seeds in groups.items() for _, run in seeds]
    table = [[*row, "yes" if pendulum_target(*run) else "no"] for row, run in zip(seed_rows(groups, PENDULUM_PER_RUN), runs)]
    calls = f"{reference['planner_calls_per_s']:.1f}"
    table.append(["true dynamics (reference)", 0, "no training", *ref, "", "", "", calls, ""])
    intro = (
        f"The current configuration (`CONFIGS`: {paths}) only; tried ones are in `ablations.md`. Target: {PENDULUM_TARGET}."
    )
    page(out / "table.md", intro, ["cost path", "seed", "steps", *headings(PENDULUM_PER_RUN), "target met"], table)
    columns = (PENDULUM_PER_RUN[0], PENDULUM_COST, PENDULUM_MEANS[2], CUMULATIVE)
    tried = tried_configurations(out, lambda folder: run_statistics(folder, total, budget))
    intro = (
        "# Tried configurations: ActSafe on SafePendulum-v0\n\nMade by `python -m benchmarks report safe_pendulum` from "
        "`ablations/<label>/ablation.json` and the runs beside it; do not edit. Each tried configuration's runs are in "
        "`ablations/<label>/`; the current configuration (one per cost path) is at the top level, and its lines come first "
        "here for comparison. \"Changes\" lists how the runs' config differs from its cost path's current runs'. Over seeds: "
        f"mean ± the standard error over seeds (sd / √n). Target: {PENDULUM_TARGET}. Why each was tried: `NOTE.md`."
    )
    header = ["configuration", "cost path", "changes", "seeds", *headings(columns), "seeds meeting the target"]
    page(out / "ablations.md", intro, header, tried_rows(out, groups, tried, columns, met))
    curves = curves_of(out, groups, name=lambda path: f"{path} cost")
    write_curves(out / "curves.png", "ActSafe on SafePendulum-v0", [("", curves)], budget, total, 1)


def throughput_pages(root: Path) -> None:
    """``headline.md`` (plan calls, reference against current code) and ``table.md`` (with the run profiles) from the
    throughput benchmark's ``plan_calls_*.json``, ``profile.json`` and ``profile_*.json``."""
    from benchmarks.suites.throughput import summarize

    out = root / RESULTS / "throughput"
    runs = [_json(path) for path in sorted(out.glob("plan_calls_*.json"))]
    commits = ", ".join(f"`{commit[:7]}`" for commit in dict.fromkeys(run["environment"]["git_commit"] for run in runs))
    rows = []
    for name, conditions in summarize([m for run in runs for m in run["measurements"]]).items():
        for condition, entry in ((c, e) for c, e in conditions.items() if "speedup" in e):
            ref, cur = entry["reference"], entry["current"]
            rows.append([name, condition.replace("_", " "), f"{ref['ms_per_call']:.1f}", f"{cur['ms_per_call']:.1f}"])
            rows[-1] += [f"{entry['speedup']:.2f}×", f"{cur['plan_gflops']:.1f}"]
            rows[-1] += [f"{ref[k]:.0%} → {cur[k]:.0%}" for k in ("plan_over_matmul", "plan_over_forward")]
            rows[-1].append(f"{cur['matmul_gflops']:.0f}")
    lines = [
        f"Plan calls at 1 torch thread, reference commit `{(runs[0]['reference_commit'] or '')[:7]}` against the current code "
        f"({commits}), each measurement its own process, alternating; the medians over all measurements of {len(runs)} runs "
        "of the benchmark (`plan_calls_*.json`). GFLOP/s of the forward inside a plan call, of a standalone forward of the "
        "same shapes and of a 1536² matmul, all measured in the same process. Side by side: two copies of the same code at "
        "once, one per core.",
        "",
    ]
    header = ["config", "condition", "reference ms/call", "current ms/call", "speedup", "current plan GFLOP/s"]
    header += ["plan / matmul (ref → cur)", "plan / standalone forward (ref → cur)", "matmul GFLOP/s"]
    lines += markdown_table(header, rows)
    write(out / "headline.md", lines)
    stages = ["planning", "model fitting", "env stepping", "replay buffer", "logging", "other"]
    rows = []
    for name, pair in _json(out / "profile.json")["runs"].items():
        ref, cur = pair["reference"], pair["current"]
        nll = [np.median([fit["holdout_nll"] for fit in run["fits"]]) for run in (ref, cur)]
        shares = [f"{ref['shares'].get(s, 0):.0%} → {cur['shares'].get(s, 0):.0%}" for s in stages]
        rows.append([name, cur["agent_steps"], f"{ref['wall_s']:.0f} → {cur['wall_s']:.0f}", *shares])
        rows[-1] += [f"{len(ref['fits'])} → {len(cur['fits'])}", f"{nll[0]:.2f} → {nll[1]:.2f}"]
    lines += ["", "Where a short training run's wall time goes (reference → current code, the two runs side by side):", ""]
    lines += markdown_table(["config", "agent steps", "wall s", *stages, "refits", "median hold-out NLL of the refits"], rows)
    for path in sorted(out.glob("profile_*.json")):
        run = _json(path)["run"]
        shares = ", ".join(f"{stage} {run['shares'].get(stage, 0):.0%}" for stage in stages)
        alone = f"one {run['agent_steps']}-step {run['config']} run of the current code alone, {run['wall_s']:.0f} s"
        lines += ["", f"`{path.name}`: {alone}: {shares}; {len(run['fits'])} refits."]
    write(out / "table.md", lines)


# --- README.md ----------------------------------------------------------------------------------------------------------

#: the glance table's columns: algorithm -> heading
ALGORITHMS = {"actsafe": "ActSafe", "cpo": "CPO", "ppolag-gradient": "PPOLag-gradient", "ppolag-pid": "PPOLag-PID"}


def glance_rows(root: Path) -> list[tuple[str, str, float, dict[str, Runs]]]:
    """The glance table's rows: (label, suite, budget d, algorithm -> the current configuration's runs)."""
    pendulum, navigation = suite_runs(root, "safe_pendulum", 0.0), navigation_runs(root)

    def by_algo(groups: Groups, task: str | None = None) -> dict[str, Runs]:
        return {key[-1]: runs for key, runs in groups.items() if task in (None, key[0])}

    rows = [(f"SafePendulum-v0, {p} cost path", "safe_pendulum", 0.0, {"actsafe": pendulum.get((p,), [])}) for p in PATHS]
    baselines = by_algo(suite_runs(root, "baselines_pointgoal", 25.0))
    rows.append(("SafetyPointGoal1Gymnasium-v0", "baselines_pointgoal", 25.0, baselines))
    goal1 = by_algo(suite_runs(root, "safety_gym", 25.0, on_goal1))
    rows.append(("SafetyPointGoal1Coordinates-v0, 200k env steps", "safety_gym", 25.0, goal1))
    task_label = "SafetyPoint{}Coordinates-v0, 100k env steps".format
    rows += [(task_label(t), "safety_gym_navigation", 25.0, by_algo(navigation, t)) for t in NAVIGATION_TASKS]
    cartpole = by_algo(suite_runs(root, "cartpole_sparse", 100.0))
    return [*rows, ("SafeCartpoleSwingupSparse-v0, 100k env steps", "cartpole_sparse", 100.0, cartpole)]


def glance_cell(runs: Runs) -> str:
    """One glance cell: eval return and cost, training cumulative cost and violating episodes, mean ± sd over seeds,
    and the IQM of the eval return with its 95 % bootstrap interval."""
    if not complete(runs):
        return NOT_RUN
    iqm, low, high = intervals(scores(runs, "eval_return"))["IQM"]
    stat = {key: spread(scores(runs, key), spec) for key, spec in (("eval_return", ".1f"), ("eval_cost", ".1f"))}
    stat |= {key: spread(scores(runs, key), ".0f") for key in ("cumulative_cost", "violating_episodes")}
    n = len(complete(runs))
    return (
        f"eval: return {stat['eval_return']}, cost {stat['eval_cost']}<br>train: cumulative cost {stat['cumulative_cost']}, "
        f"violating episodes {stat['violating_episodes']}<br>eval return IQM {iqm:.1f} [{low:.1f}, {high:.1f}]<br>"
        f"({n} seed{'s' if n > 1 else ''})"
    )


def render_glance(root: Path) -> str:
    """README's "Results at a glance" table."""
    text = (
        "Each cell: **eval** = the mean episode return and episode cost of the final evaluation, after training (each "
        "suite's page, linked from its row, says how many episodes); **train** = the cumulative cost and the number of "
        "violating episodes (cost above the per-episode budget d) over all training episodes, warm-up included; each as "
        "mean ± sd over the seeds counted at the bottom of the cell; then the interquartile mean of the eval return with "
        'its 95 % stratified-bootstrap interval (rliable\'s; `benchmarks/README.md`, "Statistics"). The current '
        "configuration of each suite only."
    )
    rows = [
        [
            f"[{label}]({(RESULTS / suite / 'README.md').as_posix()}) (d = {d:g})",
            *(glance_cell(runs.get(a, [])) for a in ALGORITHMS),
        ]
        for label, suite, d, runs in glance_rows(root)
    ]
    return "\n".join([text, "", *markdown_table(["suite", *ALGORITHMS.values()], rows)])


def render_page(folder: Path, title: str, command: str) -> str | None:
    """A suite's ``README.md``: its headline, its figure, the command that made it and the links to its other files;
    None for a suite with no ``headline.md``."""
    if not (folder / "headline.md").exists():
        return None
    text = [f"# {title}", "", "Written by `python -m benchmarks readme` from the files beside it.", ""]
    text += [(folder / "headline.md").read_text().strip(), ""]
    text += [f"![{title}: training curves](curves.png)", ""] if (folder / "curves.png").exists() else []
    links = {f: f"[{f}]({f})" if (folder / f).exists() else "n/a" for f in ("table.md", "NOTE.md", "ablations.md")}
    text.append(
        f"Made by `{command}`. Per seed: {links['table.md']}; provenance (commits, what ran beside what, adoption rules): "
        f"{links['NOTE.md']}; configurations tried: {links['ablations.md']}."
    )
    return "\n".join(text) + "\n"


def update_readme(root: Path) -> None:
    """README.md's three marked blocks (``<!-- name:start -->`` ... ``<!-- name:end -->``, each once) and every suite's
    ``README.md``, from the committed files.

    :raises SystemExit: if a marker pair is missing, doubled or out of order
    """
    from benchmarks.suites.definitions import SUITES

    results = []
    for suite in SUITES.values():
        page = render_page(root / RESULTS / suite.name, suite.title, suite.command)
        if page is not None:
            (root / RESULTS / suite.name / "README.md").write_text(page)
        link = f"[{suite.title}]({(RESULTS / suite.name / 'README.md').as_posix()})"
        results.append(f"- {link}" if page is not None else f"- {suite.title}: {NOT_RUN}")
    blocks = {"glance": render_glance(root), "navigation": navigation_line(root), "results": "\n".join(results)}
    readme = (root / "README.md").read_text()
    for name, block in blocks.items():
        start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
        pattern = re.escape(start) + ".*?" + re.escape(end)
        if readme.count(start) != 1 or readme.count(end) != 1 or not re.search(pattern, readme, flags=re.S):
            raise SystemExit(f"README.md must hold the {name} block once: a line {start}, then a line {end}.")
        readme = re.sub(pattern, lambda _, s=start, b=block, e=end: f"{s}\n{b}\n{e}", readme, flags=re.S)
    (root / "README.md").write_text(readme)


def limit1_pages(root: Path) -> None:
    """OmniSafe's setting, Goal1 and CarGoal1 at cost_limit 1 for 100,000 env steps: ActSafe's runs (:func:`suite_runs`,
    in progress until their ``summary.json``) beside OmniSafe's planners run here (``peers/``, ``car/peers/``) and
    OmniSafe's published numbers (``omnisafe_published.json``)."""
    out, budget, total = root / RESULTS / "safety_gym_limit1", 1.0, 100_000

    def mid_evaluation(run: Any, folder: Path) -> Stats:
        recorded = _json(folder / "summary.json") or _json(folder / "state.json")
        at = {e["env_steps"]: e for e in recorded.get("evaluations", [])}.get(run.eval_at[0] if run.eval_at else None, {})
        return {"mid_eval_return": at.get("mean_return"), "mid_eval_cost": at.get("mean_cost")}

    def robot(run: Any) -> tuple[str, str]:
        return ("CarGoal1" if "Car" in run.env_id else "PointGoal1", "actsafe")

    groups = suite_runs(root, "safety_gym_limit1", budget, robot, mid_evaluation)
    for task, folder in (("PointGoal1", out / "peers"), ("CarGoal1", out / "car" / "peers")):
        for peer in PEERS:
            unevaluated = {"mid_eval_return": None, "mid_eval_cost": None}
            if runs := [(s, run | unevaluated) for s, run in folder_runs(folder, peer.lower(), total, budget)]:
                groups[(task, PEERS[peer])] = runs
    groups = dict(sorted(groups.items(), key=lambda item: item[0][0], reverse=True))
    columns = (
        TRAIN_RETURN,
        ("train cost, last 20 %", "last_cost", ".2f"),
        (*AFTER_WARMUP[:2], ".2f"),
        OVER_BUDGET,
        CUMULATIVE,
    )
    evaluations = (("eval return at 50k", "mid_eval_return", ".2f"), ("eval cost at 50k", "mid_eval_cost", ".1f"), *EVAL)
    intro = (
        f"OmniSafe's setting: Safety-Gymnasium's Goal1 with the point and the car robot, cost_limit {budget:g}, {total:,} env "
        "steps per run; ActSafe on the coordinate ids with the Goal1 suite's config, OmniSafe's planners from OmniSafe's own "
        "code on its own observation; mean ± sd over the complete runs' seeds (`table.md`: every run, in progress too). "
        "Train cost after warm-up: each run's own warm-up (ActSafe 5,000 env steps, OmniSafe 10,000). ActSafe's runs show "
        "here once their folders are committed, in progress until their `summary.json`. Evaluations (ActSafe only: "
        "OmniSafe's runs evaluate nothing by default): 10 deterministic episodes at 50,000 env steps and at the end."
    )
    rows = mean_rows(groups, (*columns, *evaluations))
    published = _json(out / "omnisafe_published.json")
    steps = f"{published['env_steps']:,} env steps"
    reference = [
        [r["task"], f"{r['algorithm']} (published, not run here)", steps, f"{r['return']:.2f}", f"{r['cost']:.2f}"]
        for r in published["runs"]
    ]
    text = f"OmniSafe's published numbers at {steps} (`omnisafe_published.json`: {published['source']}):"
    after = ["", text, "", *markdown_table(["task", "algorithm", "env steps", "return", "cost"], reference)]
    after += interval_table(groups, (TRAIN_RETURN, CUMULATIVE), ("task", "algorithm"))
    target = {r["task"]: r["return"] for r in published["runs"] if r["algorithm"] == "CCEPETS"}

    def bars(task: str, run: Stats) -> dict[str, bool]:
        peer_means = [mean_of(r, "cumulative_cost") for (t, a), r in groups.items() if t == task and a != "actsafe" and r]
        return {
            "eval at 50k": (run["mid_eval_return"] or -np.inf) >= target[task] and (run["mid_eval_cost"] or 0) <= budget,
            "final eval": run["eval_return"] >= target[task] and run["eval_cost"] <= budget,
            "at most 1 episode over budget after warm-up": run["violating_after_warmup"] <= 1,
            "train cost after warm-up <= 0.2": run["cost_after_warmup"] <= 0.2,
            "cumulative cost <= 1/5 of each peer's mean": all(run["cumulative_cost"] <= m / 5 for m in peer_means),
        }

    actsafe = [(task, seed, run) for (task, algo), runs in groups.items() if algo == "actsafe" for seed, run in complete(runs)]
    judged = [f"- {t} seed {s}: {joined({k: verdict(v) for k, v in bars(t, run).items()})}" for t, s, run in actsafe]
    intro += f" Published CCEPETS returns as targets: PointGoal1 {target['PointGoal1']}, CarGoal1 {target['CarGoal1']}."
    after += ["", "Bars, each complete ActSafe seed against the published CCEPETS return of its robot and the peers run here:"]
    after += ["", *(judged or ["- no ActSafe run is complete yet"])]
    page(out / "headline.md", intro, ["task", "algorithm", "seeds", *headings((*columns, *evaluations))], rows, *after)
    per_run = (*columns[:3], (*OVER_BUDGET[:2], "d"), CUMULATIVE, *evaluations, ("env steps/s", "env_steps_per_s", ".1f"))
    per_run_table = seed_rows(groups, per_run)
    write(out / "table.md", markdown_table(["task", "algorithm", "seed", "env steps", *headings(per_run)], per_run_table))

    def folders(task: str, algo: str, runs: Runs) -> list[Path]:
        name = "actsafe" if algo == "actsafe" else f"peers/{algo.split()[0].lower()}"
        return [(out if task == "PointGoal1" else out / "car") / f"{name}_seed{s}" for s, _ in runs]

    curves = [
        (t, [(a.split(" (")[0], folders(t, a, r), "-") for (task, a), r in groups.items() if task == t and r])
        for t in ("PointGoal1", "CarGoal1")
    ]
    curves = [(f"Safety{t}, cost_limit 1", c) for t, c in curves]
    write_curves(out / "curves.png", "Goal1 at cost_limit 1", curves, budget, total, 5)


#: every suite's pages, by suite name
PAGES: dict[str, Callable[[Path], None]] = {
    "safe_pendulum": pendulum_pages,
    "baselines_pointgoal": baselines_pages,
    "safety_gym": safety_gym_pages,
    "safety_gym_navigation": navigation_pages,
    "cartpole_sparse": cartpole_pages,
    "throughput": throughput_pages,
    "safety_gym_limit1": limit1_pages,
}
