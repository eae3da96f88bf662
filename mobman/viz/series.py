"""Plain numpy arrays out of a recording, for plots and analyses (time = ``stamp_ns`` [s])."""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mobman.errors import MessageError
from mobman.msgs import (
    BasePose,
    ControllerStatus,
    JointEffortCommand,
    JointState,
    ParameterEstimate,
    codec,
)
from mobman.record.reader import read_messages


@dataclass
class NamedSeries:
    """Time series of named values: ``t`` [s] (n,), ``values`` (n, k), ``names`` (k)."""

    t: np.ndarray
    names: tuple[str, ...]
    values: np.ndarray

    def column(self, name: str) -> np.ndarray:
        """Values of ``name`` (n,)."""
        return self.values[:, self.names.index(name)]


@dataclass
class RecordingSeries:
    """Everything plottable in a recording, one entry per robot / frame / controller.

    Attributes:
        positions, velocities, efforts: per robot, joint positions/velocities/measured efforts.
        commands: per controller, commanded efforts.
        poses: per frame (``world``, ``odom``), columns x, y, theta, v, omega.
        status: per controller, ControllerStatus values.
        estimates: per robot, ParameterEstimate values; ``covariances`` likewise.
    """

    positions: dict[str, NamedSeries] = field(default_factory=dict)
    velocities: dict[str, NamedSeries] = field(default_factory=dict)
    efforts: dict[str, NamedSeries] = field(default_factory=dict)
    commands: dict[str, NamedSeries] = field(default_factory=dict)
    poses: dict[str, NamedSeries] = field(default_factory=dict)
    status: dict[str, NamedSeries] = field(default_factory=dict)
    estimates: dict[str, NamedSeries] = field(default_factory=dict)
    covariances: dict[str, NamedSeries] = field(default_factory=dict)


def _series(rows: list[tuple[float, tuple[float, ...]]], names: tuple[str, ...]) -> NamedSeries:
    # keep the last row of each stamp (lockstep re-sends), in time order
    by_t: dict[float, tuple[float, ...]] = {}
    for t, values in rows:
        by_t[t] = values
    ts = np.array(sorted(by_t))
    return NamedSeries(
        ts, names, np.array([by_t[t] for t in ts], dtype=float).reshape(len(ts), len(names))
    )


def recording_series(path: str | Path) -> RecordingSeries:
    """Read a recording into :class:`RecordingSeries` (invalid payloads are skipped)."""
    buckets: dict[tuple[str, str], list[tuple[float, tuple[float, ...]]]] = defaultdict(list)
    names: dict[tuple[str, str], tuple[str, ...]] = {}

    def put(kind: str, owner: str, t: float, n: tuple[str, ...], v: tuple[float, ...]) -> None:
        key = (kind, owner)
        if names.setdefault(key, n) != n:
            return
        buckets[key].append((t, v))

    for m in read_messages(path, include_derived=False):
        try:
            msg = codec.decode_any(m.payload, m.schema_name)
        except MessageError:
            continue
        t = getattr(msg, "stamp_ns", 0) * 1e-9
        if isinstance(msg, JointState):
            put("positions", msg.robot, t, msg.names, msg.position)
            put("velocities", msg.robot, t, msg.names, msg.velocity)
            put("efforts", msg.robot, t, msg.names, msg.effort)
        elif isinstance(msg, JointEffortCommand):
            put("commands", msg.controller, t, msg.names, msg.effort)
        elif isinstance(msg, BasePose):
            put(
                "poses",
                msg.frame,
                t,
                ("x", "y", "theta", "v", "omega"),
                (msg.x_m, msg.y_m, msg.theta_rad, msg.v_m_s, msg.omega_rad_s),
            )
        elif isinstance(msg, ControllerStatus):
            put("status", msg.controller, t, msg.names, msg.values)
        elif isinstance(msg, ParameterEstimate):
            put("estimates", msg.robot, t, msg.names, msg.values)
            put("covariances", msg.robot, t, msg.names, msg.covariance)
    out = RecordingSeries()
    for (kind, owner), rows in buckets.items():
        getattr(out, kind)[owner] = _series(rows, names[(kind, owner)])
    return out


__all__ = ["RecordingSeries", "NamedSeries", "recording_series"]
