"""The bridge's second thread: game and flow state handled off the particle path.

Building a mesh for a new part or water level takes tens of milliseconds (more
the first time a part type meets a new orientation). Done in the ROS callback,
it would make the keep-last-1 particle subscription drop frames. So the node's
executor logs particles itself and hands every other message to one
:class:`StateWorker`, which handles them in arrival order on its own thread.
For latched state (World, Cursors, FlowState, GameState) only the newest
pending message of a topic is kept: a worker that falls behind skips stale
states instead of queueing them without bound.

A second worker reconstructs the water surface (:mod:`viz.surface`) with one
latest-only slot: a frame that arrives while the last is still being
reconstructed replaces the pending one, and :attr:`StateWorker.skipped`
counts the frames so skipped.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable


class StateWorker:
    """Runs ``handle(msg)`` jobs one at a time on a daemon thread; ``on_error(topic, exc)`` hears of failures."""

    def __init__(self, on_error: Callable[[str, Exception], None], name: str = "viz-state"):
        self._on_error = on_error
        #: Pending latest-only messages replaced by a newer one before they were handled.
        self.skipped = 0
        self._ready = threading.Condition()
        self._pending: deque[list] = deque()
        self._newest: dict[str, list] = {}
        self._closed = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, topic: str, handle: Callable, msg, *, latest_only: bool) -> None:
        """Queue ``handle(msg)``; with ``latest_only`` it replaces a still-pending message of ``topic``."""
        with self._ready:
            if self._closed:
                return
            slot = self._newest.get(topic) if latest_only else None
            if slot is not None:
                slot[2] = msg  # keeps its place in the queue, carries the newer state
                self.skipped += 1
                return
            slot = [topic, handle, msg]
            self._pending.append(slot)
            if latest_only:
                self._newest[topic] = slot
            self._ready.notify()

    def _run(self) -> None:
        while True:
            with self._ready:
                while not self._pending and not self._closed:
                    self._ready.wait()
                if not self._pending:
                    return
                slot = self._pending.popleft()
                topic, handle, msg = slot
                if self._newest.get(topic) is slot:
                    del self._newest[topic]
            try:
                handle(msg)
            except Exception as exc:  # reported; the next message is handled regardless
                self._on_error(topic, exc)

    def close(self, timeout: float) -> bool:
        """Finish the pending jobs (up to ``timeout`` s) and stop; False if the thread did not finish in time."""
        with self._ready:
            self._closed = True
            self._ready.notify()
        self._thread.join(timeout)
        return not self._thread.is_alive()
