"""What the repo's documentation promises: code cites the paper or ``docs/algorithm.md`` (never a brief outside the repo),
the sections it cites exist, and PPOLagrangian's and CPO's docstrings account for every constructor argument."""

from __future__ import annotations

import inspect
import re
from pathlib import Path

import pytest
from sb3_contrib import TRPO
from stable_baselines3 import PPO

from sb3_actsafe import CPO, PPOLagrangian

ROOT = Path(__file__).resolve().parents[1]
#: the team's private brief, which is not part of the repo (spelled in two pieces so that this file does not match)
PRIVATE_BRIEF = "DES" + "IGN"
TEXT_SUFFIXES = {".py", ".md", ".rst", ".txt", ".yml", ".yaml", ".toml", ".cfg", ".json"}
_CITATION = re.compile(r"docs/algorithm\.md,\s*'([^']+)'")


def _source_files() -> list[Path]:
    """The text files of the package, the tests, the benchmark scripts (not their results) and the README."""
    files = [p for p in (ROOT / "sb3_actsafe").rglob("*") if p.is_file() and "__pycache__" not in p.parts]
    files = [p for p in files if p.suffix in TEXT_SUFFIXES]
    # not the peers' own virtual environments (benchmarks/peers/*/.venv), which are not the project's files
    scripts = [p for p in (ROOT / "benchmarks").rglob("*.py") if ".venv" not in p.parts]
    files += sorted((ROOT / "tests").glob("*.py")) + sorted(scripts) + [ROOT / "README.md"]
    return files


def test_the_package_and_its_packaging_cite_no_issue_tracker_or_brief() -> None:
    """A reader of the repo has neither the team's brief nor its issue tracker: the package, ``pyproject.toml`` and the
    requirements say what they mean instead (provenance lives in the benchmark NOTEs)."""
    files = [p for p in (ROOT / "sb3_actsafe").rglob("*.py")] + [ROOT / "pyproject.toml"]
    files += sorted((ROOT / "requirements").glob("*.txt"))
    pattern = re.compile(PRIVATE_BRIEF + r" §|\bissue [0-9]")
    offenders = [
        f"{path.relative_to(ROOT)}:{number}"
        for path in files
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1)
        if pattern.search(line)
    ]
    assert not offenders, offenders


def test_no_file_cites_the_private_brief() -> None:
    offenders = [
        f"{path.relative_to(ROOT)}:{number}"
        for path in _source_files()
        for number, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), start=1)
        if PRIVATE_BRIEF in line
    ]
    assert not offenders, f"cite the paper or a section of docs/algorithm.md instead: {offenders}"


def test_every_cited_section_of_the_algorithm_page_exists() -> None:
    headings = {
        line.lstrip("#").strip()
        for line in (ROOT / "docs" / "algorithm.md").read_text(encoding="utf-8").splitlines()
        if line.startswith("#")
    }
    cited = {
        (section, str(path.relative_to(ROOT)))
        for path in _source_files()
        for section in _CITATION.findall(path.read_text(encoding="utf-8", errors="replace"))
    }
    assert cited, "the code cites docs/algorithm.md by section"
    missing = sorted((section, where) for section, where in cited if section not in headings)
    assert not missing, f"sections cited but not in docs/algorithm.md: {missing}"


def test_the_readme_links_the_algorithm_page() -> None:
    assert "(docs/algorithm.md)" in (ROOT / "README.md").read_text(encoding="utf-8")


@pytest.mark.parametrize(
    "cls, base, docs_url",
    [
        (PPOLagrangian, PPO, "https://stable-baselines3.readthedocs.io/en/master/modules/ppo.html#parameters"),
        (CPO, TRPO, "https://sb3-contrib.readthedocs.io/en/master/modules/trpo.html#parameters"),
    ],
)
def test_every_constructor_argument_is_documented_or_taken_unchanged(cls: type, base: type, docs_url: str) -> None:
    """Each argument has a ``:param`` entry, or is named in the list of the base's arguments taken unchanged, which must
    be arguments of the base with the same default; no ``:param`` names an argument that does not exist."""
    docstring = inspect.getdoc(cls) or ""
    parameters = inspect.signature(cls.__init__).parameters
    base_parameters = inspect.signature(base.__init__).parameters
    documented = set(re.findall(r":param (\w+):", docstring))
    unchanged_paragraph = docstring.split("**Arguments.**")[1].split(":param")[0]
    unchanged = set(re.findall(r"``(\w+)``", unchanged_paragraph))
    names = [name for name in parameters if name != "self"]

    assert docs_url in unchanged_paragraph
    assert not [name for name in names if name not in documented | unchanged], "undocumented arguments"
    assert not sorted(documented - set(names)), "documented arguments that the constructor does not take"
    assert not sorted(documented & unchanged), "an argument is both documented and listed as unchanged"
    for name in unchanged:
        assert name in base_parameters, f"{name} is listed as {base.__name__}'s but is not one of its arguments"
        assert parameters[name].default == base_parameters[name].default, f"{name}'s default differs from {base.__name__}'s"
