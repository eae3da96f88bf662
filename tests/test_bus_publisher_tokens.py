"""Every typed publisher holds a liveliness token naming its session, type and key.

What ``mobman topic list`` reads.
"""

from __future__ import annotations

import pytest

from mobman import msgs
from mobman.bus import Bus, BusConfig, Keys
from mobman.runtime.launch import free_port, wait_until


@pytest.fixture
def pair():
    """Two peer sessions on loopback (the second connects to the first), prefix ``tok``."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with (
        Bus(BusConfig(listen=(endpoint,), prefix="tok")) as a,
        Bus(BusConfig(connect=(endpoint,), prefix="tok")) as b,
    ):
        assert b.wait_connected(5.0)
        yield a, b


def tokens(bus: Bus) -> list[str]:
    return bus.liveliness_keys(Keys(bus.prefix).publisher_tokens(), timeout_s=0.5)


def test_token_appears_with_the_publisher_and_goes_with_it(pair):
    """Another session sees <prefix>/_pub/<zid>/<schema>/<key> while the publisher exists, and not after close."""
    a, b = pair
    pub = a.publisher(a.key("twil", "joint_states"), msgs.JointState)
    expected = f"tok/_pub/{a.session_id}/mobman.JointState/twil/joint_states"
    assert wait_until(lambda: tokens(b) == [expected], 5.0), tokens(b)
    token = Keys("tok").parse_publisher_token(expected)
    assert token is not None and (token.session, token.schema, token.key) == (
        a.session_id,
        "mobman.JointState",
        "twil/joint_states",
    )
    pub.close()
    assert wait_until(lambda: tokens(b) == [], 5.0), tokens(b)


def test_token_goes_with_the_session(pair):
    """A publisher's token disappears for the others when its session closes without closing the publisher."""
    a, b = pair
    endpoint = a.config.listen[0]
    c = Bus(BusConfig(connect=(endpoint,), prefix="tok"))
    try:
        c.publisher(c.key("sim", "clock"), msgs.Clock)
        assert wait_until(lambda: any(c.session_id in k for k in tokens(b)), 5.0)
    finally:
        c.close()
    assert wait_until(lambda: tokens(b) == [], 5.0), tokens(b)


def test_keys_outside_the_prefix_get_no_token(pair):
    """A publisher on a key outside the prefix declares no token (it is not a topic of the stack)."""
    a, b = pair
    a.publisher("elsewhere/joint_states", msgs.JointState)
    a.publisher(a.key("inside"), msgs.Empty)
    assert wait_until(lambda: len(tokens(b)) == 1, 5.0)
    assert tokens(b) == [f"tok/_pub/{a.session_id}/mobman.Empty/inside"]
