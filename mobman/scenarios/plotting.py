"""PNG plots of scenario data (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np


def line_plot(
    path: Path,
    x: Sequence[float] | np.ndarray,
    series: Mapping[str, Sequence[float] | np.ndarray],
    *,
    xlabel: str,
    ylabel: str,
    title: str,
    equal_axes: bool = False,
    xs: Mapping[str, Sequence[float] | np.ndarray] | None = None,
    styles: Mapping[str, str] | None = None,
    min_span: float = 0.0,
    markers: Mapping[str, tuple[float, float]] | None = None,
) -> Path:
    """One figure with a line per series; returns the path.

    Args:
        path: PNG file to write.
        x: x values shared by the series.
        series: label → y values.
        xlabel: x-axis label, with units.
        ylabel: y-axis label, with units.
        title: Figure title.
        equal_axes: Same scale on both axes (x–y paths).
        xs: label → x values of a series that has its own.
        styles: label → matplotlib line style (``"--"`` for an analytic or reference curve).
        min_span: Smallest extent of each axis, in data units, centred on the data (so a path
            that barely moves is not blown up to fill the figure).
        markers: label → (x, y) of a point to mark (a start, a goal).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=100)
    for label, y in series.items():
        ax.plot(
            xs[label] if xs and label in xs else x,
            y,
            (styles or {}).get(label, "-"),
            label=label,
            linewidth=1.2,
        )
    for label, (mx, my) in (markers or {}).items():
        ax.plot([mx], [my], "o", color="k", markersize=4, label=label)
    if min_span > 0.0:
        for get, put in ((ax.get_xlim, ax.set_xlim), (ax.get_ylim, ax.set_ylim)):
            lo, hi = get()
            if hi - lo < min_span:
                mid = 0.5 * (lo + hi)
                put(mid - 0.5 * min_span, mid + 0.5 * min_span)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    if equal_axes:
        # with a forced span the limits are fixed, so the box adapts instead of the limits
        ax.set_aspect("equal", adjustable="box" if min_span > 0.0 else "datalim")
    if len(series) + len(markers or {}) > 1:
        ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


__all__ = ["line_plot"]
