"""Every model zip committed under ``benchmarks/results/`` loads and acts as it did when its action was recorded
(:mod:`benchmarks.diagnostics.committed_zips`): a change that moves a module, renames a setting or changes how a saved
function is named must keep every committed run loading and planning as before."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from benchmarks.diagnostics.committed_zips import RECORD, ROOT, action_of, committed_zips

RECORDED: dict[str, list[float]] = json.loads(RECORD.read_text())

#: the suites whose current configuration keeps its final models (``benchmarks/README.md``, "What is kept")
SUITES_WITH_MODELS = (
    "baselines_pointgoal",
    "cartpole_sparse",
    "safe_pendulum",
    "safety_gym",
    "safety_gym_limit1",
    "safety_gym_navigation",
)


def test_every_committed_zip_is_recorded_and_every_recorded_zip_is_committed() -> None:
    committed = {str(path.relative_to(ROOT)) for path in committed_zips()}
    assert not committed - set(RECORDED), (
        f"not recorded: {sorted(committed - set(RECORDED))}. "
        "Record them with the code that trained them: python -m benchmarks.diagnostics.committed_zips record"
    )
    assert not set(RECORDED) - committed, f"recorded but not committed: {sorted(set(RECORDED) - committed)}"


def test_each_suite_with_models_keeps_a_recorded_zip() -> None:
    suites = {Path(path).relative_to("benchmarks/results").parts[0] for path in RECORDED}
    assert set(SUITES_WITH_MODELS) <= suites, f"no zip recorded for {sorted(set(SUITES_WITH_MODELS) - suites)}"


@pytest.mark.parametrize("path", sorted(RECORDED))
def test_a_committed_zip_acts_as_recorded(path: str) -> None:
    np.testing.assert_allclose(action_of(ROOT / path), RECORDED[path], atol=1e-5)
