"""A recorded lockstep scenario: a valid, self-describing MCAP whose counts match what was published."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from jsonschema import Draft202012Validator
from mcap.reader import make_reader

from mobman import CONFIG_DIR, ROBOTS_DIR, SCHEMAS_DIR
from mobman.record.reader import bag_info, read_messages
from tests.record_helpers import record_open_loop, validate_mcap

TICKS = 1500
RERUN = Path(sys.executable).parent / "rerun"


@pytest.fixture(scope="module")
def scenario(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    tmp = tmp_path_factory.mktemp("rec")
    out = tmp / "run.mcap"
    result = record_open_loop(tmp, TICKS, out)
    result["path"] = out
    return result


def test_recorder_exits_cleanly(scenario: dict) -> None:
    """The recorder service finishes the file and exits 0 on SIGTERM."""
    assert scenario["recorder_exit"] == 0, scenario["log"]


def test_file_passes_independent_validator(scenario: dict) -> None:
    """Summary, chunk indexes, statistics equal to the real counts, every message valid against its schema."""
    counts = validate_mcap(scenario["path"])
    assert sum(counts.values()) > 0


def test_counts_equal_what_was_published(scenario: dict) -> None:
    """Bag info counts per key equal the messages an independent subscriber saw, and the simulator's own tick count; nothing is lost."""
    info = bag_info(scenario["path"])
    recorded = {k: c.count for k, c in info.channels.items() if not c.derived}
    assert recorded == dict(scenario["seen"])
    prefix = scenario["prefix"]
    stats = scenario["stats"]
    ticks: dict[str, list[int]] = {}
    for m in read_messages(scenario["path"], include_derived=False):
        ticks.setdefault(m.key_expr, []).append(json.loads(m.payload)["tick"])
    # every tick the simulator stepped was published (states, clock) and answered (commands)
    assert stats.ticks == TICKS
    for key in (
        "sim/clock",
        "twil/joint_states",
        "twil/ground_truth",
        "twil/effort_command/player",
    ):
        assert sorted(set(ticks[f"{prefix}/{key}"]))[:TICKS] == list(range(TICKS)), key
        assert len(set(ticks[f"{prefix}/{key}"])) <= stats.tick + 1
    assert info.lost_total == 0
    assert json.loads(json.dumps(info.metadata["mobman.lost"])) == {
        k: "0" for k in info.metadata["mobman.lost"]
    }


def test_rerun_mcap_check_accepts_it(scenario: dict) -> None:
    """`rerun mcap check` (shipped in the rerun-sdk wheel) finds no issue."""
    rerun = str(RERUN) if RERUN.exists() else shutil.which("rerun")
    assert rerun, "rerun CLI not found"
    done = subprocess.run(
        [rerun, "mcap", "check", str(scenario["path"])], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stdout + done.stderr


def test_channels_carry_key_and_type(scenario: dict) -> None:
    """Every channel's metadata names its key expression and message type; its schema is that type's."""
    with open(scenario["path"], "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    for channel in summary.channels.values():
        schema = summary.schemas[channel.schema_id]
        assert channel.metadata["message_type"] == schema.name
        if "derived_from" not in channel.metadata and not channel.topic.startswith("foxglove/"):
            assert channel.metadata["key_expr"] == channel.topic
            assert schema.data == (SCHEMAS_DIR / f"{schema.name}.json").read_bytes()


def test_publish_time_is_the_stamp(scenario: dict) -> None:
    """publish_time is the message's stamp_ns and log_time the (later, wall-clock) receive time."""
    with open(scenario["path"], "rb") as f:
        for _, _channel, message in make_reader(f).iter_messages(
            topics=[f"{scenario['prefix']}/twil/joint_states"]
        ):
            assert message.publish_time == json.loads(message.data)["stamp_ns"]
            assert message.log_time > 1_600_000_000 * 10**9


def test_urdfs_and_config_are_attached(scenario: dict) -> None:
    """The robots' URDFs and the controllers configuration travel inside the file, byte for byte."""
    with open(scenario["path"], "rb") as f:
        attachments = {a.name: a.data for a in make_reader(f).iter_attachments()}
    for name in ("twil.urdf", "wam.urdf", "twil_wam.urdf"):
        assert attachments[f"robots/{name}"] == (ROBOTS_DIR / name).read_bytes()
    assert attachments["config/controllers.yaml"] == (CONFIG_DIR / "controllers.yaml").read_bytes()


def test_foxglove_pose_channels(scenario: dict) -> None:
    """The ground-truth pose is also on foxglove.PoseInFrame and foxglove.FrameTransform channels, one copy per period of the 30 Hz default rate, whose messages validate against Foxglove's field lists and match the BasePose of their stamp."""
    with open(scenario["path"], "rb") as f:
        reader = make_reader(f)
        by_topic: dict[str, list[dict]] = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if schema.name.startswith("foxglove.") or channel.topic.endswith("/ground_truth"):
                by_topic.setdefault(channel.topic, []).append(
                    (schema.name, json.loads(message.data))
                )
    truth_key = f"{scenario['prefix']}/twil/ground_truth"
    truth = by_topic[truth_key]
    poses = by_topic[f"foxglove/pose/{truth_key}"]
    tfs = by_topic[f"foxglove/tf/{truth_key}"]
    assert {p[0] for p in poses} == {"foxglove.PoseInFrame"} and {t[0] for t in tfs} == {
        "foxglove.FrameTransform"
    }
    assert len(poses) == len(tfs)
    period_ns = round(1e9 / 30.0)
    stamps = [p["timestamp"]["sec"] * 10**9 + p["timestamp"]["nsec"] for _, p in poses]
    buckets = [s // period_ns for s in stamps]
    # the first pose of each period of sim time, every period (ticks are 1 ms apart)
    assert buckets == list(range(buckets[0], buckets[0] + len(buckets)))
    assert len(poses) >= TICKS // 34
    by_stamp = {base["stamp_ns"]: base for _, base in truth}
    first_of: dict[int, int] = {}
    for stamp in sorted(by_stamp):
        first_of.setdefault(stamp // period_ns, stamp)
    assert stamps == [first_of[b] for b in buckets]
    matched = [(by_stamp[s], p, t) for s, (_, p), (_, t) in zip(stamps, poses, tfs)]
    for base, pose, tf in matched:
        assert set(pose) == {"timestamp", "frame_id", "pose"}
        assert set(tf) == {
            "timestamp",
            "parent_frame_id",
            "child_frame_id",
            "translation",
            "rotation",
        }
        assert pose["timestamp"]["sec"] * 10**9 + pose["timestamp"]["nsec"] == base["stamp_ns"]
        assert (
            pose["pose"]["position"]["x"] == base["x_m"] and tf["translation"]["y"] == base["y_m"]
        )
        q = tf["rotation"]
        import math

        assert math.isclose(2 * math.atan2(q["z"], q["w"]), base["theta_rad"], abs_tol=1e-12)
        assert tf["parent_frame_id"] == "world" and pose["frame_id"] == "world"


def test_bag_info_cli_json(scenario: dict) -> None:
    """`mobman bag info --json` reports duration, counts, rates, schemas and lost counts."""
    done = subprocess.run(
        [sys.executable, "-m", "mobman.cli", "bag", "info", "--json", str(scenario["path"])],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=Path(__file__).parents[1],
    )
    assert done.returncode == 0, done.stderr
    info = json.loads(done.stdout)
    key = f"{scenario['prefix']}/sim/clock"
    assert (
        info["channels"][key]["count"] == scenario["seen"][key]
        and info["channels"][key]["lost"] == 0
    )
    assert info["duration_s"] > 0 and info["channels"][key]["rate_hz"] > 0
    assert "mobman.JointState" in info["schemas"] and info["lost"] == 0


def test_foxglove_schema_texts_are_valid_json_schemas() -> None:
    """The Foxglove schema texts written by mobman are valid JSON Schemas with Foxglove's names."""
    from mobman.viz.foxglove import FOXGLOVE_SCHEMAS

    for name, doc in FOXGLOVE_SCHEMAS.items():
        Draft202012Validator.check_schema(doc)
        assert doc["title"] == name


@pytest.mark.parametrize("rate_hz", [-1.0, float("nan"), float("inf")])
def test_a_pose_copy_rate_that_is_not_a_rate_is_refused(rate_hz: float) -> None:
    """A negative, NaN or infinite --pose-rate is refused at configure time with a ConfigError naming it."""
    from types import SimpleNamespace

    from mobman.errors import ConfigError
    from mobman.record.recorder import Recorder

    bus = SimpleNamespace(prefix="p", key=lambda *parts: "p/" + "/".join(parts))
    with pytest.raises(ConfigError, match="pose_copies_rate_hz"):
        Recorder(bus, writer=None, pose_copies_rate_hz=rate_hz)  # type: ignore[arg-type]
