"""TwilIdentifier on synthetic data from the Twil K-model: convergence, guards, convergence flag."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from mobman.ident.estimator import TwilIdentifier, run_offline
from mobman.ident.regressors import sample_from_states
from tests.ident_synthetic import exciting_torques, simulate, twil_model


def _identifier() -> TwilIdentifier:
    return TwilIdentifier.from_parameters(twil_model())


def test_rls_converges_to_the_model_parameters_with_noise() -> None:
    """On K-model data with seeded wheel-speed noise, K5...K8 are recovered within 1 % and 4 sigma."""
    p = twil_model()
    rng = np.random.default_rng(1234)
    states = simulate(p, exciting_torques(20000, rng), rng, noise_rad_s=1e-3)
    ident = _identifier()
    run_offline(ident, states)
    true = np.array([p.K5, p.K6, p.K7, p.K8])
    assert np.all(np.abs(ident.values - true) < 0.01 * np.abs(true))
    assert np.all(np.abs(ident.values - true) < 4 * ident.std)
    assert ident.converged


def test_noise_free_data_gives_the_parameters_to_integration_accuracy() -> None:
    """Without noise the midpoint regressor recovers the model to 1e-5 relative (O(T^2) differencing)."""
    p = twil_model()
    rng = np.random.default_rng(1234)
    ident = _identifier()
    run_offline(ident, simulate(p, exciting_torques(5000, rng), rng))
    true = np.array([p.K5, p.K6, p.K7, p.K8])
    assert np.all(np.abs(ident.values - true) < 1e-5 * np.abs(true))


def test_midpoint_regressor_is_second_order_start_is_first() -> None:
    """For a known quadratic model, the midpoint sample's residual shrinks like T^2, the thesis's (start) like T."""
    p = twil_model()
    u0 = np.array([0.5, 2.0])
    tau = np.array([0.3, -0.2])

    def residual(period: float, at: str) -> float:
        n = 200
        u = u0.copy()
        h = period / n
        for _ in range(n):  # RK4 of the exact model
            k1 = p.acceleration(u, tau)
            k2 = p.acceleration(u + 0.5 * h * k1, tau)
            k3 = p.acceleration(u + 0.5 * h * k2, tau)
            k4 = p.acceleration(u + h * k3, tau)
            u = u + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        s = sample_from_states(tuple(u0), tuple(u), tau[0], tau[1], period, at)  # type: ignore[arg-type]
        return abs(s.y1 - s.phi1 @ [p.K5, p.K7]) + abs(s.y2 - s.phi2 @ [p.K6, p.K8])

    mid = residual(0.02, "midpoint") / residual(0.01, "midpoint")
    start = residual(0.02, "start") / residual(0.01, "start")
    assert 3.5 < mid < 4.5 and 1.8 < start < 2.2


def _trained() -> tuple[TwilIdentifier, list]:
    p = twil_model()
    rng = np.random.default_rng(1234)
    states = simulate(p, exciting_torques(3000, rng), rng, noise_rad_s=1e-3)
    ident = _identifier()
    run_offline(ident, states[:2000])
    ident.estimate()  # clear flags
    return ident, states[2000:]


def _frozen(ident: TwilIdentifier) -> tuple:
    return (ident.values.copy(), ident.p_diagonal.copy(), ident.samples)


def test_nan_sample_leaves_the_estimate_unchanged_and_is_flagged() -> None:
    """A state with a NaN wheel velocity or effort updates nothing and raises the 'nan' flag."""
    ident, rest = _trained()
    before = _frozen(ident)
    for field, slot in (("velocity", 1), ("effort", 2)):
        bad_values = list(getattr(rest[0], field))
        bad_values[slot] = math.nan
        flags = ident.update(dataclasses.replace(rest[0], **{field: tuple(bad_values)}))
        assert flags == ("nan",)
    after = _frozen(ident)
    assert (
        np.array_equal(before[0], after[0])
        and np.array_equal(before[1], after[1])
        and before[2] == after[2]
    )
    est = ident.estimate()
    assert "nan" in est["flags"] and ident.counts["nan"] == 2 and est["rejected"] == 2


def test_repeated_and_stale_ticks_leave_the_estimate_unchanged() -> None:
    """A re-sent state (same tick) is 'duplicate', an older one 'stale'; neither updates the estimate."""
    ident, rest = _trained()
    ident.update(rest[0])
    ident.update(rest[1])
    before = _frozen(ident)
    assert ident.update(rest[1]) == ("duplicate",)
    assert ident.update(rest[0]) == ("stale",)
    after = _frozen(ident)
    assert np.array_equal(before[0], after[0]) and np.array_equal(before[1], after[1])
    assert set(ident.estimate()["flags"]) == {"duplicate", "stale"}
    # the chain continues normally after them
    assert ident.update(rest[2]) == () and ident.samples == before[2] + 1


def test_tick_gap_restarts_the_chain_without_updating() -> None:
    """A missing tick gives no sample (the torque over the gap is unknown): flagged 'gap'."""
    ident, rest = _trained()
    ident.update(rest[0])
    before = _frozen(ident)
    assert ident.update(rest[5]) == ("gap",)
    assert np.array_equal(before[0], ident.values) and ident.samples == before[2]
    assert ident.update(rest[6]) == ()


def test_zero_excitation_does_not_update() -> None:
    """At rest with zero torque both regressors vanish: no update, both 'unexciting' flags."""
    ident, rest = _trained()
    names = rest[0].names
    before = _frozen(ident)
    for k in range(3):
        s = dataclasses.replace(
            rest[0],
            tick=10_000 + k,
            stamp_ns=(10_000 + k) * 1_000_000,
            velocity=(0.0, 0.0, 0.0),
            effort=(0.0, 0.0, 0.0),
            names=names,
        )
        ident.update(s)
    assert np.array_equal(before[0], ident.values) and np.array_equal(before[1], ident.p_diagonal)
    assert {"unexciting_linear", "unexciting_angular"} <= set(ident.estimate()["flags"])
    assert ident.counts["unexciting_linear"] == 2 and ident.rejected >= 2


def test_missing_wheel_joint_is_malformed_not_fatal() -> None:
    """A state without the wheel joints is counted 'malformed' and ignored."""
    ident, rest = _trained()
    before = _frozen(ident)
    bad = dataclasses.replace(rest[0], names=("a", "b", "c"))
    assert ident.update(bad) == ("malformed",)
    assert ident.update(object()) == ("malformed",)  # type: ignore[arg-type]
    assert np.array_equal(before[0], ident.values)


def test_not_converged_on_short_or_unexciting_data() -> None:
    """The convergence test stays false with too little data."""
    p = twil_model()
    rng = np.random.default_rng(1234)
    ident = _identifier()
    run_offline(ident, simulate(p, exciting_torques(500, rng), rng, noise_rad_s=1e-3))
    assert not ident.converged and not ident.estimate()["converged"]


def test_estimate_has_the_parameter_estimate_fields() -> None:
    """estimate() builds a valid mobman.msgs.ParameterEstimate."""
    from mobman.msgs import ParameterEstimate

    ident, _ = _trained()
    msg = ParameterEstimate(robot="twil", **ident.estimate())
    assert (
        msg.names == ("K5", "K6", "K7", "K8")
        and msg.samples == ident.samples
        and all(c > 0 for c in msg.covariance)
    )


def test_tick_pairing_gives_a_state_up_only_once_the_other_stream_passed_its_tick() -> None:
    """TickPairing pairs by tick in order, keeps waiting while the other stream may still bring the tick, and gives it up (None) once a later tick came."""
    from mobman.ident.estimator import TickPairing

    pairing: TickPairing[str, str] = TickPairing(keep=3)
    for tick in (1, 2, 3):
        assert pairing.wait(tick, f"w{tick}") == 0
    pairing.offer(1, "o1")
    assert list(pairing.pairs()) == [(1, "w1", "o1")]
    assert list(pairing.pairs()) == []  # tick 2 may still come
    pairing.offer(3, "o3")
    assert list(pairing.pairs()) == [(2, "w2", None), (3, "w3", "o3")]
    assert [pairing.wait(t, "x") for t in (4, 5, 6, 7)] == [0, 0, 0, 1]  # keeps the newest 3
