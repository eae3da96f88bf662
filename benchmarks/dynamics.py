#!/usr/bin/env python3
"""Per-call cost of the WAM computed-torque ingredients: Pinocchio vs the thesis's Lagrange–Euler model.

Usage:
    python benchmarks/dynamics.py [--calls N] [--repeats R]

Prints the median over R repeats of the mean time per call (µs) of M(q), h(q, q̇), g(q) and a full
computed-torque step τ = M(q)(q̈r + Kd ė + Kp e) + h + g (eq. 257) for each implementation, and the
ratio Lagrange–Euler / Pinocchio. Pinocchio's step is shown two ways: crba + nonLinearEffects + a
matrix product (the same ingredients), and a single rnea(q, q̇, v) (same τ, what a controller should
call). The term-by-term (literal) Lagrange–Euler sums are timed once for scale.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import timeit
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from mobman.models import wam
from mobman.models.wam_pinocchio import WamPinocchioModel


def per_call_us(function: Callable[[], object], calls: int, repeats: int) -> float:
    """Median over ``repeats`` of the mean wall time per call [µs]."""
    function()  # warm-up
    return statistics.median(timeit.repeat(function, number=calls, repeat=repeats)) / calls * 1e6


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print a table."""
    parser = argparse.ArgumentParser(description="WAM dynamics: Pinocchio vs Lagrange–Euler")
    parser.add_argument("--calls", type=int, default=2000, help="calls per repeat")
    parser.add_argument("--repeats", type=int, default=7, help="repeats (the median is reported)")
    args = parser.parse_args(argv)

    rng = np.random.default_rng(1234)
    q = rng.uniform(wam.POSITION_LOWER_RAD, wam.POSITION_UPPER_RAD)
    qd = rng.uniform(-wam.VELOCITY_LIMITS_RAD_S, wam.VELOCITY_LIMITS_RAD_S)
    q_ref = q + 0.05
    qd_ref = np.zeros(7)
    qdd_ref = np.zeros(7)
    kp = 25.0 * np.ones(7)  # ufrgs_wam gains (diagonal)
    kd = 10.0 * np.ones(7)
    model = WamPinocchioModel()

    def command_acceleration() -> np.ndarray:
        return qdd_ref + kd * (qd_ref - qd) + kp * (q_ref - q)

    def pin_step_ingredients() -> np.ndarray:
        return model.mass_matrix(q) @ command_acceleration() + model.nonlinear_effects(q, qd)

    def pin_step_rnea() -> np.ndarray:
        return model.rnea(q, qd, command_acceleration())

    def le_step() -> np.ndarray:
        d_matrix, h, c = wam.lagrange_euler_dynamics(q, qd)
        return d_matrix @ command_acceleration() + h + c

    np.testing.assert_allclose(pin_step_ingredients(), le_step(), atol=1e-8)
    np.testing.assert_allclose(pin_step_rnea(), le_step(), atol=1e-8)

    rows = [
        ("M(q)", lambda: model.mass_matrix(q), lambda: wam.lagrange_euler_mass_matrix(q)),
        (
            "h(q, qd)",
            lambda: model.coriolis_centrifugal(q, qd),
            lambda: wam.lagrange_euler_velocity_terms(q, qd),
        ),
        ("h + g (nle)", lambda: model.nonlinear_effects(q, qd), None),
        ("g(q)", lambda: model.gravity(q), lambda: wam.lagrange_euler_gravity(q)),
        ("D, h, c together", None, lambda: wam.lagrange_euler_dynamics(q, qd)),
        ("computed-torque step", pin_step_ingredients, le_step),
        ("computed-torque step (rnea)", pin_step_rnea, None),
    ]
    print(f"WAM 7-DOF dynamics, per call [µs], median of {args.repeats} x {args.calls} calls")
    print(f"{'quantity':<30}{'Pinocchio':>12}{'Lagrange-Euler':>16}{'LE / Pin':>10}")
    for name, pin_call, le_call in rows:
        pin_us = per_call_us(pin_call, args.calls, args.repeats) if pin_call else None
        le_us = per_call_us(le_call, args.calls, args.repeats) if le_call else None
        ratio = f"{le_us / pin_us:10.1f}" if pin_us and le_us else f"{'':>10}"
        pin_text = f"{pin_us:12.2f}" if pin_us is not None else f"{'-':>12}"
        le_text = f"{le_us:16.2f}" if le_us is not None else f"{'-':>16}"
        print(f"{name:<30}{pin_text}{le_text}{ratio}")
    literal_us = per_call_us(lambda: wam.lagrange_euler_dynamics_literal(q, qd), 3, 3)
    print(f"{'LE literal sums (181)-(189)':<30}{'-':>12}{literal_us:16.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
