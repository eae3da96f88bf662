"""The Rerun blueprint of mobman.

Robot in 3D, x–y paths, efforts, joints, controller status and parameter estimates side by side
(entity layout in :mod:`mobman.viz.rerun_log`).
"""

from __future__ import annotations

from mobman.extras import missing_extra

try:
    import rerun.blueprint as rrb
except ModuleNotFoundError as exc:  # the viz extra
    raise missing_extra(exc, "viz") from exc


def default_blueprint() -> rrb.Blueprint:
    """Robot (3D) and paths (2D) on the left; time series on the right."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(origin="/", name="robot", contents=["/**", "- /path/**"]),
                rrb.Spatial2DView(origin="/path", name="x–y path [m]"),
                row_shares=[2, 1],
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="/efforts", name="measured efforts [N·m]"),
                rrb.TimeSeriesView(origin="/commands", name="commanded efforts [N·m]"),
                rrb.TimeSeriesView(origin="/joints", name="joint positions [rad]"),
                rrb.TimeSeriesView(origin="/status", name="controller status"),
                rrb.TimeSeriesView(origin="/estimates", name="parameter estimates"),
                rrb.TimeSeriesView(origin="/base", name="base velocities"),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=False,
    )


__all__ = ["default_blueprint"]
