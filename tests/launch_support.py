"""Helpers shared by the tests that run whole games through ``catchwater`` (demo, up, recordings) and by
those that bind servers: the reduced game they play, its parameter file, free loopback ports, the
processes a launch started."""

from __future__ import annotations

import os
import socket
from pathlib import Path
from typing import NamedTuple

import yaml

from catchwater_msgs_py.node_main import SPARE_NAME

#: A reduced game that ends in minutes on a loaded machine: 4 x 4 x 3 cells, 12 s of rain, a low bar for a
#: decision, two seats and a small particle budget. Per node, as in a ROS parameter file.
REDUCED = {
    "game": {
        "size": [4, 4, 3],
        "max_players": 2,
        "turn_timeout_s": 5.0,
        "rain_duration_s": 12.0,
        "score_wait_s": 60.0,  # the sim (cold numba cache on a fresh machine) may lag the wall clock
        "min_delivered_m3": 0.03,
    },
    # The tally at 0.5 % of the fall still on its way (the default's 0.1 % waits seconds longer for the last
    # of a network's water): these games are about the launch, not the last litres of the verdict.
    "sim": {"particle_budget": 1500, "tally_settled_fraction": 0.005},
}


def reduced(**game) -> dict[str, dict]:
    """:data:`REDUCED` with the game's parameters in ``game`` changed or added."""
    return {"game": {**REDUCED["game"], **game}, "sim": dict(REDUCED["sim"])}


def write_params(path: Path, params: dict[str, dict]) -> Path:
    """``params`` (node → parameters) as the ROS parameter file at ``path``."""
    path.write_text(yaml.safe_dump({node: {"ros__parameters": values} for node, values in params.items()}))
    return path


def free_ports(count: int) -> list[int]:
    """``count`` distinct free loopback ports: all bound at once while they are picked (one at a time, the
    system may hand out the same port twice, and two servers then fight over it)."""
    sockets = [socket.socket() for _ in range(count)]
    try:
        for s in sockets:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in sockets]
    finally:
        for s in sockets:
            s.close()


def pid_alive(pid: int) -> bool:
    """Whether process ``pid`` exists (a zombie too); one of another user's counts."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def group_running(group: int) -> bool:
    """Whether any process of process group ``group`` is still running: not yet a zombie (a zombie holds no
    files and takes no CPU; it lasts until its parent, or the machine's init, reaps it)."""
    return any(row.group == group and row.state != "Z" for row in processes().values())


def descendants(pid: int) -> list[int]:
    """``pid`` and every process below it (Linux: each thread's /proc children list)."""
    found, todo = [], [pid]
    while todo:
        p = todo.pop()
        found.append(p)
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                todo.extend(int(c) for c in (task / "children").read_text().split())
            except OSError:
                continue  # the thread or process ended meanwhile
    return found


class ProcessRow(NamedTuple):
    state: str
    parent: int
    group: int
    argv: list[str]
    #: /proc/PID/comm: a warm spare waiting to be woken shows node_main.SPARE_NAME.
    name: str = ""


def processes() -> dict[int, ProcessRow]:
    """Every process now, from /proc: pid -> state, parent, process group, argv (one that ends meanwhile is left out)."""
    table = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                head, tail = f.read().rsplit(")", 1)
                fields = tail.split()
            with open(f"/proc/{entry}/cmdline", "rb") as f:
                argv = [a.decode(errors="replace") for a in f.read().split(b"\0") if a]
            table[int(entry)] = ProcessRow(fields[0], int(fields[1]), int(fields[2]), argv, head.split("(", 1)[1])
        except (OSError, ValueError, IndexError):
            continue
    return table


def below(pid: int, table: dict[int, ProcessRow]) -> set[int]:
    """``pid`` and every process below it in ``table``."""
    below, frontier = {pid}, {pid}
    while frontier:
        frontier = {p for p, proc in table.items() if proc.parent in frontier} - below
        below |= frontier
    return below


def scripts_below(pid: int) -> dict[str, int]:
    """Processes below ``pid`` whose command line runs one of our console scripts: script name -> pid.
    Warm spares waiting to be woken are left out (:func:`_waiting_spare`).

    A venv Python may re-execute itself once at start, so this looks below children too.
    """
    table = processes()
    return {
        name: p
        for p in below(pid, table) - {pid}
        if not _waiting_spare(p, table[p])
        for name in (os.path.basename(a) for a in table[p].argv[:2])
        if name.startswith("catchwater-")
    }


def _waiting_spare(pid: int, row: ProcessRow) -> bool:
    """A warm spare not yet woken: named so once its imports are done, and from its start the one child of the
    launcher whose stdin is a pipe (the launcher's word to wake it; a woken spare's input is /dev/null)."""
    if row.name == SPARE_NAME.decode():
        return True
    try:
        return os.readlink(f"/proc/{pid}/fd/0").startswith("pipe:")
    except OSError:
        return False
