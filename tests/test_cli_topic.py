"""``mobman topic list/echo/hz/pub`` and ``mobman call`` as subprocesses against a real simulator (realtime, 100 Hz) and a session of the test, all on explicit loopback endpoints."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest

from mobman import msgs
from mobman.bus import Bus, BusConfig
from mobman.cli.topic_cmds import InvalidMessage, RateStats, build_message, message_type_named
from mobman.errors import MobmanError
from mobman.runtime.launch import free_port
from services.sim.harness import SimHarness

SIM_RATE_HZ = 100.0


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory) -> SimHarness:
    """A realtime twil simulator publishing at 100 Hz (10 physics steps of 1 ms per tick)."""
    args = ["--mode", "realtime", "--set", "control_period_ticks=10"]
    with SimHarness(tmp_path_factory.mktemp("topic"), "twil", args) as h:
        yield h


def mobman(
    *args: str, endpoint: str, prefix: str, timeout_s: float = 60.0
) -> subprocess.CompletedProcess[str]:
    """Run ``mobman ARGS --connect ENDPOINT --prefix PREFIX`` and return what it did."""
    argv = [sys.executable, "-m", "mobman.cli", *args, "--connect", endpoint, "--prefix", prefix]
    return subprocess.run(argv, capture_output=True, text=True, timeout=timeout_s, check=False)


def at_sim(sim: SimHarness, *args: str) -> subprocess.CompletedProcess[str]:
    return mobman(*args, endpoint=f"tcp/127.0.0.1:{sim.sim_port}", prefix=sim.prefix)


@pytest.fixture
def listener():
    """A session of the test listening on a free loopback port; yields (bus, endpoint)."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with Bus(BusConfig(listen=(endpoint,), prefix=f"pubtest{endpoint.rsplit(':', 1)[1]}")) as bus:
        yield bus, endpoint


# -- against the simulator ----------------------------------------------------------------------


@pytest.mark.slow
def test_list_shows_joint_states_with_type_and_one_publisher(sim):
    """Topic list has a row 'twil/joint_states  JointState  1'."""
    done = at_sim(sim, "topic", "list")
    assert done.returncode == 0, done.stderr
    rows = {line.split()[0]: line.split()[1:] for line in done.stdout.splitlines()[1:]}
    assert rows["twil/joint_states"] == ["JointState", "1"]
    assert rows["sim/clock"] == ["Clock", "1"]


@pytest.mark.slow
def test_list_verbose_measures_the_rate_and_names_the_session(sim):
    """Topic list -v --json gives twil/joint_states at about 100 Hz, published by one session."""
    done = at_sim(sim, "topic", "list", "-v", "--window", "2", "--json")
    assert done.returncode == 0, done.stderr
    topics = {t["key"]: t for t in map(json.loads, done.stdout.splitlines())}
    states = topics["twil/joint_states"]
    assert (
        states["types"] == ["JointState"]
        and states["publishers"] == 1
        and len(states["sessions"]) == 1
    )
    assert 0.7 * SIM_RATE_HZ < states["rate_hz"] < 1.3 * SIM_RATE_HZ


@pytest.mark.slow
def test_hz_measures_the_simulator_rate(sim):
    """Topic hz -n 3 reports about 100 Hz with min <= mean period <= max."""
    done = at_sim(sim, "topic", "hz", "twil/joint_states", "-n", "3")
    assert done.returncode == 0, done.stderr
    rates = [float(r) for r in re.findall(r"average rate: ([0-9.]+) Hz", done.stdout)]
    assert rates, done.stdout
    assert 0.8 * SIM_RATE_HZ < rates[-1] < 1.2 * SIM_RATE_HZ, done.stdout
    low, high, std = map(
        float,
        re.findall(r"min: ([0-9.]+) s max: ([0-9.]+) s std dev: ([0-9.]+) s", done.stdout)[-1],
    )
    assert low <= 1.0 / rates[-1] <= high and std >= 0


@pytest.mark.slow
def test_echo_json_prints_one_parsable_joint_state(sim):
    """Topic echo -n 1 --json prints exactly one JSON line holding a valid JointState of twil."""
    done = at_sim(sim, "topic", "echo", "twil/joint_states", "-n", "1", "--json")
    assert done.returncode == 0, done.stderr
    (line,) = done.stdout.splitlines()
    got = json.loads(line)
    assert got["key"] == f"{sim.prefix}/twil/joint_states" and got["type"] == "mobman.JointState"
    assert msgs.decode(json.dumps(got["message"]).encode(), msgs.JointState).robot == "twil"


@pytest.mark.slow
def test_echo_prints_yaml_by_default(sim):
    """Topic echo -n 1 prints a header, the fields one per line and a '---' separator."""
    done = at_sim(sim, "topic", "echo", "sim/clock", "-n", "1")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0] == "# sim/clock [Clock]" and lines[-1] == "---"
    assert (
        any(re.fullmatch(r"tick: \d+", line) for line in lines) and "period_ns: 10000000" in lines
    )


@pytest.mark.slow
def test_echo_alias_keeps_json_lines(sim):
    """Mobman echo (the alias) prints JSON lines as before."""
    done = at_sim(sim, "echo", "sim/clock", "-n", "2")
    assert done.returncode == 0, done.stderr
    assert [json.loads(line)["type"] for line in done.stdout.splitlines()] == ["mobman.Clock"] * 2


@pytest.mark.slow
def test_call_prints_the_reply(sim):
    """Call sim/stats Empty prints the SimStats of the running simulator."""
    done = at_sim(sim, "call", "sim/stats", "Empty", "{}", "--json")
    assert done.returncode == 0, done.stderr
    got = json.loads(done.stdout)
    assert (
        got["type"] == "mobman.SimStats"
        and got["message"]["world"] == "twil"
        and got["message"]["tick"] > 0
    )


@pytest.mark.slow
def test_call_with_an_error_reply_exits_1(sim):
    """Call of set_claims with an unknown interface prints the Error's code, message and hint and exits 1."""
    done = at_sim(
        sim, "call", "sim/set_claims", "SetClaimsRequest", '{"claims": {"nope/effort": "a"}}'
    )
    assert done.returncode == 1
    assert (
        "unknown command interface 'nope/effort'" in done.stderr
        and "fix: claim one of" in done.stderr
    )
    assert "Traceback" not in done.stderr


# -- against a session of the test --------------------------------------------------------------


@pytest.mark.slow
def test_pub_once_is_received(listener):
    """Topic pub --once delivers the message, as typed, to a subscriber of the test."""
    bus, endpoint = listener
    sub = bus.subscriber(bus.key("twil", "goal", "reference"), msgs.BaseGoal)
    done = mobman(
        "topic",
        "pub",
        "twil/goal/reference",
        "BaseGoal",
        '{"x_m": 1, "y_m": -2.5, "theta_rad": 0.5}',
        "--once",
        endpoint=endpoint,
        prefix=bus.prefix,
    )
    assert done.returncode == 0, done.stderr
    got = sub.recv(5.0)
    assert got is not None and got.message == msgs.BaseGoal(x_m=1.0, y_m=-2.5, theta_rad=0.5)


@pytest.mark.slow
def test_pub_at_a_rate_sends_the_given_number(listener):
    """Topic pub --rate 20 --times 5 sends exactly 5 messages."""
    bus, endpoint = listener
    sub = bus.subscriber(bus.key("sim", "clock"), msgs.Clock)
    done = mobman(
        "topic",
        "pub",
        "sim/clock",
        "Clock",
        '{"tick": 1, "stamp_ns": 0, "period_ns": 1000000}',
        "--rate",
        "20",
        "--times",
        "5",
        endpoint=endpoint,
        prefix=bus.prefix,
    )
    assert done.returncode == 0, done.stderr
    got = [sub.recv(2.0) for _ in range(5)]
    assert all(g is not None and g.message.tick == 1 for g in got) and sub.recv(0.3) is None


@pytest.mark.slow
def test_pub_of_a_bad_field_exits_naming_the_field(listener):
    """Topic pub with a string for a float exits non-zero naming BaseGoal.x_m and what it expected, no traceback."""
    bus, endpoint = listener
    done = mobman(
        "topic",
        "pub",
        "twil/goal/reference",
        "BaseGoal",
        '{"x_m": "one", "y_m": 0, "theta_rad": 0}',
        "--once",
        endpoint=endpoint,
        prefix=bus.prefix,
    )
    assert done.returncode != 0
    assert (
        "BaseGoal.x_m: expected `float`, got `str`" in done.stderr
        and "Traceback" not in done.stderr
    )


@pytest.mark.slow
def test_pub_of_an_unknown_type_lists_the_valid_ones(listener):
    """Topic pub with an unknown TYPE exits non-zero and lists the valid types."""
    bus, endpoint = listener
    done = mobman(
        "topic", "pub", "x", "Basegoal", "{}", "--once", endpoint=endpoint, prefix=bus.prefix
    )
    assert done.returncode != 0
    assert (
        "did you mean BaseGoal?" in done.stderr
        and "JointState" in done.stderr
        and "Traceback" not in done.stderr
    )


@pytest.mark.slow
def test_call_nobody_serves_exits_1(listener):
    """Call of a key nobody serves exits 1 with 'no reply'."""
    bus, endpoint = listener
    done = mobman(
        "call", "nobody/here", "Empty", "--timeout", "0.5", endpoint=endpoint, prefix=bus.prefix
    )
    assert done.returncode == 1 and "no reply from" in done.stderr


# -- pure parts ----------------------------------------------------------------------------------


def test_build_message_names_missing_and_unknown_fields():
    """A missing or an unknown field is named Type.field in the error, and the hint lists the fields."""
    goal = message_type_named("BaseGoal")
    with pytest.raises(InvalidMessage) as missing:
        build_message(goal, '{"y_m": 0, "theta_rad": 0}')
    assert (
        "BaseGoal.x_m: missing (required)" in missing.value.message
        and "x_m: float" in missing.value.hint
    )
    with pytest.raises(InvalidMessage) as unknown:
        build_message(goal, '{"x_m": 0, "y_m": 0, "theta_rad": 0, "z_m": 1}')
    assert "BaseGoal.z_m: unknown field" in unknown.value.message


def test_build_message_applies_the_receivers_checks():
    """Arrays of unequal length are refused as a receiver would refuse them."""
    with pytest.raises(InvalidMessage) as info:
        build_message(
            msgs.JointState,
            '{"robot": "r", "tick": 0, "stamp_ns": 0, "names": ["a"], "position": [1, 2], '
            '"velocity": [], "effort": []}',
        )
    assert (
        info.value.message
        == "not a valid JointState: position/velocity/effort have 2/0/0 elements for 1 names"
    )


def test_message_type_named_accepts_both_spellings():
    """JointState and mobman.JointState name the same type; an unknown name raises MobmanError."""
    assert (
        message_type_named("JointState")
        is message_type_named("mobman.JointState")
        is msgs.JointState
    )
    with pytest.raises(MobmanError):
        message_type_named("NoSuchType")


def test_rate_stats_over_the_window():
    """Arrivals every 10 ms with one 30 ms gap: 1 / mean period, min 10 ms, max 30 ms, older ones out of the window."""
    stats = RateStats(window_s=1.0)
    stamps = [0, *range(2_000_000_000, 2_100_000_001, 10_000_000), 2_130_000_000]
    for stamp in stamps:
        stats.add(stamp)
    s = stats.summary(now_ns=2_500_000_000)
    assert s.count == len(stamps) - 1  # the arrival at 0 is older than the window
    assert s.min_period_s == pytest.approx(0.010) and s.max_period_s == pytest.approx(0.030)
    assert s.rate_hz == pytest.approx((s.count - 1) / 0.130)
