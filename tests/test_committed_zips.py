"""Every model zip committed under ``benchmarks/results/`` loads and acts as it did when its action was recorded
(:mod:`benchmarks.diagnostics.committed_zips`): a change that moves a module, renames a setting or changes how a saved
function is named must keep every committed run loading and planning as before."""

from __future__ import annotations

import json

import numpy as np
import pytest

from benchmarks.diagnostics.committed_zips import RECORD, ROOT, action_of, committed_zips

RECORDED: dict[str, list[float]] = json.loads(RECORD.read_text())


def test_every_committed_zip_is_recorded() -> None:
    committed = {str(path.relative_to(ROOT)) for path in committed_zips()}
    assert committed == set(RECORDED), (
        f"not recorded: {sorted(committed - set(RECORDED))}; recorded but not committed: {sorted(set(RECORDED) - committed)}. "
        "Record the actions with the code that trained the new zips: python -m benchmarks.diagnostics.committed_zips record"
    )


@pytest.mark.parametrize("path", sorted(RECORDED))
def test_a_committed_zip_acts_as_recorded(path: str) -> None:
    np.testing.assert_allclose(action_of(ROOT / path), RECORDED[path], atol=1e-5)
