"""services.router: a Zenoh router (in Python) that can authenticate and enforce access control."""
