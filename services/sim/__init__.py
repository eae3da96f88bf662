"""services.sim: the simulator service (PyBullet or the model backend), its claims and tick protocol."""
