"""Record every stack a scenario starts: the recorder service beside each simulator.

The scenarios start their processes through :class:`mobman.runtime.launch.ProcessGroup` (the
scenario harness and the simulator harness alike). Inside :func:`record_stacks`, each time a group
starts a ``sim`` process, a ``services.recorder -a`` process joins the same group, on the sim's
prefix, connected to the sim's endpoint, writing ``<stem>.mcap`` (then ``<stem>_2.mcap`` … for a
scenario that starts several stacks). It stops with the group — before the simulator, since a
group stops in reverse start order — and finishes its file on SIGTERM.

This wraps ``ProcessGroup.start`` for the duration of the block (one thread; ``mobman main`` runs
scenarios one after the other).
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from mobman.runtime.launch import ProcessGroup, ServiceProcess, free_port


def _option(argv: Sequence[str], name: str) -> str | None:
    for i, arg in enumerate(argv[:-1]):
        if arg == name:
            return argv[i + 1]
    return None


def _read_from(path: Path, offset: int) -> bytes:
    try:
        with open(path, "rb") as f:
            f.seek(offset)
            return f.read()
    except FileNotFoundError:
        return b""


@contextlib.contextmanager
def record_stacks(stem: Path, wait_s: float = 30.0) -> Iterator[list[Path]]:
    """Within the block, record every started simulator's prefix; yields the list of files written."""
    files: list[Path] = []
    original = ProcessGroup.start

    def start(
        self: ProcessGroup,
        name: str,
        argv: Sequence[str],
        env: dict[str, str] | None = None,
        machine: Any = None,
    ) -> ServiceProcess:
        proc = original(self, name, argv, env, machine)
        prefix, listen = _option(argv, "--prefix"), _option(argv, "--listen")
        if name != "sim" or prefix is None or listen is None:
            return proc
        path = (
            stem.with_suffix(".mcap")
            if not files
            else stem.with_name(f"{stem.name}_{len(files) + 1}.mcap")
        )
        path.parent.mkdir(parents=True, exist_ok=True)
        path.unlink(missing_ok=True)
        files.append(path)
        import sys

        log = self.log_dir / "recorder.log"
        offset = log.stat().st_size if log.exists() else 0
        rec = original(
            self,
            "recorder",
            [
                sys.executable,
                "-m",
                "services.recorder",
                "-a",
                "-o",
                str(path),
                "--prefix",
                prefix,
                "--zenoh-mode",
                "peer",
                "--connect",
                listen,
                "--listen",
                f"tcp/127.0.0.1:{free_port()}",
            ],
            None,
        )
        deadline = time.monotonic() + wait_s
        while (
            time.monotonic() < deadline
            and rec.alive()
            and b"recording " not in _read_from(log, offset)
        ):
            time.sleep(0.05)
        time.sleep(0.2)  # let its subscription reach the simulator
        return proc

    ProcessGroup.start = start  # type: ignore[method-assign]
    try:
        yield files
    finally:
        ProcessGroup.start = original  # type: ignore[method-assign]


__all__ = ["record_stacks"]
