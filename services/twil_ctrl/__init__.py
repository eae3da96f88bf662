"""services.twil_ctrl: the controller host of the Twil base."""
