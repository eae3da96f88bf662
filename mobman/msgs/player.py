"""Messages of the bag player's control queries (``<prefix>/player/<verb>``).

| verb | request | reply |
|---|---|---|
| ``pause``, ``resume``, ``toggle``, ``stop``, ``get_rate``, ``status`` | Empty | PlayerStatus |
| ``step`` | Empty (publish the next message while paused) | PlayerStatus |
| ``burst`` | BurstRequest (publish the next n messages while paused) | PlayerStatus |
| ``seek`` | SeekRequest | PlayerStatus |
| ``set_rate`` | SetRateRequest | PlayerStatus |
"""

from __future__ import annotations

from typing import Annotated

import msgspec

from mobman.msgs.base import Message, check_finite_scalar
from mobman.msgs.types import Text


class BurstRequest(Message, frozen=True):
    """Publish the next ``n`` messages at once (the player stays paused).

    Attributes:
        n: Number of messages.
    """

    n: Annotated[int, msgspec.Meta(ge=1, le=100_000_000)] = 1


class SeekRequest(Message, frozen=True):
    """Jump to a time of the recording.

    Attributes:
        time_s: Offset from the recording's first message [s] (log time).
    """

    time_s: Annotated[float, msgspec.Meta(ge=0.0)]

    def __post_init__(self) -> None:
        check_finite_scalar("time_s", self.time_s)


class SetRateRequest(Message, frozen=True):
    """Change the playback rate.

    Attributes:
        rate: Playback speed relative to the recording (1 = recorded timing).
    """

    rate: Annotated[float, msgspec.Meta(gt=0.0, le=1e6)]

    def __post_init__(self) -> None:
        check_finite_scalar("rate", self.rate)


class PlayerStatus(Message, frozen=True):
    """State of the bag player after a control query.

    Attributes:
        ok: Whether the request took effect.
        message: Human-readable outcome.
        paused: Whether playback is paused now.
        rate: Playback rate.
        position_s: Log-time offset of the next message from the first one [s].
        duration_s: Duration of the recording [s].
        played: Messages published so far.
        file: Recording being played (its path as the player was given it).
        loop: Whether playback starts over at the end.
    """

    ok: bool
    message: Text = ""
    paused: bool = False
    rate: float = 1.0
    position_s: float = 0.0
    duration_s: float = 0.0
    played: Annotated[int, msgspec.Meta(ge=0)] = 0
    file: Text = ""
    loop: bool = False


__all__ = ["BurstRequest", "SeekRequest", "SetRateRequest", "PlayerStatus"]
