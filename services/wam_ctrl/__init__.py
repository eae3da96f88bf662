"""The WAM controller host service: see :mod:`services.wam_ctrl.service`."""
