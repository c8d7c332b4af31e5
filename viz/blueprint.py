"""The viewer layout every output gets as its default: the 3D world large, the game panel and events beside it.

The camera is framed on the world that is played: the bridge sends the layout
once the first World arrives, and again, framed anew, when a World with another
size arrives (:meth:`viz.scene.Scene.world`); until then a viewer shows Rerun's
own layout.
"""

from __future__ import annotations

import math

import numpy as np
import rerun.blueprint as rrb

from viz import paths

#: Width of the 3D view against the side column. The side column is a third: at 640 × 400 (the live viewer's size
#: on a machine without a GPU, docs/viz.md) a quarter left the game panel 160 px, too narrow for its first line.
_COLUMN_SHARES = (2, 1)
#: The share of the window's width the 3D view takes (its left edge is the window's).
VIEW_WIDTH_FRACTION = _COLUMN_SHARES[0] / sum(_COLUMN_SHARES)
#: Heights of the game panel, the delivered-volume bars, and the tabs of the event log and the plots in the side
#: column (the panel holds the phase, the turn, the rain and a table row per player: four players' rows must fit).
_ROW_SHARES = (6, 2, 4)
#: Where a plot's legend goes: the top left, which the series leave empty (volumes start at 0 and rise).
_LEGEND = rrb.PlotLegend(corner="LeftTop")
#: The default world's extent, m (8 × 8 × 6 cells of 1 m).
DEFAULT_WORLD_EXTENT_M = (8.0, 8.0, 6.0)
#: The viewer's vertical field of view for a 3D view, radians (Rerun's default eye, 55°).
FOV_Y_RAD = math.radians(55.0)
#: How far the camera looks down, radians: "from above and in front".
_PITCH_RAD = math.radians(35.0)
#: Where the camera aims, as a fraction of the world's extent (centre in x and y, low, where parts stand).
_TARGET_FRACTION = (0.5, 0.5, 0.35)
#: Distance as a multiple of the one at which the world's bounding sphere just fills the view's height: below 1,
#: because the sphere overstates the box (tests/test_viz_camera.py projects the box's corners, square view up).
_MARGIN = 0.9


def camera(extent_m) -> tuple[np.ndarray, np.ndarray]:
    """(eye position, look target), m, for a world of ``extent_m`` (x, y, z) with its corner at the origin.

    The game's viewpoint: in front of the world (on its −x side) and above it, looking along +x and
    down, far enough back that the world's box fits the view (see :data:`_MARGIN`).
    """
    extent = np.asarray(extent_m, dtype=np.float64)
    if extent.shape != (3,) or not np.all(np.isfinite(extent)) or not np.all(extent > 0):
        raise ValueError(f"world extent must be three positive lengths (m), got {extent_m!r}")
    target = extent * np.asarray(_TARGET_FRACTION)
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)]) * extent
    radius = float(np.max(np.linalg.norm(corners - target, axis=1)))
    distance = _MARGIN * radius / math.sin(FOV_Y_RAD / 2)
    back_and_up = np.array([-math.cos(_PITCH_RAD), 0.0, math.sin(_PITCH_RAD)])
    return target + distance * back_and_up, target


def default_blueprint(world_extent_m=DEFAULT_WORLD_EXTENT_M) -> rrb.Blueprint:
    eye, target = camera(world_extent_m)
    side = rrb.Vertical(
        rrb.TextDocumentView(origin=paths.GAME_STATUS, name="Game"),
        rrb.Spatial2DView(origin=paths.GAME_BARS, name="Delivered vs fair share"),
        # The story and the plots share one tabbed pane: four rows of a column 720 px high left each a strip
        # under 100 px, where the plots' legends covered the plots.
        rrb.Tabs(
            # The story's text needs the room: the sim time and the sentence, not the entity path or the level.
            rrb.TextLogView(
                origin=paths.EVENTS,
                name="Events",
                columns=rrb.TextLogColumns(timeline_columns=[paths.SIM_TIME], text_log_columns=["body"]),
            ),
            # No legend: four entries for two players covered the plot. The lines wear the players' colours, as
            # the bars above do with their names; a fair share's line is the thin one (docs/viz.md).
            rrb.TimeSeriesView(origin=paths.SCORES, name="Scores (m³)", plot_legend=rrb.PlotLegend(visible=False)),
            rrb.TimeSeriesView(origin=paths.SIM_WATER, name="Water ledger (m³)", plot_legend=_LEGEND),
            rrb.TimeSeriesView(origin=paths.SIM_FRAME_MS, name="Frame time (ms)", plot_legend=_LEGEND),
            rrb.TimeSeriesView(
                origin=paths.SIM,
                contents=[paths.sim_stat(n) for n in paths.SIM_STATS],
                name="Simulation",
                plot_legend=_LEGEND,
            ),
        ),
        row_shares=list(_ROW_SHARES),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(
                origin=paths.WORLD,
                name="Catchwater",
                eye_controls=rrb.EyeControls3D(position=eye, look_target=target, eye_up=(0, 0, 1)),
                # The raw particles are there for one click (the eye in the entity list); the surface is the view.
                overrides={paths.PARTICLES: rrb.EntityBehavior(visible=False)},
            ),
            side,
            column_shares=list(_COLUMN_SHARES),
        ),
        rrb.TimePanel(timeline=paths.SIM_TIME, state="collapsed"),
        collapse_panels=True,
    )
