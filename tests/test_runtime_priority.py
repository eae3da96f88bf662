"""The control path's real-time priority (MOBMAN_RT_PRIORITY): SCHED_FIFO when allowed, a warning when not."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from mobman.errors import ConfigError
from mobman.runtime.service import RT_PRIORITY_ENV, apply_realtime_priority

SNIPPET = (
    "import os, threading; from mobman.runtime.service import apply_realtime_priority as a; "
    "p = a('t'); seen = []; t = threading.Thread(target=lambda: seen.append(os.sched_getscheduler(0))); t.start(); t.join(); "
    "print(p, os.sched_getscheduler(0) == os.SCHED_FIFO, seen[0] == os.SCHED_FIFO)"
)


def test_priority_applies_sched_fifo_to_the_process_and_later_threads() -> None:
    """With MOBMAN_RT_PRIORITY=5 the process runs under SCHED_FIFO and a thread it starts afterwards inherits it; where the right is missing it stays an ordinary process and reports 0."""
    out = subprocess.run(
        [sys.executable, "-c", SNIPPET],
        env={**os.environ, RT_PRIORITY_ENV: "5"},
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    priority, main_fifo, thread_fifo = out.stdout.split()
    if priority == "0":
        assert "cannot run under SCHED_FIFO" in out.stderr and main_fifo == thread_fifo == "False"
    else:
        assert (priority, main_fifo, thread_fifo) == ("5", "True", "True")


def test_unset_or_zero_leaves_the_process_alone() -> None:
    """No variable, or 0, applies nothing."""
    assert apply_realtime_priority("t", environ={}) == 0
    assert apply_realtime_priority("t", environ={RT_PRIORITY_ENV: "0"}) == 0
    assert os.sched_getscheduler(0) == os.SCHED_OTHER


@pytest.mark.parametrize("value", ["high", "-1", "100"])
def test_bad_priority_is_refused_naming_the_variable(value: str) -> None:
    """A value that is not an integer in [0, 99] raises a ConfigError naming the variable."""
    with pytest.raises(ConfigError, match=RT_PRIORITY_ENV):
        apply_realtime_priority("t", environ={RT_PRIORITY_ENV: value})
