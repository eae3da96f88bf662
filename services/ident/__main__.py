"""``python -m services.ident [--robot twil] [--urdf twil.urdf] [--decimation N] [bus options]``."""

import os

# One Zenoh rx worker thread instead of two: the service drains its queue in batches (nothing
# waits on it within a tick), and with two workers each arriving joint state tends to wake both
# (twil_wam lockstep: rx threads ~43 -> ~30 µs of CPU per simulated tick). Set before zenoh
# starts its runtime; an explicit ZENOH_RUNTIME wins.
os.environ.setdefault("ZENOH_RUNTIME", "(rx: (worker_threads: 1))")

from services.ident.service import cli_app

if __name__ == "__main__":
    cli_app(prog_name="python -m services.ident")
