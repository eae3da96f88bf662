"""``python -m services.recorder [-a | KEYEXPR…] [-x REGEX] -o FILE.mcap [--split-size B] [--split-duration S] [bus options]``."""

import os

# One Zenoh rx worker thread instead of two: the recorder only takes samples (nothing waits on
# it within a tick), and with two workers each arriving message tends to wake both: on the
# project's 2-core machine, twil_wam lockstep, its rx threads took ~210 µs of CPU per simulated
# tick with two workers and ~165 µs with one. Set before zenoh starts its runtime; an explicit
# ZENOH_RUNTIME wins.
os.environ.setdefault("ZENOH_RUNTIME", "(rx: (worker_threads: 1))")

from services.recorder.service import cli_app

if __name__ == "__main__":
    cli_app(prog_name="python -m services.recorder")
