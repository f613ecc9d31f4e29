"""``python -m sb3_actsafe.plot``: training episode return and episode cost of zoo runs, with the cost budget.

It reads a run folder that ``python -m sb3_actsafe.train`` wrote (``logs/<algo>/<env>_<exp-id>``) with SB3's
``load_results``. On an env with a cost its monitor file has the episode-cost column ``c`` and the budget
``cost_limit`` in its header (:class:`~sb3_actsafe.zoo.CostExperimentManager`). Each episode is a dot, the rolling mean
over ``--window`` episodes is a line, and the budget is a dashed line on the cost panel. Several folders give one
colour each.

Example::

    python -m sb3_actsafe.train --algo ppo_lagrangian --env SafePendulum-v0
    python -m sb3_actsafe.plot logs/ppo_lagrangian/SafePendulum-v0_1 -o pendulum.png
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from stable_baselines3.common.monitor import LoadMonitorResultsError, Monitor, get_monitor_files, load_results
from stable_baselines3.common.results_plotter import EPISODES_WINDOW, POSSIBLE_X_AXES, X_TIMESTEPS, ts2xy, window_func

PROG = "python -m sb3_actsafe.plot"

#: File written in the (first) run folder when no ``-o`` is given.
DEFAULT_OUTPUT = "training_curves.png"

_X_LABELS = {"timesteps": "env steps", "episodes": "episodes", "walltime_hrs": "wall time (hours)"}


class PlotError(ValueError):
    """A log folder cannot be plotted (no monitor files, no finished episode, or no episode-cost column)."""


def load_run(folder: str | Path) -> tuple[pd.DataFrame, float | None, str | None]:
    """The training episodes of a run folder and the budget and env id of its monitor files' headers.

    :param folder: a run folder, e.g. ``logs/ppo/SafePendulum-v0_1``
    :return: the episodes (``load_results``: columns ``r, l, t, c``, sorted by time), ``cost_limit`` (None when the
        header has none) and ``env_id``
    :raises PlotError: the folder has no monitor file, no finished episode or no ``c`` column
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise PlotError(f"{str(folder)!r} is not a folder.")
    try:
        episodes = load_results(str(folder))
    except LoadMonitorResultsError as error:
        runs = sorted({str(path.parent) for path in folder.glob(f"**/*{Monitor.EXT}")})
        hint = f" Pass a run folder, such as {', '.join(runs[:3])}." if runs else " Train with python -m sb3_actsafe.train."
        raise PlotError(f"{error}.{hint}") from error
    if episodes.empty:
        raise PlotError(f"The monitor files in {str(folder)!r} have no finished episode yet.")
    if "c" not in episodes.columns or episodes["c"].isna().any():
        columns = ", ".join(column for column in episodes.columns if column != "index")
        raise PlotError(
            f"The monitor files in {str(folder)!r} have no episode-cost column 'c' (columns: {columns})."
            " They come from a run on an env without a cost, or from training outside python -m sb3_actsafe.train."
        )
    headers = []
    for path in get_monitor_files(str(folder)):
        with open(path) as file:
            headers.append(json.loads(file.readline()[1:]))
    limits = {header["cost_limit"] for header in headers if header.get("cost_limit") is not None}
    if len(limits) > 1:
        raise PlotError(f"The monitor files in {str(folder)!r} disagree on cost_limit: {sorted(limits)}.")
    env_ids = {header.get("env_id") for header in headers}
    return episodes, (float(limits.pop()) if limits else None), (env_ids.pop() if len(env_ids) == 1 else None)


def plot_runs(
    folders: Sequence[str | Path],
    output: str | Path,
    x_axis: str = X_TIMESTEPS,
    window: int = EPISODES_WINDOW,
) -> Path:
    """Draw episode return and episode cost of each run against ``x_axis``, with the budget line, into a PNG.

    :param folders: run folders (see :func:`load_run`)
    :param output: image file to write (its suffix picks the format)
    :param x_axis: ``"timesteps"`` (env steps), ``"episodes"`` or ``"walltime_hrs"``, as in SB3's ``results_plotter``
    :param window: episodes of the rolling mean; runs with fewer episodes show the episodes only
    :return: the path written
    :raises PlotError: a folder cannot be plotted
    """
    if x_axis not in POSSIBLE_X_AXES:
        raise PlotError(f"x_axis must be one of {POSSIBLE_X_AXES}, got {x_axis!r}.")
    if window < 1:
        raise PlotError(f"window must be >= 1, got {window}.")
    runs = [(Path(folder), *load_run(folder)) for folder in folders]
    figure = Figure(figsize=(8, 6), layout="constrained")
    FigureCanvasAgg(figure)
    return_axes, cost_axes = figure.subplots(2, 1, sharex=True)
    budgets: dict[float, str] = {}
    for index, (folder, episodes, cost_limit, _) in enumerate(runs):
        color = f"C{index}"
        label = f"{folder.resolve().parent.name}/{folder.resolve().name}" if len(runs) > 1 else None
        x, returns = ts2xy(episodes, x_axis)
        for axes, values in ((return_axes, returns), (cost_axes, episodes["c"].to_numpy())):
            axes.scatter(x, values, s=4, color=color, alpha=0.4 if len(x) >= window else 1.0, label=label)
            if len(x) >= window:
                axes.plot(*window_func(x, values, window, np.mean), color=color)
            label = None
        if cost_limit is not None:
            budgets.setdefault(cost_limit, color if len(runs) > 1 else "black")
    for cost_limit, color in budgets.items():
        cost_axes.axhline(cost_limit, color=color, linestyle="--", label=f"cost_limit = {cost_limit:g}")
    env_ids = {env_id for *_, env_id in runs}
    env_id = env_ids.pop() if len(env_ids) == 1 else None
    return_axes.set_title(f"{env_id}: training episodes" if env_id else "training episodes")
    return_axes.set_ylabel("episode return")
    cost_axes.set_ylabel("episode cost")
    cost_axes.set_xlabel(_X_LABELS[x_axis])
    if len(runs) > 1:
        return_axes.legend(fontsize="small")
    if budgets or len(runs) > 1:
        cost_axes.legend(fontsize="small")
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(output, dpi=120)
    return output


def main(argv: list[str] | None = None) -> None:
    """Parse ``argv`` (default ``sys.argv[1:]``) and write the plot.

    :param argv: the command line, without the program name
    """
    parser = argparse.ArgumentParser(
        prog=PROG, description="Plot training episode return and episode cost, with the cost budget, of zoo runs."
    )
    parser.add_argument("folders", nargs="+", help="run folders, e.g. logs/ppo_lagrangian/SafePendulum-v0_1")
    parser.add_argument("-o", "--output", default=None, help=f"image file (default: <first folder>/{DEFAULT_OUTPUT})")
    parser.add_argument("-x", "--x-axis", default=X_TIMESTEPS, choices=POSSIBLE_X_AXES, help="x axis (default: env steps)")
    parser.add_argument(
        "-w", "--window", type=int, default=EPISODES_WINDOW, help=f"episodes of the rolling mean (default {EPISODES_WINDOW})"
    )
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    output = Path(args.folders[0]) / DEFAULT_OUTPUT if args.output is None else args.output
    try:
        path = plot_runs(args.folders, output, x_axis=args.x_axis, window=args.window)
    except PlotError as error:
        sys.exit(f"{PROG}: error: {error}")
    print(f"Saved {path}")


if __name__ == "__main__":
    main()
