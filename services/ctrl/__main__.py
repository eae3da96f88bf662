"""``python -m services.ctrl --robot-file FILE --robot GROUP [--config FILE] [--activate NAME …] [bus options]``."""

from services.ctrl.service import cli_app

if __name__ == "__main__":
    cli_app(prog_name="python -m services.ctrl")
