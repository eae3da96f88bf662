"""A fake controller host for the loss tests: ``python -m tests.procs.tick_publisher ENDPOINT PREFIX PLAN.json``.

It publishes, as a host named ``fakehost`` would for a controller ``skipper`` of robot ``twil``:
``<prefix>/twil/effort_command/skipper`` (JointEffortCommand) every tick while active,
``<prefix>/twil/skipper/status`` (ControllerStatus) every ``status_every`` ticks counted from each
activation, and ``<prefix>/activity/fakehost`` (ActivityEvent, seq from 0) on every activation and
deactivation. The plan (JSON) says::

    {"segments": [[first_tick, end_tick], ...],   # active from first_tick to end_tick - 1
     "skip": [tick, ...],                          # ticks it publishes nothing for, on purpose
     "status_every": 10, "tick_period_s": 0.0005}

After each segment it deactivates the controller (an event at the segment's end tick), except
after the last one with ``"deactivate_last": false`` (a host that dies with its controller active).
It declares ``<prefix>/alive/peer`` when ready, waits ``start_delay_s`` (default 0.5 s) and exits
when the plan is done.
"""

from __future__ import annotations

import json
import sys
import time

from mobman.bus import Bus, BusConfig
from mobman.models.twil import WHEEL_JOINTS
from mobman.msgs import (
    ActivityEvent,
    ControllerState,
    ControllerStatus,
    JointEffortCommand,
)

HOST, CONTROLLER, ROBOT = "fakehost", "skipper", "twil"
JOINTS = WHEEL_JOINTS


def main() -> None:
    endpoint, prefix, plan_path = sys.argv[1], sys.argv[2], sys.argv[3]
    with open(plan_path) as f:
        plan = json.load(f)
    skip = set(plan.get("skip", ()))
    status_every = int(plan.get("status_every", 10))
    period_s = float(plan.get("tick_period_s", 0.0005))
    with Bus(BusConfig(mode="peer", connect=(endpoint,), prefix=prefix)) as bus:
        commands = bus.publisher(bus.key(ROBOT, "effort_command", CONTROLLER), JointEffortCommand)
        status = bus.publisher(bus.key(ROBOT, CONTROLLER, "status"), ControllerStatus)
        activity = bus.publisher(bus.key("activity", HOST), ActivityEvent, express=True)
        bus.liveliness_token(bus.key("alive", "peer"))
        time.sleep(float(plan.get("start_delay_s", 0.5)))
        seq = 0

        def event(state: str, tick: int) -> None:
            nonlocal seq
            controller = ControllerState(
                name=CONTROLLER, type="effort_forward", host=HOST, state=state, robot=ROBOT
            )  # type: ignore[arg-type]
            activity.put(
                ActivityEvent(
                    seq=seq,
                    source=HOST,
                    kind="controller_state",
                    message=f"{CONTROLLER} {state}",
                    tick=tick,
                    controllers=(controller,),
                )
            )
            seq += 1

        segments = plan["segments"]
        for n, (first, end) in enumerate(segments):
            event("active", first)
            time.sleep(0.02)
            for tick in range(first, end):
                if tick not in skip:
                    commands.put(
                        JointEffortCommand(
                            controller=CONTROLLER, tick=tick, names=JOINTS, effort=(0.0, 0.0)
                        )
                    )
                    if (tick - first) % status_every == 0:
                        status.put(
                            ControllerStatus(
                                controller=CONTROLLER, tick=tick, stamp_ns=tick * 1_000_000
                            )
                        )
                time.sleep(period_s)
            time.sleep(0.02)
            if n + 1 < len(segments) or plan.get("deactivate_last", True):
                event("inactive", end)
            time.sleep(0.05)
        time.sleep(0.3)


if __name__ == "__main__":
    main()
