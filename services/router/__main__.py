"""``python -m services.router --listen tcp/0.0.0.0:7447 [--acl config/acl.yaml --users users.txt]``."""

from services.router.service import cli_app

if __name__ == "__main__":
    cli_app(prog_name="python -m services.router")
