"""The generic controller host service: :class:`mobman.runtime.host.ControllerHost` for any group.

``python -m services.ctrl --robot-file robot.yaml --robot GROUP [--config controllers.yaml]
[--activate NAME …] [bus options]``; the host is named ``<GROUP>_ctrl`` unless ``--host-name``
says otherwise.
"""

from mobman.runtime.host import host_cli

#: The typer app (``--robot`` is required in practice: the default names no group).
cli_app = host_cli("", "arm")

__all__ = ["cli_app"]
