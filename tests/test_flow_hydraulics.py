"""Water moves through the network as fast as water does, and fills a level pipe as deep as it would.

The partly full relation is checked against published hydraulic-elements values and against its own
computation here by another method (the segment's area by integrating chord widths); transit times
against the velocity that relation gives; back-up against the game's rain on a row of catchers.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from flow_support import DOWN, EAST, NORTH, SOUTH, UP, assert_ledger, build, emission_at, part

from catchwater_model.geometry.pipe_water import level_for_fill
from catchwater_model.parts import PIPE_RADIUS
from catchwater_sim.config import MM_PER_H_IN_M_PER_S, SimConfig
from catchwater_sim.flow import RIM, FlowParams, depth_for_flow, fill_for_flow
from catchwater_sim.flow.hydraulics import DRAIN_BORE, DRAIN_FALL, PVC_ROUGHNESS

DT = 1 / 30
#: A level part's full-bore flow with the default drains, m³/s.
CAPACITY = FlowParams().capacity_for(DRAIN_BORE)
#: One 1 m² catcher's rain at the game's default intensity, m³/s.
CATCHER_RAIN = SimConfig().rain_intensity_mm_h * MM_PER_H_IN_M_PER_S * 1.0

#: Hydraulic elements of a circular pipe at constant n, as published in sewer design tables:
#: depth d/D → (area A/A_full, flow Q/Q_full), to three places.
PUBLISHED = {
    0.1: (0.052, 0.021),
    0.2: (0.142, 0.088),
    0.3: (0.252, 0.196),
    0.4: (0.374, 0.337),
    0.5: (0.500, 0.500),
    0.6: (0.626, 0.672),
    0.7: (0.748, 0.837),
    0.8: (0.858, 0.977),
}


def segment_by_integration(depth: float, diameter: float = 1.0, samples: int = 20_001) -> tuple[float, float]:
    """Area and wetted perimeter of water ``depth`` deep in a round pipe: the area by Simpson's rule over
    the chord width 2√(z (D − z)), the perimeter by summing the arc's chords. No angle formula used."""
    z = np.linspace(0.0, depth, samples)
    width = 2.0 * np.sqrt(np.clip(z * (diameter - z), 0.0, None))
    h = depth / (samples - 1)
    area = h / 3.0 * (width[0] + width[-1] + 4.0 * width[1:-1:2].sum() + 2.0 * width[2:-1:2].sum())
    half = width / 2.0
    arc = np.hypot(np.diff(z), np.diff(half)).sum()  # one side of the wetted wall, bottom to surface
    return float(area), float(2.0 * arc)


def manning_by_integration(depth_fraction: float) -> tuple[float, float]:
    """(A / A_full, Q / Q_full) at ``depth_fraction`` of the bore, from :func:`segment_by_integration`."""
    area, perimeter = segment_by_integration(depth_fraction)
    full_area, full_perimeter = math.pi / 4.0, math.pi
    flow = area * (area / perimeter) ** (2 / 3)
    full = full_area * (full_area / full_perimeter) ** (2 / 3)
    return area / full_area, flow / full


def normal_depth_by_scan(q: float) -> tuple[float, float]:
    """(d / D, A / A_full) carrying Q / Q_full = ``q``, interpolated in a table of depths scanned by integration."""
    depths = np.linspace(0.002, 0.8, 400)
    table = np.array([manning_by_integration(d) for d in depths])
    return float(np.interp(q, table[:, 1], depths)), float(np.interp(q, table[:, 1], table[:, 0]))


def test_the_independent_integration_reproduces_the_published_table():
    for depth, (area, flow) in PUBLISHED.items():
        a, q = manning_by_integration(depth)
        assert a == pytest.approx(area, abs=1.5e-3) and q == pytest.approx(flow, abs=1.5e-3), depth


@pytest.mark.parametrize("depth", sorted(PUBLISHED))
def test_depth_and_fill_for_flow_match_the_published_hydraulic_elements(depth):
    area, flow = PUBLISHED[depth]
    assert depth_for_flow(flow) == pytest.approx(depth, abs=2e-3)
    assert fill_for_flow(flow) == pytest.approx(area, abs=2e-3)


@pytest.mark.parametrize("depth", [0.03, 0.08, 0.15, 0.25, 0.45, 0.55, 0.65, 0.75, 0.81])
def test_depth_and_fill_for_flow_match_an_independent_computation(depth):
    area, flow = manning_by_integration(depth)
    assert depth_for_flow(flow) == pytest.approx(depth, rel=1e-4)
    assert fill_for_flow(flow) == pytest.approx(area, rel=1e-4)


def test_the_relation_is_increasing_and_full_exactly_at_capacity():
    flows = np.linspace(0.0, 1.0, 501)
    fills = [fill_for_flow(float(q)) for q in flows]
    assert fills[0] == 0.0 and fills[-1] == 1.0
    assert all(b > a for a, b in zip(fills, fills[1:], strict=False))
    # Just below capacity the free surface stands at 0.82 D (where Manning's flow first reaches Q_full);
    # a pipe carrying its full-bore flow runs full.
    assert depth_for_flow(1.0 - 1e-9) == pytest.approx(0.8196, abs=1e-3)
    assert depth_for_flow(1.0) == 1.0 and fill_for_flow(2.0) == 1.0


def test_default_drain_is_the_documented_manning_pipe():
    area = math.pi * DRAIN_BORE**2 / 4
    full = area * (DRAIN_BORE / 4) ** (2 / 3) * math.sqrt(DRAIN_FALL) / PVC_ROUGHNESS
    assert pytest.approx(full, rel=1e-12) == CAPACITY
    # One catcher's rain runs a third of the way up the bore at about 1 m/s.
    depth, fill = normal_depth_by_scan(CATCHER_RAIN / CAPACITY)
    assert 0.3 < depth < 0.4
    assert 0.9 < CATCHER_RAIN / (fill * area) < 1.1


def _level_line(n: int):
    """A horizontal catcher (part 1) draining east through ``n`` level straights (2..n+1), open at the end."""
    parts = [part(1, "horizontal_catcher", (0, 0, 1), {0: EAST})]
    parts += [part(2 + i, "straight", (1 + i, 0, 1), {0: EAST}) for i in range(n)]
    return build(parts, world_size=(n + 1, 1, 2))


def _drop_line(n: int):
    """A vertical catcher (part 1) over ``n`` straights standing on the ground (2..n+1)."""
    parts = [part(1, "vertical_catcher", (0, 0, n))]
    parts += [part(2 + k, "straight", (0, 0, n - 1 - k)) for k in range(n)]
    return build(parts, world_size=(1, 1, n + 1))


def _times(net, rate: float, first_part: int, horizon: float = 30.0) -> tuple[float, float, float]:
    """Seconds from the feed's start to: water entering ``first_part``, the first water out of the line,
    95 % of ``rate`` out."""
    t_in = t_first = None
    for n in range(1, int(horizon / DT) + 1):
        result = net.step(DT, {1: rate})
        assert_ledger(result)
        t = n * DT
        out = (result.volume_emitted + result.volume_delivered) / DT
        if t_in is None and result.part(first_part).inflow > 0:
            t_in = t - DT  # it came in during this step
        if t_first is None and out > 0:
            t_first = t - DT
        if out >= 0.95 * rate:
            return t_in, t_first, t
    raise AssertionError(f"95 % of the flow did not come out within {horizon} s")


def test_a_level_part_passes_its_flow_within_two_seconds_at_the_velocity_of_its_normal_depth():
    q = CATCHER_RAIN
    t_in, t_first, t_95 = _times(_level_line(1), q, first_part=2)
    assert t_95 - t_in <= 2.0
    # Water takes length / mean velocity to cross the 1 m part, the velocity Q / A of its normal depth.
    _, fill = normal_depth_by_scan(q / CAPACITY)
    velocity = q / (fill * math.pi * DRAIN_BORE**2 / 4)
    assert 0.9 < velocity < 1.1
    assert t_first - t_in == pytest.approx(1.0 / velocity, abs=1.5 * DT)
    assert t_95 - t_in == pytest.approx(1.0 / velocity, abs=2.5 * DT)


def test_a_drop_of_three_parts_passes_the_flow_faster_than_three_level_parts():
    q = CATCHER_RAIN
    level_in, _, level_95 = _times(_level_line(3), q, first_part=2)
    drop_in, drop_first, drop_95 = _times(_drop_line(3), q, first_part=2)
    assert drop_95 - drop_in < level_95 - level_in
    # Each drop is a fall from rest through 1 m: √(2 × 1 m / g).
    # (each part may show its first sliver up to a step early: its window opens within a step)
    assert drop_first - drop_in == pytest.approx(3 * math.sqrt(2 / 9.81), abs=3 * DT)
    assert drop_95 - drop_in < 0.6 * (level_95 - level_in)


def test_a_chain_of_eight_parts_reaches_95_percent_of_its_steady_outflow_within_10_s():
    _, _, t_95 = _times(_level_line(8), CATCHER_RAIN, first_part=2)
    assert t_95 <= 10.0  # from the start of the feed, the catcher's own transit included


def test_a_level_part_in_steady_flow_holds_the_relation_and_the_viewer_draws_its_depth():
    q = CATCHER_RAIN
    net = _level_line(1)
    for _ in range(int(20 / DT)):
        result = net.step(DT, {1: q})
    depth, fill = normal_depth_by_scan(q / CAPACITY)
    assert result.part(2).fill == pytest.approx(fill, rel=2e-3)
    # The viewer turns the fill into a water level in the drawn pipe (volume fraction of its bore): the
    # same fraction of its diameter, a stream a third of the way up, not a film and not half full.
    orientation = part(2, "straight", (0, 0, 0), {0: EAST}).orientation
    level = level_for_fill("straight", orientation, result.part(2).fill)
    drawn_depth = (level + PIPE_RADIUS) / (2 * PIPE_RADIUS)
    assert drawn_depth == pytest.approx(depth, abs=0.01)


def test_a_level_part_fed_exactly_its_capacity_runs_full_without_backing_up():
    net = _level_line(1)
    for _ in range(int(20 / DT)):
        result = net.step(DT, {1: CAPACITY})
        assert_ledger(result)
    assert result.part(2).fill == pytest.approx(1.0, abs=1e-9)
    assert emission_at(result, 2, 0).rate == pytest.approx(CAPACITY, rel=1e-9)
    rim = emission_at(result, 1, RIM)
    assert rim is None or rim.rate < 1e-9 * CAPACITY


def _catchers_into_one_pipe(n: int):
    """``n`` catchers (3 or 4) feeding one level pipe that runs east, open at its end: horizontal catchers
    from the west, north and south into a cross (or a five-way, with a vertical catcher on top too)."""
    parts = [
        part(10, "horizontal_catcher", (0, 1, 1), {0: EAST}),
        part(11, "horizontal_catcher", (1, 2, 1), {0: SOUTH}),
        part(12, "horizontal_catcher", (1, 0, 1), {0: NORTH}),
        part(30, "straight", (2, 1, 1), {0: EAST}),
    ]
    if n == 3:
        parts.append(part(20, "cross", (1, 1, 1), {0: EAST, 1: NORTH}))
    else:
        parts.append(part(20, "five_way", (1, 1, 1), {0: EAST, 1: NORTH, 4: UP}))
        parts.append(part(13, "vertical_catcher", (1, 1, 2)))
    return build(parts, world_size=(3, 3, 3))


@pytest.mark.parametrize(("catchers", "backs_up"), [(3, False), (4, True)])
def test_the_default_rain_of_four_catchers_backs_up_one_pipe_and_three_do_not(catchers, backs_up):
    net = _catchers_into_one_pipe(catchers)
    rain = dict.fromkeys(range(10, 10 + catchers), CATCHER_RAIN)
    for _ in range(int(30 / DT)):
        result = net.step(DT, rain)
        assert_ledger(result)
    rims = sum(e.rate for e in result.emissions if e.connector == RIM)
    out = emission_at(result, 30, 0).rate
    if backs_up:
        assert out == pytest.approx(CAPACITY, rel=1e-6)
        assert rims == pytest.approx(catchers * CATCHER_RAIN - CAPACITY, rel=1e-6)
        assert result.part(30).fill == pytest.approx(1.0, abs=1e-9)
    else:
        assert rims == 0.0
        assert out == pytest.approx(catchers * CATCHER_RAIN, rel=1e-9)
        assert result.part(30).fill < 0.9


def test_a_drop_at_capacity_runs_as_a_falling_film_and_backs_up_beyond_it():
    net = build([part(1, "vertical_catcher", (0, 0, 1)), part(2, "straight", (0, 0, 0), {0: UP, 1: DOWN})])
    for _ in range(int(10 / DT)):
        result = net.step(DT, {1: CAPACITY})
    assert emission_at(result, 1, RIM) is None
    assert result.volume_delivered == pytest.approx(CAPACITY * DT, rel=1e-9)
    # Falling through 1 m takes √(2 / g): the drop holds half its volume, not a full column.
    area = math.pi * DRAIN_BORE**2 / 4
    assert result.part(2).fill == pytest.approx(CAPACITY * math.sqrt(2 / 9.81) / area, rel=1e-6)
    for _ in range(int(10 / DT)):
        result = net.step(DT, {1: 1.5 * CAPACITY})
    # Beyond capacity the catcher's drop backs up: it fills and its rim overflows.
    assert emission_at(result, 1, RIM).rate == pytest.approx(0.5 * CAPACITY, rel=1e-6)
    assert result.part(1).fill == pytest.approx(1.0, abs=1e-9)
