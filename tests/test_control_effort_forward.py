"""effort_forward: forwarding with a command timeout in simulation time."""

from __future__ import annotations

import numpy as np

from mobman.control.effort_forward import EffortForwardController
from mobman.control.interface import JointStateView
from mobman.models.twil import WHEEL_JOINTS
from mobman.msgs.types import EffortReference

JOINTS = WHEEL_JOINTS


def test_effort_forward_times_out_to_zero() -> None:
    """A reference is forwarded (reordered to the joints) until command_timeout_s, then zero."""
    c = EffortForwardController("fwd")
    c.configure({"joints": JOINTS, "command_timeout_s": 0.5})
    state = JointStateView(JOINTS, np.zeros(2), np.zeros(2), np.zeros(2))
    c.activate(state)
    ref = EffortReference(names=(JOINTS[1], JOINTS[0]), effort=(-1.0, 2.0))
    dt = 1e-3
    commands = [
        c.update(k, k * dt, dt, state, ref if k == 100 else None).efforts.copy()
        for k in range(1000)
    ]
    commands = np.array(commands)
    np.testing.assert_array_equal(commands[:100], 0.0)  # nothing before the first reference
    np.testing.assert_array_equal(commands[100:601], np.tile([2.0, -1.0], (501, 1)))  # held 0.5 s
    np.testing.assert_array_equal(commands[601:], 0.0)  # then zero
    assert c.status()["timed_out"] == 1.0
