"""The recording files the bridge leaves: compacted when it closes, recovered after a kill or a restart.

Chunks: the SDK batches what is logged into chunks on a background thread.
With a gRPC sink it flushes every 8 ms by default, a chunk per message (the
figures: docs/recordings.md); the bridge's stream flushes every
:data:`viz.outputs.BATCHER_FLUSH_TICK_S` instead (a second: a live web viewer's cost is
mostly per chunk), and when it closes, the saved file is rewritten by ``rerun rrd
optimize`` into chunks of up to :data:`CHUNK_MAX_BYTES` /
:data:`CHUNK_MAX_ROWS`, so the file a viewer opens later is a few hundred
chunks that it loads and plays at speed. A bridge killed before it closes
leaves the unoptimised file, which still opens. The compacted copy is written
beside it (``<name>.optimizing``, created before the optimiser starts) and
renamed over it only when complete, so a bridge killed while compacting (a
long game's compaction can outlast the launcher's stop grace) leaves the
complete unoptimised file and that copy; its optimiser dies with it.
:func:`recover_file` (run by ``catchwater demo``, ``up`` and ``replay`` once
the launch has stopped, and by ``catchwater view``) removes the copy and
compacts again.

No Rerun SDK here (only the path of its bundled ``rerun`` binary): the launcher, which imports this to finish
a recording after a launch, starts in a fraction of a second.
"""

from __future__ import annotations

import os
import signal
import subprocess
from pathlib import Path

import rerun_cli

from catchwater_msgs_py import parent_death

#: Sizes the saved file's chunks are compacted to when the recording closes.
CHUNK_MAX_BYTES = "4MiB"
CHUNK_MAX_ROWS = 4096
#: How long compacting the saved file may take before the unoptimised file is kept, seconds.
OPTIMIZE_TIMEOUT_S = 120.0
#: The compacted copy's name while it is written: the recording's name and this.
PARTIAL_SUFFIX = ".optimizing"
#: The optimiser dies with the process that started it (a killed bridge's compaction does not run on).
_DIE_WITH_CALLER = parent_death.on_parent_death(signal.SIGKILL)


def partial_path(path: Path) -> Path:
    """Where the compacted copy of ``path`` is written until it replaces ``path``."""
    path = Path(path)
    return path.with_name(path.name + PARTIAL_SUFFIX)


#: A bridge restarted onto a recording that is already there keeps the earlier part beside it under this
#: suffix and a number; the close (or :func:`recover_file`) merges every part back into the one file.
EARLIER_SUFFIX = ".before-restart-"


def earlier_parts(path: Path) -> list[Path]:
    """The parts of ``path`` that earlier bridges wrote before a restart, oldest first."""
    path = Path(path)
    found = [(p, p.name[len(path.name + EARLIER_SUFFIX) :]) for p in path.parent.glob(path.name + EARLIER_SUFFIX + "*")]
    return [p for p, n in sorted(found, key=lambda item: int(item[1]) if item[1].isdigit() else -1) if n.isdigit()]


def keep_earlier_part(path: Path) -> Path | None:
    """Move a recording an earlier bridge left at ``path`` aside (a restart), so the new one adds to it."""
    path = Path(path)
    if not path.is_file() or path.stat().st_size == 0:
        return None
    target = path.with_name(f"{path.name}{EARLIER_SUFFIX}{len(earlier_parts(path)) + 1}")
    os.replace(path, target)
    return target


def optimize_file(path: Path, timeout_s: float = OPTIMIZE_TIMEOUT_S) -> str:
    """Compact the chunks of the finished recording ``path`` in place; what happened, in words.

    Written to :func:`partial_path` and renamed over ``path`` (atomic, after an fsync) only when ``rerun rrd
    optimize`` succeeded, so a failure, a timeout or a kill keeps the original, which is complete and opens,
    only in more chunks. A copy left by an earlier, killed compaction is removed first."""
    path = Path(path)
    partial = partial_path(path)
    partial.unlink(missing_ok=True)
    if not path.is_file():
        return f"no recording at {path} to optimise"
    partial.touch()  # from now until the rename, its presence says a compaction is under way
    parts = earlier_parts(path)
    argv = [rerun_executable(), "rrd", "optimize", *(str(p) for p in parts), str(path), "-o", str(partial)]
    argv += ["--max-size", CHUNK_MAX_BYTES, "--max-rows", str(CHUNK_MAX_ROWS)]
    before = path.stat().st_size
    try:
        done = subprocess.run(argv, capture_output=True, text=True, timeout=timeout_s, stdin=subprocess.DEVNULL,
                              preexec_fn=_DIE_WITH_CALLER)  # fmt: skip
    except subprocess.TimeoutExpired:
        partial.unlink(missing_ok=True)
        return f"optimising {path} took over {timeout_s:.0f} s; kept the unoptimised file"
    if done.returncode != 0 or not partial.is_file():
        partial.unlink(missing_ok=True)
        return f"rerun rrd optimize failed on {path} ({done.stderr.strip()[-300:]}); kept the unoptimised file"
    with open(partial, "rb") as f:
        os.fsync(f.fileno())
    os.replace(partial, path)
    directory = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(directory)
    finally:
        os.close(directory)
    for part in parts:
        part.unlink()
    merged = f" (merged with {len(parts)} part(s) from before a restart)" if parts else ""
    return f"optimised {path}{merged}: {before / 1e6:.1f} MB -> {path.stat().st_size / 1e6:.1f} MB"


def recover_file(path: Path) -> str | None:
    """Finish the compaction of ``path`` that a killed bridge left undone (see the module docstring): remove
    the partial copy and compact again. None when no compaction was interrupted."""
    partial = partial_path(path)
    if partial.exists():
        return f"{partial} was left by an interrupted compaction; " + optimize_file(path)
    if earlier_parts(path):
        return "the bridge was restarted; " + optimize_file(path)
    return None


def rerun_executable() -> str:
    """The ``rerun`` binary bundled with rerun-sdk (the same one ``rerun`` on PATH wraps)."""
    override = os.environ.get("RERUN_CLI_PATH")
    if override:
        return override
    binary = Path(rerun_cli.__file__).with_name("rerun")
    if not binary.exists():
        raise FileNotFoundError(f"rerun binary not found at {binary}; is rerun-sdk installed in this environment?")
    return str(binary)
