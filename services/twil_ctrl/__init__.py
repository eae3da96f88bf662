"""The Twil controller host service: see :mod:`services.twil_ctrl.service`."""
