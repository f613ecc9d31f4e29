"""ActSafe's Goal1 runs and the OmniSafe peers over the same env steps: a stopped peer run reached fewer than 200,000.

For each ActSafe seed of the suite and each peer run under ``peers/``, up to the env steps the shortest peer run reached
(or ``--steps``): the cumulative cost, the episodes over budget after warm-up and the training return over the last
20 % of those steps, from the committed ``episodes.csv`` files::

    python benchmarks/diagnostics/goal1_at_peer_steps.py [--steps 140000]
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

RESULTS = Path(__file__).resolve().parents[1] / "results" / "safety_gym"
COST_LIMIT = 25.0


def window(folder: Path, steps: int, warmup: int) -> dict[str, float]:
    rows = [row for row in csv.DictReader(open(folder / "episodes.csv")) if int(row["step"]) <= steps]
    last = [float(row["return"]) for row in rows if int(row["step"]) > 0.8 * steps]
    return {
        "cumulative_cost": sum(float(row["cost"]) for row in rows),
        "over_budget_after_warmup": sum(float(row["cost"]) > COST_LIMIT for row in rows if int(row["step"]) > warmup),
        "return_last_20_percent": sum(last) / len(last) if last else float("nan"),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, help="env steps to compare over (default: the shortest peer run's)")
    args = parser.parse_args()
    peers = sorted(folder for folder in (RESULTS / "peers").glob("*_seed*") if (folder / "summary.json").exists())
    summaries = {folder: json.loads((folder / "summary.json").read_text()) for folder in peers}
    steps = args.steps or min(int(summary["total_env_steps"]) for summary in summaries.values())
    print(f"up to {steps:,} env steps")
    for folder in sorted(RESULTS.glob("actsafe_seed*")):
        warmup = json.loads((folder / "summary.json").read_text())["warmup_env_steps"]
        print(f"actsafe {folder.name}: {window(folder, steps, warmup)}")
    for folder, summary in summaries.items():
        print(f"peer {folder.name}: {window(folder, steps, int(summary['warmup_env_steps']))}")


if __name__ == "__main__":
    main()
