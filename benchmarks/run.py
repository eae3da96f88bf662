"""All benchmarks in one command, each figure against a baseline measured in the same run.

    python benchmarks/run.py [--quick] [--out out/benchmarks.md] [--json out/benchmarks.json] [--only cycle,lockstep,realtime,controllers,switch,recorder,scaling]
    python benchmarks/run.py --gate [--trials 3] [--seconds 8]   # the CPU regression gate (gate.py)
    python benchmarks/run.py --plot-history [PNG]                 # history.jsonl over the runs

Rows (figure | baseline | ratio):

* control cycle sim → controller → sim over Zenoh (lockstep ``twil``, one remote effort player;
  tick-to-tick arrival interval of the JointState in this process) vs a bare zenoh-python
  ping-pong of the same payload (:mod:`bus_roundtrip`);
* lockstep real-time factor of ``twil``, ``wam``, ``twil_wam`` with every service of
  ``docker-compose.yml`` running as local processes (``mobman up`` machinery: router, sim,
  twil_ctrl, wam_ctrl, ident, supervisor with its spawn list, recorder) vs the bare PyBullet step;
* realtime mode at 1 kHz (same full stack, ``twil_wam``): period error p50/p99 of the JointState
  arrivals in this process and the deadline-miss rate (owner-ticks without the owner's command);
* controller update costs (:mod:`controllers`), switch latency (:mod:`switch`), recorder
  throughput (:mod:`recorder`);
* scaling: N = 1, 2, 4, 8 Twil bases in one simulator service (``--copies N``: robots ``twil``,
  ``twil_2`` …), one remote effort player process per base over Zenoh, lockstep: wall-clock cost
  per tick vs the same N-robot world's bare PyBullet tick.

The table goes to stdout and, as markdown, to ``--out``; a full run (every benchmark, not
``--quick``) appends its figures, date, commit and load to ``benchmarks/history.jsonl``. Every
window starts after a warm-up (realtime: :data:`REALTIME_WARMUP_S`, whose misses are reported
apart), so ``--quick`` measures the same thing as a full run over a shorter window.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import bus_roundtrip
import controllers as controllers_bench
import recorder as recorder_bench
import sim_step
import switch as switch_bench

from mobman.msgs import (
    ClaimsReply,
    Empty,
    JointState,
    SimStats,
    SwitchReply,
    SwitchRequest,
)

Row = tuple[str, str, str, str]  # what, figure, baseline, ratio / note


def pct(values: list[float], q: float) -> float:
    """The q-quantile of ``values`` (nearest rank; NaN when empty)."""
    if not values:
        return float("nan")
    values = sorted(values)
    return values[min(len(values) - 1, int(q * len(values)))]


# ---------------------------------------------------------------------- full stack (mobman up)
def full_stack(
    world: str,
    *,
    realtime: bool,
    log_dir: Path,
    body: Callable[[object, object], dict[str, float]],
    placement: str = "isolated",
    warmup_s: float = 1.0,
) -> dict[str, float]:
    """Run ``body(stack, bus)`` against the compose topology as local processes (recorder on), with ``placement`` applied (``isolated``: a process per service; ``colocated``: hosts in the sim), ``warmup_s`` after the claims are installed.

    ``world``: a thesis world (the compose file's topology), or a robot file's path (its
    ``mobman up --robot`` topology: one generated host per group, no ident).
    """
    from mobman.runtime.launch import free_port
    from mobman.runtime.stack import (
        COMPOSE_FILE,
        THESIS_WORLDS,
        LocalStack,
        load_topology,
        robot_topology,
        stack_variables,
    )

    port = free_port()
    prefix = f"bench{port}"
    robot = None
    controllers = None
    if world not in THESIS_WORLDS:
        from mobman.control.generate import controllers_yaml
        from mobman.description import load_robot_file

        robot = load_robot_file(world)
        log_dir.mkdir(parents=True, exist_ok=True)
        controllers = log_dir / f"controllers_{robot.name}.yaml"
        controllers.write_text(controllers_yaml(robot))
    variables = stack_variables(
        prefix=prefix,
        world=world,
        realtime=realtime,
        record=log_dir / "stack.mcap",
        router_port=port,
        robot=robot,
        controllers=controllers,
    )
    topology = load_topology(COMPOSE_FILE, variables)
    if robot is not None:
        assert controllers is not None
        topology = robot_topology(topology, robot, controllers)
    topology = topology.placed(placement)
    with LocalStack(
        topology, prefix, log_dir, profiles=("record",), router_port=port, wait_s=90.0
    ) as stack:
        bus = stack._bus
        # the supervisor's spawn list (twil_effort + wam_gravity_hold) is STRICT and needs both
        # robots; a single-robot world gets its robot's controller by a switch of this run
        own = {"twil": ("twil_effort",), "wam": ("wam_gravity_hold",)}.get(world, ())
        deadline = time.monotonic() + 60.0
        asked = time.monotonic() + 5.0
        while time.monotonic() < deadline:
            claims = bus.call(f"{prefix}/sim/get_claims", Empty(), ClaimsReply, timeout_s=10.0)
            if claims.claims:
                break
            if own and time.monotonic() > asked:
                bus.query(
                    f"{prefix}/supervisor/switch",
                    SwitchRequest(activate=own, strictness="BEST_EFFORT", timeout_s=10.0),
                    SwitchReply,
                    timeout_s=20.0,
                )
                asked = float("inf")
            time.sleep(0.2)
        time.sleep(warmup_s)
        result = body(stack, bus)
        result["owners"] = float(len(set(claims.claims.values())))
        result["services"] = float(len(stack.processes))
        dead = [n for n, p in stack.processes.items() if not p.alive()]
        if dead:
            raise RuntimeError(f"services died during the benchmark: {dead}")
        return result


def cpu_s(pid: int) -> float:
    """User + system CPU time [s] of every thread of process ``pid`` so far (Linux /proc)."""
    total = 0
    for task in os.listdir(f"/proc/{pid}/task"):
        try:
            with open(f"/proc/{pid}/task/{task}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:  # the thread ended meanwhile
            continue
        total += int(fields[11]) + int(fields[12])
    return total / os.sysconf("SC_CLK_TCK")


def lockstep_rtf(
    world: str,
    seconds: float,
    log_dir: Path,
    placement: str = "isolated",
    warmup_s: float = 1.0,
) -> dict[str, float]:
    """Lockstep real-time factor of ``world`` with every service running, and the CPU time each service uses per simulated tick (``cpu_us.<service>``)."""

    def body(stack: object, bus: object) -> dict[str, float]:
        prefix = stack.prefix  # type: ignore[attr-defined]
        pids = {name: p.popen.pid for name, p in stack.processes.items() if p.popen is not None}  # type: ignore[attr-defined]
        c0 = {name: cpu_s(pid) for name, pid in pids.items()}
        s0 = bus.call(f"{prefix}/sim/stats", Empty(), SimStats, timeout_s=10.0)  # type: ignore[attr-defined]
        time.sleep(seconds)
        s1 = bus.call(f"{prefix}/sim/stats", Empty(), SimStats, timeout_s=10.0)  # type: ignore[attr-defined]
        c1 = {name: cpu_s(pid) for name, pid in pids.items()}
        ticks = max(s1.ticks - s0.ticks, 1)
        rate = (s1.ticks - s0.ticks) / max(s1.wall_s - s0.wall_s, 1e-9)
        out = {
            "rtf": rate * 1e-3,
            "misses": float(s1.misses - s0.misses),
            "ticks": float(s1.ticks - s0.ticks),
        }
        out.update({f"cpu_us.{name}": (c1[name] - c0[name]) / ticks * 1e6 for name in pids})
        return out

    out = full_stack(
        world, realtime=False, log_dir=log_dir, body=body, placement=placement, warmup_s=warmup_s
    )
    out["bare_rtf"] = sim_step.bare_ticks_per_s(world) * 1e-3
    return out


#: The third-party mobile manipulator of the benchmarks (PyPI's example-robot-data).
TIAGO = Path(__file__).resolve().parent.parent / "examples" / "robots" / "tiago.yaml"


#: Realtime runs: seconds after the claims are installed that no window counts. Start-up (the
#: services' first ticks, the recorder's first chunk, Zenoh's first routes) misses ticks that a
#: running stack does not; its misses are reported apart (``warmup_miss_rate``).
REALTIME_WARMUP_S = 5.0


def realtime_1khz(seconds: float, log_dir: Path, placement: str = "isolated") -> dict[str, float]:
    """Realtime twil_wam at 1 kHz with every service: period error and deadline-miss rate.

    Over a window of ``seconds`` that starts :data:`REALTIME_WARMUP_S` after the claims are
    installed; the warm-up's own misses are reported apart.
    """

    def body(stack: object, bus: object) -> dict[str, float]:
        prefix = stack.prefix  # type: ignore[attr-defined]
        states = bus.subscriber(f"{prefix}/twil/joint_states", JointState, mode="queue")  # type: ignore[attr-defined]
        sw = bus.call(f"{prefix}/sim/stats", Empty(), SimStats, timeout_s=10.0)  # type: ignore[attr-defined]
        time.sleep(REALTIME_WARMUP_S)
        s0 = bus.call(f"{prefix}/sim/stats", Empty(), SimStats, timeout_s=10.0)  # type: ignore[attr-defined]
        arrivals: list[tuple[int, int]] = []
        end = time.monotonic() + seconds
        states.drain()
        while time.monotonic() < end:
            got = states.recv(0.5)
            if got is not None:
                arrivals.append((got.message.tick, time.perf_counter_ns()))
        s1 = bus.call(f"{prefix}/sim/stats", Empty(), SimStats, timeout_s=10.0)  # type: ignore[attr-defined]
        errors = [
            abs((b[1] - a[1]) / 1e3 - 1000.0)
            for a, b in zip(arrivals, arrivals[1:])
            if b[0] == a[0] + 1
        ]
        ticks = s1.ticks - s0.ticks

        def delta(a: dict[str, int], b: dict[str, int]) -> float:
            return float(sum(b.values()) - sum(a.values()))

        return {
            "ticks": float(ticks),
            "wall_s": s1.wall_s - s0.wall_s,
            "rtf": ticks / max(s1.wall_s - s0.wall_s, 1e-9) * 1e-3,
            "period_error_p50_us": pct(errors, 0.5),
            "period_error_p99_us": pct(errors, 0.99),
            "misses": float(s1.misses - s0.misses),
            "late": float(s1.late_commands - s0.late_commands),
            "fresh": delta(s0.fresh_by_controller, s1.fresh_by_controller),
            "stale": delta(s0.stale_by_controller, s1.stale_by_controller),
            "safe": delta(s0.safe_by_controller, s1.safe_by_controller),
            "trips": float(s1.watchdog_trips - s0.watchdog_trips),
            "warmup_ticks": float(s0.ticks - sw.ticks),
            "warmup_misses": float(s0.misses - sw.misses),
        }

    # the body's own warm-up is the whole of it: the first stats are taken as the claims install
    out = full_stack(
        "twil_wam", realtime=True, log_dir=log_dir, body=body, placement=placement, warmup_s=0.0
    )
    owner_ticks = max(out["fresh"] + out["stale"] + out["safe"], 1.0)
    out["miss_rate"] = out["misses"] / max(out["ticks"] * out["owners"], 1.0)
    out["warmup_miss_rate"] = out["warmup_misses"] / max(out["warmup_ticks"] * out["owners"], 1.0)
    out["stale_rate"] = out["stale"] / owner_ticks
    out["safe_rate"] = out["safe"] / owner_ticks
    return out


# ---------------------------------------------------------------------- scaling
def scaling(n_robots: int, seconds: float, log_dir: Path) -> dict[str, float]:
    """N Twil bases in one simulator service (``--copies N``), one effort player process per base over Zenoh, lockstep: wall-clock cost per tick [µs], against the same world's bare PyBullet tick (step + joint reads + N base poses, in process) measured in this run."""
    rate, stats, _ = sim_step.remote_cycle("twil", seconds, log_dir, copies=n_robots, probe=False)
    bare = sim_step.bare_ticks_per_s("twil", 2000, copies=n_robots)
    return {
        "tick_us": 1e6 / rate,
        "bare_us": 1e6 / bare,
        "misses": float(stats.misses),
        "rtf": rate * 1e-3,
    }


# ---------------------------------------------------------------------- the table
PLACEMENTS = ("isolated", "colocated")


def build(
    quick: bool, only: set[str], tmp: Path, keys: dict[str, float] | None = None
) -> list[Row]:
    """Run the benchmarks of ``only``; the table rows, and the acceptance figures in ``keys``."""
    rows: list[Row] = []
    keys = {} if keys is None else keys

    def add(what: str, figure: str, baseline: str, ratio: str) -> None:
        # "isolated | colocated" inside a cell would split the markdown row: a divides sign
        what, figure, baseline, ratio = (
            c.replace(" | ", " ∣ ") for c in (what, figure, baseline, ratio)
        )
        rows.append((what, figure, baseline, ratio))
        print(f"| {what} | {figure} | {baseline} | {ratio} |", flush=True)

    if "cycle" in only:
        rt = bus_roundtrip.measure(1000 if quick else 5000, 200 if quick else 500)
        cyc = sim_step.measure("twil", 3.0 if quick else 10.0, tmp / "cycle")
        keys["bus_ratio_p50"] = rt["ratio_p50"]
        add(
            "bus round trip typed (mobman.bus) p50 / p99",
            f"{rt['typed_p50_us']:.0f} / {rt['typed_p99_us']:.0f} µs",
            f"raw zenoh ping-pong {rt['raw_p50_us']:.0f} / {rt['raw_p99_us']:.0f} µs",
            f"{rt['ratio_p50']:.2f}× p50 (target ≤ 1.3×)",
        )
        ceiling_us = 1e6 / cyc["raw_ceiling_ticks_per_s"]
        add(
            "control cycle sim→controller→sim (lockstep twil) p50 / p99",
            f"{cyc['cycle_p50_us']:.0f} / {cyc['cycle_p99_us']:.0f} µs",
            f"raw zenoh ping-pong {rt['raw_p50_us']:.0f} µs (bare PyBullet tick {cyc['bare_step_us']:.0f} µs; "
            f"the same tick over raw zenoh-python {ceiling_us:.0f} µs = {ceiling_us / rt['raw_p50_us']:.2f}× ping-pong)",
            f"{cyc['cycle_p50_us'] / rt['raw_p50_us']:.2f}× p50 (target ≤ 1.3×)",
        )
        add(
            "lockstep real-time factor `twil`, sim + one effort player, no observer",
            f"{cyc['real_time_factor']:.2f}×",
            f"the same tick over raw zenoh-python {cyc['raw_ceiling_real_time_factor']:.2f}×",
            f"{cyc['real_time_factor'] / cyc['raw_ceiling_real_time_factor']:.2f} of the raw ceiling",
        )
    if "lockstep" in only:
        for world in ("twil", "wam"):
            r = lockstep_rtf(world, 3.0 if quick else 10.0, tmp / f"lockstep_{world}")
            add(
                f"lockstep real-time factor `{world}`, all services, isolated ({r['services']:.0f} processes, {r['owners']:.0f} owners)",
                f"{r['rtf']:.2f}×",
                f"bare PyBullet {r['bare_rtf']:.1f}×",
                f"{r['rtf'] / r['bare_rtf']:.3f} of bare; misses {r['misses']:.0f}",
            )
        both = {
            p: lockstep_rtf("twil_wam", 3.0 if quick else 10.0, tmp / f"lockstep_twil_wam_{p}", p)
            for p in PLACEMENTS
        }
        iso, colo = both["isolated"], both["colocated"]
        keys["bare_rtf_twil_wam"] = iso["bare_rtf"]
        keys["lockstep_rtf_twil_wam_all_isolated"] = iso["rtf"]
        keys["lockstep_rtf_twil_wam_all_colocated"] = colo["rtf"]
        add(
            "lockstep real-time factor `twil_wam`, all services: isolated | colocated",
            f"{iso['rtf']:.2f}× ({iso['services']:.0f} processes) | {colo['rtf']:.2f}× ({colo['services']:.0f} processes)",
            f"bare PyBullet {iso['bare_rtf']:.1f}×",
            f"colocated {colo['rtf'] / max(iso['rtf'], 1e-9):.2f}× isolated; misses {iso['misses']:.0f} | {colo['misses']:.0f} (targets ≥ 1.0 | ≥ 3.0)",
        )
        totals = {}
        for p, r in both.items():
            cpu = {
                k.split(".", 1)[1]: v for k, v in r.items() if k.startswith("cpu_us.") and v > 0.5
            }
            totals[p] = sum(cpu.values())
            keys[f"cpu_us_per_tick_twil_wam_all_{p}"] = totals[p]
            if "recorder" in cpu:  # the acceptance key is the isolated run's (the issue's baseline)
                keys["cpu_us_per_tick_recorder" + ("" if p == "isolated" else "_colocated")] = cpu[
                    "recorder"
                ]
            add(
                f"CPU per simulated 1 ms tick, `twil_wam` lockstep, all services, {p}",
                f"{totals[p]:.0f} µs: "
                + ", ".join(f"{k} {v:.0f}" for k, v in sorted(cpu.items(), key=lambda kv: -kv[1])),
                f"{os.cpu_count()} cores = {1000 * (os.cpu_count() or 1)} µs of CPU per wall-clock ms",
                f"real time needs {totals[p] / 1000:.2f} cores"
                + (" (target ≤ 1500 µs, recorder ≤ 250 µs)" if p == "isolated" else ""),
            )
    if "lockstep" in only:
        tiago = lockstep_rtf(
            str(TIAGO), 3.0 if quick else 10.0, tmp / "lockstep_tiago_colocated", "colocated"
        )
        tiago_cpu = {
            k.split(".", 1)[1]: v for k, v in tiago.items() if k.startswith("cpu_us.") and v > 0.5
        }
        keys["lockstep_rtf_tiago_all_colocated"] = tiago["rtf"]
        keys["cpu_us_per_tick_tiago_all_colocated"] = sum(tiago_cpu.values())
        keys["bare_rtf_tiago"] = tiago["bare_rtf"]
        add(
            f"lockstep real-time factor `tiago` (examples/robots/tiago.yaml), all services, colocated ({tiago['services']:.0f} processes)",
            f"{tiago['rtf']:.2f}×; {sum(tiago_cpu.values()):.0f} µs per tick: "
            + ", ".join(
                f"{k} {v:.0f}" for k, v in sorted(tiago_cpu.items(), key=lambda kv: -kv[1])
            ),
            f"bare PyBullet {tiago['bare_rtf']:.1f}×",
            f"{tiago['rtf'] / tiago['bare_rtf']:.3f} of bare; misses {tiago['misses']:.0f} (target ≥ 2.0)",
        )
    if "realtime" in only:
        seconds = 10.0 if quick else 60.0
        both = {p: realtime_1khz(seconds, tmp / f"realtime_{p}", p) for p in PLACEMENTS}
        for p, r in both.items():
            keys[f"realtime_miss_pct_twil_wam_all_{p}"] = 100.0 * r["miss_rate"]
            keys[f"realtime_warmup_miss_pct_twil_wam_all_{p}"] = 100.0 * r["warmup_miss_rate"]
            keys[f"realtime_safe_pct_twil_wam_all_{p}"] = 100.0 * r["safe_rate"]
            keys[f"realtime_stale_pct_twil_wam_all_{p}"] = 100.0 * r["stale_rate"]
        iso, colo = both["isolated"], both["colocated"]
        add(
            f"realtime 1 kHz `twil_wam`, all services, {seconds:.0f} s: period error p50 / p99, isolated | colocated",
            f"{iso['period_error_p50_us']:.0f} / {iso['period_error_p99_us']:.0f} µs | {colo['period_error_p50_us']:.0f} / {colo['period_error_p99_us']:.0f} µs",
            "period 1000 µs",
            f"RTF {iso['rtf']:.3f} | {colo['rtf']:.3f}",
        )
        add(
            "realtime 1 kHz owner-ticks without a fresh command (misses): isolated | colocated",
            f"{100 * iso['miss_rate']:.2f}% | {100 * colo['miss_rate']:.2f}%",
            f"{iso['ticks']:.0f} | {colo['ticks']:.0f} ticks × {iso['owners']:.0f} owners",
            "targets ≤ 5% | ≤ 0.5%",
        )
        add(
            f"realtime 1 kHz misses during the {REALTIME_WARMUP_S:.0f} s warm-up before the window (not in the rows above): isolated | colocated",
            f"{100 * iso['warmup_miss_rate']:.2f}% | {100 * colo['warmup_miss_rate']:.2f}%",
            f"{iso['warmup_ticks']:.0f} | {colo['warmup_ticks']:.0f} ticks",
            "start-up, reported apart",
        )
        add(
            "realtime 1 kHz owner-ticks given the held (stale) / the safe command: isolated | colocated",
            f"{100 * iso['stale_rate']:.2f}% / {100 * iso['safe_rate']:.2f}% | {100 * colo['stale_rate']:.2f}% / {100 * colo['safe_rate']:.2f}%",
            f"watchdog trips {iso['trips']:.0f} | {colo['trips']:.0f}",
            "target safe ≤ 0.5% isolated",
        )
        for world in ("twil", "twil_wam"):
            c = sim_step.realtime_misses(
                world, seconds / 2, tmp / f"realtime_{world}_players", warmup_s=REALTIME_WARMUP_S
            )
            keys[f"realtime_control_path_miss_pct_{world}"] = 100.0 * c["miss_rate"]
            add(
                f"realtime 1 kHz deadline misses, `{world}`, sim + {c['owners']:.0f} effort player(s) only, {seconds / 2:.0f} s",
                f"{c['miss_rate'] * 100:.2f}% ({c['misses']:.0f} of {c['ticks'] * c['owners']:.0f})",
                f"{c['ticks']:.0f} ticks, RTF {c['rtf']:.3f}",
                "the control path alone (target ≤ 0.5%)",
            )
    if "controllers" in only:
        costs = controllers_bench.measure(1000 if quick else 5000)
        base = costs["effort_forward"][0]
        for name, (p50, p99) in costs.items():
            add(
                f"controller update `{name}` p50 / p99",
                f"{p50:.1f} / {p99:.1f} µs",
                f"effort_forward {base:.1f} µs",
                f"{p50 / base:.1f}×",
            )
    if "switch" in only:
        for mode, r in switch_bench.measure(30 if quick else 200).items():
            add(
                f"switch latency ({mode}) p50 / p99",
                f"{r['switch_p50_ms']:.1f} / {r['switch_p99_ms']:.1f} ms",
                f"sim query {r['sim_query_p50_ms']:.2f} ms, host query {r['host_query_p50_ms']:.2f} ms",
                f"{r['switch_p50_ms'] / r['sim_query_p50_ms']:.1f}× sim query; {r['ticks_to_effect_p50']:.0f} ticks to effect",
            )
    if "recorder" in only:
        r = recorder_bench.measure(5.0 if quick else 20.0)
        add(
            "recorder throughput (twil_wam realtime, 2 players)",
            f"{r['recorded_per_s']:.0f} msgs/s, lost {r['lost']:.0f}",
            f"in-process subscriber {r['baseline_per_s']:.0f} msgs/s",
            f"{r['ratio']:.4f}",
        )
    if "scaling" in only:
        first = None
        for n in (1, 2, 4, 8):
            r = scaling(n, 2.0 if quick else 5.0, tmp / f"scaling_{n}")
            first = first or r["tick_us"]
            add(
                f"scaling: {n} Twil base(s) in one sim (`--copies {n}`) + {n} effort player(s), lockstep tick",
                f"{r['tick_us']:.0f} µs (RTF {r['rtf']:.2f}×, misses {r['misses']:.0f})",
                f"bare PyBullet {r['bare_us']:.0f} µs",
                f"{r['tick_us'] / first:.2f}× N=1; {r['tick_us'] / n:.0f} µs per robot",
            )
    return rows


#: One line per full run: when, which commit, the machine's load and bare speed, the figures.
HISTORY_FILE = ROOT / "benchmarks" / "history.jsonl"


def git_commit() -> str:
    """The checked-out commit (short), with ``+dirty`` when the tree has uncommitted changes."""
    import subprocess

    def git(*a: str) -> str:
        return subprocess.run(
            ["git", *a], cwd=ROOT, capture_output=True, text=True, check=False
        ).stdout.strip()

    commit = git("rev-parse", "--short", "HEAD") or "unknown"
    # the history file itself changes with every full run: it does not make the code dirty
    dirty = git(
        "status", "--porcelain", "--untracked-files=no", "--", ".", ":!benchmarks/history.jsonl"
    )
    return commit + ("+dirty" if dirty else "")


def append_history(keys: dict[str, float], header: dict[str, object], path: Path) -> None:
    """Append one full run's line to the history file."""
    import json

    line = {**header, "figures": {k: round(v, 4) for k, v in sorted(keys.items())}}
    with path.open("a") as f:
        f.write(json.dumps(line) + "\n")


def plot_history(path: Path, out: Path) -> Path:
    """Plot the history's figures over its runs to ``out`` (PNG); returns ``out``.

    CPU per tick is shown in bare-tick units (divided by the same run's bare PyBullet tick), so
    runs on machines of different speeds compare.
    """
    import json

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    if not runs:
        raise SystemExit(f"error: {path} holds no run (a full run of benchmarks/run.py adds one)")
    labels = [f"{r['date'][:10]}\n{r['commit']}" for r in runs]
    x = list(range(len(runs)))

    def series(key: str, per_bare: bool = False) -> list[float]:
        values = []
        for r in runs:
            f = r["figures"]
            v = f.get(key, float("nan"))
            if per_bare:
                v = v * f.get("bare_rtf_twil_wam", float("nan")) / 1000.0
            values.append(v)
        return values

    fig, axes = plt.subplots(2, 2, figsize=(12, 8), sharex=True)
    panels = [
        (
            axes[0][0],
            "lockstep real-time factor, twil_wam, all services",
            [
                ("colocated", series("lockstep_rtf_twil_wam_all_colocated")),
                ("isolated", series("lockstep_rtf_twil_wam_all_isolated")),
            ],
        ),
        (
            axes[0][1],
            "CPU per tick / bare PyBullet tick CPU (same run)",
            [
                ("colocated, all", series("cpu_us_per_tick_twil_wam_all_colocated", True)),
                ("isolated, all", series("cpu_us_per_tick_twil_wam_all_isolated", True)),
                ("recorder, colocated", series("cpu_us_per_tick_recorder_colocated", True)),
                ("recorder, isolated", series("cpu_us_per_tick_recorder", True)),
            ],
        ),
        (
            axes[1][0],
            "realtime 1 kHz misses [%]",
            [
                ("all services, isolated", series("realtime_miss_pct_twil_wam_all_isolated")),
                ("all services, colocated", series("realtime_miss_pct_twil_wam_all_colocated")),
                ("control path alone, twil_wam", series("realtime_control_path_miss_pct_twil_wam")),
            ],
        ),
        (
            axes[1][1],
            "bare PyBullet tick, twil_wam [× real time] (the machine)",
            [("bare", series("bare_rtf_twil_wam"))],
        ),
    ]
    for ax, title, lines in panels:
        for name, values in lines:
            ax.plot(x, values, marker="o", label=name)
        ax.set_title(title, fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    for ax in axes[1]:
        ax.set_xticks(x, labels, fontsize=7, rotation=45, ha="right")
    fig.suptitle(f"mobman benchmark history ({path.name}, {len(runs)} runs)")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def main() -> None:
    if "--gate" in sys.argv[1:]:
        import gate

        sys.exit(gate.main([a for a in sys.argv[1:] if a != "--gate"]))
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--gate",
        action="store_true",
        help="Run the CPU regression gate instead (benchmarks/gate.py; its options follow).",
    )
    parser.add_argument(
        "--history",
        type=Path,
        default=HISTORY_FILE,
        help="A full run (no --quick, no --only) appends its line here.",
    )
    parser.add_argument(
        "--no-history", action="store_true", help="Do not append this run to the history."
    )
    parser.add_argument(
        "--plot-history",
        nargs="?",
        const=ROOT / "out" / "benchmarks_history.png",
        type=Path,
        default=None,
        metavar="PNG",
        help="Plot the history (default out/benchmarks_history.png) and exit.",
    )
    parser.add_argument(
        "--quick", action="store_true", help="Shorter runs (realtime 10 s instead of 60 s)."
    )
    parser.add_argument(
        "--out", type=Path, default=ROOT / "out" / "benchmarks.md", help="Markdown table file."
    )
    parser.add_argument(
        "--only", default="cycle,lockstep,realtime,controllers,switch,recorder,scaling"
    )
    parser.add_argument(
        "--json",
        type=Path,
        default=None,
        help="Also write the acceptance figures (numbers, no units) here.",
    )
    args = parser.parse_args()
    if args.plot_history is not None:
        print(f"written to {plot_history(args.history, args.plot_history)}")
        return
    default_only = parser.get_default("only")
    only = set(args.only.split(","))
    load_before = os.getloadavg()
    started = time.monotonic()
    print(
        "| benchmark | figure | baseline (same run) | ratio / target |\n|---|---|---|---|",
        flush=True,
    )
    with tempfile.TemporaryDirectory(prefix="mobman_bench_") as tmp:
        keys: dict[str, float] = {}
        rows = build(args.quick, only, Path(tmp), keys)
    load_after = os.getloadavg()
    header = (
        f"mobman benchmarks ({'--quick' if args.quick else 'full'}), {time.strftime('%Y-%m-%d %H:%M')}, "
        f"{os.cpu_count()} cores, load average before {load_before[0]:.2f} / after {load_after[0]:.2f} (1 min), "
        f"{time.monotonic() - started:.0f} s"
    )
    lines = [
        header,
        "",
        "| benchmark | figure | baseline (same run) | ratio / target |",
        "|---|---|---|---|",
    ]
    lines += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n")
    print(header)
    print(f"written to {args.out}")
    if args.json is not None:
        import json

        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(dict(sorted(keys.items())), indent=2) + "\n")
        for key, value in sorted(keys.items()):
            print(f"{key} = {value:.4g}")
        print(f"written to {args.json}")
    if not args.quick and args.only == default_only and not args.no_history:
        append_history(
            keys,
            {
                "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                "commit": git_commit(),
                "cores": os.cpu_count(),
                "load_before": round(load_before[0], 2),
                "load_after": round(load_after[0], 2),
                "duration_s": round(time.monotonic() - started),
            },
            args.history,
        )
        print(f"appended to {args.history}")


if __name__ == "__main__":
    main()
