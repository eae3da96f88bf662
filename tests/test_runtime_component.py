"""mobman.runtime.component: typed queries of a component, answered across two Zenoh peers on loopback."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import pytest

from mobman import msgs
from mobman.bus import Bus, BusConfig
from mobman.errors import ControllerError, MobmanError
from mobman.runtime.component import (
    ComponentBase,
    Deferred,
    ErrorCode,
    Query,
    QueryDispatch,
    Refused,
    code_of,
)
from mobman.runtime.launch import free_port


@pytest.fixture
def peers() -> Iterator[tuple[Bus, Bus]]:
    """A serving and a calling peer: peer mode, no multicast, explicit loopback endpoints."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    prefix = f"comp{free_port()}"
    server = Bus(BusConfig(mode="peer", listen=(endpoint,), multicast=False, prefix=prefix))
    try:
        client = Bus(
            BusConfig(
                mode="peer",
                listen=(f"tcp/127.0.0.1:{free_port()}",),
                connect=(endpoint,),
                multicast=False,
                prefix=prefix,
            )
        )
    except BaseException:
        server.close()
        raise
    try:
        yield server, client
    finally:
        client.close()
        server.close()


def key(bus: Bus):  # type: ignore[no-untyped-def]
    return lambda verb: bus.key("comp", verb)


def call(
    client: Bus,
    verb: str,
    request: msgs.Message,
    reply_type=msgs.LifecycleReply,
    timeout_s: float = 5.0,
):  # type: ignore[no-untyped-def]
    """Query ``verb`` until the queryable is reachable (declarations propagate)."""
    deadline = time.monotonic() + 10.0
    while True:
        try:
            return client.query(client.key("comp", verb), request, reply_type, timeout_s=timeout_s)
        except MobmanError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.05)


def hello(request: msgs.NameRequest) -> msgs.LifecycleReply:
    return msgs.LifecycleReply(ok=True, message=f"hello {request.name}")


def query_in_thread(client: Bus, verb: str, request: msgs.Message) -> tuple[threading.Thread, list]:
    out: list = []
    thread = threading.Thread(target=lambda: out.append(call(client, verb, request)), daemon=True)
    thread.start()
    return thread, out


def test_worker_query_gets_the_handlers_typed_reply(peers):
    """A worker query's reply is the handler's message, decoded as the reply type."""
    server, client = peers
    dispatch = QueryDispatch(
        server, key(server), [Query("hello", msgs.NameRequest, hello)], name="t"
    )
    try:
        assert call(client, "hello", msgs.NameRequest(name="x")) == msgs.LifecycleReply(
            ok=True, message="hello x"
        )
    finally:
        dispatch.close()


def test_loop_query_is_answered_only_when_the_loop_polls(peers):
    """A loop-handled query waits until dispatch.poll(), and then runs in the polling thread."""
    server, client = peers
    ran_in: list[str] = []

    def handler(request: msgs.NameRequest) -> msgs.LifecycleReply:
        ran_in.append(threading.current_thread().name)
        return hello(request)

    dispatch = QueryDispatch(
        server, key(server), [Query("hello", msgs.NameRequest, handler, runs_in="loop")], name="t"
    )
    try:
        thread, out = query_in_thread(client, "hello", msgs.NameRequest(name="x"))
        assert dispatch.wait(10.0)
        time.sleep(0.3)
        assert out == [] and ran_in == []
        assert dispatch.poll() == 1
        thread.join(5.0)
        assert out == [msgs.LifecycleReply(ok=True, message="hello x")]
        assert ran_in == [threading.current_thread().name]
    finally:
        dispatch.close()


def test_deferred_reply_goes_out_when_settled(peers):
    """A handler returning a Deferred is answered when the Deferred is settled, not before."""
    server, client = peers
    pending: list[Deferred] = []

    def handler(request: msgs.NameRequest) -> Deferred:
        pending.append(Deferred())
        return pending[-1]

    dispatch = QueryDispatch(
        server, key(server), [Query("later", msgs.NameRequest, handler, runs_in="loop")], name="t"
    )
    try:
        thread, out = query_in_thread(client, "later", msgs.NameRequest(name="x"))
        assert dispatch.poll(10.0) == 1
        time.sleep(0.3)
        assert out == [] and len(pending) == 1
        assert pending[0].reply(msgs.LifecycleReply(ok=True, message="done"))
        assert not pending[0].reply(msgs.LifecycleReply(ok=True, message="twice"))
        thread.join(5.0)
        assert out == [msgs.LifecycleReply(ok=True, message="done")]
    finally:
        dispatch.close()


def test_refused_gives_an_error_with_its_code_and_hint(peers):
    """A handler raising Refused gives an Error reply with the Refused's code, message and hint."""
    server, client = peers

    def handler(_: msgs.NameRequest) -> msgs.LifecycleReply:
        raise Refused(ErrorCode.INVALID_STATE, "cannot do that now", "deactivate it first")

    dispatch = QueryDispatch(
        server, key(server), [Query("refuse", msgs.NameRequest, handler)], name="t"
    )
    try:
        reply = call(client, "refuse", msgs.NameRequest(name="x"))
        assert reply == msgs.Error(
            code="invalid_state", message="cannot do that now", hint="deactivate it first"
        )
    finally:
        dispatch.close()


def test_mobman_error_gives_its_class_name_as_code(peers):
    """A handler raising another MobmanError gives an Error whose code is the class name (as today)."""
    server, client = peers

    def handler(_: msgs.NameRequest) -> msgs.LifecycleReply:
        raise ControllerError("bad owner", hint="name one")

    dispatch = QueryDispatch(
        server, key(server), [Query("raise", msgs.NameRequest, handler)], name="t"
    )
    try:
        reply = call(client, "raise", msgs.NameRequest(name="x"))
        assert isinstance(reply, msgs.Error) and (reply.code, reply.message, reply.hint) == (
            "controller_error",
            "bad owner",
            "name one",
        )
    finally:
        dispatch.close()


def test_other_exception_gives_internal_and_the_component_lives_on(peers):
    """A handler raising a non-MobmanError gives `internal`, and the next query is answered."""
    server, client = peers
    calls = []

    def handler(request: msgs.NameRequest) -> msgs.LifecycleReply:
        calls.append(request.name)
        if len(calls) == 1:
            raise ZeroDivisionError("boom")
        return hello(request)

    dispatch = QueryDispatch(
        server, key(server), [Query("flaky", msgs.NameRequest, handler)], name="t"
    )
    try:
        first = call(client, "flaky", msgs.NameRequest(name="a"))
        assert (
            isinstance(first, msgs.Error)
            and first.code == ErrorCode.INTERNAL
            and "ZeroDivisionError" in first.message
        )
        assert call(client, "flaky", msgs.NameRequest(name="b")) == msgs.LifecycleReply(
            ok=True, message="hello b"
        )
    finally:
        dispatch.close()


def test_malformed_request_gives_malformed(peers):
    """A request of the wrong type gets a `malformed` Error and never reaches the handler."""
    server, client = peers
    calls = []
    dispatch = QueryDispatch(
        server,
        key(server),
        [Query("hello", msgs.NameRequest, lambda r: calls.append(r) or hello(r))],
        name="t",
    )
    try:
        reply = call(client, "hello", msgs.Empty())
        assert isinstance(reply, msgs.Error) and reply.code == "malformed" and calls == []
    finally:
        dispatch.close()


def test_one_worker_thread_serves_every_verb(peers):
    """Every worker verb is answered on the same single worker thread."""
    server, client = peers
    seen: dict[str, str] = {}

    def handler_for(verb: str):  # type: ignore[no-untyped-def]
        def handler(request: msgs.NameRequest) -> msgs.LifecycleReply:
            seen[verb] = threading.current_thread().name
            return hello(request)

        return handler

    verbs = [f"v{i}" for i in range(6)]
    dispatch = QueryDispatch(
        server, key(server), [Query(v, msgs.NameRequest, handler_for(v)) for v in verbs], name="t"
    )
    try:
        for verb in verbs:
            assert isinstance(call(client, verb, msgs.NameRequest(name=verb)), msgs.LifecycleReply)
        assert set(seen) == set(verbs) and len(set(seen.values())) == 1
        assert len(dispatch.threads) == 1
    finally:
        dispatch.close()


def test_blocking_handler_does_not_hold_up_the_other_verbs(peers):
    """While a blocks=True handler waits, another verb is still answered by the worker."""
    server, client = peers
    release = threading.Event()

    def slow(request: msgs.NameRequest) -> msgs.LifecycleReply:
        release.wait(10.0)
        return hello(request)

    dispatch = QueryDispatch(
        server,
        key(server),
        [
            Query("slow", msgs.NameRequest, slow, blocks=True),
            Query("fast", msgs.NameRequest, hello),
        ],
        name="t",
    )
    try:
        thread, out = query_in_thread(client, "slow", msgs.NameRequest(name="s"))
        assert call(client, "fast", msgs.NameRequest(name="f")) == msgs.LifecycleReply(
            ok=True, message="hello f"
        )
        assert out == []
        release.set()
        thread.join(5.0)
        assert out == [msgs.LifecycleReply(ok=True, message="hello s")]
    finally:
        release.set()
        dispatch.close()


def test_close_leaves_no_thread(peers):
    """After close() none of the dispatch's threads (worker, pool) is alive."""
    server, client = peers
    dispatch = QueryDispatch(
        server,
        key(server),
        [
            Query("slow", msgs.NameRequest, hello, blocks=True),
            Query("fast", msgs.NameRequest, hello),
        ],
        name="closing",
    )
    assert isinstance(call(client, "slow", msgs.NameRequest(name="s")), msgs.LifecycleReply)
    assert len(dispatch.threads) == 2
    dispatch.close()
    assert dispatch.threads == []
    assert not [t for t in threading.enumerate() if t.name.startswith("closing:")]


def test_component_base_opens_its_declared_queries(peers):
    """ComponentBase.open_queries declares queries() under the key function; run() polls loop verbs."""
    server, client = peers

    class Echo(ComponentBase):
        name = "echo"

        def queries(self):  # type: ignore[no-untyped-def]
            return [Query("hello", msgs.NameRequest, hello, runs_in="loop")]

    component = Echo()
    component.open_queries(server, key(server))
    stop = threading.Event()
    loop = threading.Thread(target=component.run, args=(stop,), daemon=True)
    loop.start()
    try:
        assert call(client, "hello", msgs.NameRequest(name="c")) == msgs.LifecycleReply(
            ok=True, message="hello c"
        )
    finally:
        stop.set()
        loop.join(5.0)
        component.close()


def test_error_codes_are_todays_wire_strings():
    """ErrorCode values are the strings on the wire; class-named codes follow the nearest listed class."""
    assert (
        ErrorCode("busy") is ErrorCode.BUSY
        and ErrorCode.BUSY == "busy"
        and str(ErrorCode.NO_STATE) == "no_state"
    )

    class PluginError(ControllerError):
        pass

    assert code_of(PluginError("x")) is ErrorCode.CONTROLLER_ERROR
    assert code_of(MobmanError("x")) is ErrorCode.ERROR
    with pytest.raises(ValueError):
        Refused("not_a_code", "x")


def test_every_error_code_is_snake_case():
    """Every ErrorCode value on the wire is snake_case (no Python class names)."""
    import re

    assert all(re.fullmatch(r"[a-z]+(_[a-z]+)*", code.value) for code in ErrorCode)


def test_a_query_timeout_in_a_handler_is_the_code_timeout():
    """A handler whose own call times out (QueryTimeout) gives `timeout`, as the host's calls do."""
    from mobman.errors import QueryTimeout

    assert code_of(QueryTimeout("sim/stats", 0.5)) is ErrorCode.TIMEOUT


def test_every_error_code_is_documented_in_the_schemas_readme():
    """schemas/README.md's error-code table has a row for every ErrorCode."""
    from mobman import SCHEMAS_DIR

    text = (SCHEMAS_DIR / "README.md").read_text()
    missing = [c.value for c in ErrorCode if f"| `{c.value}` |" not in text]
    assert missing == []


def test_a_loop_query_whose_call_times_out_replies_timeout_on_the_wire():
    """A loop handler (as the simulator's) whose own call times out replies `timeout`, not a class name or `internal`."""
    from mobman.bus.memory import MemoryBus, MemoryNetwork
    from mobman.errors import QueryTimeout

    network = MemoryNetwork()
    server, client = MemoryBus("rc", network), MemoryBus("rc", network)

    def handler(_: msgs.Empty) -> msgs.Message:
        raise QueryTimeout("rc/sim/stats", 0.5)

    dispatch = QueryDispatch(
        server,  # type: ignore[arg-type]
        lambda verb: f"rc/sim/{verb}",
        [Query("stats", msgs.Empty, handler, runs_in="loop")],
        name="t",
        linger_s=0.0,
    )
    try:
        pending = client.send_query("rc/sim/stats", msgs.Empty())
        assert dispatch.poll() == 1 and pending.wait(1.0)
        assert isinstance(pending.result, msgs.Error) and pending.result.code == "timeout"
    finally:
        dispatch.close()
        server.close()
        client.close()
