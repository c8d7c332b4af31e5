"""The game panel: phase, turn and its time left, the rain's time left, and scores against fair shares."""

from __future__ import annotations

import time

import pytest
import viz_recording as rec_read
from builtin_interfaces.msg import Time
from catchwater_msgs.msg import GameState, Player, PlayerScore, RainControl, Scores
from viz_support import Recorded, strict_rerun  # noqa: F401 — the fixture applies to this module too

from viz import colours, panel, paths

NAMES = {1: "ada", 2: "bo"}


def _state(phase=GameState.PHASE_BUILDING, current=1, deadline_s=0.0, raining=False, **kw):
    players = [Player(id=pid, name=name, seat=pid - 1, active=True) for pid, name in NAMES.items()]
    sec = int(deadline_s)
    deadline = Time(sec=sec, nanosec=int((deadline_s - sec) * 1e9))
    return GameState(phase=phase, players=players, current_player=current, turn=7, turn_deadline=deadline,
                     raining=raining, **kw)  # fmt: skip


def _scores(rain_time=0.0, rain_over=False, lost=(0.0, 0.0, 0.0), **volumes):
    """Scores of players ``pN=(volume, fair share[, by pipe])``; ``lost``: out of bounds, refused, at restart."""
    players = [
        PlayerScore(player=int(k[1:]), volume=v[0], fair_share=v[1], by_pipe=v[2] if len(v) > 2 else 0.0)
        for k, v in volumes.items()
    ]
    causes = dict(zip(("lost_out_of_bounds", "lost_refused", "lost_at_restart"), lost, strict=True))
    return Scores(sim_time=5.0, rain_time=rain_time, rain_over=rain_over, players=players, lost=sum(lost), **causes)


def test_the_panel_names_the_phase_the_player_to_play_and_the_time_left():
    text = panel.status_markdown(_state(deadline_s=1000.0 + 23.4), None, None, NAMES, now_s=1000.0)
    assert "Building · turn 7" in text
    assert "**ada** to play · 0:24 left" in text
    assert "Rain: not yet" in text
    assert "| player" not in text  # no scores yet
    untimed = panel.status_markdown(_state(current=2), None, None, NAMES, now_s=1000.0)
    assert "**bo** to play" in untimed and "left" not in untimed.split("\n")[1]


def test_the_panel_counts_down_the_rain_and_tables_the_scores_in_litres():
    state = _state(phase=GameState.PHASE_RAINING, current=0, raining=True)
    scores = _scores(rain_time=30.5, lost=(0.0021, 0.0, 0.0004), p1=(0.012, 0.010, 0.009), p2=(0.004, 0.0))
    text = panel.status_markdown(state, scores, 120.0, NAMES, now_s=0.0)
    assert "Raining · turn 7" in text and "Rain: 1:30 left" in text
    assert "| ada | 12.0 | 9.0 | 10.0 | 120% |" in text  # delivered, of it by pipe, fair share, ratio
    assert "| bo | 4.0 | 0.0 | 0.0 | – |" in text
    # Where the rest went, by cause, under the table (the score first).
    assert text.endswith(
        "| bo | 4.0 | 0.0 | 0.0 | – |\n\nLost 2.5 L (out of the world 2.1, on its way at a restart 0.4)"
    )
    over = panel.status_markdown(state, _scores(rain_time=120.0, rain_over=True), 120.0, NAMES, now_s=0.0)
    assert "Rain: over" in over


def test_the_panel_announces_the_result():
    state = _state(phase=GameState.PHASE_OVER, current=0, winner=2, result="bo delivered 40% over fair share")
    assert "**bo delivered 40% over fair share**" in panel.status_markdown(state, None, None, NAMES, 0.0)
    draw = _state(phase=GameState.PHASE_OVER, current=0, draw=True)
    assert "**A draw**" in panel.status_markdown(draw, None, None, NAMES, 0.0)
    bare = _state(phase=GameState.PHASE_OVER, current=0, winner=2, result="")
    assert "**bo wins**" in panel.status_markdown(bare, None, None, NAMES, 0.0)


def test_bars_scale_the_tallest_to_the_bar_height_and_keep_the_ratios():
    found = panel.bars(_scores(p1=(0.02, 0.01), p2=(0.005, 0.01)), NAMES)
    assert [b.player for b in found] == [1, 2] and [b.x for b in found] == [0.0, 1.0]
    assert found[0].volume == pytest.approx(panel.BAR_HEIGHT)
    assert found[1].volume == pytest.approx(panel.BAR_HEIGHT / 4)
    assert found[0].fair_share == pytest.approx(found[1].fair_share) == pytest.approx(panel.BAR_HEIGHT / 2)
    assert found[0].label == "ada"
    assert all(b.volume == 0 for b in panel.bars(_scores(p1=(0.0, 0.0)), NAMES))


def test_the_scene_logs_the_panel_when_its_text_changes_and_bars_in_player_colours(tmp_path):
    recorded = Recorded(tmp_path / "panel.rrd")
    scene = recorded.scene
    scene.game_state(_state(phase=GameState.PHASE_RAINING, current=0, raining=True))
    scene.rain(RainControl(raining=True, duration_s=60.0))
    scene.scores(_scores(rain_time=10.0, p1=(0.003, 0.002), p2=(0.001, 0.002)))
    scene.refresh_panel()  # nothing on it depends on the clock now: not re-logged
    scene.rain(RainControl(raining=True, duration_s=float("nan")))  # refused, warned
    path = recorded.read()
    texts = rec_read.panel_texts(path)
    assert len(texts) == 2 and len(set(texts)) == 2  # the rain duration alone changes nothing before scores
    assert "Rain: 0:50 left" in texts[-1] and "| ada | 3.0 | 0.0 | 2.0 | 150% |" in texts[-1]
    (media,) = {r.value[0] for r in rec_read.rows(path, "TextDocument:media_type", paths.GAME_STATUS)}
    assert media == "text/markdown"
    (bar_colours,) = rec_read.rows(path, "LineStrips2D:colors", paths.GAME_VOLUME_BARS)
    assert [c >> 8 for c in bar_colours.value] == [
        int.from_bytes(bytes(colours.player_colour(p)), "big") for p in NAMES
    ]
    (labels,) = rec_read.rows(path, "LineStrips2D:labels", paths.GAME_VOLUME_BARS)
    assert labels.value == ["ada", "bo"]
    assert any("nan" in w for w in recorded.warnings)


def test_the_turn_clock_ticks_on_the_panel(tmp_path):
    recorded = Recorded(tmp_path / "tick.rrd")
    recorded.scene.game_state(_state(deadline_s=time.time() + 30.0))
    first = time.monotonic()
    while time.monotonic() - first < 1.2:  # the panel's text moves once the clock passes a whole second
        recorded.scene.refresh_panel()
        time.sleep(0.05)
    path = recorded.read()
    texts = rec_read.panel_texts(path)
    assert len(texts) >= 2 and all("to play" in t for t in texts)


def test_the_lobby_panel_names_the_seated_the_ready_and_what_the_start_waits_for():
    state = _state(phase=GameState.PHASE_LOBBY, current=0, deadline_s=1017.2, max_players=4)
    state.players[1].ready = True
    text = panel.status_markdown(state, None, None, NAMES, now_s=1000.0)
    assert "Lobby · turn 7" in text
    assert "Lobby 2/4: ada, bo (ready) | starts: table full, all ready or in 17 s" in text
    unset = _state(phase=GameState.PHASE_LOBBY, current=0, max_players=4)
    assert "all ready\n" in panel.status_markdown(unset, None, None, NAMES, now_s=1000.0) + "\n"
