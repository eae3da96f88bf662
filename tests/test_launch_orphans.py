"""Children started through mobman.runtime.launch never outlive the process that started them."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

from mobman.runtime.launch import wait_until

PARENT = """
import sys, time
from pathlib import Path
from mobman.runtime.launch import ProcessGroup
group = ProcessGroup(Path(sys.argv[1]))
child = group.start("sleeper", [sys.executable, "-c", "import time; time.sleep(600)"])
print(child.pid, flush=True)
time.sleep(600)
"""


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as f:  # a zombie is gone for our purpose
        return f.read().split()[2] != "Z"


def test_child_dies_when_its_parent_is_sigkilled(tmp_path):
    """SIGKILL of the parent (no atexit, no cleanup) still ends the child within 2 s."""
    parent = subprocess.Popen(
        [sys.executable, "-c", PARENT, str(tmp_path)], stdout=subprocess.PIPE, text=True
    )
    try:
        child_pid = int(parent.stdout.readline())
        assert alive(child_pid)
        parent.send_signal(signal.SIGKILL)
        parent.wait(5)
        assert wait_until(lambda: not alive(child_pid), 2.0)
    finally:
        if parent.poll() is None:
            parent.kill()
