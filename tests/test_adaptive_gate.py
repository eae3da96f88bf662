"""The adaptation gate (mobman.ident.adaptation) and the adapt service's routing, without a simulator."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from mobman.errors import ConfigError
from mobman.ident.adaptation import AdaptationGate, AdaptConfig, controller_parameters

NAMES = ("K5", "K6", "K7", "K8")
TRUE = np.array([-0.0008, 0.027, 0.767, 4.37])


def _cov(rel_std: float, theta: np.ndarray, floor: float = 0.05) -> list[float]:
    scale = np.maximum(np.abs(theta), np.array([floor, floor, 0.0, 0.0]))
    return list((rel_std * scale) ** 2)


def test_closed_until_the_identifier_has_converged() -> None:
    """However small the covariance, no push while the converged flag is false."""
    gate = AdaptationGate(AdaptConfig(stable_estimates=1))
    d = gate.offer(NAMES, TRUE, _cov(1e-4, TRUE), converged=False)
    assert not d.push and d.reason == "not_converged"


def test_closed_while_the_covariance_is_above_the_threshold() -> None:
    """A converged estimate with sqrt(cov)/scale above max_relative_std is refused."""
    gate = AdaptationGate(AdaptConfig(stable_estimates=1, max_relative_std=0.03))
    d = gate.offer(NAMES, TRUE, _cov(0.05, TRUE), converged=True)
    assert not d.push and d.reason == "covariance" and d.relative_std["K7"] == pytest.approx(0.05)


def test_opens_after_n_stable_estimates_and_pushes_the_newest() -> None:
    """With stable_estimates = 4, the 4th consecutive stable estimate opens the gate with its own values."""
    rng = np.random.default_rng(1234)
    gate = AdaptationGate(AdaptConfig(stable_estimates=4, max_relative_change=0.02))
    decisions = []
    for _ in range(4):
        theta = TRUE * (1 + rng.uniform(-0.004, 0.004, 4))
        decisions.append((gate.offer(NAMES, theta, _cov(0.01, theta), True), theta))
    assert [d.push for d, _ in decisions] == [False, False, False, True]
    last, theta = decisions[-1]
    assert last.parameters == dict(zip(NAMES, theta))


def test_moving_estimates_keep_it_closed() -> None:
    """Estimates drifting by more than max_relative_change over the window do not pass."""
    gate = AdaptationGate(AdaptConfig(stable_estimates=3, max_relative_change=0.02))
    out = [gate.offer(NAMES, TRUE * (1 + 0.02 * i), _cov(0.01, TRUE), True) for i in range(5)]
    assert not any(d.push for d in out) and out[-1].reason == "unstable"


def test_near_zero_parameter_is_judged_against_its_floor() -> None:
    """K5 ~ 1e-3 with an absolute std of 1e-3 passes with a floor of 0.05 and fails without one."""
    theta = TRUE.copy()
    cov = [1e-6, 1e-6, (0.005 * theta[2]) ** 2, (0.005 * theta[3]) ** 2]
    floored = AdaptationGate(AdaptConfig(stable_estimates=1))
    bare = AdaptationGate(AdaptConfig(stable_estimates=1, scale_floor={}))
    assert floored.offer(NAMES, theta, cov, True).push
    assert bare.offer(NAMES, theta, cov, True).reason == "covariance"


def test_no_second_push_for_a_change_in_the_noise() -> None:
    """After a push, an estimate within min_relative_update of it is not pushed; a larger change is."""
    gate = AdaptationGate(AdaptConfig(stable_estimates=1, min_relative_update=0.02))
    d = gate.offer(NAMES, TRUE, _cov(0.01, TRUE), True)
    assert d.push
    gate.pushed(d.parameters)
    assert gate.offer(NAMES, TRUE * 1.01, _cov(0.01, TRUE), True).reason == "no_change"
    assert gate.offer(NAMES, TRUE * 1.05, _cov(0.01, TRUE), True).push


def test_missing_or_non_finite_estimates_are_refused() -> None:
    """An estimate without every gated name, or with a NaN, never opens the gate."""
    gate = AdaptationGate(AdaptConfig(stable_estimates=1))
    assert gate.offer(("K7", "K8"), TRUE[2:], [1e-9, 1e-9], True).reason == "missing"
    bad = TRUE.copy()
    bad[2] = np.nan
    assert gate.offer(NAMES, bad, _cov(0.01, TRUE), True).reason == "missing"


def test_config_rejects_unknown_names_and_negative_thresholds() -> None:
    """AdaptConfig validates its values (ConfigError names the key)."""
    with pytest.raises(ConfigError):
        AdaptConfig(parameters=("K9",))
    with pytest.raises(ConfigError):
        AdaptConfig(max_relative_std=-1.0)
    with pytest.raises(ConfigError):
        AdaptConfig(stable_estimates=0)


def test_controller_parameter_names_are_lower_case_k() -> None:
    """Estimate names K5..K8 map to the controllers' k5..k8."""
    assert controller_parameters(dict(zip(NAMES, TRUE))) == dict(
        zip(("k5", "k6", "k7", "k8"), TRUE.tolist())
    )


def test_config_file_loads_and_overrides() -> None:
    """config/adapt.yaml loads as AdaptConfig and ConvergenceConfig; --set style overrides apply."""
    from services.adapt.service import load_adapt_config
    from services.ident.service import convergence_config

    cfg = load_adapt_config(None, {"stable_estimates": 7})
    assert cfg.stable_estimates == 7 and cfg.scale_floor["K5"] > 0
    conv = convergence_config("adapt.yaml")
    assert len(conv.scale_floor) == 4 and conv.window > 0


@pytest.fixture()
def bus_pair():  # type: ignore[no-untyped-def]
    from mobman.bus import Bus, BusConfig
    from mobman.runtime.launch import free_port

    port = free_port()
    prefix = f"adaptgate{port}"
    a = Bus(
        BusConfig(mode="peer", listen=(f"tcp/127.0.0.1:{port}",), multicast=False, prefix=prefix)
    )
    b = Bus(
        BusConfig(
            mode="peer",
            listen=(f"tcp/127.0.0.1:{free_port()}",),
            connect=(f"tcp/127.0.0.1:{port}",),
            multicast=False,
            prefix=prefix,
        )
    )
    yield a, b
    b.close()
    a.close()


def _fake_target(bus, key: str, calls: list, stop: threading.Event) -> threading.Thread:  # type: ignore[no-untyped-def]
    from mobman.bus import answer
    from mobman.msgs import LifecycleReply, SetParametersRequest

    q = bus.queryable(key, SetParametersRequest)

    def loop() -> None:
        while not stop.is_set():
            incoming = q.recv(0.05)
            if incoming is not None:

                def reply(req: SetParametersRequest) -> LifecycleReply:
                    calls.append(req)
                    return LifecycleReply(ok=True, message="set at tick 7")

                answer(incoming, reply)

    t = threading.Thread(target=loop, daemon=True)
    t.start()
    return t


def _estimate(converged: bool = True):  # type: ignore[no-untyped-def]
    from mobman.msgs import ParameterEstimate

    return ParameterEstimate(
        robot="twil",
        tick=1000,
        stamp_ns=10**9,
        names=NAMES,
        values=tuple(TRUE.tolist()),
        covariance=tuple(_cov(0.001, TRUE)),
        converged=converged,
    )


@pytest.mark.parametrize("supervisor", [False, True], ids=["host", "supervisor"])
def test_push_goes_to_the_supervisor_when_alive_else_to_the_host(
    bus_pair, supervisor: bool
) -> None:  # type: ignore[no-untyped-def]
    """A passing estimate is sent once as SetParametersRequest{k5..k8}.

    Via the supervisor if its token is alive, else via the host; an ActivityEvent kind 'adapt' on
    <prefix>/activity/adapt says which.
    """
    from mobman.bus import Keys
    from mobman.msgs import ActivityEvent
    from services.adapt.service import AdaptService

    service_bus, other = bus_pair
    keys = Keys(other.prefix)
    host_calls: list = []
    sup_calls: list = []
    stop = threading.Event()
    threads = [
        _fake_target(other, keys.host("twil_ctrl", "set_parameters"), host_calls, stop),
        _fake_target(other, keys.supervisor("set_parameters"), sup_calls, stop),
    ]
    if supervisor:
        other.liveliness_token(keys.alive("supervisor"))
    events = other.subscriber(keys.activity("adapt"), ActivityEvent, mode="queue", depth=100)
    svc = AdaptService(
        service_bus, AdaptationGate(AdaptConfig(stable_estimates=1)), "twil_backstepping"
    )
    time.sleep(0.5)
    try:
        svc.handle(_estimate(converged=False))
        svc.handle(_estimate())
        svc.handle(_estimate())  # same values: no second push
        deadline = time.monotonic() + 5.0
        got = []
        while not got and time.monotonic() < deadline:
            got = [r.message for r in events.drain()]
            time.sleep(0.05)
    finally:
        stop.set()
        for t in threads:
            t.join(2.0)
    calls = sup_calls if supervisor else host_calls
    assert len(calls) == 1 and len(sup_calls if not supervisor else host_calls) == 0
    assert calls[0].name == "twil_backstepping"
    assert dict(calls[0].parameters) == pytest.approx(
        dict(zip(("k5", "k6", "k7", "k8"), TRUE.tolist()))
    )
    assert (
        len(got) == 1
        and got[0].kind == "adapt"
        and got[0].details["via"] == ("supervisor" if supervisor else "host")
    )
    assert svc.counts["pushed"] == 1 and svc.counts["offered"] == 3


PAYLOAD_NAMES = (
    "payload_mass_kg",
    "payload_com_x_in_tool_m",
    "payload_com_y_in_tool_m",
    "payload_com_z_in_tool_m",
)


def test_payload_estimates_map_to_the_arm_and_base_controllers_parameters() -> None:
    """The payload's mass and COM components become payload_mass_kg and one payload_com_in_tool_m (#18)."""
    values = dict(zip(PAYLOAD_NAMES, (4.0, 0.05, 0.0, 0.03)))
    assert controller_parameters(values) == {
        "payload_mass_kg": 4.0,
        "payload_com_in_tool_m": (0.05, 0.0, 0.03),
    }
    with pytest.raises(ConfigError):
        AdaptConfig(parameters=("payload_mass_kg", "payload_com_x_in_tool_m"))


def test_payload_config_gates_on_the_com_floor() -> None:
    """adapt_payload.yaml: a COM near zero is judged against its 0.2 m floor, so a converged payload passes."""
    from mobman.resources import config_file
    from services.adapt.service import load_adapt_config

    cfg = load_adapt_config(config_file("adapt_payload.yaml"))
    gate = AdaptationGate(cfg)
    theta = [4.0, 0.05, 0.0, 0.03]
    cov = [(0.001 * 4.0) ** 2, 1e-8, 1e-8, 1e-8]
    decisions = [gate.offer(PAYLOAD_NAMES, theta, cov, True) for _ in range(cfg.stable_estimates)]
    assert [d.push for d in decisions] == [False] * (cfg.stable_estimates - 1) + [True]
    assert gate.offer(PAYLOAD_NAMES, theta, [1.0, 1e-8, 1e-8, 1e-8], True).reason == "covariance"


def test_one_push_goes_to_every_target(bus_pair) -> None:  # type: ignore[no-untyped-def]
    """With two targets (arm and base controllers) one passing estimate is sent to both hosts, then counted once."""
    from mobman.bus import Keys
    from mobman.msgs import ParameterEstimate
    from services.adapt.service import AdaptService

    service_bus, other = bus_pair
    keys = Keys(other.prefix)
    wam_calls: list = []
    twil_calls: list = []
    stop = threading.Event()
    threads = [
        _fake_target(other, keys.host("wam_ctrl", "set_parameters"), wam_calls, stop),
        _fake_target(other, keys.host("twil_ctrl", "set_parameters"), twil_calls, stop),
    ]
    svc = AdaptService(
        service_bus,
        AdaptationGate(
            AdaptConfig(
                parameters=PAYLOAD_NAMES,
                stable_estimates=1,
                scale_floor=dict.fromkeys(PAYLOAD_NAMES[1:], 0.2),
            )
        ),
        "wam_trajectory",
        "wam_ctrl",
        robot="wam",
        via="host",
        also=(("twil_backstepping", "twil_ctrl"),),
    )
    time.sleep(0.5)
    estimate = ParameterEstimate(
        robot="wam",
        tick=1000,
        stamp_ns=10**9,
        names=PAYLOAD_NAMES,
        values=(4.0, 0.05, 0.0, 0.03),
        covariance=(1e-8,) * 4,
        converged=True,
    )
    try:
        svc.handle(estimate)
    finally:
        stop.set()
        for t in threads:
            t.join(2.0)
    assert [c.name for c in wam_calls] == ["wam_trajectory"]
    assert [c.name for c in twil_calls] == ["twil_backstepping"]
    sent = dict(twil_calls[0].parameters)
    assert sent["payload_mass_kg"] == pytest.approx(4.0)
    assert tuple(sent["payload_com_in_tool_m"]) == pytest.approx((0.05, 0.0, 0.03))
    assert svc.counts["pushed"] == 1 and svc.counts["failed"] == 0
