"""Logging the stack's messages to Rerun 0.41.

The robot from its URDF animated by joint states and the base pose, the x–y paths, efforts, joint
positions, controller status and parameter estimates, on the ``sim_time`` timeline (the messages'
``stamp_ns``).

Data is buffered per entity and sent as columns (``rr.send_columns``), which is what makes
converting a 1 kHz recording fast; the live viewer calls :meth:`RerunSink.flush` a few times a
second. Entity layout (the blueprint in :mod:`mobman.viz.blueprint` uses it):

| entity | content |
|---|---|
| ``/<urdf name>/…`` | the URDF's geometry (built-in loader, ``rerun.urdf.UrdfTree``) |
| ``/transforms/<joint>`` | joint transforms (``UrdfJoint.compute_transform_columns``) |
| ``/transforms/base`` | the base pose (root link in the view's root frame) |
| ``/path/ground_truth``, ``/path/odometry`` | x–y paths (LineStrips2D) [m] |
| ``/efforts/<robot>/<joint>`` | measured joint efforts [N·m] |
| ``/commands/<controller>/<joint>`` | commanded efforts [N·m] |
| ``/joints/<robot>/<joint>`` | joint positions [rad] |
| ``/base/<frame>/v``, ``/base/<frame>/omega`` | base velocities [m/s, rad/s] |
| ``/status/<controller>/<name>`` | ControllerStatus values (e, ψ, α, η, u …) |
| ``/estimates/<robot>/<name>`` | ParameterEstimate values |
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from mobman.extras import missing_extra

try:
    import rerun as rr
except ModuleNotFoundError as exc:  # the viz extra
    raise missing_extra(exc, "viz") from exc

from mobman.msgs import (
    BasePose,
    ControllerStatus,
    JointEffortCommand,
    JointState,
    Message,
    ParameterEstimate,
)

TIMELINE = "sim_time"
#: Root frame of the 3D view (the implicit frame of the root entity).
ROOT_FRAME = "tf#/"


def base_height_m(urdf_path: Path) -> float:
    """Height of the root link above the ground [m]: wheel radius minus the wheel joint's z.

    0 when the URDF has no wheels, e.g. the fixed-base arm.
    """
    try:
        root = ET.parse(urdf_path).getroot()
    except (ET.ParseError, OSError):
        return 0.0
    links = {link.get("name"): link for link in root.findall("link")}
    for joint in root.findall("joint"):
        name = joint.get("name", "")
        if joint.get("type") != "continuous" or "wheel" not in name or "castor" in name:
            continue
        origin = joint.find("origin")
        z = float(origin.get("xyz", "0 0 0").split()[2]) if origin is not None else 0.0
        child = joint.find("child")
        link = links.get(child.get("link") if child is not None else None)
        cylinder = link.find("collision/geometry/cylinder") if link is not None else None
        if cylinder is None and link is not None:
            cylinder = link.find("visual/geometry/cylinder")
        if cylinder is not None:
            return float(cylinder.get("radius", "0")) - z
    return 0.0


class _Series:
    __slots__ = ("times", "values")

    def __init__(self) -> None:
        self.times: list[float] = []
        self.values: list[float] = []


class RerunSink:
    """Turns mobman messages into Rerun data on one recording stream.

    Args:
        rec: Recording stream (saving to an .rrd, or connected to a viewer).
        urdf_path: URDF of the robot (``twil_wam.urdf`` …); None = no 3D robot.
        path_every: Re-send the x–y path strips every this many poses (they grow with time).
    """

    def __init__(
        self, rec: rr.RecordingStream, urdf_path: Path | None = None, *, path_every: int = 50
    ) -> None:
        self.rec = rec
        self.tree: Any = None
        self.root_link = ""
        self.base_z = 0.0
        self.joints: dict[str, Any] = {}
        if urdf_path is not None:
            self.tree = rr.urdf.UrdfTree.from_file_path(str(urdf_path))
            self.tree.log_urdf_to_recording(rec)
            self.root_link = self.tree.root_link().name
            self.base_z = base_height_m(Path(urdf_path))
            self.joints = {j.name: j for j in self.tree.joints() if j.joint_type != "fixed"}
        self.scalars: dict[str, _Series] = defaultdict(_Series)
        self.joint_values: dict[str, _Series] = defaultdict(_Series)
        self.base: dict[str, list[float]] = {"t": [], "x": [], "y": [], "theta": []}
        self.paths: dict[str, list[tuple[float, float]]] = defaultdict(list)
        self.path_time: dict[str, float] = {}
        self.path_every = path_every
        self._path_pending: dict[str, int] = defaultdict(int)
        self.logged: set[str] = set()

    # -- intake
    def add(self, message: Message) -> None:
        """Buffer one message (unknown types are ignored)."""
        t = getattr(message, "stamp_ns", 0) * 1e-9
        if isinstance(message, JointState):
            for name, q, tau in zip(message.names, message.position, message.effort):
                self._scalar(f"joints/{message.robot}/{name}", t, q)
                self._scalar(f"efforts/{message.robot}/{name}", t, tau)
                if name in self.joints:
                    s = self.joint_values[name]
                    s.times.append(t)
                    s.values.append(q)
        elif isinstance(message, JointEffortCommand):
            for name, tau in zip(message.names, message.effort):
                self._scalar(f"commands/{message.controller}/{name}", t, tau)
        elif isinstance(message, BasePose):
            frame = "ground_truth" if message.frame == "world" else message.frame
            self._scalar(f"base/{frame}/v", t, message.v_m_s)
            self._scalar(f"base/{frame}/omega", t, message.omega_rad_s)
            path = "ground_truth" if message.frame == "world" else "odometry"
            self.paths[path].append((message.x_m, message.y_m))
            self.path_time[path] = t
            self._path_pending[path] += 1
            if self._path_pending[path] >= self.path_every:
                self._send_path(path)
            if message.frame == "world":
                self.base["t"].append(t)
                self.base["x"].append(message.x_m)
                self.base["y"].append(message.y_m)
                self.base["theta"].append(message.theta_rad)
        elif isinstance(message, ControllerStatus):
            for name, value in zip(message.names, message.values):
                self._scalar(f"status/{message.controller}/{name}", t, value)
        elif isinstance(message, ParameterEstimate):
            for name, value in zip(message.names, message.values):
                self._scalar(f"estimates/{message.robot}/{name}", t, value)

    def _scalar(self, entity: str, t: float, value: float) -> None:
        s = self.scalars[entity]
        s.times.append(t)
        s.values.append(value)

    # -- output
    def _send_path(self, path: str) -> None:
        self._path_pending[path] = 0
        points = self.paths[path]
        if len(points) < 2:
            return
        self.rec.set_time(TIMELINE, duration=self.path_time[path])
        color = (40, 160, 40) if path == "ground_truth" else (220, 120, 20)
        self.rec.log(f"path/{path}", rr.LineStrips2D([points], colors=[color], labels=[path]))
        self.logged.add(f"path/{path}")

    def flush(self) -> None:
        """Send everything buffered since the last flush."""
        for entity, s in self.scalars.items():
            if not s.times:
                continue
            self.rec.send_columns(
                entity,
                indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(s.times))],
                columns=rr.Scalars.columns(scalars=np.asarray(s.values)),
            )
            self.logged.add(entity)
            s.times.clear()
            s.values.clear()
        for name, s in self.joint_values.items():
            if not s.times:
                continue
            joint = self.joints[name]
            self.rec.send_columns(
                f"transforms/{name}",
                indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(s.times))],
                columns=joint.compute_transform_columns(s.values, clamp=False),
            )
            self.logged.add(f"transforms/{name}")
            s.times.clear()
            s.values.clear()
        if self.base["t"] and self.root_link:
            theta = np.asarray(self.base["theta"])
            n = len(theta)
            quats = np.column_stack(
                [np.zeros(n), np.zeros(n), np.sin(0.5 * theta), np.cos(0.5 * theta)]
            )
            translations = np.column_stack(
                [self.base["x"], self.base["y"], np.full(n, self.base_z)]
            )
            self.rec.send_columns(
                "transforms/base",
                indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(self.base["t"]))],
                columns=rr.Transform3D.columns(
                    translation=translations,
                    quaternion=quats,
                    parent_frame=[ROOT_FRAME] * n,
                    child_frame=[self.root_link] * n,
                ),
            )
            self.logged.add("transforms/base")
            for v in self.base.values():
                v.clear()
        for path, pending in list(self._path_pending.items()):
            if pending:
                self._send_path(path)

    def close(self) -> None:
        """Flush and flush the stream."""
        self.flush()
        self.rec.flush()


def quaternion_z(theta_rad: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by ``theta_rad`` about z."""
    return (0.0, 0.0, math.sin(0.5 * theta_rad), math.cos(0.5 * theta_rad))


__all__ = ["RerunSink", "base_height_m", "TIMELINE", "ROOT_FRAME", "quaternion_z"]
