"""The viewer layout every output gets as its default: the 3D world large, scores and events beside it."""

from __future__ import annotations

import rerun.blueprint as rrb

from viz import paths

#: Width of the 3D view against the side column.
_COLUMN_SHARES = (3, 1)
#: Heights of scores, events and the simulation tabs in the side column.
_ROW_SHARES = (2, 2, 1)
#: The default world's extent, m (8 × 8 × 6 cells of 1 m): the camera starts framed on it.
_WORLD_EXTENT_M = (8.0, 8.0, 6.0)
#: Camera start: above and outside the front-left corner, looking at the lower middle where parts stand (m).
_EYE_POSITION_M = (-0.35 * _WORLD_EXTENT_M[0], -0.5 * _WORLD_EXTENT_M[1], 1.25 * _WORLD_EXTENT_M[2])
_LOOK_TARGET_M = (0.5 * _WORLD_EXTENT_M[0], 0.5 * _WORLD_EXTENT_M[1], 0.25 * _WORLD_EXTENT_M[2])


def default_blueprint() -> rrb.Blueprint:
    side = rrb.Vertical(
        rrb.TimeSeriesView(origin=paths.SCORES, name="Scores and fair shares (m³)"),
        rrb.TextLogView(origin=paths.EVENTS, name="Events"),
        rrb.Tabs(
            rrb.TimeSeriesView(origin=paths.SIM_WATER, name="Water ledger (m³)"),
            rrb.TimeSeriesView(origin=paths.SIM_FRAME_MS, name="Frame time (ms)"),
            rrb.TimeSeriesView(
                origin=paths.SIM, contents=[paths.sim_stat(n) for n in paths.SIM_STATS], name="Simulation"
            ),
        ),
        row_shares=list(_ROW_SHARES),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(
                origin=paths.WORLD,
                name="Catchwater",
                eye_controls=rrb.EyeControls3D(position=_EYE_POSITION_M, look_target=_LOOK_TARGET_M, eye_up=(0, 0, 1)),
            ),
            side,
            column_shares=list(_COLUMN_SHARES),
        ),
        rrb.TimePanel(timeline=paths.SIM_TIME, state="collapsed"),
        collapse_panels=True,
    )
