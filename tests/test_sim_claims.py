"""Claim table, command mixing and watchdog of the simulator (pure Python)."""

from __future__ import annotations

import pytest

from mobman.errors import ControllerError
from mobman.models.twil import WHEEL_JOINTS
from services.sim.claims import ClaimTable, CommandMixer
from services.sim.watchdog import Watchdog

JOINTS = WHEEL_JOINTS
IFACES = tuple(j + "/effort" for j in JOINTS)
LIMITS = (20.0, 20.0)


def make(claims: dict[str, str] | None = None) -> tuple[ClaimTable, CommandMixer]:
    table = ClaimTable(IFACES, claims or {})
    return table, CommandMixer(JOINTS, LIMITS, table)


def test_requested_table_is_not_in_force_before_its_boundary() -> None:
    """A table requested for tick N leaves the old owners in force at every boundary before N."""
    table, _ = make({IFACES[0]: "a"})
    table.request({IFACES[0]: "b"}, at_tick=5)
    for tick in range(5):
        assert table.boundary(tick) == []
        assert table.owner(IFACES[0]) == "a"
    installed = table.boundary(5)
    assert [p.installed_tick for p in installed] == [5]
    assert table.owner(IFACES[0]) == "b" and table.effective_tick == 5


def test_new_table_replaces_the_whole_old_one() -> None:
    """Installing a table makes the interfaces it leaves out unowned (no mix of two tables)."""
    table, _ = make({IFACES[0]: "a", IFACES[1]: "a"})
    table.request({IFACES[1]: "b"})
    table.boundary(3)
    assert table.claims == {IFACES[1]: "b"}
    assert table.owner(IFACES[0]) is None


def test_past_tick_installs_at_the_next_boundary() -> None:
    """A table requested for a tick already passed applies from the next boundary."""
    table, _ = make()
    pending = table.request({IFACES[0]: "a"}, at_tick=2)
    table.boundary(7)
    assert pending.installed_tick == 7


def test_unknown_interface_is_refused() -> None:
    """A claim on an interface the hardware does not have is refused at request time."""
    table, _ = make()
    with pytest.raises(ControllerError):
        table.request({"wam_joint_9/effort": "a"})


def test_unowned_interfaces_get_the_safe_command() -> None:
    """An interface nobody owns gets zero effort even if someone commands it."""
    table, mixer = make({IFACES[0]: "a"})
    mixer.begin(0)
    mixer.offer("a", 0, JOINTS, (1.5, 2.5))
    assert mixer.effort == [1.5, 0.0]


def test_non_owner_entries_are_rejected_and_counted() -> None:
    """Entries for joints the sender does not own are not applied and are counted."""
    table, mixer = make({IFACES[0]: "a", IFACES[1]: "b"})
    mixer.begin(0)
    mixer.offer("b", 0, JOINTS, (3.0, 4.0))
    mixer.offer("intruder", 0, JOINTS, (9.0, 9.0))
    assert mixer.effort == [0.0, 4.0]
    assert mixer.rejected == 3


def test_missing_owner_gets_the_safe_command() -> None:
    """An owner that does not answer a tick leaves its interfaces at zero for that tick."""
    table, mixer = make({IFACES[0]: "a", IFACES[1]: "b"})
    mixer.begin(0)
    mixer.offer("a", 0, JOINTS[:1], (1.0,))
    mixer.offer("b", 0, JOINTS[1:], (2.0,))
    mixer.begin(1)
    mixer.offer("a", 1, JOINTS[:1], (1.0,))
    assert mixer.effort == [1.0, 0.0] and mixer.answered == {"a"}


def test_late_command_is_counted_and_not_applied() -> None:
    """A command answering another tick than the current one changes nothing and counts as late."""
    table, mixer = make({IFACES[0]: "a"})
    mixer.begin(4)
    assert not mixer.offer("a", 3, JOINTS[:1], (1.0,))
    assert mixer.effort == [0.0, 0.0] and mixer.late == 1 and not mixer.answered


def test_commands_are_clamped_to_the_effort_limits() -> None:
    """Efforts beyond the URDF limit are clamped to ±limit."""
    table, mixer = make({IFACES[0]: "a", IFACES[1]: "a"})
    mixer.begin(0)
    mixer.offer("a", 0, JOINTS, (100.0, -100.0))
    assert mixer.effort == [LIMITS[0], -LIMITS[1]]


def test_mixer_follows_a_newly_installed_table() -> None:
    """After a table is installed, the next tick accepts the new owner and rejects the old one."""
    table, mixer = make({IFACES[0]: "a"})
    table.request({IFACES[0]: "b"}, at_tick=1)
    table.boundary(1)
    mixer.begin(1)
    mixer.offer("a", 1, JOINTS[:1], (1.0,))
    mixer.offer("b", 1, JOINTS[:1], (2.0,))
    assert mixer.effort[0] == 2.0 and mixer.rejected == 1


def test_watchdog_trips_after_the_configured_misses_and_recovers() -> None:
    """An owner trips after exactly trip_ticks consecutive misses and recovers when it answers."""
    dog = Watchdog(trip_ticks=3)
    events = [dog.end_tick({"a"}, set()) for _ in range(3)]
    assert events[:2] == [([], []), ([], [])] and events[2] == (["a"], [])
    assert dog.tripped == {"a"} and dog.misses == 3
    assert dog.end_tick({"a"}, {"a"}) == ([], ["a"])
    assert not dog.tripped and dog.trips == 1


def test_watchdog_recovers_on_any_command() -> None:
    """A tripped owner heard again (even late) is no longer tripped."""
    dog = Watchdog(trip_ticks=1)
    dog.end_tick({"a"}, set())
    assert dog.heard("a") and not dog.tripped
    assert not dog.heard("a")


def test_late_owner_gets_its_newest_command_while_young_enough() -> None:
    """Stale-command policy.

    An owner that misses tick k gets its newest command again while it is at most max_age ticks old,
    then the safe command; each owner-tick is counted once.
    """
    _, mixer = make({IFACES[0]: "a"})
    mixer.begin(0)
    mixer.offer("a", 0, (JOINTS[0],), (3.0,))
    assert mixer.hold({"a"}, 2) == []
    for tick in (1, 2):
        mixer.begin(tick)
        assert (
            mixer.hold({"a"}, 2) == ["a"] and mixer.effort[0] == 3.0 and mixer.applied_by[0] == "a"
        )
    mixer.begin(3)
    assert mixer.hold({"a"}, 2) == [] and mixer.effort[0] == 0.0
    assert (mixer.fresh_by_controller, mixer.stale_by_controller, mixer.safe_by_controller) == (
        {"a": 1},
        {"a": 2},
        {"a": 1},
    )


def test_a_late_command_is_held_for_the_next_tick() -> None:
    """A command of tick k-1 arriving during tick k is not applied to k as fresh, but becomes the owner's newest command: held (stale, age 1) if k ends without a fresh one."""
    _, mixer = make({IFACES[0]: "a"})
    mixer.begin(5)
    assert not mixer.offer("a", 4, (JOINTS[0],), (2.0,))
    assert mixer.late == 1 and mixer.effort[0] == 0.0
    assert mixer.hold({"a"}, 1) == ["a"] and mixer.effort[0] == 2.0


def test_tripped_owner_and_zero_age_get_the_safe_command() -> None:
    """max_age 0 (lockstep) never holds, and neither does a tripped owner's policy."""
    _, mixer = make({IFACES[0]: "a"})
    mixer.begin(0)
    mixer.offer("a", 0, (JOINTS[0],), (3.0,))
    mixer.hold({"a"}, 0)
    mixer.begin(1)
    assert mixer.hold({"a"}, 0) == [] and mixer.effort[0] == 0.0
    mixer.begin(2)
    assert mixer.hold({"a"}, 5, exclude={"a"}) == [] and mixer.effort[0] == 0.0
    assert mixer.safe_by_controller == {"a": 2}


def test_held_command_keeps_only_owned_entries() -> None:
    """A held command is mixed like a fresh one: entries for joints the owner does not own stay safe."""
    _, mixer = make({IFACES[0]: "a"})
    mixer.begin(0)
    mixer.offer("a", 0, JOINTS, (1.0, 9.0))
    rejected = mixer.rejected
    mixer.begin(1)
    mixer.hold({"a"}, 3)
    assert mixer.effort == [1.0, 0.0] and mixer.rejected == rejected


def test_late_command_from_a_non_owner_is_rejected_too() -> None:
    """A command for another tick is late whoever sends it, and its entries for joints the sender does not own are rejected as well: the count does not depend on when it arrives."""
    _, mixer = make({IFACES[0]: "a"})
    mixer.begin(3)
    assert not mixer.offer("a", 2, (JOINTS[1],), (1.0,))
    assert not mixer.offer("a", 2, (JOINTS[0],), (1.0,))
    assert (mixer.late, mixer.rejected) == (2, 1) and mixer.effort == [0.0, 0.0]


def test_a_new_owner_is_never_given_a_command_from_before_its_claim() -> None:
    """Forgetting the new owners' commands at a claim change.

    A command computed while not owning (tick N-1 of a switch's prepare phase) is not held for tick
    N.
    """
    table, mixer = make({IFACES[0]: "a"})
    mixer.begin(4)
    mixer.offer("b", 4, (JOINTS[0],), (7.0,))  # b prepares: computes, does not own
    table.request({IFACES[0]: "b"})
    before = table.owners()
    table.boundary(5)
    mixer.forget_commands(table.owners() - before)
    mixer.begin(5)
    assert mixer.hold({"b"}, 3) == [] and mixer.effort[0] == 0.0
