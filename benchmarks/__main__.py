"""``python -m benchmarks``: run, report and render any suite of :mod:`benchmarks.suites.definitions`::

    python -m benchmarks list                                   # the suites, and how many of their runs are complete
    python -m benchmarks list safety_gym                        # one suite's runs, their status and harness commands
    python -m benchmarks run safety_gym --algo actsafe --seeds 3-5 --jobs 2
    python -m benchmarks run cartpole_sparse --address auto     # on the Ray cluster this machine belongs to
    python -m benchmarks run safety_gym --algo actsafe --seeds 0 --set horizon=5   # a tried configuration, in ablations/
    python -m benchmarks report safety_gym                      # its tables and figure (--all: every suite's)
    python -m benchmarks readme                                 # README.md's glance and every suite's page

``run`` skips the complete runs and starts or resumes the others, each as a Ray task of one CPU (:mod:`benchmarks.runner`)
trained by :func:`benchmarks.harness.train`. ``--set key=value`` (repeatable) runs the selected runs as a tried
configuration: their config with the overrides, in ``<suite results>/ablations/<label>/`` with an ``ablation.json``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from benchmarks.runner import ROOT, execute, parse_seeds, select
from benchmarks.suites.definitions import RESULTS, SUITES


def _suite(name: str) -> str:
    if name not in SUITES:
        raise argparse.ArgumentTypeError(f"no suite {name!r}; the suites are {', '.join(SUITES)}")
    return name


def _seeds(text: str) -> list[int]:
    try:
        return parse_seeds(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    commands = parser.add_subparsers(dest="command", required=True)
    listing = commands.add_parser("list", help="the suites, or one suite's runs")
    listing.add_argument("suite", nargs="?", type=_suite)
    run = commands.add_parser("run", help="run a suite's runs that are not complete")
    run.add_argument("suite", type=_suite)
    run.add_argument("--algo", nargs="+", default=[], help="only these algorithms (as `list <suite>` names them)")
    run.add_argument("--seeds", type=_seeds, default=[], help="only these seeds: 0-4, 3,5 or 0-2,7")
    run.add_argument("--env", nargs="+", default=[], help="only these env ids")
    run.add_argument("--folder", nargs="+", default=[], help="only the runs of these folders (as `list <suite>` names them)")
    overrides = "override an argument of the runs' algorithm (repeatable); the runs go to <suite results>/ablations/<label>/"
    run.add_argument("--set", action="extend", nargs="+", default=[], metavar="KEY=VALUE", help=overrides)
    run.add_argument("--jobs", type=int, help="CPUs of the local Ray (default: all of this machine's)")
    run.add_argument("--address", help="an existing Ray cluster (`auto`, or ray://<head>:10001) instead of a local Ray")
    root_help = "the checkout whose benchmarks/results the runs read and write (default: this one), so that a frozen copy of "
    run.add_argument("--root", default=None, help=root_help + "the code can run into a checkout that is being edited")
    run.add_argument("--dry-run", action="store_true", help="list what would run, run nothing")
    report = commands.add_parser("report", help="write a suite's pages (or every suite's) from its run folders")
    report.add_argument("suite", nargs="?", help="a suite of `list`")
    report.add_argument("--all", action="store_true", help="every suite's pages")
    commands.add_parser("readme", help="render README.md's blocks and every suite's README.md from the committed files")
    args = parser.parse_args(argv)

    if args.command == "list":
        if args.suite is None:
            for suite in SUITES.values():
                runs = suite.runs()
                done = sum(run.complete(ROOT / run.folder) for run in runs)
                print(f"{suite.name:<24} {done:>3} of {len(runs):>3} runs complete  {suite.title}")
            return
        for run in SUITES[args.suite].runs():
            status = "complete" if run.complete(ROOT / run.folder) else "to run"
            print(f"{status:<9} {run.algo:<19} seed {run.seed:<3} {run.env_id:<36} {run.folder}")
    elif args.command == "run":
        if args.jobs is not None and args.jobs < 1:
            parser.error(f"--jobs {args.jobs}: at least 1")
        root = ROOT if args.root is None else Path(args.root)
        if not (root / "benchmarks" / "results").is_dir():
            parser.error(f"--root {args.root}: no benchmarks/results under it; pass the root of a checkout of this project")
        runs = select(SUITES[args.suite].runs(), args.algo, args.seeds, args.env, args.folder)
        if args.set:
            from benchmarks.harness import with_overrides

            runs = [with_overrides(run, args.set, RESULTS / args.suite, None if args.dry_run else root) for run in runs]
        if args.dry_run:
            for run in runs:
                print(f"{'complete' if run.complete(root / run.folder) else 'to run':<9} {run.describe()}")
            return
        status = execute(runs, jobs=args.jobs, address=args.address, root=root)
        if failed := [run for run, text in status.items() if text.startswith("failed")]:
            logs = ", ".join(str(run.log) for run in failed)
            sys.exit(f"{len(failed)} of {len(status)} runs failed; see their logs: {logs}")
    elif args.command == "report":
        from benchmarks.report import PAGES

        if (args.suite is None) == (not args.all) or not (args.all or args.suite in PAGES):
            parser.error(f"report: give --all or one of {', '.join(PAGES)}")
        for name in PAGES if args.all else [args.suite]:
            PAGES[name](ROOT)
    else:
        from benchmarks.report import update_readme

        update_readme(ROOT)


if __name__ == "__main__":
    main()
