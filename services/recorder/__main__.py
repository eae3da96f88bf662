"""``python -m services.recorder [-a | KEYEXPR…] [-x REGEX] -o FILE.mcap [--split-size B] [--split-duration S] [bus options]``."""

from services.recorder.service import cli_app

if __name__ == "__main__":
    cli_app(prog_name="python -m services.recorder")
