"""The supervisor service (controller manager): see :mod:`services.supervisor.service`."""
