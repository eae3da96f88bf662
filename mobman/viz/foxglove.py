"""Foxglove well-known types for the base pose.

``foxglove.PoseInFrame`` and ``foxglove.FrameTransform`` (JSON encoding), so a mobman MCAP opens
usefully in Foxglove; the per-link ``foxglove.FrameTransform`` messages of
:mod:`mobman.viz.link_frames` and the URDF as a ``std_msgs/String`` (``/robot_description``, what
Foxglove's URDF layer reads from a topic).

Foxglove recognises a schema by its exact name; the JSON Schema texts below are written from
Foxglove's published field lists (timestamp {sec, nsec}; frame_id; pose {position {x, y, z},
orientation {x, y, z, w}}; parent_frame_id, child_frame_id, translation, rotation).
The base pose is planar: z is the root link's height above the floor (``base_height_m``, 0 by
default) and the orientation is a rotation about z by θ.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import msgspec

from mobman.msgs import BasePose

POSE_IN_FRAME = "foxglove.PoseInFrame"
FRAME_TRANSFORM = "foxglove.FrameTransform"
#: Schema of the ``/robot_description`` channel: ROS's ``std_msgs/String`` (one ``data`` string).
ROBOT_DESCRIPTION = "std_msgs/String"
#: Topic of the URDF text in recordings and on the live server.
ROBOT_DESCRIPTION_TOPIC = "/robot_description"


def _number(description: str) -> dict[str, Any]:
    return {"type": "number", "description": description}


def _time(description: str) -> dict[str, Any]:
    return {
        "type": "object",
        "title": "time",
        "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
        },
        "description": description,
    }


def _vector3(description: str) -> dict[str, Any]:
    return {
        "title": "foxglove.Vector3",
        "description": description,
        "type": "object",
        "properties": {
            "x": _number("x coordinate length"),
            "y": _number("y coordinate length"),
            "z": _number("z coordinate length"),
        },
    }


def _quaternion(description: str) -> dict[str, Any]:
    return {
        "title": "foxglove.Quaternion",
        "description": description,
        "type": "object",
        "properties": {
            "x": _number("x value"),
            "y": _number("y value"),
            "z": _number("z value"),
            "w": _number("w value"),
        },
    }


def _root(title: str, description: str, properties: dict[str, Any]) -> dict[str, Any]:
    return {
        "title": title,
        "description": description,
        "$comment": "Foxglove well-known schema (https://docs.foxglove.dev/docs/visualization/message-schemas), written by mobman",
        "type": "object",
        "properties": properties,
    }


FOXGLOVE_SCHEMAS: dict[str, dict[str, Any]] = {
    POSE_IN_FRAME: _root(
        POSE_IN_FRAME,
        "A timestamped pose for an object or reference frame in 3D space",
        {
            "timestamp": _time("Timestamp of pose"),
            "frame_id": {
                "type": "string",
                "description": "Frame of reference for pose position and orientation",
            },
            "pose": {
                "title": "foxglove.Pose",
                "description": "Pose in 3D space",
                "type": "object",
                "properties": {
                    "position": _vector3("Point denoting position in 3D space"),
                    "orientation": _quaternion("Quaternion denoting orientation in 3D space"),
                },
            },
        },
    ),
    FRAME_TRANSFORM: _root(
        FRAME_TRANSFORM,
        "A transform between two reference frames in 3D space",
        {
            "timestamp": _time("Timestamp of transform"),
            "parent_frame_id": {"type": "string", "description": "Name of the parent frame"},
            "child_frame_id": {"type": "string", "description": "Name of the child frame"},
            "translation": _vector3("Translation component of the transform"),
            "rotation": _quaternion("Rotation component of the transform"),
        },
    ),
    ROBOT_DESCRIPTION: {
        "title": ROBOT_DESCRIPTION,
        "description": "A string (the robot's URDF text), as ROS's std_msgs/String, which Foxglove's URDF layer reads from a topic",
        "$comment": "written by mobman",
        "type": "object",
        "properties": {"data": {"type": "string", "description": "URDF XML"}},
    },
}

_encoder = msgspec.json.Encoder()


def timestamp(stamp_ns: int) -> dict[str, int]:
    """Foxglove ``time`` of a stamp [ns]."""
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def yaw_quaternion(theta_rad: float) -> dict[str, float]:
    """Unit quaternion (x, y, z, w) of a rotation by ``theta_rad`` about z."""
    return {"x": 0.0, "y": 0.0, "z": math.sin(0.5 * theta_rad), "w": math.cos(0.5 * theta_rad)}


def child_frame(pose: BasePose) -> str:
    """Frame the base pose places.

    ``<robot>_base_link`` in ``world`` (ground truth, matching the URDF's root link),
    ``<robot>_base_link_<frame>`` in any other frame (odometry).
    """
    return (
        f"{pose.robot}_base_link"
        if pose.frame == "world"
        else f"{pose.robot}_base_link_{pose.frame}"
    )


def pose_in_frame(pose: BasePose) -> bytes:
    """``foxglove.PoseInFrame`` JSON of a planar base pose."""
    return _encoder.encode(
        {
            "timestamp": timestamp(pose.stamp_ns),
            "frame_id": pose.frame,
            "pose": {
                "position": {"x": pose.x_m, "y": pose.y_m, "z": 0.0},
                "orientation": yaw_quaternion(pose.theta_rad),
            },
        }
    )


def frame_transform(pose: BasePose) -> bytes:
    """``foxglove.FrameTransform`` JSON from ``pose.frame`` to :func:`child_frame`."""
    return _encoder.encode(
        {
            "timestamp": timestamp(pose.stamp_ns),
            "parent_frame_id": pose.frame,
            "child_frame_id": child_frame(pose),
            "translation": {"x": pose.x_m, "y": pose.y_m, "z": 0.0},
            "rotation": yaw_quaternion(pose.theta_rad),
        }
    )


def pose_copies(pose: BasePose, base_height_m: float = 0.0) -> tuple[bytes, bytes]:
    """``(pose_in_frame(pose), frame_transform(pose))``.

    The same bytes, with z = ``base_height_m`` [m] — with the timestamp, position and quaternion
    computed once (the recorder writes both for every base pose).
    """
    sec, nsec = divmod(int(pose.stamp_ns), 1_000_000_000)
    stamp = {"sec": sec, "nsec": nsec}
    half = 0.5 * pose.theta_rad
    rotation = {"x": 0.0, "y": 0.0, "z": math.sin(half), "w": math.cos(half)}
    position = {"x": pose.x_m, "y": pose.y_m, "z": base_height_m}
    encode = _encoder.encode
    return (
        encode(
            {
                "timestamp": stamp,
                "frame_id": pose.frame,
                "pose": {"position": position, "orientation": rotation},
            }
        ),
        encode(
            {
                "timestamp": stamp,
                "parent_frame_id": pose.frame,
                "child_frame_id": child_frame(pose),
                "translation": position,
                "rotation": rotation,
            }
        ),
    )


def link_transform(
    stamp_ns: int,
    parent_frame: str,
    child_frame: str,
    translation_m: Sequence[float],
    rotation_xyzw: Sequence[float],
) -> bytes:
    """``foxglove.FrameTransform`` JSON placing ``child_frame`` in ``parent_frame``.

    Args:
        stamp_ns: Timestamp [ns] (simulation time, as the messages' ``stamp_ns``).
        parent_frame: Parent frame (URDF parent link, or ``world``).
        child_frame: Child frame (URDF child link).
        translation_m: Child origin in the parent frame (x, y, z) [m].
        rotation_xyzw: Child orientation in the parent frame, unit quaternion (x, y, z, w).
    """
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    x, y, z = translation_m
    qx, qy, qz, qw = rotation_xyzw
    return _encoder.encode(
        {
            "timestamp": {"sec": sec, "nsec": nsec},
            "parent_frame_id": parent_frame,
            "child_frame_id": child_frame,
            "translation": {"x": float(x), "y": float(y), "z": float(z)},
            "rotation": {"x": float(qx), "y": float(qy), "z": float(qz), "w": float(qw)},
        }
    )


def robot_description(urdf_xml: str) -> bytes:
    """``std_msgs/String`` JSON carrying the URDF text."""
    return _encoder.encode({"data": urdf_xml})


def derived_topics(key_expr: str) -> tuple[str, str]:
    """MCAP topics of the Foxglove copies of a BasePose channel: (PoseInFrame, FrameTransform)."""
    return f"foxglove/pose/{key_expr}", f"foxglove/tf/{key_expr}"


__all__ = [
    "FOXGLOVE_SCHEMAS",
    "POSE_IN_FRAME",
    "FRAME_TRANSFORM",
    "ROBOT_DESCRIPTION",
    "ROBOT_DESCRIPTION_TOPIC",
    "link_transform",
    "robot_description",
    "pose_in_frame",
    "frame_transform",
    "pose_copies",
    "derived_topics",
    "child_frame",
    "yaw_quaternion",
    "timestamp",
]
