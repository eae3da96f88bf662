"""A stack spread over two hosts.

The controller hosts run on "another machine" (a network namespace of their own, reached over a link
with 1 ms of delay each way), the simulator, router and the other services on this one, over TCP
between real addresses.

The link is a veth pair with ``tc qdisc … netem delay 1ms`` on both ends when the kernel has
netem; kernels built without it (``CONFIG_NET_SCH_NETEM`` unset, as on this project's CI
machines) get the same wire from ``tests/procs/delay_line.py``: two TUN devices and a SCHED_FIFO
process forwarding every packet 1 ms late each way. The namespace, its devices and the delay line
are removed after the module, even on failure, and ones left by a dead run are removed first.

Measured here (lockstep real-time factors, realtime counters, goal errors) is printed (``-s``) and
quoted in the README ("A stack over two machines").
"""

from __future__ import annotations

import math
import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mobman.runtime.launch import Machine, ServiceProcess
from mobman.runtime.stack_state import pid_running

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
#: Names of this test's namespaces and links: ``<PREFIX><pid of the pytest process>`` (+ h/n).
PREFIX = "mmnx"
DELAY_MS = 1.0
#: Lockstep mobile manipulator: the arm at the fixed-base WAM's limits (its trajectory 3.2 s),
#: then 0.26 s of the Cartesian goal after the switch; the base drives all along.
LOCKSTEP_S = 4.0
ARM_TIME_SCALE = 1.0
GOAL = (1.0, 1.0, 1.5708)
#: Realtime: physics steps (1 ms) per control tick. 4 ms leaves the 2.1–2.4 ms round trip and
#: the controller's step 1.6 ms of slack; at 1 ms no command can arrive within its tick (README).
RT_CONTROL_PERIOD_TICKS = 4


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check)


def _remove_stale() -> None:
    """Delete the namespaces and links of this test whose pytest process is gone."""
    names = [line.split()[0] for line in _ip("netns", "list").stdout.splitlines() if line.strip()]
    links = [
        line.split(":")[1].strip().split("@")[0]
        for line in _ip("-o", "link", "show").stdout.splitlines()
    ]
    for name in names + links:
        if not name.startswith(PREFIX):
            continue
        digits = name[len(PREFIX) :].rstrip("hn")
        if not digits.isdigit() or pid_running(int(digits)):
            continue
        if name in names:
            _ip("netns", "del", name, check=False)
        else:
            _ip("link", "del", name, check=False)


def _free_subnet() -> int:
    """A third octet k such that no address or route of this machine is in 10.77.k.0/24."""
    used = _ip("-o", "addr", "show").stdout + _ip("route", "show", "table", "all").stdout
    for offset in range(250):
        k = (os.getpid() + offset) % 250 + 1
        if f"10.77.{k}." not in used:
            return k
    raise RuntimeError("no free 10.77.k.0/24 subnet")


@dataclass
class Link:
    """The other machine and how it is reached.

    Attributes:
        machine: The namespace as a :class:`Machine` (its launcher and address).
        address: This machine's end of the link (where the simulator and router listen).
        kind: ``netem`` (veth + tc netem) or ``delay_line`` (TUN + user-space delay).
        rtt_us: Round trips over the link, sorted [µs] (a UDP echo).
    """

    machine: Machine
    address: str
    kind: str
    rtt_us: np.ndarray
    delay_line: ServiceProcess | None = None


def _netem(dev: str, namespace: str | None = None) -> subprocess.CompletedProcess[str]:
    cmd = ["tc", "qdisc", "add", "dev", dev, "root", "netem", "delay", f"{DELAY_MS:g}ms"]
    if namespace is not None:
        cmd = ["ip", "netns", "exec", namespace, *cmd]
    return subprocess.run(cmd, capture_output=True, text=True)


def _measure_rtt_us(namespace: str, address: str, peer: str, count: int = 200) -> np.ndarray:
    """Round trips [µs] of ``count`` UDP datagrams to an echo in ``namespace`` at ``peer``."""
    port = 47000 + os.getpid() % 1000
    echo = (
        "import socket,sys\n"
        f"s=socket.socket(socket.AF_INET,socket.SOCK_DGRAM); s.bind(({peer!r},{port})); print('ready',flush=True)\n"
        f"for _ in range({count}):\n    d,a=s.recvfrom(64); s.sendto(d,a)\n"
    )
    server = subprocess.Popen(
        ["ip", "netns", "exec", namespace, sys.executable, "-c", echo],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert server.stdout is not None and server.stdout.readline().strip() == "ready"
        out = []
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind((address, 0))
            s.settimeout(1.0)
            for i in range(count):
                t0 = time.perf_counter_ns()
                s.sendto(i.to_bytes(4, "big"), (peer, port))
                s.recvfrom(64)
                out.append((time.perf_counter_ns() - t0) * 1e-3)
                time.sleep(0.002)
        return np.sort(np.array(out))
    finally:
        server.kill()
        server.wait()


@pytest.fixture(scope="module")
def link(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Link]:
    """A network namespace behind a 1 ms-each-way link; removed afterwards, whatever happened."""
    if os.geteuid() != 0:
        pytest.skip("needs root: network namespaces, links and qdiscs")
    if subprocess.run(["which", "ip", "tc"], capture_output=True).returncode != 0:
        subprocess.run(["apt-get", "install", "-y", "-q", "iproute2"], capture_output=True)
    if subprocess.run(["which", "ip", "tc"], capture_output=True).returncode != 0:
        pytest.skip("ip/tc (iproute2) missing and not installable")
    _remove_stale()
    k = _free_subnet()
    ns = f"{PREFIX}{os.getpid()}"
    outer, inner = f"{ns}h", f"{ns}n"
    address, peer = f"10.77.{k}.1", f"10.77.{k}.2"
    made = _ip("netns", "add", ns, check=False)
    if made.returncode != 0:
        pytest.skip(f"no network namespace: {made.stderr.strip()}")
    delay_line: ServiceProcess | None = None
    try:
        _ip("link", "add", outer, "type", "veth", "peer", "name", inner)
        probe = _netem(outer)
        if probe.returncode == 0:
            kind = "netem"
        elif "unknown" in probe.stderr.lower():  # no sch_netem in this kernel
            _ip("link", "del", outer)
            kind = "delay_line"
            log = tmp_path_factory.mktemp("delay_line") / "delay_line.log"
            delay_line = ServiceProcess(
                "delay_line",
                [
                    sys.executable,
                    str(ROOT / "tests" / "procs" / "delay_line.py"),
                    "--outer",
                    outer,
                    "--inner",
                    inner,
                    "--delay-ms",
                    f"{DELAY_MS:g}",
                ],
                log,
            ).start()
            deadline = time.monotonic() + 10.0
            while not all(Path(f"/sys/class/net/{d}").exists() for d in (outer, inner)):
                assert delay_line.alive(), delay_line.log_tail()
                assert time.monotonic() < deadline, "the delay line made no devices in 10 s"
                time.sleep(0.02)
        else:
            raise RuntimeError(f"tc netem: {probe.stderr.strip()}")
        _ip("link", "set", inner, "netns", ns)
        if kind == "netem":
            _ip("addr", "add", f"{address}/24", "dev", outer)
            _ip("-n", ns, "addr", "add", f"{peer}/24", "dev", inner)
        else:  # point-to-point TUN devices; loopback's MTU, so a Zenoh batch is one packet
            _ip("addr", "add", address, "peer", peer, "dev", outer)
            _ip("-n", ns, "addr", "add", peer, "peer", address, "dev", inner)
            _ip("link", "set", outer, "mtu", "65000")
            _ip("-n", ns, "link", "set", inner, "mtu", "65000")
        _ip("link", "set", outer, "up")
        _ip("-n", ns, "link", "set", inner, "up")
        _ip("-n", ns, "link", "set", "lo", "up")
        if kind == "netem":
            done = _netem(inner, ns)
            assert done.returncode == 0, done.stderr
        rtt_us = _measure_rtt_us(ns, address, peer)
        print(
            f"\nlink {kind}: {address} <-> {peer} (namespace {ns}), {DELAY_MS:g} ms each way; UDP round trip "
            f"p50 {np.percentile(rtt_us, 50):.0f} µs, p99 {np.percentile(rtt_us, 99):.0f} µs"
        )
        yield Link(Machine(peer, ("ip", "netns", "exec", ns)), address, kind, rtt_us, delay_line)
    finally:
        if delay_line is not None:
            delay_line.stop(timeout_s=5.0)
            print(delay_line.log_tail(3))
        _ip("netns", "del", ns, check=False)
        _ip("link", "del", outer, check=False)


def test_link_delays_each_way(link: Link) -> None:
    """The link delays a round trip by 2 ms (both ways), and not by much more."""
    p50_us = float(np.percentile(link.rtt_us, 50))
    assert 2000.0 * DELAY_MS <= p50_us < 2000.0 * DELAY_MS + 1500.0, link.rtt_us


def _lockstep(tmp_path: Path, name: str, **where: Any) -> tuple[dict[str, Any], str, float]:
    """The mobile manipulator in lockstep: (data, apply log, real-time factor of the stepping)."""
    from mobman.scenarios import mobile_manipulator

    stepped = {"ticks": 0, "wall_s": 0.0}

    def timed(stack: Any) -> None:  # time the stepping only (not start-up, set-up, shut-down)
        step = stack.step

        def step_timed(ticks: int, **kwargs: Any) -> int:
            t0 = time.perf_counter()
            try:
                return step(ticks, **kwargs)
            finally:
                stepped["wall_s"] += time.perf_counter() - t0
                stepped["ticks"] += ticks

        stack.step = step_timed

    log = tmp_path / f"apply_{name}.jsonl"
    _, data = mobile_manipulator.run(
        duration_s=LOCKSTEP_S,
        arm_time_scale=ARM_TIME_SCALE,
        placement="isolated",
        on_stack=timed,
        sim_args=("--apply-log", str(log)),
        log_dir=tmp_path / name,
        **where,
    )
    return data, log.read_text(), stepped["ticks"] * 1e-3 / stepped["wall_s"]


def test_lockstep_is_bit_identical_with_the_hosts_on_another_host(
    link: Link, tmp_path: Path
) -> None:
    """Lockstep mobile manipulator.

    Ground truth, arm states, every command and the claim history are bit-identical with both
    controller hosts here or behind the delayed link.
    """
    local, local_log, local_rtf = _lockstep(tmp_path, "local")
    remote, remote_log, remote_rtf = _lockstep(
        tmp_path, "remote", hosts_on=link.machine, address=link.address
    )
    print(
        f"\nlockstep mobile_manipulator {LOCKSTEP_S:g} s: real-time factor local {local_rtf:.2f}, hosts over the "
        f"{link.kind} link {remote_rtf:.2f} (ticks {len(local['ground_truth'])})"
    )
    for key in ("ground_truth", "t", "q", "qd", "base_commands", "arm_commands"):
        assert local[key].shape == remote[key].shape, key
        assert np.array_equal(local[key], remote[key]), key
    assert local["switch_tick"] == remote["switch_tick"] > 0
    assert local_log == remote_log and "wam_cartesian" in local_log
    assert (
        len(local["ground_truth"]) >= LOCKSTEP_S * 1000 - 1
        and np.ptp(local["ground_truth"][:, 1]) > 0.05
    )  # it moved
    # the hosts really were behind the link: every tick waited one round trip of it
    assert remote_rtf < 1.0 / (2 * DELAY_MS)


def test_realtime_backstepping_at_250_hz_over_the_link(
    link: Link, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Realtime backstepping to (1, 1, π/2) with both controller hosts behind the link, at a 4 ms control period (the round trip, > 2 ms, is longer than 1 kHz's period: README): the goal is reached within 2 cm and 2° in ground truth."""
    from mobman.scenarios import backstepping

    monkeypatch.setenv("MOBMAN_SIM_CONTROL_PERIOD_TICKS", str(RT_CONTROL_PERIOD_TICKS))
    summary, _ = backstepping.run_realtime(
        GOAL,
        placement="isolated",
        duration_s=40.0,
        log_dir=tmp_path / "rt",
        hosts_on=link.machine,
        address=link.address,
    )
    print(
        f"\nrealtime backstepping {GOAL} at {1000 // RT_CONTROL_PERIOD_TICKS} Hz over the {link.kind} link: "
        f"reached {summary['time_s']} s, error {summary['position_error_m'] * 100:.2f} cm / "
        f"{math.degrees(summary['heading_error_rad']):.2f}°; owner-ticks fresh {summary['fresh_pct']:.2f} %, "
        f"held {summary['stale_pct']:.2f} %, safe {summary['safe_pct']:.2f} %, watchdog trips {summary['watchdog_trips']}, "
        f"sim ticks {summary['sim_ticks']}, real-time factor {summary['sim_real_time_factor']:.3f}"
    )
    assert set(summary["services"]) >= {
        "twil_ctrl",
        "wam_ctrl",
        "sim",
        "supervisor",
        "recorder",
        "ident",
    }
    assert summary["time_s"] is not None, summary
    assert summary["position_error_m"] < 0.02 and summary["heading_error_rad"] < math.radians(
        2.0
    ), summary
    # the counts are printed, not bounded: on a machine shared with other SCHED_FIFO work they
    # ranged from 99 % fresh to 46 % fresh / 45 % held / 9 % safe, the goal reached in both
    assert abs(summary["fresh_pct"] + summary["stale_pct"] + summary["safe_pct"] - 100.0) < 1e-6
