"""A network link with a fixed one-way delay, in user space.

``tc netem delay`` for kernels built without ``sch_netem`` (``CONFIG_NET_SCH_NETEM`` unset, as on
this project's CI machines).

``python -m tests.procs.delay_line --outer A --inner B --delay-ms 1`` creates two point-to-point
TUN devices ``A`` and ``B`` (in the caller's network namespace; the caller moves ``B`` into another
namespace and gives both their addresses) and forwards every IP packet that leaves one of them out
of the other ``delay-ms`` later, in order: two machines joined by a wire of that latency each way.
The devices vanish when this process exits. On SIGTERM it prints one line ``delay_line: …`` with
the packets forwarded each way and how late they left after their due time (p50 / p99 / max
[µs]), so a test can tell the delay it asked for from the delay it got.

It runs under SCHED_FIFO (``--rt-priority``, when permitted) with a 1 ns timer slack, as a NIC's
interrupt and the kernel's netem timer preempt user processes: the link must not queue behind the
processes whose traffic it carries.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import fcntl
import os
import select
import signal
import struct
import sys
import time
from collections import deque

TUNSETIFF = 0x400454CA
IFF_TUN = 0x0001
IFF_NO_PI = 0x1000
PR_SET_TIMERSLACK = 29
MAX_PACKET_BYTES = 65536
MAX_SAMPLES = 1_000_000


def open_tun(name: str) -> int:
    """A non-blocking file descriptor of a new TUN device ``name`` (IP packets, no header)."""
    fd = os.open("/dev/net/tun", os.O_RDWR | os.O_NONBLOCK)
    fcntl.ioctl(fd, TUNSETIFF, struct.pack("16sH", name.encode(), IFF_TUN | IFF_NO_PI))
    return fd


def _percentile_us(samples_ns: list[int], q: float) -> float:
    if not samples_ns:
        return 0.0
    ordered = sorted(samples_ns)
    return ordered[min(int(q * len(ordered)), len(ordered) - 1)] * 1e-3


def run(outer: str, inner: str, delay_ns: int) -> None:
    """Forward packets between the TUN devices ``outer`` and ``inner``, each ``delay_ns`` late."""
    fd_outer, fd_inner = open_tun(outer), open_tun(inner)
    peer = {fd_outer: fd_inner, fd_inner: fd_outer}
    pending: dict[int, deque[tuple[int, bytes]]] = {
        fd_outer: deque(),
        fd_inner: deque(),
    }  # by output fd
    forwarded = {fd_outer: 0, fd_inner: 0}  # by output fd
    lateness_ns: list[int] = []
    print(f"delay_line: {outer} <-> {inner}, {delay_ns * 1e-6:g} ms each way", flush=True)
    try:
        while True:
            now_ns = time.monotonic_ns()
            for fd_out, queue in pending.items():
                while queue and queue[0][0] <= now_ns:
                    due_ns, packet = queue.popleft()
                    try:
                        os.write(fd_out, packet)
                    except OSError:  # the device is down (tearing down): the packet is lost
                        continue
                    forwarded[fd_out] += 1
                    if len(lateness_ns) < MAX_SAMPLES:
                        lateness_ns.append(time.monotonic_ns() - due_ns)
            heads = [q[0][0] for q in pending.values() if q]
            timeout_s = max(min(heads) - time.monotonic_ns(), 0) * 1e-9 if heads else None
            ready, _, _ = select.select([fd_outer, fd_inner], [], [], timeout_s)
            arrived_ns = time.monotonic_ns()
            for fd_in in ready:
                while True:
                    try:
                        packet = os.read(fd_in, MAX_PACKET_BYTES)
                    except BlockingIOError:
                        break
                    pending[peer[fd_in]].append((arrived_ns + delay_ns, packet))
    finally:
        print(
            f"delay_line: forwarded {outer}->{inner} {forwarded[fd_inner]}, {inner}->{outer} {forwarded[fd_outer]} packets; "
            f"left after their due time p50 {_percentile_us(lateness_ns, 0.5):.0f} µs, "
            f"p99 {_percentile_us(lateness_ns, 0.99):.0f} µs, max {_percentile_us(lateness_ns, 1.0):.0f} µs",
            flush=True,
        )


def _raise_exit(signum: int, frame: object) -> None:
    raise SystemExit(0)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m tests.procs.delay_line", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--outer", required=True, help="TUN device that stays in this namespace")
    parser.add_argument(
        "--inner", required=True, help="TUN device the caller moves to the other namespace"
    )
    parser.add_argument("--delay-ms", type=float, default=1.0, help="one-way delay [ms]")
    parser.add_argument("--rt-priority", type=int, default=20, help="SCHED_FIFO priority (0: none)")
    args = parser.parse_args(argv)
    signal.signal(signal.SIGTERM, _raise_exit)
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_TIMERSLACK, 1, 0, 0, 0)
    if args.rt_priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.rt_priority))
        except (PermissionError, OSError) as exc:
            print(
                f"delay_line: no SCHED_FIFO ({exc}): running as an ordinary process",
                file=sys.stderr,
                flush=True,
            )
    run(args.outer, args.inner, int(round(args.delay_ms * 1e6)))


if __name__ == "__main__":
    main()
