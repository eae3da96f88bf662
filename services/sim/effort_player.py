r"""A minimal remote controller for tests, scenarios and benchmarks.

Plays a scripted torque profile into the simulator, answering every JointState tick with a
JointEffortCommand.

The profile is a list of steps ``JOINT@T=EFFORT``: from simulation time T [s] on, JOINT gets
EFFORT [N·m] (the latest step at or before the state's ``stamp_ns`` wins; before its first step a
joint gets 0). The output depends only on the states' stamps, so a lockstep run is reproducible.

``python -m services.sim.effort_player --robot twil --controller player \
    --joints twil_wheel_left_joint,twil_wheel_right_joint --step twil_wheel_left_joint@0.5=0.2``
"""

from __future__ import annotations

import bisect
import time
from collections.abc import Sequence
from dataclasses import dataclass

import typer

from mobman.bus import Bus, Keys
from mobman.errors import ConfigError
from mobman.msgs import JointEffortCommand, JointState
from mobman.runtime.service import (
    BusOptions,
    setup_logging,
    stop_event_on_signals,
    with_bus_options,
)


@dataclass(frozen=True)
class TorqueProfile:
    """Piecewise-constant efforts per joint.

    Args:
        joints: Joints commanded, in command order.
        steps: (joint, start time [s], effort [N·m]) triples.
    """

    joints: tuple[str, ...]
    steps: tuple[tuple[str, float, float], ...] = ()

    def __post_init__(self) -> None:
        for joint, _, _ in self.steps:
            if joint not in self.joints:
                raise ConfigError("step", "a step on one of " + ", ".join(self.joints), joint)
        times: dict[str, list[int]] = {j: [] for j in self.joints}
        values: dict[str, list[float]] = {j: [] for j in self.joints}
        for joint, t, e in sorted(self.steps, key=lambda s: s[1]):
            times[joint].append(int(round(t * 1e9)))
            values[joint].append(e)
        object.__setattr__(self, "_times", tuple(tuple(times[j]) for j in self.joints))
        object.__setattr__(self, "_values", tuple(tuple(values[j]) for j in self.joints))

    @classmethod
    def parse(cls, joints: Sequence[str], steps: Sequence[str]) -> TorqueProfile:
        """From ``JOINT@T=EFFORT`` strings.

        Raises:
            ConfigError: A step of another form.
        """
        parsed = []
        for text in steps:
            try:
                joint, rest = text.split("@", 1)
                t, e = rest.split("=", 1)
                parsed.append((joint.strip(), float(t), float(e)))
            except ValueError:
                raise ConfigError(
                    "step", "JOINT@T=EFFORT, e.g. twil_wheel_left_joint@0.5=0.2", text
                ) from None
        return cls(tuple(joints), tuple(parsed))

    def efforts(self, stamp_ns: int) -> tuple[float, ...]:
        """Efforts [N·m] at simulation time ``stamp_ns`` [ns]."""
        out = []
        for times, values in zip(self._times, self._values):  # type: ignore[attr-defined]
            i = bisect.bisect_right(times, stamp_ns)
            out.append(values[i - 1] if i else 0.0)
        return tuple(out)


def play(
    bus: Bus, robot: str, controller: str, profile: TorqueProfile, stop, delay_s: float = 0.0
) -> int:  # type: ignore[no-untyped-def]
    """Answer every new JointState tick of ``robot`` until ``stop`` is set; returns ticks answered.

    Each ``delay_s`` [s] after it arrived (a slow or distant controller).
    """
    keys = Keys(bus.prefix)
    states = bus.subscriber(keys.joint_states(robot), JointState, mode="latest")
    pub = bus.publisher(keys.effort_command(robot, controller), JointEffortCommand)
    bus.liveliness_token(keys.alive(f"effort_player/{controller}"))
    # and one per robot: two players of one controller on two robots share the first token
    bus.liveliness_token(keys.alive(f"effort_player/{controller}/{robot}"))
    names = profile.joints
    last_tick = -2
    answered = 0
    while not stop.is_set():
        received = states.recv(0.1)
        if received is None:
            continue
        state = received.message
        if state.tick == last_tick:  # the simulator re-sent it while waiting: answered already
            continue
        last_tick = state.tick
        if delay_s > 0:
            time.sleep(delay_s)
        pub.put(
            JointEffortCommand(
                controller=controller,
                tick=state.tick,
                names=names,
                effort=profile.efforts(state.stamp_ns),
                stamp_ns=state.stamp_ns,
            )
        )
        answered += 1
    return answered


@with_bus_options
def main(
    robot: str = typer.Option(
        ..., "--robot", help="Robot whose joint_states to answer (twil, wam)."
    ),
    controller: str = typer.Option(
        "player", "--controller", help="Controller name (claim-table owner)."
    ),
    joints: str = typer.Option(..., "--joints", help="Comma-separated joints to command."),
    step: list[str] | None = typer.Option(None, "--step", help="JOINT@T=EFFORT (repeatable)."),
    delay_ms: float = typer.Option(
        0.0, "--delay-ms", help="Answer each state this long after it arrived [ms]."
    ),
    *,
    bus_options: BusOptions,
) -> None:
    """Play a scripted torque profile into the simulator (a minimal remote controller)."""
    log = setup_logging(f"effort_player/{controller}")
    profile = TorqueProfile.parse([j.strip() for j in joints.split(",") if j.strip()], step or [])
    stop = stop_event_on_signals()
    with Bus(bus_options.config()) as bus:
        n = play(bus, robot, controller, profile, stop, delay_ms * 1e-3)
    log.info("answered %d ticks", n)


if __name__ == "__main__":
    typer.run(main)
