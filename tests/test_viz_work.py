"""The state thread handles messages in order, keeps only the newest pending latched state, and survives errors."""

from __future__ import annotations

import threading

from ros_fixtures import wait_until

from viz.work import StateWorker


def test_jobs_run_in_order_and_a_newer_latched_state_replaces_a_pending_one():
    gate = threading.Event()
    seen: list = []
    errors: list = []
    worker = StateWorker(lambda topic, exc: errors.append((topic, exc)))

    def blocked(msg):
        gate.wait(10)
        seen.append(msg)

    worker.submit("first", blocked, "hold", latest_only=False)
    worker.submit("world", seen.append, "world r1", latest_only=True)
    worker.submit("scores", seen.append, "score 1", latest_only=False)
    worker.submit("world", seen.append, "world r2", latest_only=True)  # r1 still pending: replaced, keeps its place
    worker.submit("scores", seen.append, "score 2", latest_only=False)  # a series: both kept
    gate.set()
    assert worker.close(timeout=10)
    assert seen == ["hold", "world r2", "score 1", "score 2"]
    assert errors == []


def test_a_failing_job_is_reported_and_the_next_one_still_runs():
    seen: list = []
    errors: list = []
    worker = StateWorker(lambda topic, exc: errors.append((topic, type(exc))))

    def bad(msg):
        raise ValueError(msg)

    worker.submit("flows", bad, "fill 2.0", latest_only=True)
    worker.submit("scores", seen.append, "after", latest_only=False)
    wait_until(lambda: seen == ["after"], 10, "the job after the failing one")
    assert errors == [("flows", ValueError)]
    assert worker.close(timeout=10)
    worker.submit("scores", seen.append, "too late", latest_only=False)  # closed: ignored
    assert seen == ["after"]
