"""Which outlet each live particle came from, so that a viewer can draw a jet as one stream.

A particle the network puts back into the world (a jet from an open connector, a spill over a full rim)
belongs to its outlet's *stream*; rain and a removed part's water belong to none (stream 0). The fluid
gives particles consecutive ids in the order they are added, so the tags are kept as runs of ids — one
entry per outlet per frame, not per particle — and looked up by id when a cloud is published. Runs older
than every live particle are dropped.
"""

from __future__ import annotations

import numpy as np

#: The stream of a particle that came from no outlet (rain, a removed part's water).
NO_STREAM = 0


class StreamTags:
    """Runs of particle ids → stream number; streams are numbered from 1 in the order outlets first emit."""

    def __init__(self) -> None:
        self._numbers: dict[object, int] = {}
        self._starts = np.zeros(1, np.int64)  # run k holds ids [starts[k], starts[k + 1])
        self._streams = np.zeros(1, np.int32)

    def number(self, outlet) -> int:
        """The stream number of ``outlet`` (any hashable key), given on first use."""
        return self._numbers.setdefault(outlet, len(self._numbers) + 1)

    def added(self, first_id: int, streams: np.ndarray) -> None:
        """Particles with ids ``first_id, first_id + 1, …`` were added with these stream numbers."""
        streams = np.asarray(streams, np.int32)
        if len(streams) == 0:
            return
        begins = np.concatenate([[0], np.flatnonzero(np.diff(streams)) + 1])
        if streams[0] == self._streams[-1]:
            begins = begins[1:]  # the last run goes on (rain after rain): a game without jets keeps one run
        self._starts = np.concatenate([self._starts, begins + int(first_id)])
        self._streams = np.concatenate([self._streams, streams[begins]])

    def of(self, ids: np.ndarray) -> np.ndarray:
        """The stream number of each particle id (ids added before any run, or never: stream 0)."""
        ids = np.asarray(ids, np.int64)
        run = np.searchsorted(self._starts, ids, side="right") - 1
        return self._streams[np.maximum(run, 0)]

    def forget_before(self, oldest_live_id: int) -> None:
        """Drop the runs that end before ``oldest_live_id``: no live particle can be in them."""
        keep_from = max(int(np.searchsorted(self._starts, oldest_live_id, side="right")) - 1, 0)
        if keep_from:
            self._starts = self._starts[keep_from:]
            self._streams = self._streams[keep_from:]

    @property
    def runs(self) -> int:
        return len(self._starts)
