"""``python -m services.ident [--robot twil] [--urdf robots/twil.urdf] [--decimation N] [bus options]``."""

from services.ident.service import cli_app

if __name__ == "__main__":
    cli_app(prog_name="python -m services.ident")
