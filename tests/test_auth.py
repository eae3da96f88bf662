"""Authenticated deployment: the router authenticates every session and enforces config/acl.yaml."""

from __future__ import annotations

import sys
import time

import pytest

from mobman import CONFIG_DIR, msgs
from mobman.bus import Bus, BusConfig
from mobman.bus.acl import access_control, load_roles, write_credentials
from mobman.errors import BusError, ConfigError, QueryTimeout
from mobman.runtime.launch import ProcessGroup, free_port, wait_until

ACL = CONFIG_DIR / "acl.yaml"


@pytest.fixture(scope="module")
def router(tmp_path_factory):
    """A router process with authentication and the project's ACL; yields (endpoint, passwords)."""
    tmp = tmp_path_factory.mktemp("auth")
    passwords = write_credentials(load_roles(ACL), tmp / "secrets")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    group = ProcessGroup(tmp / "logs")
    proc = group.start(
        "router",
        [
            sys.executable,
            "-m",
            "services.router",
            "--listen",
            endpoint,
            "--acl",
            str(ACL),
            "--users",
            str(tmp / "secrets" / "users.txt"),
        ],
    )

    def connectable() -> bool:
        try:
            with Bus(
                BusConfig(
                    mode="client", connect=(endpoint,), user="viewer", password=passwords["viewer"]
                )
            ):
                return True
        except BusError:
            return False

    assert wait_until(connectable, 20.0), proc.log_tail()
    yield endpoint, passwords
    group.stop()


def session(
    endpoint: str, passwords: dict[str, str], user: str, password: str | None = None
) -> Bus:
    return Bus(
        BusConfig(
            mode="client",
            connect=(endpoint,),
            user=user,
            password=passwords[user] if password is None else password,
        )
    )


def command(controller: str, tick: int) -> msgs.JointEffortCommand:
    return msgs.JointEffortCommand(
        controller=controller, tick=tick, names=("wam_joint_1",), effort=(1.0,)
    )


def collect(sub, seconds: float) -> list:
    out, deadline = [], time.monotonic() + seconds
    while time.monotonic() < deadline:
        got = sub.recv(0.05)
        if got is not None:
            out.append(got.message)
    return out


def test_policy_file_loads_and_denies_by_default():
    """config/acl.yaml loads and yields a default-deny policy with one subject per role."""
    roles = load_roles(ACL)
    acl = access_control(roles, "mobman")
    assert acl["default_permission"] == "deny" and acl["enabled"]
    assert {s["id"] for s in acl["subjects"]} == {f"subject:{r.name}" for r in roles}
    assert any(
        "mobman/*/joint_states" in r["key_exprs"] and r["id"].startswith("sim:publish")
        for r in acl["rules"]
    )


def test_bad_policy_file_names_the_key(tmp_path):
    """An unknown verb in the roles file raises ConfigError naming roles.<role>.<verb>."""
    bad = tmp_path / "acl.yaml"
    bad.write_text("roles:\n  sim:\n    users: [sim]\n    shout: ['{p}/**']\n")
    with pytest.raises(ConfigError) as info:
        load_roles(bad)
    assert info.value.key == "roles.sim.shout"


def test_unauthenticated_and_wrong_password_sessions_are_refused(router):
    """A session without credentials, or with a wrong password, cannot even connect."""
    endpoint, passwords = router
    with pytest.raises(BusError):
        Bus(BusConfig(mode="client", connect=(endpoint,)))
    with pytest.raises(BusError):
        session(endpoint, passwords, "wam_ctrl", password="not-the-password")


def test_only_controller_hosts_command_efforts(router):
    """The sim receives effort commands from a controller host but not from a viewer or the operator."""
    endpoint, passwords = router
    with (
        session(endpoint, passwords, "sim") as sim,
        session(endpoint, passwords, "wam_ctrl") as host,
        session(endpoint, passwords, "viewer") as viewer,
        session(endpoint, passwords, "operator") as operator,
    ):
        sub = sim.subscriber("mobman/wam/effort_command/*", msgs.JointEffortCommand, mode="queue")
        pubs = {
            name: bus.publisher(f"mobman/wam/effort_command/{name}", msgs.JointEffortCommand)
            for name, bus in (("host", host), ("viewer", viewer), ("operator", operator))
        }
        time.sleep(0.5)
        for tick in range(20):
            for name, pub in pubs.items():
                pub.put(command(name, tick))
        got = collect(sub, 1.5)
    senders = {m.controller for m in got}
    assert senders == {"host"}
    assert len(got) == 20


def test_only_the_simulator_publishes_joint_states(router):
    """A controller host receives joint states from the sim and none forged by another controller host."""
    endpoint, passwords = router
    with (
        session(endpoint, passwords, "sim") as sim,
        session(endpoint, passwords, "twil_ctrl") as forger,
        session(endpoint, passwords, "wam_ctrl") as host,
    ):
        sub = host.subscriber("mobman/wam/joint_states", msgs.JointState, mode="queue")
        real = sim.publisher("mobman/wam/joint_states", msgs.JointState)
        fake = forger.publisher("mobman/wam/joint_states", msgs.JointState)
        time.sleep(0.5)
        for tick in range(10):
            state = dict(
                tick=tick,
                stamp_ns=tick,
                names=("wam_joint_1",),
                position=(0.0,),
                velocity=(0.0,),
                effort=(0.0,),
            )
            real.put(msgs.JointState(robot="wam", **state))
            fake.put(msgs.JointState(robot="forged", **state))
        got = collect(sub, 1.5)
    assert {m.robot for m in got} == {"wam"} and len(got) == 10


def test_only_the_operator_may_call_switch(router):
    """The supervisor's switch answers the operator; a controller host's and a viewer's switch calls get no reply."""
    endpoint, passwords = router
    with session(endpoint, passwords, "supervisor") as supervisor:
        q = supervisor.queryable("mobman/supervisor/switch", msgs.SwitchRequest)
        q.serve(lambda request: msgs.SwitchReply(ok=True, message="switched", effective_tick=42))
        time.sleep(0.5)
        request = msgs.SwitchRequest(activate=("wam_gravity_hold",))
        with session(endpoint, passwords, "operator") as operator:
            reply = operator.call(
                "mobman/supervisor/switch", request, msgs.SwitchReply, timeout_s=5
            )
            assert reply.ok and reply.effective_tick == 42
        for intruder in ("wam_ctrl", "viewer"):
            with session(endpoint, passwords, intruder) as bus, pytest.raises(QueryTimeout):
                bus.query("mobman/supervisor/switch", request, msgs.SwitchReply, timeout_s=1.0)
        assert q.received == 1


def test_only_the_supervisor_installs_claim_tables(router):
    """The sim's set_claims answers the supervisor and never sees the operator's or a host's request."""
    endpoint, passwords = router
    with session(endpoint, passwords, "sim") as sim:
        q = sim.queryable("mobman/sim/set_claims", msgs.SetClaimsRequest)
        q.serve(lambda request: msgs.ClaimsReply(claims=request.claims, effective_tick=7))
        time.sleep(0.5)
        request = msgs.SetClaimsRequest(claims={"wam_joint_1/effort": "wam_computed_torque"})
        with session(endpoint, passwords, "supervisor") as supervisor:
            assert (
                supervisor.call(
                    "mobman/sim/set_claims", request, msgs.ClaimsReply, timeout_s=5
                ).effective_tick
                == 7
            )
        for intruder in ("operator", "wam_ctrl"):
            with session(endpoint, passwords, intruder) as bus, pytest.raises(QueryTimeout):
                bus.query("mobman/sim/set_claims", request, msgs.ClaimsReply, timeout_s=1.0)
        assert q.received == 1


def test_publisher_tokens_follow_the_publish_rights(router):
    """The operator sees the sim's joint-state publisher token through the router, never the token of a publisher the role may not publish on."""
    endpoint, passwords = router
    with (
        session(endpoint, passwords, "sim") as sim,
        session(endpoint, passwords, "twil_ctrl") as forger,
        session(endpoint, passwords, "operator") as operator,
    ):
        sim.publisher("mobman/wam/joint_states", msgs.JointState)
        forger.publisher("mobman/wam/joint_states", msgs.JointState)
        expected = f"mobman/_pub/{sim.session_id}/mobman.JointState/wam/joint_states"
        assert wait_until(
            lambda: expected in operator.liveliness_keys("mobman/_pub/**", timeout_s=1.0), 5.0
        )
        time.sleep(0.3)
        keys = operator.liveliness_keys("mobman/_pub/**", timeout_s=1.0)
    assert [k for k in keys if "/wam/joint_states" in k] == [expected]
