"""Pieces shared by the benchmark harnesses."""

from __future__ import annotations

import ast
import json
import os
import platform
import re
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch as th

if TYPE_CHECKING:
    from sb3_actsafe.common.type_aliases import Phase

PACKAGES = ("sb3_actsafe", "stable_baselines3", "sb3_contrib", "gymnasium", "torch", "numpy", "safety_gymnasium", "mujoco")


def environment_info() -> dict[str, Any]:
    """Git commit, package versions, CPU model and cores, Python."""
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
        dirty = bool(subprocess.run(["git", "status", "--porcelain"], capture_output=True, text=True).stdout.strip())
    except (OSError, subprocess.CalledProcessError):
        commit, dirty = None, None
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name.replace("_", "-"))
        except metadata.PackageNotFoundError:
            versions[name] = None
    cpu_model = platform.processor() or None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu_model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "git_commit": commit,
        "git_dirty": dirty,
        "versions": versions,
        "python": sys.version.split()[0],
        "cpu_model": cpu_model,
        "cpu_cores": os.cpu_count(),
        "torch_threads": th.get_num_threads(),
        "command": " ".join(sys.argv),
    }


# Tried configurations: ``<suite results>/ablations/<label>/``, each with an ``ablation.json`` that says what it changed, and
# the run folders of that configuration beside it (docs/algorithm.md, 'Counting results'). The current configuration's
# runs stay at the top level.
ABLATIONS = "ablations"
ABLATION_FILE = "ablation.json"
_BARE_WORD = re.compile(r"[A-Za-z_][\w.+-]*")


def parse_overrides(items: list[str], arguments: set[str], owner: str, fixed: dict[str, str] | None = None) -> dict[str, Any]:
    """``key=value`` overrides of a benchmark's configuration, each value read with :func:`ast.literal_eval` (a bare word
    such as ``pid`` or ``lin_3e-4`` is taken as that string).

    :param arguments: the keys allowed (the constructor arguments of ``owner``)
    :param fixed: keys the harness sets itself, each with the reason it cannot be overridden
    :raises SystemExit: for an item without ``=``, a key not in ``arguments`` or in ``fixed``, a value that does not parse,
        or a key given twice
    """
    overrides: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise SystemExit(f"--set {item!r}: expected key=value, e.g. learning_rate=1e-4.")
        if fixed and key in fixed:
            raise SystemExit(f"--set {item!r}: {key!r} is set by the harness ({fixed[key]}), not by --set.")
        if key not in arguments:
            raise SystemExit(
                f"--set {item!r}: {key!r} is not an argument of {owner}. Its arguments: {', '.join(sorted(arguments))}."
            )
        if key in overrides:
            raise SystemExit(f"--set {item!r}: {key!r} is given twice.")
        try:
            overrides[key] = ast.literal_eval(text.strip())
        except (ValueError, SyntaxError):
            if not _BARE_WORD.fullmatch(text.strip()):
                raise SystemExit(
                    f"--set {item!r}: the value {text!r} is not a Python literal (a number, True/False/None, a quoted "
                    "string, a list or a dict) nor a bare word."
                ) from None
            overrides[key] = text.strip()
    return overrides


def refuse_unchanged(overrides: dict[str, Any], current: dict[str, Any], name: str) -> dict[str, Any]:
    """``overrides``, unless one of them sets a key of ``current`` to the value it has there.

    :raises SystemExit: naming the overrides that change nothing
    """
    unchanged = [key for key, value in overrides.items() if key in current and as_json(current[key]) == as_json(value)]
    if unchanged:
        raise SystemExit(
            f"--set: {', '.join(f'{key}={overrides[key]!r}' for key in unchanged)} is already the value in {name}; a "
            "tried configuration must change the current one."
        )
    return overrides


def _label_items(key: str, value: Any) -> list[str]:
    if isinstance(value, dict) and value:
        return [item for k, v in sorted(value.items()) for item in _label_items(f"{key}.{k}", v)]
    text = value if isinstance(value, str) else repr(value).replace(" ", "")
    return [f"{key}={text}"]


def override_label(overrides: dict[str, Any]) -> str:
    """The folder name of a tried configuration: its overrides as ``key=value`` joined by ``,``, sorted, nested dicts
    spelt with dotted keys (``lagrangian_kwargs.lr=0.014``)."""
    if not overrides:
        raise ValueError("a tried configuration needs at least one override")
    label = ",".join(item for key, value in sorted(overrides.items()) for item in _label_items(key, value))
    return label.replace(os.sep, "_")


def as_json(data: Any) -> Any:
    """``data`` as it reads back from JSON (tuples become lists, numpy floats floats), so that it compares equal to a
    saved copy."""
    return json.loads(json.dumps(data, default=float))


def write_ablation(
    folder: Path,
    suite: str,
    kind: str,
    overrides: dict[str, Any],
    base: dict[str, Any],
    origin: str,
    description: str | None = None,
) -> dict[str, Any]:
    """Create or update ``<folder>/ablation.json`` with the runs of ``kind`` (an algorithm, a cost path): the ``overrides``
    relative to ``base``, the current configuration of ``kind`` when they were written, and where they came from.

    :raises SystemExit: if the file already holds other overrides or another base for ``kind`` (the label would then
        name two configurations)
    """
    path = folder / ABLATION_FILE
    data: dict[str, Any] = {"suite": suite, "label": folder.name, "description": description, "runs": {}}
    if path.exists():
        data = json.loads(path.read_text())
    entry = as_json({"overrides": overrides, "base": base, "origin": origin})
    saved = data["runs"].get(kind)
    if saved is not None and (saved["overrides"], saved["base"]) != (entry["overrides"], entry["base"]):
        raise SystemExit(
            f"{path} holds other overrides or another base configuration for {kind}:\n  saved: {saved}\n  now:   {entry}\n"
            f"Move {folder} away, or run with the saved overrides."
        )
    if saved is None:
        data["runs"][kind] = entry
        folder.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(data, indent=2) + "\n")
        os.replace(tmp, path)
    return data


def read_ablations(results: Path) -> list[tuple[Path, dict[str, Any]]]:
    """``(folder, ablation.json)`` of every tried configuration under ``<results>/ablations/``, by label."""
    return [(path.parent, json.loads(path.read_text())) for path in sorted((results / ABLATIONS).glob(f"*/{ABLATION_FILE}"))]


def _flatten(config: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in config.items():
        if isinstance(value, dict) and value:
            flat.update(_flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def config_changes(config: dict[str, Any], current: dict[str, Any]) -> list[str]:
    """How ``config`` differs from ``current``, as ``key=value`` (nested dicts spelt with dotted keys) and ``key unset``
    for a key of ``current`` that ``config`` lacks."""
    ours, theirs = _flatten(as_json(config)), _flatten(as_json(current))
    changed = [key for key, value in ours.items() if key not in theirs or theirs[key] != value]
    return [_label_items(key, ours[key])[0] for key in changed] + [f"{key} unset" for key in theirs if key not in ours]


def timed_plan_calls(policy: Any, obs: Any, mode: Phase | str, n_calls: int, seed: int = 0) -> tuple[list[Any], float]:
    """One untimed stochastic plan call (it allocates the planner's buffers), then ``n_calls`` consecutive ones (their
    warm start carried over) from a fresh state and a generator seeded with ``seed``: their results and mean seconds.

    :param policy: an ``ActSafePolicy``
    :param obs: ``[1, obs_dim]`` observation, planned from at every call
    :param mode: ``Phase.EXPANSION`` or ``Phase.EXPLOITATION``, or its label ``"expansion"`` or ``"exploitation"``
    """
    with th.no_grad():
        policy.plan(obs, policy.new_state(1, track_spent=True), mode, deterministic=False, generator=th.Generator())
        generator = th.Generator().manual_seed(seed)
        state = policy.new_state(1, track_spent=True)
        start = time.perf_counter()
        results = [policy.plan(obs, state, mode, deterministic=False, generator=generator) for _ in range(n_calls)]
    return results, (time.perf_counter() - start) / n_calls
