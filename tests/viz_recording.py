"""Read a Rerun recording back for the viz tests: rows of one component, with their timelines.

``live=True`` reads a file still being written (no footer yet) by scanning it
whole, so a test can wait on what the bridge has logged so far.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import pyarrow as pa
from rerun.chunk import RrdReader

from viz import paths


@dataclass(frozen=True)
class Row:
    entity: str
    sim_time: float | None
    step: int | None
    value: object


def _column(batch, name: str, n: int) -> list:
    """A timeline column as plain ints (durations as nanoseconds), or Nones where the chunk lacks it."""
    if name not in batch.schema.names:
        return [None] * n
    return batch.column(name).cast(pa.int64()).to_pylist()


def rows(path: Path, component: str, content: str = "/**", *, live: bool = False) -> list[Row]:
    """Every logged row of ``component`` (e.g. ``"Scalars:scalars"``) under entity filter ``content``."""
    if not Path(path).exists():
        return []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a file still being written has no footer yet (a RerunWarning)
        try:
            reader = RrdReader(path)
            stream = reader.stream() if live else reader.store().stream()
            chunks = stream.filter(content=content, components=component).to_chunks()
        except (RuntimeError, ValueError):
            if not live:
                raise
            return []  # being written: it may end mid-message or hold no recording yet; ask again later
    out = []
    for chunk in chunks:
        batch = chunk.to_record_batch()
        values = batch.column(component).to_pylist()
        times = _column(batch, "sim_time", len(values))
        steps = _column(batch, "step", len(values))
        for value, t, step in zip(values, times, steps, strict=True):
            out.append(Row(str(chunk.entity_path), None if t is None else t / 1e9, step, value))
    return out


def texts(path: Path, *, live: bool = False) -> list[str]:
    """Every line of the /events text log."""
    return [r.value[0] for r in rows(path, "TextLog:text", "/events", live=live) if r.value]


def panel_texts(path: Path) -> list[str]:
    """Every text the game panel (paths.GAME_STATUS) was logged with, in order."""
    return [r.value[0] for r in rows(path, "TextDocument:text", paths.GAME_STATUS) if r.value]


def entities(path: Path, component: str, content: str = "/**", *, live: bool = False) -> set[str]:
    return {r.entity for r in rows(path, component, content, live=live)}


def blueprint_eyes(path: Path) -> list[tuple[list[float], list[float]]]:
    """(eye position, look target) of the 3D view of every blueprint in the file (not in the order sent)."""
    reader = RrdReader(path)
    found = []
    for entry in reader.blueprints():
        for chunk in reader.store(store=entry).stream().to_chunks():
            batch = chunk.to_record_batch()
            if "EyeControls3D:position" in batch.schema.names:
                position = batch.column("EyeControls3D:position").to_pylist()[-1][0]
                target = batch.column("EyeControls3D:look_target").to_pylist()[-1][0]
                found.append((position, target))
    return found


def log_times(path: Path, component: str, content: str = "/**") -> list[float]:
    """Wall-clock seconds (Rerun's own ``log_time``) of every logged row of ``component``, sorted."""
    reader = RrdReader(path)
    out = []
    for chunk in reader.store().stream().filter(content=content, components=component).to_chunks():
        out += [t / 1e9 for t in _column(chunk.to_record_batch(), "log_time", 0) or []]
    return sorted(out)
