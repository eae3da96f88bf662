"""Switch latency through the supervisor: request → effective tick → reply, lockstep and realtime.

Starts sim (twil) + twil_ctrl + supervisor as processes on loopback, alternates
``twil_effort`` ⇄ ``twil_linearizing`` N times and prints, per pacing mode:

* reply latency p50/p99 [ms] (wall clock, request sent → SwitchReply received);
* ticks from the request to the effective tick (sim clock at the request vs ``effective_tick``);
* the baseline measured in the same run: a bare simulator ``get_claims`` query round trip and a
  host ``list_controllers`` round trip (what one switch needs at least several of), and the ratio.

``python benchmarks/switch.py [--n 200]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mobman.msgs import ClaimsReply, Clock, Empty, ListControllersReply, SwitchReply
from mobman.scenarios.harness import twil_host
from tests.supervisor_stack import SupervisedStack, owning


def pct(values: list[float], q: float) -> float:
    values = sorted(values)
    return values[min(len(values) - 1, int(q * len(values)))]


def run(mode: str, n: int) -> dict[str, float]:
    sim_args = ("--mode", "realtime") if mode == "realtime" else ()
    with SupervisedStack(
        "twil",
        [twil_host()],
        Path(tempfile.mkdtemp(prefix=f"bench_switch_{mode}_")),
        sim_args=sim_args,
        supervisor_args=("--spawn", "twil_effort"),
    ) as s:
        s.wait_controllers(lambda st: owning(st, "twil_effort"))
        clock = s.bus.subscriber(s.keys.clock(), Clock, mode="latest")
        s.resume()
        time.sleep(0.5)
        base_sim, base_host = [], []
        for _ in range(n):
            t0 = time.perf_counter()
            s.bus.call(s.keys.sim("get_claims"), Empty(), ClaimsReply)
            t1 = time.perf_counter()
            s.bus.call(s.keys.host("twil_ctrl", "list_controllers"), Empty(), ListControllersReply)
            base_sim.append((t1 - t0) * 1e3)
            base_host.append((time.perf_counter() - t1) * 1e3)
        latency, ticks = [], []
        pair = ("twil_effort", "twil_linearizing")
        for i in range(n):
            inc, out = pair[(i + 1) % 2], pair[i % 2]
            got = clock.poll()
            tick0 = got.message.tick if got is not None else -1
            t0 = time.perf_counter()
            reply = s.switch([inc], [out])
            dt = (time.perf_counter() - t0) * 1e3
            assert isinstance(reply, SwitchReply) and reply.ok, reply
            latency.append(dt)
            if tick0 >= 0:
                ticks.append(reply.effective_tick - tick0)
        s.pause()
    return {
        "switch_p50_ms": statistics.median(latency),
        "switch_p99_ms": pct(latency, 0.99),
        "ticks_to_effect_p50": statistics.median(ticks),
        "ticks_to_effect_p99": pct(ticks, 0.99),
        "sim_query_p50_ms": statistics.median(base_sim),
        "host_query_p50_ms": statistics.median(base_host),
    }


def measure(
    n: int = 200, modes: tuple[str, ...] = ("lockstep", "realtime")
) -> dict[str, dict[str, float]]:
    """:func:`run` for each pacing mode."""
    return {mode: run(mode, n) for mode in modes}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--n", type=int, default=200, help="Switches per mode.")
    args = parser.parse_args()
    for mode, r in measure(args.n).items():
        print(
            f"{mode:9s} switch reply p50 {r['switch_p50_ms']:.2f} ms p99 {r['switch_p99_ms']:.2f} ms | "
            f"request→effective tick p50 {r['ticks_to_effect_p50']:.0f} p99 {r['ticks_to_effect_p99']:.0f} ticks | "
            f"baseline sim query p50 {r['sim_query_p50_ms']:.2f} ms, host query p50 {r['host_query_p50_ms']:.2f} ms | "
            f"switch/sim-query ratio {r['switch_p50_ms'] / r['sim_query_p50_ms']:.1f}"
        )


if __name__ == "__main__":
    main()
