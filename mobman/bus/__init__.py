"""The typed Zenoh bus (the only package that imports zenoh)."""

from mobman.bus.config import BusConfig, bus_config_from_env
from mobman.bus.keys import Keys
from mobman.bus.session import (
    MAX_PAYLOAD_BYTES,
    Arrivals,
    Bus,
    IncomingQuery,
    LivelinessWatcher,
    Outbox,
    Publisher,
    Queryable,
    RawPublisher,
    RawSample,
    RawSubscriber,
    Received,
    Subscriber,
    answer,
)

__all__ = [
    "Arrivals",
    "Bus",
    "BusConfig",
    "bus_config_from_env",
    "Keys",
    "Publisher",
    "Outbox",
    "Subscriber",
    "Queryable",
    "IncomingQuery",
    "LivelinessWatcher",
    "Received",
    "RawPublisher",
    "RawSample",
    "RawSubscriber",
    "answer",
    "MAX_PAYLOAD_BYTES",
]
