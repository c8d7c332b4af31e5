"""A replay's revision schedule (catchwater_sim.revisions), without ROS: the log a game writes, and a
replay's World held until its rain time, released on the frame nearest it, waited for when late, given
up on after the limit; unscheduled and skipped revisions."""

from __future__ import annotations

import dataclasses

import pytest
import sim_worlds

from catchwater_sim import revisions
from catchwater_sim.revisions import Arrival, GiveUp, Release, Run, Schedule, Switch, Wait

FRAME_DT = 1.0 / 30.0
BASE = sim_worlds.catcher_over_pipe()


def spec(revision: int):
    return dataclasses.replace(BASE, revision=revision)


def steps(schedule: Schedule, current: int, raining: bool, elapsed: float, now: float = 0.0) -> list:
    """What the node does before one frame: every step up to the one that runs the frame or waits."""
    done = []
    while True:
        step = schedule.step(current, raining, elapsed, FRAME_DT, now)
        done.append(step)
        if isinstance(step, Run | Wait):
            return done
        if isinstance(step, Release):
            current = step.spec.revision


def test_the_log_holds_the_switches_made_in_the_rain_and_loads_back_as_a_schedule(tmp_path):
    log = revisions.RevisionLog(tmp_path / "revisions.jsonl")
    assert not log.switched(2, raining=False, rain_elapsed_s=0.0)
    assert log.switched(3, raining=True, rain_elapsed_s=1.5)
    assert log.switched(5, raining=True, rain_elapsed_s=4.25)
    assert revisions.load(log.path) == [Switch(3, 1.5), Switch(5, 4.25)]


def test_the_revision_a_rain_begins_on_is_logged_once_at_rain_time_0(tmp_path):
    log = revisions.RevisionLog(tmp_path / "revisions.jsonl")
    assert log.rain_begins(4)  # the rain's first frame runs on revision 4
    assert not log.rain_begins(4)
    assert log.switched(6, raining=True, rain_elapsed_s=0.0)
    assert not log.rain_begins(6)  # a switch at rain time 0 says it already
    assert revisions.load(log.path) == [Switch(4, 0.0), Switch(6, 0.0)]


def test_the_revision_the_rain_began_on_is_waited_for_when_its_world_comes_after_the_rain():
    """The game's sim read World 10 just before the RainControl, its replay just after: 10 is not skipped as a
    revision the game never simulated, the rain's first frame waits for it."""
    schedule = Schedule([Switch(10, 0.0), Switch(11, 1.5)])
    assert steps(schedule, current=9, raining=True, elapsed=0.0, now=0.0) == [Wait(10, first=True)]
    ten = spec(10)
    assert schedule.arrived(ten, current=9, raining=True) is Arrival.HELD
    assert steps(schedule, current=9, raining=True, elapsed=0.0, now=0.1) == [Release(ten), Run()]


def test_a_rain_on_a_revision_scheduled_at_its_start_takes_it_exactly():
    schedule = Schedule([Switch(10, 0.0)])
    ten = spec(10)
    assert schedule.arrived(ten, current=9, raining=False) is Arrival.HELD
    assert schedule.release_for_rain(10) == (ten, 0.0)


@pytest.mark.parametrize(
    "text",
    ['{"revision": 3}', "not json", '{"revision": -1, "rain_elapsed_s": 1}', '{"revision": 1, "rain_elapsed_s": NaN}'],
)
def test_a_log_line_that_is_not_a_switch_is_refused_with_its_line_number(tmp_path, text):
    path = tmp_path / "revisions.jsonl"
    path.write_text('{"revision": 2, "rain_elapsed_s": 0.5}\n' + text + "\n")
    with pytest.raises(revisions.ScheduleError, match="line 2"):
        revisions.load(path)


def test_without_a_schedule_every_world_switches_at_once_and_every_frame_runs():
    schedule = Schedule()
    assert not schedule
    assert schedule.arrived(spec(2), current=1, raining=True) is Arrival.SWITCH
    assert steps(schedule, current=1, raining=True, elapsed=3.0) == [Run()]
    assert schedule.release_for_rain(2) is None


def test_an_early_world_is_held_until_the_frame_nearest_its_rain_time():
    schedule = Schedule([Switch(2, 1.0)])
    world = spec(2)
    assert schedule.arrived(world, current=1, raining=False) is Arrival.HELD
    assert steps(schedule, current=1, raining=False, elapsed=0.0) == [Run()]
    # The frames of the rain before it: half a frame early is not yet due.
    for frame in range(29):
        assert steps(schedule, current=1, raining=True, elapsed=frame * FRAME_DT) == [Run()]
    assert steps(schedule, current=1, raining=True, elapsed=1.0 - 0.51 * FRAME_DT) == [Run()]
    assert steps(schedule, current=1, raining=True, elapsed=1.0 - 0.49 * FRAME_DT) == [Release(world), Run()]
    assert not schedule
    # Released once: a re-delivery of the latched World is not held again.
    assert schedule.arrived(world, current=2, raining=True) is Arrival.SWITCH


def test_a_re_delivered_held_world_replaces_the_held_copy():
    schedule = Schedule([Switch(2, 1.0)])
    first, again = spec(2), dataclasses.replace(spec(2), parts=BASE.parts[:1])
    assert schedule.arrived(first, current=1, raining=True) is Arrival.HELD
    assert schedule.arrived(again, current=1, raining=True) is Arrival.HELD
    assert steps(schedule, current=1, raining=True, elapsed=1.0) == [Release(again), Run()]


def test_a_late_world_makes_the_water_wait_until_it_comes():
    schedule = Schedule([Switch(2, 1.0)], wait_limit_s=30.0)
    assert steps(schedule, current=1, raining=True, elapsed=1.0, now=100.0) == [Wait(2, first=True)]
    assert steps(schedule, current=1, raining=True, elapsed=1.0, now=129.9) == [Wait(2, first=False)]
    world = spec(2)
    assert schedule.arrived(world, current=1, raining=True) is Arrival.HELD
    assert steps(schedule, current=1, raining=True, elapsed=1.0, now=129.95) == [Release(world), Run()]
    # The wait clock starts again for the next late revision.
    schedule = Schedule([Switch(2, 1.0), Switch(3, 2.0)], wait_limit_s=30.0)
    assert steps(schedule, current=1, raining=True, elapsed=1.0, now=0.0) == [Wait(2, first=True)]
    schedule.arrived(spec(2), current=1, raining=True)
    assert steps(schedule, current=1, raining=True, elapsed=1.0, now=29.0) == [Release(spec(2)), Run()]
    assert steps(schedule, current=2, raining=True, elapsed=2.0, now=31.0) == [Wait(3, first=True)]
    assert steps(schedule, current=2, raining=True, elapsed=2.0, now=60.0) == [Wait(3, first=False)]


def test_a_world_that_does_not_come_within_the_limit_is_given_up_and_the_water_goes_on():
    schedule = Schedule([Switch(2, 1.0), Switch(4, 1.0)], wait_limit_s=30.0)
    held = spec(4)
    assert schedule.arrived(held, current=1, raining=True) is Arrival.HELD
    assert steps(schedule, current=1, raining=True, elapsed=1.0, now=5.0) == [Wait(2, first=True)]
    assert steps(schedule, current=1, raining=True, elapsed=1.0, now=35.0) == [GiveUp(2), Release(held), Run()]
    assert not schedule
    # Given up: when it comes after all, it is a revision like any other.
    assert schedule.arrived(spec(2), current=4, raining=True) is Arrival.SWITCH


def test_an_unscheduled_revision_switches_unless_the_recorded_game_skipped_it_in_the_rain():
    schedule = Schedule([Switch(2, 1.0), Switch(4, 3.0)])
    # Before the rain every revision takes effect (none is logged then).
    assert schedule.arrived(spec(1), current=0, raining=False) is Arrival.SWITCH
    assert schedule.arrived(spec(3), current=2, raining=False) is Arrival.SWITCH
    # In the rain, 3 lies between the water's 2 and the scheduled 4: the recorded game never simulated it.
    assert schedule.arrived(spec(3), current=2, raining=True) is Arrival.SKIPPED
    # Past the last scheduled revision the recording says nothing: it switches.
    assert schedule.arrived(spec(5), current=2, raining=True) is Arrival.SWITCH
    # A scheduled revision the water holds already (or one older) is not held.
    assert schedule.arrived(spec(2), current=2, raining=True) is Arrival.SWITCH


def test_revisions_the_water_went_past_are_struck_off_the_schedule():
    schedule = Schedule([Switch(2, 1.0), Switch(3, 2.0), Switch(6, 5.0)])
    schedule.arrived(spec(3), current=1, raining=True)
    # The water restarted at revision 4 (a new grid): 2 and 3 (held) are gone, 6 still waits for its time.
    assert steps(schedule, current=4, raining=True, elapsed=2.0) == [Run()]
    assert schedule.at(6) == 5.0
    with pytest.raises(KeyError):
        schedule.at(3)
    assert steps(schedule, current=4, raining=True, elapsed=5.0, now=0.0) == [Wait(6, first=True)]


def test_a_rain_that_falls_on_a_held_revision_takes_it_at_once():
    schedule = Schedule([Switch(3, 2.0), Switch(5, 4.0)])
    three, five = spec(3), spec(5)
    schedule.arrived(three, current=1, raining=False)
    schedule.arrived(five, current=1, raining=False)
    assert schedule.release_for_rain(6) is None
    assert schedule.release_for_rain(4) == (five, 4.0)
    with pytest.raises(KeyError):
        schedule.at(5)
    assert schedule.at(3) == 2.0
