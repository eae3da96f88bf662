"""PNG plots of scenario data (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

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
) -> Path:
    """One figure with a line per series (``xs`` gives a series its own x values); returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=100)
    for label, y in series.items():
        ax.plot(xs[label] if xs and label in xs else x, y, label=label, linewidth=1.2)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    if equal_axes:
        ax.set_aspect("equal", adjustable="datalim")
    if len(series) > 1:
        ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


__all__ = ["line_plot"]
