"""Where ``package://NAME/...`` URIs point: the package path, as ROS and Pinocchio search it.

The path is, in order:

* each entry of ``MOBMAN_PACKAGE_PATH`` (``os.pathsep``-separated);
* each entry of ``ROS_PACKAGE_PATH`` (ROS 1's variable);
* ``share/`` of each entry of ``AMENT_PREFIX_PATH`` (a sourced ROS 2 workspace);
* ``share/`` of the installed cmeel prefix (``site-packages/cmeel.prefix``), where PyPI's
  ``example-robot-data`` and Pinocchio's own data land.

An entry may be a package's own folder (its name is ``NAME``) or a folder holding packages
(``NAME`` is a sub-folder), as ``ROS_PACKAGE_PATH`` entries are. When none holds it, the URDF's
own folder and its parents are tried last, as PyBullet does (a description shipped beside its
mesh package, such as ``pybullet_data/xarm``).
"""

from __future__ import annotations

import os
import sys
import sysconfig
from collections.abc import Mapping, Sequence
from pathlib import Path

from mobman.errors import ModelError

__all__ = ["PACKAGE_PREFIX", "cmeel_share", "package_path", "resolve_package_uri"]

PACKAGE_PREFIX = "package://"


def cmeel_share() -> Path | None:
    """``share/`` of the cmeel prefix in this interpreter's site-packages, if there is one."""
    candidates = [Path(sysconfig.get_paths()["purelib"]), *(Path(p) for p in sys.path if p)]
    for folder in candidates:
        share = folder / "cmeel.prefix" / "share"
        if share.is_dir():
            return share
    return None


def package_path(environ: Mapping[str, str] | None = None) -> tuple[Path, ...]:
    """The folders searched for packages, in order (module docstring).

    Args:
        environ: The environment to read (default ``os.environ``).
    """
    env = os.environ if environ is None else environ
    out: list[Path] = []
    for var in ("MOBMAN_PACKAGE_PATH", "ROS_PACKAGE_PATH"):
        out.extend(Path(p) for p in env.get(var, "").split(os.pathsep) if p)
    out.extend(Path(p) / "share" for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p)
    share = cmeel_share()
    if share is not None:
        out.append(share)
    return tuple(out)


def resolve_package_uri(
    uri: str, search: Sequence[Path] | None = None, urdf_folder: Path | None = None
) -> Path:
    """The file a ``package://NAME/rest`` URI names.

    Args:
        uri: The URI (a plain path is returned as it is).
        search: Folders to search (default :func:`package_path`).
        urdf_folder: The folder of the URDF that names it: it and its parents are tried last.

    Raises:
        ModelError: No folder of the path holds package ``NAME``.
    """
    if not uri.startswith(PACKAGE_PREFIX):
        return Path(uri)
    name, _, rest = uri[len(PACKAGE_PREFIX) :].partition("/")
    folders = tuple(package_path() if search is None else search)
    if urdf_folder is not None:
        folders += (urdf_folder, *urdf_folder.parents)
    for folder in folders:
        if folder.name == name and folder.is_dir():
            return folder / rest
        if (folder / name).is_dir():
            return folder / name / rest
    raise ModelError(
        f"package '{name}' of {uri!r} is on no folder of the package path",
        hint="add the folder holding it to MOBMAN_PACKAGE_PATH (searched: "
        + (", ".join(str(f) for f in folders) or "nothing")
        + ")",
        uri=uri,
    )
