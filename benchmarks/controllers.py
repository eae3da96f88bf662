"""Update cost of each controller type (p50 / p99 in µs), computed torque with Pinocchio vs the thesis's Lagrange–Euler model, and the torque check of the default trajectory limits.

Run: python benchmarks/controllers.py [--n 5000]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from mobman.control import JointStateView, create_controller
from mobman.models.twil import WHEEL_JOINTS
from mobman.msgs.types import (
    BaseAcceleration,
    BaseGoal,
    CartesianTarget,
    EffortReference,
    JointTarget,
)

TWIL = WHEEL_JOINTS


def _time(controller, states, references, n: int) -> tuple[float, float]:
    samples = np.empty(n)
    dt = 1e-3
    for k in range(n):
        s = states[k % len(states)]
        ref = references[k] if k < len(references) else None
        t0 = time.perf_counter_ns()
        res = controller.update(k, k * dt, dt, s, ref)
        samples[k] = time.perf_counter_ns() - t0
        if not res.ok:
            raise RuntimeError(f"{controller.name}: {res.error}")
    return float(np.percentile(samples, 50)) / 1e3, float(np.percentile(samples, 99)) / 1e3


def measure(n: int = 5000, verbose: bool = False) -> dict[str, tuple[float, float]]:
    """Update cost p50/p99 [µs] per controller case, keyed ``type`` or ``type[model]``."""
    rng = np.random.default_rng(1234)
    twil_states = [
        JointStateView(TWIL, rng.uniform(-1, 1, 2), rng.uniform(-5, 5, 2), np.zeros(2))
        for _ in range(64)
    ]
    from mobman.models.wam import INITIAL

    wam_states = []
    for _ in range(64):
        q = INITIAL + rng.uniform(-0.05, 0.05, 7)
        wam_states.append(
            JointStateView(
                tuple(f"wam_joint_{i}" for i in range(1, 8)),
                q,
                rng.uniform(-0.2, 0.2, 7),
                np.zeros(7),
            )
        )
    cases = [
        (
            "effort_forward",
            {"joints": TWIL},
            twil_states,
            [EffortReference(names=TWIL, effort=(1.0, 1.0))],
        ),
        (
            "linearizing",
            {},
            twil_states,
            [BaseAcceleration(v_dot_m_s2=0.075, omega_dot_rad_s2=0.0)],
        ),
        (
            "nonsmooth_backstepping",
            {},
            twil_states,
            [BaseGoal(x_m=1.0, y_m=1.0, theta_rad=math.pi / 2)],
        ),
        ("gravity_hold", {"model": "pinocchio"}, wam_states, []),
        (
            "computed_torque",
            {"model": "pinocchio"},
            wam_states,
            [JointTarget(position=tuple(INITIAL))],
        ),
        (
            "computed_torque",
            {"model": "lagrange_euler"},
            wam_states,
            [JointTarget(position=tuple(INITIAL))],
        ),
        (
            "joint_trajectory",
            {"model": "pinocchio"},
            wam_states,
            [JointTarget(position=tuple(INITIAL + 0.3))],
        ),
    ]
    from mobman.models.wam import forward_kinematics

    pose = forward_kinematics(INITIAL + 0.1)
    from scipy.spatial.transform import Rotation

    quat = tuple(Rotation.from_matrix(pose[:3, :3]).as_quat())
    cases.append(
        (
            "cartesian_goal",
            {"model": "pinocchio"},
            wam_states,
            [CartesianTarget(position_m=tuple(pose[:3, 3]), quaternion_xyzw=quat)],
        )
    )

    if verbose:
        print(f"controller update cost over {n} updates (µs)")
        print(f"{'type':24s} {'params':28s} {'p50':>8s} {'p99':>8s}")
    results: dict[str, tuple[float, float]] = {}
    for type_name, params, states, refs in cases:
        c = create_controller(type_name, type_name)
        c.configure(params)
        c.activate(states[0])
        _time(c, states, [], 200)  # warm-up
        p50, p99 = _time(c, states, refs, n)
        model = params.get("model")
        results[f"{type_name}[{model}]" if model else type_name] = (p50, p99)
        if verbose:
            print(f"{type_name:24s} {str(params)[:28]:28s} {p50:8.1f} {p99:8.1f}")
    return results


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--n", type=int, default=5000)
    n = parser.parse_args().n
    rng = np.random.default_rng(1234)
    results = measure(n, verbose=True)
    pin50 = results["computed_torque[pinocchio]"][0]
    le50 = results["computed_torque[lagrange_euler]"][0]
    print(f"computed_torque p50: Lagrange–Euler / Pinocchio = {le50 / pin50:.1f}x")
    from scipy.spatial.transform import Rotation

    from mobman.models.wam import INITIAL, forward_kinematics

    wam_states = [
        JointStateView(
            tuple(f"wam_joint_{i}" for i in range(1, 8)),
            INITIAL + rng.uniform(-0.05, 0.05, 7),
            rng.uniform(-0.2, 0.2, 7),
            np.zeros(7),
        )
    ]
    pose = forward_kinematics(INITIAL + 0.1)
    cartesian = CartesianTarget(
        position_m=tuple(pose[:3, 3]),
        quaternion_xyzw=tuple(Rotation.from_matrix(pose[:3, :3]).as_quat()),
    )

    # first reference (trajectory planning / IK) cost, measured separately
    for type_name, ref in (
        ("joint_trajectory", JointTarget(position=tuple(INITIAL + 0.3))),
        ("cartesian_goal", cartesian),
    ):
        c = create_controller(type_name, type_name)
        c.configure({})
        c.activate(wam_states[0])
        costs = []
        for k in range(200):
            t0 = time.perf_counter_ns()
            c.update(k, k * 1e-3, 1e-3, wam_states[0], ref)
            costs.append(time.perf_counter_ns() - t0)
        print(
            f"{type_name} update with a new reference (plan{' + IK' if type_name == 'cartesian_goal' else ''}): p50 {np.percentile(costs, 50) / 1e3:.1f} µs"
        )

    # trajectory torque check: home -> initial with the default limits
    from mobman.control.joint_trajectory import (
        WAM_ACCELERATION_LIMITS_RAD_S2,
        WAM_JERK_LIMITS_RAD_S3,
        WAM_VELOCITY_LIMITS_RAD_S,
        plan_trajectory,
    )
    from mobman.models.wam import EFFORT_LIMITS_NM, HOME
    from mobman.models.wam_pinocchio import WamPinocchioModel

    model = WamPinocchioModel()
    z = np.zeros(7)
    for a, b, label in ((HOME, INITIAL, "home->initial"), (INITIAL, HOME, "initial->home")):
        traj = plan_trajectory(
            a,
            z,
            z,
            b,
            z,
            z,
            np.array(WAM_VELOCITY_LIMITS_RAD_S),
            np.array(WAM_ACCELERATION_LIMITS_RAD_S2),
            np.array(WAM_JERK_LIMITS_RAD_S3),
        )
        worst = np.zeros(7)
        for t in np.linspace(0.0, traj.duration, 1000):
            p, v, acc = traj.at_time(t)
            worst = np.maximum(worst, np.abs(model.rnea(np.array(p), np.array(v), np.array(acc))))
        print(
            f"{label}: {traj.duration:.2f} s, peak |tau| / limit per joint = {np.round(worst / EFFORT_LIMITS_NM, 3).tolist()}"
        )


if __name__ == "__main__":
    main()
