"""Shared helpers of the record/viz tests: an independent MCAP validator and scenario runners."""

from __future__ import annotations

import json
import time
from collections import Counter
from pathlib import Path

from jsonschema import Draft202012Validator
from mcap.reader import make_reader

from mobman.msgs import Empty, JointState, SimControlReply, SimStats, StepRequest
from mobman.runtime.launch import bus_args
from services.sim.harness import Player, SimHarness

LEFT = "twil_wheel_left_joint"
RIGHT = "twil_wheel_right_joint"


def validate_mcap(path: Path) -> Counter[str]:
    """Check a finished MCAP file independently of mobman.record; return message counts per topic.

    Summary present, chunk indexes present, statistics equal to the real per-channel counts,
    every message parses as JSON and validates against its channel's JSON Schema.
    """
    counts: Counter[int] = Counter()
    topics: dict[int, str] = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None, "no summary section"
        assert summary.chunk_indexes, "no chunk indexes"
        assert summary.statistics is not None, "no statistics"
        validators: dict[int, Draft202012Validator] = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            assert schema is not None and schema.encoding == "jsonschema", channel.topic
            assert channel.message_encoding == "json", channel.topic
            validator = validators.get(schema.id)
            if validator is None:
                doc = json.loads(schema.data)
                Draft202012Validator.check_schema(doc)
                validator = validators[schema.id] = Draft202012Validator(doc)
            validator.validate(json.loads(message.data))
            counts[channel.id] += 1
            topics[channel.id] = channel.topic
        stats = summary.statistics
        assert stats.message_count == sum(counts.values())
        assert {k: v for k, v in stats.channel_message_counts.items() if v} == dict(counts)
        assert stats.channel_count == len(summary.channels)
    return Counter({topics[cid]: n for cid, n in counts.items()})


def record_open_loop(
    tmp: Path, ticks: int, out: Path, recorder_args: tuple[str, ...] = ("-a",)
) -> dict[str, object]:
    """Lockstep Twil open-loop scenario (effort player) recorded by the recorder service.

    Returns the test's own view: messages per key seen by an independent subscriber, the
    simulator's stats and the recorder's exit code.
    """
    sim_args = [
        "--claim",
        f"{LEFT}/effort=player",
        "--claim",
        f"{RIGHT}/effort=player",
        "--start-paused",
    ]
    player = Player("twil", "player", (LEFT, RIGHT), (f"{LEFT}@0=0.2", f"{RIGHT}@0.3=0.2"))
    with SimHarness(tmp / "logs", "twil", sim_args, [player]) as h:
        assert h.bus is not None
        seen = h.bus.subscriber(h.keys.all(), None, mode="queue", depth=1_000_000)
        rec = h.group.start_module(
            "recorder",
            "services.recorder",
            [*recorder_args, "-o", str(out), *bus_args(h.peer_config())],
        )
        watcher = h.bus.liveliness_watcher(h.keys.alive("**"))
        assert watcher.wait_for(h.keys.alive("recorder"), True, 20.0), rec.log_tail()
        time.sleep(0.3)
        h.call("step", StepRequest(ticks=ticks), SimControlReply, timeout_s=120.0)
        stats = h.call("stats", Empty(), SimStats)
        time.sleep(0.5)  # let the last samples arrive
        code = rec.stop()
        counts: Counter[str] = Counter(r.key_expr for r in seen.drain())
        return {
            "seen": counts,
            "stats": stats,
            "recorder_exit": code,
            "prefix": h.prefix,
            "log": rec.log_tail(),
        }


__all__ = ["validate_mcap", "record_open_loop", "LEFT", "RIGHT", "JointState"]
