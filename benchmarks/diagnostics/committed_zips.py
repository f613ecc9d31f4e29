"""Every model zip committed under ``benchmarks/results/``: load it and plan (or act) once on a fixed observation.

``record`` adds the action of each committed zip not yet in ``tests/data/committed_zip_actions.json`` and keeps the
actions already there, which were recorded with the code that trained their zips; ``tests/test_committed_zips.py`` loads
every zip again and checks that it gives the same action, so a change to the package that moves a module, renames a
setting or changes how a saved function is named must still load and plan every committed run as it did. A deleted
zip's entry is removed from the file by hand.

    python -m benchmarks.diagnostics.committed_zips record
"""

from __future__ import annotations

import argparse
import json
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "benchmarks" / "results"
RECORD = ROOT / "tests" / "data" / "committed_zip_actions.json"


def committed_zips() -> list[Path]:
    """The model zips that git tracks under ``benchmarks/results/``, sorted: a run in flight writes zips that are not
    committed yet (replay buffers are pickles, not zips), and the checkpoint of an unfinished run (a ``state.json``
    without its ``summary.json``) changes when it resumes, so it is not one of them."""
    listed = subprocess.run(["git", "ls-files", "-z", "--", "*.zip"], cwd=RESULTS, capture_output=True, text=True, check=True)
    paths = [RESULTS / name for name in listed.stdout.split("\0") if name]
    return sorted(
        path for path in paths if (path.parent / "summary.json").exists() or not (path.parent / "state.json").exists()
    )


def algorithm_class(path: Path) -> type[Any]:
    """The class that saved ``path``, as :func:`~sb3_actsafe.common.save_checks.saved_algorithm` tells it."""
    from sb3_actsafe import CPO, ActSafe, PPOLagrangian
    from sb3_actsafe.common.save_checks import saved_algorithm

    return {"ActSafe": ActSafe, "CPO": CPO, "PPOLagrangian": PPOLagrangian}[str(saved_algorithm(path))]


def action_of(path: Path) -> list[float]:
    """Load ``path`` on the CPU without an env and act once, ``deterministic=True``, on a seeded observation."""
    torch.manual_seed(0)
    model = algorithm_class(path).load(path, device="cpu")
    space = model.observation_space
    observation = np.random.default_rng(0).normal(size=space.shape).astype(np.float32)
    observation = np.clip(observation, space.low, space.high)
    action, _ = model.predict(observation, episode_start=np.ones(1, dtype=bool), deterministic=True)
    return [float(x) for x in np.asarray(action).reshape(-1)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("command", choices=["record"])
    parser.parse_args(argv)
    torch.set_num_threads(1)
    recorded = json.loads(RECORD.read_text()) if RECORD.exists() else {}
    keys = [str(path.relative_to(ROOT)) for path in committed_zips()]
    added = {key: action_of(ROOT / key) for key in keys if key not in recorded}
    RECORD.write_text(json.dumps(recorded | added, indent=1, sort_keys=True) + "\n")
    print(f"{len(added)} zips added, {len(recorded)} kept -> {RECORD.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
