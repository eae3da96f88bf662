"""Test plugin (``--plugin tests/flaky_plugin.py``).

A controller type ``test_flaky`` that commands 1 N·m on its joints, then raises in update from sim
time ``fail_after_s`` on.
"""

from dataclasses import dataclass

import numpy as np

from mobman.control import Controller, register_controller_type


@dataclass(frozen=True)
class FlakyParams:
    joints: tuple[str, ...] = ()
    fail_after_s: float = 0.01


class Flaky(Controller):
    type_name = "test_flaky"
    description = "commands 1 N·m, then raises"
    params_type = FlakyParams

    def update(self, tick, t_s, dt_s, state, reference=None):  # type: ignore[no-untyped-def]  # bypasses the never-raise wrapper
        if t_s >= self.params.fail_after_s:
            raise RuntimeError(f"boom at {t_s:.3f} s")
        return super().update(tick, t_s, dt_s, state, reference)

    def compute(self, tick, t_s, dt_s, state):  # type: ignore[no-untyped-def]
        return np.ones(len(self.joints)), ()


register_controller_type("test_flaky", Flaky)
