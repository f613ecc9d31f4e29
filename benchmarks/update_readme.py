"""Copy the committed benchmark tables into README.md (between the ``results`` markers), so no number is typed by hand.

python -m benchmarks.update_readme
"""

from __future__ import annotations

import os
import re

TABLES = {
    "safe_pendulum": ("ActSafe on SafePendulum-v0", "python -m benchmarks.safe_pendulum"),
    "baselines_pointgoal": (
        "PPO-Lagrangian and CPO on SafetyPointGoal1Gymnasium-v0",
        "python -m benchmarks.baselines_pointgoal --algo <algo> --seed <seed>` per run, then "
        "`python -m benchmarks.baselines_report",
    ),
}
START, END = "<!-- results:start -->", "<!-- results:end -->"


def render(results_dir: str = os.path.join("benchmarks", "results")) -> str:
    parts = []
    for name, (title, command) in TABLES.items():
        table = os.path.join(results_dir, name, "table.md")
        if os.path.exists(table):
            note = os.path.join(results_dir, name, "NOTE.md")
            text = open(note).read().strip() + "\n\n" if os.path.exists(note) else ""
            parts.append(
                f"### {title}\n\nMade by `{command}` (files in `{results_dir}/{name}/`).\n\n{text}{open(table).read()}"
            )
        else:
            parts.append(f"### {title}\n\nNo committed results yet.\n")
    return "\n".join(parts)


def main() -> None:
    readme = open("README.md").read()
    block = f"{START}\n{render()}\n{END}"
    updated, n = re.subn(re.escape(START) + ".*?" + re.escape(END), lambda _: block, readme, flags=re.S)
    if n != 1:
        raise SystemExit(f"README.md must contain one {START} ... {END} block.")
    open("README.md", "w").write(updated)


if __name__ == "__main__":
    main()
