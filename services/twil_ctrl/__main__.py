"""``python -m services.twil_ctrl [--config FILE] [--activate NAME …] [bus options]``."""

from services.twil_ctrl.service import cli_app

if __name__ == "__main__":
    cli_app(prog_name="python -m services.twil_ctrl")
