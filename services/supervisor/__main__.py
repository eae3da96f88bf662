"""``python -m services.supervisor [--config config/controllers.yaml] [--stack FILE] [--spawn NAME …] [bus options]``."""

from services.supervisor.service import cli_app

if __name__ == "__main__":
    cli_app(prog_name="python -m services.supervisor")
