"""One reduced ``catchwater demo``, played once for the session and shared by the tests that read it
(test_demo: the table, the journal, the bots' behaviour; test_recordings: the bag, the .rrd, replays).

A pytest plugin (conftest.py lists it): the ``game`` fixture runs the demo while a probe in the test process
listens to the same topics, so what the bag holds can be compared with what was published.
"""

from __future__ import annotations

import os
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest
from catchwater_msgs.msg import CommandResult, FlowState, GameState, PlayerCommand, Scores, World
from launch_support import reduced, write_params
from ros_fixtures import Probe
from sensor_msgs.msg import PointCloud2

from catchwater_bag.recorder import recording_qos
from catchwater_game.ops.launcher import entry_point
from catchwater_msgs_py import topics

#: The reduced game with 15 s of rain, parts placed during it; nobody wins early: the whole rain is played.
REDUCED = reduced(rain_duration_s=15.0, margin=10.0)
TIME_LIMIT_S = 180
RAIN_AFTER = 4
#: Parts each bot places (the first asks for the rain after RAIN_AFTER of them, both go on in the rain).
MAX_PARTS = 8


def catchwater_argv(*args: str) -> list[str]:
    return entry_point("catchwater", "catchwater_game.ops.cli", *args)


@dataclass
class Game:
    out: str
    run_dir: Path
    heard: dict[str, list]

    @property
    def bag_dir(self) -> Path:
        return self.run_dir / "bag"

    @property
    def rrd(self) -> Path:
        return self.run_dir / "game.rrd"

    @property
    def journal(self) -> Path:
        return self.run_dir / "journal.sqlite"


@pytest.fixture(scope="session")
def game(tmp_path_factory) -> Game:
    """One reduced demo with building in the rain, heard by a probe on the same topics."""

    tmp = tmp_path_factory.mktemp("recorded")
    params = write_params(tmp / "reduced.yaml", REDUCED)
    probe = Probe("recordings_probe")
    # With the recorder's history depth: a keep-last-1 reader may rightly miss a message that the next replaced.
    types = {
        topics.SCORES: Scores, topics.WORLD: World, topics.GAME_STATE: GameState, topics.FLOWS: FlowState,
        topics.COMMAND: PlayerCommand, topics.COMMAND_RESULT: CommandResult, topics.PARTICLES: PointCloud2,
    }  # fmt: skip
    heard = {t: probe.subscribe(cls, t, recording_qos(t)) for t, cls in types.items()}
    try:
        argv = catchwater_argv(
            "demo", "--params", str(params), "--runs-dir", str(tmp / "runs"), "--headless", "--build-in-rain",
            "--time-limit", str(TIME_LIMIT_S), "--think", "1.5", "--rain-after", str(RAIN_AFTER),
            "--max-parts", str(MAX_PARTS),
        )  # fmt: skip
        done = subprocess.run(argv, env=dict(os.environ), capture_output=True, text=True, timeout=TIME_LIMIT_S + 90)
        out = done.stdout + done.stderr
        (tmp / "demo.log").write_text(out)
        assert done.returncode == 0, out[-4000:]
    finally:
        messages = {name: c.messages for name, c in heard.items()}
        probe.close()
    (run_dir,) = (tmp / "runs").iterdir()
    return Game(out, run_dir, messages)
