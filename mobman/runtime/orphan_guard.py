"""``python -m mobman.runtime.orphan_guard CMD ARGS…``.

Exec CMD so that it gets SIGTERM when the process that started it dies (Linux ``PR_SET_PDEATHSIG``),
even if that parent was SIGKILLed.

:class:`mobman.runtime.launch.ServiceProcess` starts every child through this, so a test run or a
``mobman up`` that is killed never leaves simulators and controller hosts running. (Setting the
flag from ``preexec_fn`` instead would run Python in a forked child of a multi-threaded parent.)
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys

PR_SET_PDEATHSIG = 1


def main() -> None:
    """Exec ``argv[1:]`` so that it receives SIGTERM when its parent dies (Linux prctl)."""
    if len(sys.argv) < 2:
        raise SystemExit("usage: python -m mobman.runtime.orphan_guard CMD [ARGS…]")
    parent = int(os.environ.pop("MOBMAN_GUARD_PARENT", "0") or 0)
    with contextlib.suppress(OSError, AttributeError):  # not Linux: run unguarded
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    if parent and os.getppid() != parent:  # the parent died before the flag was set
        raise SystemExit(1)
    os.execvp(sys.argv[1], sys.argv[1:])


if __name__ == "__main__":
    main()
