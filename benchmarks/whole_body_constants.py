#!/usr/bin/env python3
"""Cost and range of the base constants K5…K8(q_arm) of mobman.models.whole_body_dynamics.

Usage:
    python benchmarks/whole_body_constants.py [--calls N] [--repeats R] [--samples S]

Prints the median and the best of R repeats of the mean time per call (µs) of ``base_constants(q_arm)`` (one
CRBA), of the full H, f (``dynamics``) and of a forward-dynamics step, then the range of K5…K8 and of
the inertia coupling H_vω over S arm configurations drawn uniformly within the joint limits (seeded),
with the values at the zero and ``initial`` poses the controllers use today.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import timeit
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from mobman.models import wam
from mobman.models.twil import ARM_INITIAL_Q
from mobman.models.whole_body_dynamics import WholeBodyModel

FIELDS = ("K5", "K6", "K7", "K8", "inertia_coupling_kgm")


def main(argv: list[str] | None = None) -> int:
    """Run the timing and the workspace sweep; print both."""
    parser = argparse.ArgumentParser(description="K5..K8(q_arm): time per call and range")
    parser.add_argument("--calls", type=int, default=2000, help="calls per repeat")
    parser.add_argument("--repeats", type=int, default=7, help="repeats (the median is reported)")
    parser.add_argument(
        "--samples", type=int, default=20000, help="arm configurations for the range"
    )
    args = parser.parse_args(argv)

    model = WholeBodyModel()
    rng = np.random.default_rng(18)
    q_arm = rng.uniform(wam.POSITION_LOWER_RAD, wam.POSITION_UPPER_RAD)
    q = model.configuration((0.3, -0.2, 0.5), q_arm)
    u = rng.uniform(-1, 1, 9)
    tau = rng.uniform(-3, 3, 9)
    rows = [
        ("base_constants(q_arm)", lambda: model.base_constants(q_arm)),
        ("dynamics(q, u): H, f, G", lambda: model.dynamics(q, u)),
        ("acceleration(q, u, tau)", lambda: model.acceleration(q, u, tau)),
    ]
    print(
        f"per call [µs] over {args.repeats} x {args.calls} calls: median and best repeat (a loaded machine)"
    )
    for name, function in rows:
        function()
        times = timeit.repeat(function, number=args.calls, repeat=args.repeats)
        median, best = statistics.median(times) / args.calls, min(times) / args.calls
        print(f"  {name:<28}{median * 1e6:8.1f}{best * 1e6:8.1f}")

    samples = rng.uniform(wam.POSITION_LOWER_RAD, wam.POSITION_UPPER_RAD, size=(args.samples, 7))
    values = np.array([[getattr(model.base_constants(s), f) for f in FIELDS] for s in samples])
    at = {"zero": model.base_constants(np.zeros(7)), "initial": model.base_constants(ARM_INITIAL_Q)}
    print(f"\nover {args.samples} arm configurations within the joint limits")
    print(f"  {'':<22}{'min':>11}{'max':>11}{'zero pose':>11}{'initial':>11}{'|max/min|':>10}")
    for k, name in enumerate(FIELDS):
        lo, hi = values[:, k].min(), values[:, k].max()
        ratio = (
            f"{max(abs(lo), abs(hi)) / min(abs(lo), abs(hi)):9.2f}"
            if lo * hi > 0
            else f"{'sign±':>9}"
        )
        print(
            f"  {name:<22}{lo:11.4f}{hi:11.4f}{getattr(at['zero'], name):11.4f}{getattr(at['initial'], name):11.4f}{ratio}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
