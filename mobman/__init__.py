"""mobman: control stack for the Twil + Barrett WAM mobile manipulator over Zenoh."""

from mobman.resources import config_dir, robots_dir, schemas_dir

__version__ = "0.1.0"

#: The packaged data folders (``mobman/data/…``, see :mod:`mobman.resources`).
ROBOTS_DIR = robots_dir()
SCHEMAS_DIR = schemas_dir()
CONFIG_DIR = config_dir()
