"""mobman: control stack for the Twil + Barrett WAM mobile manipulator over Zenoh."""

from pathlib import Path

__version__ = "0.1.0"

#: Repository root (robots/, config/, schemas/ live here).
REPO_ROOT = Path(__file__).resolve().parent.parent
ROBOTS_DIR = REPO_ROOT / "robots"
SCHEMAS_DIR = REPO_ROOT / "schemas"
CONFIG_DIR = REPO_ROOT / "config"
