"""The Rerun web viewer's own state, as its page gives it: ``window._handle.viewer_state()`` is the encoded
``GetStateResponse`` of Rerun's viewer-control API (protobuf). Only the few fields used are read, by number
(:data:`STATE`), without the schema: the active recording, its timelines, its time cursor and play state.

Used by tests/test_recordings.py and bench/bench_viewer_playback.py.
"""

from __future__ import annotations

from dataclasses import dataclass

#: Field numbers of the viewer-control GetStateResponse (rerun 0.41), found by reading it back.
STATE = {
    "active": 2,  # GetStateResponse.active_recording: the store id (text)
    "recordings": 3,  # GetStateResponse.recordings (repeated Recording)
    "store_id": 1,  # Recording.store_id
    "timelines": 2,  # Recording.timelines: {1: {1: name}, 2: type, 3: {1: start, 2: end}}
    "cursor": 3,  # Recording's current time: {1: {1: timeline name}, 2: type, 3: {1: time}}
    "play_state": 5,  # Recording's play state, see PLAY_STATES
}
PLAY_STATES = {1: "paused", 2: "playing", 3: "following"}
#: The page's expression for the state: a list of byte values, or null before the viewer has started.
READ_STATE = "window._handle ? Array.from(window._handle.viewer_state()) : null"


def _varint(data: bytes, i: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        byte = data[i]
        i += 1
        value |= (byte & 0x7F) << shift
        shift += 7
        if byte < 0x80:
            return value, i


def fields(data: bytes) -> list[tuple[int, int | bytes]]:
    """One protobuf message in wire format, without its schema: (field number, value) in order; a
    length-delimited value (text, bytes or a nested message) stays bytes for the caller to read as it is."""
    out, i = [], 0
    while i < len(data):
        key, i = _varint(data, i)
        field, wire = key >> 3, key & 7
        if wire == 0:
            value, i = _varint(data, i)
        elif wire == 1:
            value, i = int.from_bytes(data[i : i + 8], "little"), i + 8
        elif wire == 5:
            value, i = int.from_bytes(data[i : i + 4], "little"), i + 4
        elif wire == 2:
            n, i = _varint(data, i)
            value, i = data[i : i + n], i + n
        else:
            raise ValueError(f"unexpected protobuf wire type {wire}")
        out.append((field, value))
    return out


def _one(data: bytes, field: int, default=b""):
    return next((v for f, v in fields(data) if f == field), default)


def _all(data: bytes, field: int) -> list:
    return [v for f, v in fields(data) if f == field]


@dataclass
class Cursor:
    timeline: str
    time_s: float
    end_s: float
    play_state: str


def cursor(state: bytes) -> Cursor | None:
    """The active recording's time cursor, its timeline's end and its play state (None before it has one)."""
    active = _one(state, STATE["active"])
    for rec in _all(state, STATE["recordings"]):
        if _one(rec, STATE["store_id"]) != active:
            continue
        current = _one(rec, STATE["cursor"], None)
        if current is None:
            return None
        name = _one(_one(current, 1), 1)
        time_ns = _one(_one(current, 3), 1, 0)
        end_ns = 0
        for timeline in _all(rec, STATE["timelines"]):
            if _one(_one(timeline, 1), 1) == name:
                end_ns = _one(_one(timeline, 3), 2, 0)
        play = PLAY_STATES.get(_one(rec, STATE["play_state"], 0), "?")
        return Cursor(name.decode(), time_ns / 1e9, end_ns / 1e9, play)
    return None
