"""The repository stands on its own: no file reads or cites a path outside it.

A user's clone has only the repository. Design notes, reference data and
platform facts the project relies on live in ``docs/`` and ``tests/data/``;
a reference to a document or folder beside the repository would send the
reader (or a test) somewhere that does not exist.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

#: Folders that are built or installed, not written by the project.
SKIPPED_DIRS = {".git", ".venv", "build", "runs", "__pycache__", ".pytest_cache", ".ruff_cache"}

# The patterns are assembled from pieces so that this file does not match itself.
_OUTSIDE = [
    (r"\.\./" + "shared", "a folder beside the repository"),
    (r"/" + r"work/", "an absolute path of the development machine"),
    (r"\b(?:DESIGN|PLATFORM|STYLE)" + r"\.md\b", "a founding document that is not in the repository"),
    (r"\b(?:DESIGN|PLATFORM|STYLE) " + r"§", "a section of a founding document that is not in the repository"),
    (r"\bseed" + r"(?:'s)? §", "a section of the original paper, which is not in the repository"),
]
#: Any case: a capitalised citation at the start of a docstring is the same reference.
PATTERNS = [(re.compile(p, re.IGNORECASE), why) for p, why in _OUTSIDE]


def _project_files() -> list[Path]:
    """The tracked and untracked-but-not-ignored files, as a fresh clone would hold them."""
    try:
        out = subprocess.run(
            ["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
            cwd=ROOT,
            check=True,
            capture_output=True,
        ).stdout
        names = [n for n in out.decode().split("\0") if n]
        return [ROOT / n for n in names if (ROOT / n).is_file()]
    except (OSError, subprocess.CalledProcessError):
        found = []
        for path in ROOT.rglob("*"):
            if path.is_file() and not SKIPPED_DIRS.intersection(path.relative_to(ROOT).parts):
                found.append(path)
        return found


def _outside_references(text: str) -> list[tuple[int, str, str]]:
    hits = []
    for number, line in enumerate(text.splitlines(), start=1):
        for pattern, why in PATTERNS:
            if pattern.search(line):
                hits.append((number, why, line.strip()))
    return hits


@pytest.mark.parametrize(
    "line",
    [
        "see ../" + "shared/PLATFORM" + ".md",
        'DATA = Path("/' + 'work/shared/data/x.csv")',
        "(DESIGN" + ".md §1)",
        "the budget of DESIGN" + " §8",
        "(seed" + " §3.5)",
        "the seed's" + " §3.3 key map",
        "Seed" + " §3.4: when a part is committed",
    ],
)
def test_the_check_finds_each_kind_of_outside_reference(line):
    assert _outside_references(line), line


def test_the_check_leaves_ordinary_text_alone():
    assert not _outside_references("the rain's seed; --seed N; docs/rules.md; tests/data/dam_break_surge_front.csv")


def test_no_file_of_the_repository_refers_outside_it():
    files = _project_files()
    assert any(f.name == "pyproject.toml" for f in files), "the walk found no project files"
    problems = []
    for path in files:
        try:
            text = path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            continue  # binary data: nothing to cite
        for number, why, line in _outside_references(text):
            problems.append(f"{path.relative_to(ROOT)}:{number}: {why}: {line}")
    assert not problems, "references outside the repository:\n" + "\n".join(problems)


def test_reference_data_ships_with_the_tests():
    data = ROOT / "tests" / "data" / "dam_break_surge_front.csv"
    text = data.read_text()
    assert "Koshizuka" in text, "the data file names its source"
    rows = [line for line in text.splitlines() if line and not line.startswith("#")]
    assert rows[0] == "T,Z" and len(rows) > 5
