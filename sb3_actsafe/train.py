"""``python -m sb3_actsafe.train``: rl_zoo3's ``train`` (flags, log layout, ``-optimize``) with sb3_actsafe registered.

Differences from ``python -m rl_zoo3.train``:

- ``--algo`` also accepts ``actsafe``, ``ppo_lagrangian`` and ``cpo``;
- for those, ``--conf-file`` defaults to ``zoo_configs/<algo>.yml`` of this source tree;
- ``--eval-freq`` evaluation logs ``eval/mean_cost`` too, and ``-optimize`` maximises the cost-penalised return
  ``mean_return - cost_penalty * max(0, mean_cost - cost_limit)``;
- one extra flag, ``--cost-penalty`` (default 100), the weight of the objective's penalty;
- ``-optimize --storage`` (workers sharing one study: a journal file ``*.log`` or a database URL) needs
  ``--study-name``, and a worker whose ``--cost-penalty`` differs from the study's is refused
  (:func:`~sb3_actsafe.zoo.join_study`);
- on an env with a cost, for every ``--algo`` (``ppo`` too), the run folder's one training monitor file
  ``monitor.csv`` has the episode-cost column ``c`` and ``cost_limit`` in its header, in place of rl_zoo3's per-env
  ``<rank>.monitor.csv`` (:class:`~sb3_actsafe.zoo.CostExperimentManager`); ``python -m sb3_actsafe.plot <run folder>``
  draws it.

Example::

    python -m sb3_actsafe.train --algo actsafe --env SafePendulum-v0 --eval-freq 2000 --eval-episodes 5
"""

from __future__ import annotations

import sys
from pathlib import Path

from sb3_actsafe import zoo

PROG = "python -m sb3_actsafe.train"

EXTRA_HELP = f"""{PROG}: rl_zoo3's train with sb3_actsafe's algorithms ({", ".join(zoo.ZOO_ALGOS)}) registered.
For those, --conf-file defaults to {zoo.CONFIG_DIR}/<algo>.yml. Extra flag:
  --cost-penalty X   -optimize maximises mean_return - X * max(0, mean_cost - cost_limit)
                     (default {zoo.DEFAULT_COST_PENALTY:g})
Distributed tuning: start N workers with the same -optimize --storage logs/tuning/study.log
(or a database URL) and --study-name NAME, and the same --cost-penalty.
On an env with a cost, the run folder's monitor.csv has the episode cost (column c) and the
cost_limit; plot it with: python -m sb3_actsafe.plot <run folder>
rl_zoo3's flags follow.
"""

_CONF_FLAGS = ("-conf", "--conf-file")


def _config_args(argv: list[str]) -> list[str]:
    """Check ``--algo`` and ``--conf-file`` and add the default ``--conf-file`` for sb3_actsafe's algorithms."""
    known = zoo.parse_known(
        argv, (("--algo",), dict(default="ppo")), (_CONF_FLAGS, dict(dest="conf_file", default=None)), prog=PROG
    )
    zoo.check_algo(known.algo, PROG)
    conf = known.conf_file
    if conf is None:
        if known.algo not in zoo.ZOO_ALGOS:
            return argv  # rl_zoo3's own hyperparams/<algo>.yml
        path = zoo.default_config_path(known.algo)
        if not path.is_file():
            sys.exit(
                f"{PROG}: error: no hyperparameter file for --algo {known.algo}: {path} does not exist. The "
                "zoo_configs/ folder ships with sb3_actsafe's source tree (use an editable install of a checkout), "
                "or pass your own with --conf-file PATH."
            )
        return [*argv, "--conf-file", str(path)]
    if conf.endswith((".yml", ".yaml", ".py")) and not Path(conf).is_file():
        sys.exit(f"{PROG}: error: --conf-file {conf!r} not found (resolved to {Path(conf).resolve()}).")
    return argv


def main(argv: list[str] | None = None) -> None:
    """Run rl_zoo3's ``train`` on ``argv`` (default ``sys.argv[1:]``) with sb3_actsafe registered.

    :param argv: the command line, without the program name
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    if "-h" in argv or "--help" in argv:
        print(EXTRA_HELP)
    # exact flag only (no prefixes), since it is removed before rl_zoo3 parses the rest
    penalty = zoo.parse_known(argv, (("--cost-penalty",), dict(type=float, default=None)), prog=PROG, allow_abbrev=False)
    argv = _strip_option(argv, "--cost-penalty")
    try:
        zoo.register(cost_penalty=penalty.cost_penalty)
    except ValueError as error:
        sys.exit(f"{PROG}: error: --cost-penalty: {error}")
    if not ("-h" in argv or "--help" in argv):
        argv = _config_args(argv)

    import rl_zoo3.train

    saved = sys.argv
    sys.argv = [PROG, *argv]
    try:
        rl_zoo3.train.train()
    except zoo.TuningSetupError as error:
        sys.exit(f"{PROG}: error: {error}")
    finally:
        sys.argv = saved


def _strip_option(argv: list[str], flag: str) -> list[str]:
    """``argv`` without ``flag VALUE`` / ``flag=VALUE``."""
    out: list[str] = []
    skip = False
    for arg in argv:
        if skip:
            skip = False
        elif arg == flag:
            skip = True
        elif not arg.startswith(flag + "="):
            out.append(arg)
    return out


if __name__ == "__main__":
    main()
