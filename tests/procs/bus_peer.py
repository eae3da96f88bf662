"""A second process for the bus tests: ``python -m tests.procs.bus_peer ROLE ENDPOINT [PREFIX]``.

Roles:
    echo   -- republish every JointState from <prefix>/in on <prefix>/out
    serve  -- answer NameRequest queries on <prefix>/svc with a LifecycleReply ("hello <name>");
              <prefix>/slow accepts queries and never answers them
    fuzz   -- a JointState subscriber on <prefix>/fuzz/sub and a NameRequest queryable on
              <prefix>/fuzz/q; <prefix>/fuzz/stats answers with Counters of what they saw
    token  -- hold the liveliness token <prefix>/alive/peer and sleep
All roles declare <prefix>/alive/peer once ready and run until SIGTERM/SIGKILL.
"""

from __future__ import annotations

import sys

from mobman import msgs
from mobman.bus import Bus, BusConfig
from mobman.runtime.service import stop_event_on_signals


def main() -> None:
    role, endpoint = sys.argv[1], sys.argv[2]
    prefix = sys.argv[3] if len(sys.argv) > 3 else "mobman"
    stop = stop_event_on_signals()
    with Bus(BusConfig(connect=(endpoint,), prefix=prefix)) as bus:
        if role == "echo":
            sub = bus.subscriber(bus.key("in"), msgs.JointState, mode="queue")
            pub = bus.publisher(bus.key("out"), msgs.JointState)
            bus.liveliness_token(bus.key("alive", "peer"))
            while not stop.is_set():
                got = sub.recv(0.1)
                if got is not None:
                    pub.put(got.message)
        elif role == "serve":
            q = bus.queryable(bus.key("svc"), msgs.NameRequest)
            q.serve(lambda request: msgs.LifecycleReply(ok=True, message=f"hello {request.name}"))
            _slow = bus.queryable(bus.key("slow"), msgs.Empty)  # receives queries, never answers
            bus.liveliness_token(bus.key("alive", "peer"))
            stop.wait()
        elif role == "fuzz":
            sub = bus.subscriber(bus.key("fuzz", "sub"), msgs.JointState, mode="queue")
            q = bus.queryable(bus.key("fuzz", "q"), msgs.NameRequest)
            q.serve(lambda request: msgs.LifecycleReply(ok=True, message=request.name))
            stats = bus.queryable(bus.key("fuzz", "stats"), msgs.Empty)
            bus.liveliness_token(bus.key("alive", "peer"))
            valid = 0
            while not stop.is_set():
                if sub.recv(0.01) is not None:
                    valid += 1
                incoming = stats.recv(0.0)
                if incoming is not None:
                    counts = {
                        "sub_received": sub.received,
                        "sub_valid": valid,
                        "sub_rejected": bus.rejects.snapshot().get(bus.key("fuzz", "sub"), 0),
                        "q_received": q.received,
                        "q_rejected": q.rejected,
                    }
                    incoming.reply(
                        msgs.Counters(
                            source="fuzz", names=tuple(counts), values=tuple(counts.values())
                        )
                    )
        elif role == "token":
            bus.liveliness_token(bus.key("alive", "peer"))
            stop.wait()
        else:
            raise SystemExit(f"unknown role {role}")


if __name__ == "__main__":
    main()
