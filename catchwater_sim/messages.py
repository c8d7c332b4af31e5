"""ROS messages in and out of the simulation: World → WorldSpec, and the reports → FlowState, Scores, SimStats.

Every header is stamped with *sim time* in frame ``world`` (the viewer puts these on its ``sim_time``
timeline), never the wall clock.
"""

from __future__ import annotations

import numpy as np
from catchwater_msgs.msg import FlowState, PartFlow, PlayerScore, Scores, SimStats

from catchwater_model.parts import by_code
from catchwater_model.world import Link, PlacedPart, Zone
from catchwater_msgs_py import stamps
from catchwater_msgs_py.pointcloud import to_pointcloud2
from catchwater_sim.flow import FlowResult
from catchwater_sim.scoring import ScoreSheet
from catchwater_sim.water import FrameReport
from catchwater_sim.world_spec import InvalidWorld, WorldSpec


def world_spec(msg) -> WorldSpec:
    """The :class:`WorldSpec` of a ``World`` message; InvalidWorld names what is wrong with it."""
    links = tuple(Link(int(k.part_a), int(k.connector_a), int(k.part_b), int(k.connector_b)) for k in msg.links)
    zones = tuple(
        Zone(int(z.owner), tuple(int(c) for c in z.min_cell), tuple(int(c) for c in z.max_cell)) for z in msg.zones
    )
    try:
        parts = tuple(
            PlacedPart(int(p.id), by_code(p.type), tuple(int(c) for c in p.cell), int(p.orientation), int(p.owner))
            for p in msg.parts
        )
        size = tuple(int(n) for n in msg.size)
        return WorldSpec(int(msg.revision), size, float(msg.cell_size), parts, links, zones)
    except (TypeError, ValueError) as exc:  # InvalidWorld, UnknownPart and InvalidOrientation among them
        if isinstance(exc, InvalidWorld):
            raise
        raise InvalidWorld(f"World message: {exc}") from None


def particles(positions: np.ndarray, speeds: np.ndarray, streams: np.ndarray, order: np.ndarray, sim_time: float):
    """The particle cloud, float32, in frame ``world``: x, y, z (m), speed (m/s), ``stream`` (the outlet a
    particle came from, 0 for none: :mod:`catchwater_sim.stream_tags`) and ``order`` (emission order among
    the live particles, 0 the oldest), so a viewer can join a jet's particles from its mouth down."""
    return to_pointcloud2(positions, {"speed": speeds, "stream": streams, "order": order}, stamp=sim_time)


def flow_state(result: FlowResult | None, revision: int, sim_time: float) -> FlowState:
    msg = FlowState(world_revision=revision, sim_time=sim_time)
    msg.header = stamps.header(sim_time)
    if result is not None:
        msg.parts = [
            PartFlow(
                part_id=p.part_id,
                inflow=p.inflow,
                outflow=list(p.outflow),
                fill=min(max(p.fill, 0.0), 1.0),
                transducer_rate=p.transducer_rate,
                emission_rate=p.emission_rate,
            )
            for p in result.parts
        ]
    return msg


def scores(sheet: ScoreSheet) -> Scores:
    msg = Scores(
        sim_time=sheet.sim_time,
        players=[
            PlayerScore(player=p.player, volume=p.volume, fair_share=p.fair_share, ratio=p.ratio, by_pipe=p.by_pipe)
            for p in sheet.players
        ],
        fallen=sheet.fallen,
        in_flight=sheet.in_flight,
        in_catchers=sheet.in_catchers,
        in_pipes=sheet.in_pipes,
        delivered=sheet.delivered,
        lost=sheet.lost,
        lost_out_of_bounds=sheet.lost_out_of_bounds,
        lost_refused=sheet.lost_refused,
        lost_at_restart=sheet.lost_at_restart,
        rain_time=sheet.rain_time,
        rain_over=sheet.rain_over,
    )
    msg.header = stamps.header(sheet.sim_time)
    return msg


def sim_stats(report: FrameReport, frame_ms: float, publish_ms: float, real_time_factor: float) -> SimStats:
    msg = SimStats(
        particles=report.alive,
        step=report.frame,
        sim_time=report.sim_time,
        frame_ms=frame_ms,
        sph_ms=report.sph_ms,
        collision_ms=report.collision_ms,
        flow_ms=report.flow_ms,
        publish_ms=publish_ms,
        substeps=report.substeps,
        dt=report.dt,
        real_time_factor=real_time_factor,
    )
    msg.header = stamps.header(report.sim_time)
    return msg
