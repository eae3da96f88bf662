"""The CPU regression gate: the stack's CPU per simulated tick against the bare PyBullet tick's.

    python benchmarks/run.py --gate [--trials 3] [--seconds 8] [--json out/gate.json]
    python benchmarks/gate.py [same options]

What it measures, in one run on one machine:

* the **bare tick**: the CPU time [µs] of one :func:`sim_step.physics_tick` of ``twil_wam`` in
  this process (PyBullet's step, every joint read, the base's pose), the fastest of five
  repeats of :data:`BARE_TICKS` ticks;
* the **stack**: ``twil_wam`` in lockstep with every service of ``docker-compose.yml`` running
  (recorder on), colocated and isolated, the CPU time of every service's process per simulated
  tick over a window that starts :data:`WARMUP_S` after the stack is up.

Each figure is divided by the bare tick's CPU of the same trial, so the ratio does not depend on
how fast the machine is, and CPU time, not wall time, is measured. Every trial runs on one CPU
at raised priority (:func:`pin`): what a tick costs in CPU depends on how many cores its
processes share, and pinned the figure stays what it is whatever else the machine does. The gate
takes each figure's least CPU per tick over ``--trials`` trials, divided by the least bare tick
(other work on the machine only adds CPU to a trial: under a test suite's load a trial now and
then measured 25 % more, never less) and fails (exit 1) when that exceeds its stored
reference (:data:`REFERENCE_FILE`, per processor model) by more than the reference's margin.

The reference changes only in a commit that says why (``--write-reference`` prints the new
figures and writes them; the margin and the reason are the committer's).
"""

from __future__ import annotations

import argparse
import inspect
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import sim_step  # noqa: E402  (benchmarks/ on sys.path above)

#: The stored reference of each ratio, its margin and why it is what it is.
REFERENCE_FILE = ROOT / "benchmarks" / "gate_reference.json"
#: Ticks of one bare-tick repeat.
BARE_TICKS = 4000
#: Seconds between the stack being up and the start of a window (start-up is not measured).
WARMUP_S = 2.0
#: The gated figures: name → (placement, what is summed: "all" services or one service's name).
FIGURES: dict[str, tuple[str, str]] = {
    "stack_colocated": ("colocated", "all"),
    "recorder_colocated": ("colocated", "recorder"),
    "stack_isolated": ("isolated", "all"),
    "recorder_isolated": ("isolated", "recorder"),
}


def bare_tick_cpu_us(world: str = "twil_wam", ticks: int = BARE_TICKS, repeats: int = 5) -> float:
    """CPU time [µs] of one bare PyBullet tick of ``world`` in this process (fastest repeat)."""
    from services.sim.world import World

    w = World(world)
    zeros = [0.0] * len(w.actuated_names)
    try:
        for _ in range(300):  # warm-up
            sim_step.physics_tick(w, zeros)
        best = float("inf")
        for _ in range(repeats):
            t0 = time.process_time()
            for _ in range(ticks):
                sim_step.physics_tick(w, zeros)
            best = min(best, (time.process_time() - t0) / ticks * 1e6)
        return best
    finally:
        w.close()


def stack_cpu_us(placement: str, seconds: float, log_dir: Path) -> dict[str, float]:
    """CPU time [µs] per simulated tick of each service of the lockstep ``twil_wam`` stack."""
    import run  # benchmarks/run.py: the stack as local processes

    if "warmup_s" in inspect.signature(run.lockstep_rtf).parameters:
        r = run.lockstep_rtf("twil_wam", seconds, log_dir, placement, warmup_s=WARMUP_S)
    else:  # an older tree's run.py (bisecting with this gate): its own 1 s warm-up
        r = run.lockstep_rtf("twil_wam", seconds, log_dir, placement)
    out = {k.split(".", 1)[1]: v for k, v in r.items() if k.startswith("cpu_us.")}
    out["all"] = sum(out.values())
    out["rtf"] = r["rtf"]
    return out


def measure(
    trials: int,
    seconds: float,
    progress: bool = True,
    placements: tuple[str, ...] = ("colocated", "isolated"),
) -> dict[str, object]:
    """Run ``trials`` trials; per figure its ratio in each trial, the minimum and the median."""
    per_trial: list[dict[str, float]] = []
    with tempfile.TemporaryDirectory(prefix="mobman_gate_") as tmp:
        for trial in range(trials):
            bare = bare_tick_cpu_us()
            stacks = {p: stack_cpu_us(p, seconds, Path(tmp) / f"{trial}_{p}") for p in placements}
            row: dict[str, float] = {"bare_tick_cpu_us": bare}
            for name, (placement, part) in FIGURES.items():
                if placement in stacks:
                    row[name] = stacks[placement].get(part, 0.0) / bare
                    row[f"{name}_cpu_us"] = stacks[placement].get(part, 0.0)
            for placement, stack in stacks.items():
                row[f"rtf_{placement}"] = stack["rtf"]
            per_trial.append(row)
            if progress:
                print(
                    f"trial {trial + 1}/{trials}: bare tick {bare:.1f} µs CPU; "
                    + ", ".join(
                        f"{n} {row[n]:.2f} ({row[n + '_cpu_us']:.0f} µs)"
                        for n in FIGURES
                        if n in row
                    ),
                    flush=True,
                )
    # other work on the machine only ever adds CPU to a trial: each figure is the least CPU per
    # tick of its trials over the least bare tick of the run (not the least of the per-trial
    # ratios, which a disturbed bare tick would lower)
    best = {k: min(r[k] for r in per_trial) for k in per_trial[0]}
    for name in FIGURES:
        if f"{name}_cpu_us" in best:
            best[name] = best[f"{name}_cpu_us"] / best["bare_tick_cpu_us"]
    medians = {k: statistics.median(r[k] for r in per_trial) for k in per_trial[0]}
    return {"trials": per_trial, "min": best, "median": medians}


def pin(cpu: int) -> str:
    """Run this process and every process it starts on ``cpu`` alone, at raised priority.

    What a tick costs in CPU depends on how many cores its processes share: the stack spread over
    two idle cores wakes its processes on the other core, on one core it switches between them
    (measured here: colocated stack 230 µs per tick on two idle cores, 315 µs pinned to one; with a
    busy loop on one of the two cores, 305 µs unpinned and 310 µs pinned). On one core, ahead of
    the machine's other work (nice -15 when root), the figure stays what it is on a quiet machine.
    Returns how the trials run, for the report.
    """
    if cpu < 0 or not hasattr(os, "sched_setaffinity"):
        return "not pinned"
    try:
        os.sched_setaffinity(0, {cpu})
    except OSError as exc:  # a CPU this process may not use (a container's cpuset)
        return f"not pinned (CPU {cpu}: {exc.strerror})"
    try:
        os.nice(-15 - os.nice(0))
        priority = "nice -15"
    except PermissionError:
        priority = f"nice {os.nice(0)}"
    return f"pinned to CPU {cpu}, {priority}"


def cpu_model() -> str:
    """The processor's model name (``/proc/cpuinfo``), or ``unknown``."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


def load_reference(path: Path = REFERENCE_FILE) -> dict[str, object]:
    """The stored reference.

    ``{"margins": {figure: m}, "machines": {cpu model: {"ratios": {figure: ratio}, "why": ...}}}``:
    a figure fails above ``ratio * (1 + m)``. The
    ratios depend a little on the processor (its caches, its system calls), so each model has
    its own, measured on a quiet machine of it.
    """
    return json.loads(path.read_text())


def verdict(
    figures: dict[str, float], reference: dict[str, object], model: str
) -> list[tuple[str, float, float, float, bool]]:
    """Per gated figure of ``model``'s reference: (name, measured, reference, limit, passed).

    Empty when the reference has no figures for ``model``.
    """
    margins: dict[str, float] = reference["margins"]  # type: ignore[assignment]
    machines: dict[str, dict[str, object]] = reference["machines"]  # type: ignore[assignment]
    ratios: dict[str, float] = machines.get(model, {}).get("ratios", {})  # type: ignore[assignment]
    rows = []
    for name in FIGURES:
        if name not in ratios or name not in figures:
            continue
        limit = ratios[name] * (1.0 + float(margins[name]))
        rows.append((name, figures[name], ratios[name], limit, figures[name] <= limit))
    return rows


def main(argv: list[str] | None = None) -> int:
    """Run the gate; 0 when every figure is within its limit, 1 otherwise."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=3, help="Trials (the least is gated).")
    parser.add_argument("--seconds", type=float, default=8.0, help="Window of each trial [s].")
    parser.add_argument("--reference", type=Path, default=REFERENCE_FILE)
    parser.add_argument("--json", type=Path, default=None, help="Write the result here.")
    parser.add_argument(
        "--write-reference",
        action="store_true",
        help="Store these figures as this processor's reference (say why in it and the commit).",
    )
    parser.add_argument(
        "--cpu",
        type=int,
        default=max(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else -1,
        help="The one CPU that the trials run on (default the last this process may use); "
        "-1: no pinning.",
    )
    parser.add_argument(
        "--placements",
        default="colocated,isolated",
        help="Which placements to measure (bisecting: colocated alone halves a run).",
    )
    args = parser.parse_args(argv)
    placements = tuple(p for p in args.placements.split(",") if p)
    pinned = pin(args.cpu)
    load = os.getloadavg()[0]
    started = time.monotonic()
    result = measure(args.trials, args.seconds, placements=placements)
    best: dict[str, float] = result["min"]  # type: ignore[assignment]
    reference = load_reference(args.reference)
    model = cpu_model()
    rows = verdict(best, reference, model)
    print(
        f"\ngate: the least of {args.trials} trials ({pinned}), {time.monotonic() - started:.0f} s, "
        f"load average before {load:.2f}; {model}, bare tick {best['bare_tick_cpu_us']:.1f} µs "
        f"CPU"
    )
    print("| figure (CPU per tick / bare tick CPU) | measured | reference | limit | |")
    print("|---|---|---|---|---|")
    for name, measured, ref, limit, ok in rows:
        print(f"| {name} | {measured:.2f} | {ref:.2f} | {limit:.2f} | {'pass' if ok else 'FAIL'} |")
    failed = [r[0] for r in rows if not r[4]]
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(
            json.dumps({**result, "failed": failed, "load_before": load}, indent=2) + "\n"
        )
    if args.write_reference:
        machines: dict[str, dict[str, object]] = reference["machines"]  # type: ignore[assignment]
        machines[model] = {
            "ratios": {n: round(best[n], 3) for n in FIGURES if n in best},
            "why": "(say why here and in the commit)",
        }
        args.reference.write_text(json.dumps(reference, indent=2) + "\n")
        print(f"reference for {model} written to {args.reference}: say why in it and the commit")
        return 0
    if not rows:
        print(
            f"gate: no reference for this processor ({model}) in {args.reference}: nothing "
            "gated. Measure one on a quiet machine of it (--trials 5 --write-reference) and "
            "commit it with the reason."
        )
        return 0
    if failed:
        print(
            f"gate FAILED: {', '.join(failed)} above the reference by more than the margin. "
            "Profile the tick (README, Benchmarks) and fix the cost; change the reference only "
            "in a commit that says why.",
            file=sys.stderr,
        )
        return 1
    print("gate passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
