"""``mobman view --foxglove``.

The live stack on a Foxglove WebSocket server (``foxglove-sdk``, the ``foxglove`` extra), straight
from Zenoh.

What a client (Foxglove: Open connection → Foxglove WebSocket → ``ws://localhost:8765``) gets:

| topic | schema | content |
|---|---|---|
| ``<prefix>/<key>`` (every key under the prefix) | ``mobman.<Type>`` (JSON Schema) | the message as on the bus (JSON): joint states, ground truth, odometry, statuses, commands … |
| ``foxglove/links/<key>/tf`` | ``foxglove.FrameTransform`` | per-link transforms from each joint-state and ground-truth key, at ``tf_rate_hz`` of sim time (:mod:`mobman.viz.link_frames`) |
| ``/robot_description`` | ``std_msgs/String`` | the URDF text (sent when a client subscribes, and every few seconds) |

The URDF (the one the simulator loads for the world's robot file) is also the
``/robot_description`` parameter (Parameters capability) and the asset
``package://mobman/robots/<file>.urdf``, ``<file>`` its file name (so a URDF layer with that URL
loads it from the server; the packaged robots' URDFs are served too).
Messages go out as they arrive (the server drops a slow client's oldest data, never the bus).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from mobman import ROBOTS_DIR
from mobman.bus import Bus, Subscriber
from mobman.errors import MobmanError
from mobman.record.writer import schema_text
from mobman.viz import foxglove as fox
from mobman.viz.link_frames import DEFAULT_RATE_HZ, LinkFrameStream, link_topic

log = logging.getLogger("mobman.viz.foxglove_live")

#: Default port of the server (Foxglove's own default).
DEFAULT_PORT = 8765
#: The URDF on ``/robot_description`` is sent again this often [s] (late subscribers get it).
DESCRIPTION_PERIOD_S = 5.0
#: URL prefix of the URDFs served as assets.
ASSET_PREFIX = "package://mobman/robots/"


class FoxgloveUnavailable(MobmanError):
    """The ``foxglove-sdk`` package is not installed."""


def _sdk() -> Any:
    try:
        import foxglove
    except ImportError as exc:
        raise FoxgloveUnavailable(
            f"mobman view --foxglove needs the foxglove-sdk package ({exc})",
            hint="pip install 'mobman[foxglove]' (or pip install foxglove-sdk)",
        ) from exc
    return foxglove


def robot_asset(uri: str, urdf: Path | None = None) -> bytes | None:
    """The bytes of ``package://mobman/robots/<file>``, else None.

    ``<file>``: a file of ``robots/``, or the name of ``urdf`` (the served robot's URDF).
    """
    if not uri.startswith(ASSET_PREFIX):
        return None
    name = uri[len(ASSET_PREFIX) :]
    if "/" in name or ".." in name:
        return None
    path = urdf if urdf is not None and name == urdf.name else ROBOTS_DIR / name
    if not path.is_file():
        return None
    return path.read_bytes()


class FoxgloveBridge:
    """Bus messages → Foxglove channels of one server context.

    Args:
        links: The per-link transforms.
        context: A ``foxglove.Context`` (the server's).
    """

    def __init__(self, links: LinkFrameStream, context: Any) -> None:
        self.foxglove = _sdk()
        self.links = links
        self.context = context
        self.channels: dict[tuple[str, str], Any] = {}
        self.messages = 0
        self.transforms = 0
        self.description_wanted = threading.Event()
        self._description = fox.robot_description(links.kinematics.urdf_xml)
        self._description_channel = self.channel(fox.ROBOT_DESCRIPTION_TOPIC, fox.ROBOT_DESCRIPTION)
        self._description_sent_s = float("-inf")

    def channel(self, topic: str, schema_name: str) -> Any:
        """The JSON channel of ``topic`` with the JSON Schema of ``schema_name`` (made on first use)."""
        found = self.channels.get((topic, schema_name))
        if found is None:
            schema = self.foxglove.Schema(
                name=schema_name, encoding="jsonschema", data=schema_text(schema_name)
            )
            found = self.channels[(topic, schema_name)] = self.foxglove.Channel(
                topic, schema=schema, message_encoding="json", context=self.context
            )
        return found

    def add(self, key_expr: str, message: Any, payload: bytes) -> None:
        """Send one bus message and the link transforms it gives."""
        self.channel(key_expr, type(message).schema_name).log(payload)
        self.messages += 1
        transforms = self.links.add(message)
        if transforms:
            channel = self.channel(link_topic(key_expr), fox.FRAME_TRANSFORM)
            for t in transforms:
                channel.log(t.payload)
            self.transforms += len(transforms)

    def maybe_send_description(self, now_s: float) -> None:
        """Send the URDF if a client subscribed to it since, or every :data:`DESCRIPTION_PERIOD_S`."""
        if (
            self.description_wanted.is_set()
            or now_s - self._description_sent_s >= DESCRIPTION_PERIOD_S
        ):
            self.description_wanted.clear()
            self._description_channel.log(self._description)
            self._description_sent_s = now_s


def _listener(bridge: FoxgloveBridge, urdf_xml: str) -> Any:
    foxglove = bridge.foxglove

    class Listener:
        """Server callbacks (they run on the SDK's threads: only flag work for the loop)."""

        def on_subscribe(self, client: Any, channel: Any) -> None:
            if channel.topic == fox.ROBOT_DESCRIPTION_TOPIC:
                bridge.description_wanted.set()

        def on_get_parameters(
            self, client: Any, param_names: list[str], request_id: str | None = None
        ) -> list[Any]:
            if not param_names or fox.ROBOT_DESCRIPTION_TOPIC in param_names:
                return [foxglove.Parameter(fox.ROBOT_DESCRIPTION_TOPIC, value=urdf_xml)]
            return []

    return Listener()


def serve_foxglove(
    bus: Bus,
    *,
    host: str = "127.0.0.1",
    port: int = DEFAULT_PORT,
    world: str | Path = "twil_wam",
    urdf: str | Path | None = None,
    tf_rate_hz: float = DEFAULT_RATE_HZ,
    stop: threading.Event | None = None,
    duration_s: float = 0.0,
    ready: Callable[[int], None] | None = None,
) -> FoxgloveBridge:
    """Serve every message under the bus prefix to Foxglove clients until ``stop`` (or ``duration_s``).

    Args:
        bus: Open bus.
        host: Address to bind (``0.0.0.0`` for other machines).
        port: TCP port (0 = any free one).
        world: Simulator world: a robot file, packaged name or path (its simulated URDF, base
            and groups: :meth:`mobman.viz.link_frames.LinkFrameStream.for_world`).
        urdf: Another URDF instead of the world's.
        tf_rate_hz: Link transforms per second of sim time, per source [Hz].
        stop: Set to end.
        duration_s: End after this long [s] (0 = only on ``stop``).
        ready: Called with the bound port once the server listens.

    Returns:
        The bridge (its counters).

    Raises:
        FoxgloveUnavailable: foxglove-sdk is not installed.
        ConfigError: ``world`` is no robot file that loads.
        MobmanError: The port cannot be bound.
    """
    foxglove = _sdk()
    from foxglove.websocket import Capability

    stop = stop or threading.Event()
    links = LinkFrameStream.for_world(world, urdf=urdf, rate_hz=tf_rate_hz)
    served = Path(links.kinematics.source)
    context = foxglove.Context()
    bridge = FoxgloveBridge(links, context)
    try:
        server = foxglove.start_server(
            name="mobman",
            host=host,
            port=port,
            capabilities=[Capability.Parameters],
            server_listener=_listener(bridge, links.kinematics.urdf_xml),
            asset_handler=lambda uri: robot_asset(uri, served),
            context=context,
        )
    except Exception as exc:  # the SDK raises its own error types (port in use …)
        raise MobmanError(
            f"cannot start the Foxglove server on {host}:{port}: {exc}",
            hint="pick a free port with --port",
        ) from exc
    bound = server.port
    log.info("Foxglove WebSocket server on ws://%s:%d (prefix %s)", host, bound, bus.prefix)
    if ready is not None:
        ready(bound)
    sub: Subscriber[Any] = bus.subscriber(bus.key("**"), None, mode="queue", depth=100_000)
    from mobman.msgs import codec

    encode = codec.encode_fast
    start = time.monotonic()
    try:
        while not stop.is_set():
            got = sub.recv(0.05)
            while got is not None:
                bridge.add(got.key_expr, got.message, encode(got.message))
                got = sub.recv(0.0)
            now = time.monotonic()
            bridge.maybe_send_description(now)
            if duration_s and now - start >= duration_s:
                break
    finally:
        server.stop()
    return bridge


__all__ = ["serve_foxglove", "FoxgloveBridge", "FoxgloveUnavailable", "robot_asset", "DEFAULT_PORT"]
