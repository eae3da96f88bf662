"""services.wam_ctrl: the controller host of the WAM arm."""
