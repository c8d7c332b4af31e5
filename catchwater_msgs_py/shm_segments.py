"""Remove the shared-memory files that killed ROS 2 processes leave behind.

Every DDS participant of the project's profile (dds/loopback.xml) maps a 32 MiB Fast DDS segment in
/dev/shm. A process that exits cleanly removes it; one killed by a signal it cannot handle (SIGKILL, an
out-of-memory kill, a crash) leaves it there, and a tmpfs file holds its memory until it is removed. A
launch kills its warm spares and restarts crashed nodes, so without a clean-up each game leaves a few of
them, and a machine that plays (or tests) for a day runs out of memory: the segments of 2 000 killed
processes held 23 GB of a 24 GB machine.

Fast DDS ships the clean-up itself (``fastdds shm clean``): a segment whose lock file no living process
holds is a zombie. It is safe beside running participants: a participant locks its segment's name before it
creates the segment. This module runs that tool's clean-up in this process (a few milliseconds; the
``fastdds`` command would start an interpreter, 0.2 s, at every stop of a launch).
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import re
import sys
from dataclasses import dataclass
from pathlib import Path

#: Fast DDS's ``shm clean`` command, as the ROS 2 wheels install its tool in this interpreter's environment.
FASTDDS_CLEAN = Path(sys.prefix) / "tools" / "fastdds" / "shm" / "clean.py"


@dataclass(frozen=True)
class Cleaned:
    """What one clean-up found."""

    zombie_segments: int
    segments_in_use: int


def clean_zombies() -> Cleaned | str:
    """Remove the segments and ports no living process holds; what was found, or why nothing was done."""
    if not FASTDDS_CLEAN.is_file():
        return f"Fast DDS's shm tool is not installed ({FASTDDS_CLEAN})"
    said = io.StringIO()
    try:
        spec = importlib.util.spec_from_file_location("_fastdds_shm_clean", FASTDDS_CLEAN)
        tool = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(tool)
        with contextlib.redirect_stdout(said):
            tool.Clean().run()
    except Exception as exc:  # noqa: BLE001 - a tool of another project: whatever it raises, say it
        return f"fastdds shm clean failed: {type(exc).__name__}: {exc}"
    zombies = re.search(r"(\d+) zombie segments cleaned", said.getvalue())
    in_use = re.search(r"(\d+) segments in use", said.getvalue())
    if zombies is None or in_use is None:
        return f"fastdds shm clean said something unexpected: {said.getvalue().strip()[-200:]}"
    return Cleaned(int(zombies.group(1)), int(in_use.group(1)))
