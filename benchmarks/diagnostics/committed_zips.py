"""Every model zip committed under ``benchmarks/results/``: load it and plan (or act) once on a fixed observation.

``record`` writes each zip's action to ``tests/data/committed_zip_actions.json``; ``tests/test_committed_zips.py`` loads
every zip again and checks that it gives the same action, so a change to the package that moves a module, renames a
setting or changes how a saved function is named must still load and plan every committed run as it did.

    python -m benchmarks.diagnostics.committed_zips record
"""

from __future__ import annotations

import argparse
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "benchmarks" / "results"
RECORD = ROOT / "tests" / "data" / "committed_zip_actions.json"


def committed_zips() -> list[Path]:
    """The model zips under ``benchmarks/results/``, sorted (replay buffers are pickles, not zips)."""
    return sorted(path for path in RESULTS.rglob("*.zip") if zipfile.is_zipfile(path))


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
    actions = {str(path.relative_to(ROOT)): action_of(path) for path in committed_zips()}
    RECORD.write_text(json.dumps(actions, indent=1, sort_keys=True) + "\n")
    print(f"{len(actions)} zips -> {RECORD.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
