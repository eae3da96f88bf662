"""The package data of mobman: robot descriptions, configuration files and message schemas.

They ship inside the package (``mobman/data/robots``, ``mobman/data/config``,
``mobman/data/schemas``, declared in ``pyproject.toml`` as package data) and are found with
:mod:`importlib.resources`, so the same code reads them from a checkout, an editable install, a
wheel installed in any virtual environment, or a container image. Nothing here depends on the
current working directory or on where the repository is.

PyBullet and Pinocchio open URDFs and meshes by file name, so the accessors return real
:class:`pathlib.Path` objects: when the package is on a file system (every install pip makes)
that is the file itself; when it is not (a zip import), the data folder is extracted once with
:func:`importlib.resources.as_file` and kept until the interpreter exits.
"""

from __future__ import annotations

import atexit
import contextlib
import functools
from importlib import resources
from pathlib import Path

from mobman.errors import MobmanError

__all__ = [
    "DataFileNotFound",
    "config_dir",
    "config_file",
    "config_path",
    "data_dir",
    "robot_file",
    "robot_path",
    "robots_dir",
    "schema_file",
    "schemas_dir",
]

#: Folder of the package holding the data, relative to the ``mobman`` package.
DATA_PACKAGE_DIR = "data"


class DataFileNotFound(MobmanError):
    """A file asked for by name is not in the package data."""


_extracted = contextlib.ExitStack()
atexit.register(_extracted.close)


@functools.cache
def data_dir() -> Path:
    """The folder ``mobman/data`` as a real path (extracted once if the package is zipped).

    Returns:
        An existing directory holding ``robots/``, ``config/`` and ``schemas/``.
    """
    traversable = resources.files("mobman") / DATA_PACKAGE_DIR
    if isinstance(traversable, Path):
        return traversable
    return _extracted.enter_context(resources.as_file(traversable))


def robots_dir() -> Path:
    """The robot descriptions: URDFs, their generator scripts and ``wheels/*.yaml``."""
    return data_dir() / "robots"


def config_dir() -> Path:
    """The configuration files: ``controllers.yaml``, ``adapt.yaml``, ``fault.yaml``, ``acl.yaml``."""
    return data_dir() / "config"


def schemas_dir() -> Path:
    """The JSON Schemas of the messages (``mobman.<Type>.json``) and their ``README.md``."""
    return data_dir() / "schemas"


def _existing(folder: Path, name: str, kind: str) -> Path:
    path = folder / name
    if not path.exists():
        available = ", ".join(sorted(p.name for p in folder.iterdir())) if folder.is_dir() else ""
        raise DataFileNotFound(
            f"no {kind} file {name!r} in the package data ({folder})",
            hint=f"one of: {available}" if available else "reinstall mobman (package data missing)",
        )
    return path


def robot_file(name: str) -> Path:
    """A file of the packaged robot descriptions.

    Args:
        name: Path relative to the robots folder, e.g. ``twil.urdf`` or ``wheels/twil.yaml``.

    Returns:
        The file's path.

    Raises:
        DataFileNotFound: No such file in the package data.
    """
    return _existing(robots_dir(), name, "robot")


def config_file(name: str) -> Path:
    """A packaged configuration file, e.g. ``controllers.yaml``.

    Args:
        name: File name in the config folder.

    Returns:
        The file's path.

    Raises:
        DataFileNotFound: No such file in the package data.
    """
    return _existing(config_dir(), name, "config")


def schema_file(name: str) -> Path:
    """A packaged JSON Schema, e.g. ``mobman.JointState.json``.

    Args:
        name: File name in the schemas folder.

    Returns:
        The file's path.

    Raises:
        DataFileNotFound: No such file in the package data.
    """
    return _existing(schemas_dir(), name, "schema")


def _given_or_packaged(path: str | Path, folder: Path) -> Path:
    given = Path(path)
    if given.exists() or given.is_absolute():
        return given
    packaged = folder / given
    return packaged if packaged.exists() else given


def config_path(path: str | Path) -> Path:
    """A configuration file given on a command line: a path, else a packaged config file name.

    A path that exists (relative to the working directory, or absolute) is used as it is, so a
    user's own file always wins; otherwise a relative name (``controllers.yaml``, as the compose
    topology passes it) names the file of the packaged config folder. This is how
    ``--robot-description twil_wam.urdf`` already resolves in the robots folder.

    Args:
        path: File path or packaged file name.

    Returns:
        The path to open (it may not exist: the caller reports a missing file).
    """
    return _given_or_packaged(path, config_dir())


def robot_path(path: str | Path) -> Path:
    """A robot file given on a command line: a path, else a name in the packaged robots folder.

    As :func:`config_path`: ``twil_wam.urdf`` or ``wheels/twil.yaml`` name packaged files unless
    such a path exists in the working directory.

    Args:
        path: File path or packaged file name.

    Returns:
        The path to open (it may not exist: the caller reports a missing file).
    """
    return _given_or_packaged(path, robots_dir())
