"""One-off (issue 18): move the tried configurations' runs into each suite's ``ablations/`` folder, drop their models, and
write each one's ``ablation.json`` from the labels that lived in ``VARIANTS`` / ``OTHER_VERSIONS`` and the runs' own
``config.json`` / ``run.json``. Run once, at commit ba21630, from the repository root::

    python -m benchmarks.migrate_ablations
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

from benchmarks.baselines_pointgoal import ALGOS
from benchmarks.baselines_report import OTHER_VERSIONS
from benchmarks.common import ABLATIONS, as_json, override_label, write_ablation
from benchmarks.safe_pendulum import CONFIG

RESULTS = Path("benchmarks/results")
COMMIT = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()


def git(*args: str) -> None:
    subprocess.run(["git", *args], check=True)


def migrate_baselines() -> None:
    suite = RESULTS / "baselines_pointgoal"
    for name, label in OTHER_VERSIONS.items():
        target = suite / ABLATIONS / name
        target.parent.mkdir(parents=True, exist_ok=True)
        git("mv", str(suite / name), str(target))
        for checkpoint in sorted(target.glob("*_seed*/checkpoint")):
            git("rm", "-r", "-q", "-f", str(checkpoint))
        for algo, (_, current) in ALGOS.items():
            configs = [json.loads(p.read_text())["hyperparameters"] for p in sorted(target.glob(f"{algo}_seed*/config.json"))]
            if not configs:
                continue
            assert all(config == configs[0] for config in configs), f"{target}: the seeds of {algo} differ"
            base = as_json(current)
            assert set(base) <= set(configs[0]), f"{target}: {algo} lacks keys of ALGOS, which overrides cannot express"
            overrides = {key: value for key, value in configs[0].items() if base.get(key, object()) != value}
            origin = (
                f"benchmarks/migrate_ablations.py at commit {COMMIT}: moved from {suite / name}/, description from "
                "OTHER_VERSIONS of benchmarks/baselines_report.py, overrides relative to ALGOS of that commit"
            )
            write_ablation(target, suite.name, algo, overrides, base, origin, description=label)


def migrate_pendulum() -> None:
    suite = RESULTS / "safe_pendulum"
    for folder in sorted(p for p in suite.iterdir() if p.is_dir() and "=" in p.name):
        meta = json.loads((folder / "run.json").read_text())
        overrides = {key: value for key, value in meta["config"].items() if key not in CONFIG or CONFIG[key] != value}
        run_name = f"{meta['path']}_seed{meta['seed']}"
        label = override_label(overrides)
        assert folder.name == f"{run_name}_{label}", folder
        target = suite / ABLATIONS / label / run_name
        target.parent.mkdir(parents=True, exist_ok=True)
        git("mv", str(folder), str(target))
        git("rm", "-q", "-f", str(target / "final_model.zip"))
        origin = f"benchmarks/migrate_ablations.py at commit {COMMIT}: moved from {folder}/, overrides relative to CONFIG"
        write_ablation(target.parent, suite.name, meta["path"], overrides, CONFIG, origin)


if __name__ == "__main__":
    migrate_baselines()
    migrate_pendulum()
