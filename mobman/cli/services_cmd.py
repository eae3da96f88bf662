"""``mobman sim``, ``mobman host twil_ctrl|wam_ctrl``, ``mobman ident-service``.

Run one service of the stack in the foreground (the same entry points as ``python -m
services.<name>``).

The service modules are imported only when their command runs, so the CLI stays quick to start.
"""

from __future__ import annotations

import importlib

import typer

_PASS_THROUGH = {"allow_extra_args": True, "ignore_unknown_options": True, "help_option_names": []}

#: command name → (module holding ``cli_app``, one-line help)
SERVICES = {
    "sim": (
        "services.sim.service",
        "Run the simulator service (e.g. --world twil_wam --mode lockstep --backend pybullet|model).",
    ),
    "twil-host": ("services.twil_ctrl.service", "Run the Twil controller host (twil_ctrl)."),
    "wam-host": ("services.wam_ctrl.service", "Run the WAM controller host (wam_ctrl)."),
    "ident-service": ("services.ident.service", "Run the identification service."),
    "router": (
        "services.router.service",
        "Run a Zenoh router (optionally authenticating, with access control).",
    ),
}


def _runner(module: str, name: str):  # type: ignore[no-untyped-def]
    def command(ctx: typer.Context) -> None:
        cli_app = importlib.import_module(module).cli_app
        cli_app(args=list(ctx.args), prog_name=f"mobman {name}")

    return command


def register(app: typer.Typer) -> None:
    """Add one pass-through command per service (``--help`` shows the service's own options)."""
    for name, (module, help_text) in SERVICES.items():
        app.command(name, help=help_text, context_settings=_PASS_THROUGH, add_help_option=False)(
            _runner(module, name)
        )
