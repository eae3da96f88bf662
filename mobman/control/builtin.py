"""Imports the built-in controller modules, which register their types."""

from mobman.control import backstepping, effort_forward, linearization  # noqa: F401
