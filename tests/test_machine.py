"""The suite's needs of the machine (tests/machine.py) and CI's refusal of a skip for one of them (.ci/run)."""

from __future__ import annotations

import re
from pathlib import Path

import machine
import pytest

ROOT = Path(__file__).resolve().parent.parent


def _ci_pattern() -> re.Pattern:
    """The extended regular expression .ci/run greps pytest's summary for, to fail a run with such skips."""
    text = (ROOT / ".ci" / "run").read_text()
    found = re.search(r"grep -qE '(\^SKIPPED [^']*)' \"\$log\"", text)
    assert found, ".ci/run no longer looks for skips of what the machine lacks"
    return re.compile(found.group(1))


@pytest.mark.parametrize("name", sorted(machine.REQUIREMENTS))
def test_a_skip_for_a_missing_requirement_is_one_ci_fails_on(name):
    mark = machine.needs(name)
    reason = mark.kwargs["reason"]
    assert reason.startswith(machine.SKIP_PREFIX)
    # pytest's -ra summary line for such a skip, as .ci/run reads it
    assert _ci_pattern().search(f"SKIPPED [3] tests/test_x.py:12: {machine.SKIP_PREFIX}{name} stand-in")


def test_other_skips_do_not_fail_ci():
    assert not _ci_pattern().search("SKIPPED [1] tests/test_isolation.py:36: this run's domain id was given")
