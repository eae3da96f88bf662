"""``python -m services.adapt --controller twil_backstepping[@twil_ctrl] [--config config/adapt.yaml] [bus options]``."""

from services.adapt.service import cli_app

if __name__ == "__main__":
    cli_app(prog_name="python -m services.adapt")
