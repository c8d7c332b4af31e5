"""A spectator's live web viewer keeps up with a real demo game and still shows its end.

The whole of bench/bench_live_viewer.py, run as it is: `catchwater up --web` with two bots on the demo's rules
(real game, sim and viz nodes, real DDS), and Debian's chromium, headless with software WebGL, on the printed
viewer URL, sampled once a second — the simulation time the viewer's own time cursor shows against the times
the simulation published — until 10 s after the game is over. The window is 640 × 400 at half the device
pixels (a quarter of the pixels), the size at which the software renderer reaches ~10 frames a second on
this 2-core machine (docs/viz.md, "A live spectator").
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
import yaml
from launch_support import free_ports
from machine import needs

pytestmark = [pytest.mark.browser, pytest.mark.solo]

BENCH = Path(__file__).resolve().parent.parent / "bench" / "bench_live_viewer.py"
DEMO = Path(__file__).resolve().parent.parent / "catchwater_game" / "demo.yaml"
#: The issue's bound on how far behind the game the live view may be, seconds.
MAX_LATENCY_S = 5.0


@needs("chromium")
def test_a_live_viewer_of_a_demo_game_stays_within_seconds_of_it_and_shows_its_end(spawn, tmp_path):
    grpc_port, web_port = free_ports(2)
    params = yaml.safe_load(DEMO.read_text())
    params["viz"] = {"ros__parameters": {"grpc_port": grpc_port, "web_port": web_port}}
    (tmp_path / "game.yaml").write_text(yaml.safe_dump(params))
    samples = tmp_path / "samples.jsonl"
    argv = [sys.executable, str(BENCH), "--params", str(tmp_path / "game.yaml"), "--grpc-port", str(grpc_port)]
    bench = spawn([*argv, "--scale", "0.5", "--limit", "400", "--json", str(samples)], name="bench")
    assert bench.wait_exit(500) == 0, bench.output()[-4000:]
    rows = [json.loads(line) for line in samples.read_text().splitlines()]
    print(bench.output().splitlines()[-1])

    # From the viewer's first view of the game's time (before it, the page is still loading: cursor at 0).
    shown = [r for r in rows if r["shown_sim_s"] > 0.0]
    assert len(shown) >= 30, rows  # the demo's rain lasts 40 s
    late = [(r["wall_s"], r["shown_sim_s"], r["newest_sim_s"], r["latency_s"]) for r in shown
            if r["latency_s"] >= MAX_LATENCY_S]  # fmt: skip
    assert not late, f"the view fell {MAX_LATENCY_S:g} s or more behind (wall s, shown, newest, latency): {late}"
    assert all(r["play_state"] == "following" for r in shown)
    # After the game (`up` keeps serving): the viewer is still there, following, and shows the game's end.
    after = [r for r in rows if r["over"]]
    assert len(after) >= 5, rows
    assert after[-1]["shown_sim_s"] >= after[0]["newest_sim_s"], (after[0], after[-1])
