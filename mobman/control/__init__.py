"""mobman.control: the controller interface and the thesis's control laws (pure maths, no I/O).

The controller types register themselves when imported; :func:`controller_types` imports them all.
"""

from mobman.control.interface import (
    Controller,
    JointStateView,
    LifecycleState,
    UpdateResult,
    controller_types,
    create_controller,
    parse_params,
    per_joint,
    register_controller_type,
)
from mobman.control.odometry import Odometry

__all__ = [
    "Controller",
    "JointStateView",
    "LifecycleState",
    "UpdateResult",
    "Odometry",
    "controller_types",
    "create_controller",
    "parse_params",
    "per_joint",
    "register_controller_type",
]
