"""The twil controller host service: :class:`mobman.runtime.host.ControllerHost` for robot ``twil``.

``python -m services.twil_ctrl [--config config/controllers.yaml] [--activate NAME …] [bus options]``
"""

from mobman.runtime.host import host_cli

#: Host name and robot this service defaults to.
HOST_NAME = "twil_ctrl"
ROBOT = "twil"

#: The typer app (the lead can mount it, e.g. as ``mobman host twil``).
cli_app = host_cli(HOST_NAME, ROBOT)

__all__ = ["cli_app", "HOST_NAME", "ROBOT"]
