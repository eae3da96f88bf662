"""Optional parts of mobman (pip extras) and the error their absence raises.

``pip install mobman`` brings what the services, the models, the scenarios and their PNG plots
need. The heavy viewers are extras (sizes measured, README "Installing"):

* ``viz``: ``rerun-sdk`` (``mobman view``, ``mobman bag to-rerun``);
* ``foxglove``: ``foxglove-sdk`` (``mobman view --foxglove``).

A module that needs an extra imports it in ``try``/``except ModuleNotFoundError`` and raises
:func:`missing_extra`, so a missing extra is one clear line (``pip install 'mobman[viz]'``), not
a traceback, while static type checkers still see the real import.
"""

from __future__ import annotations

from mobman.errors import MobmanError

__all__ = ["EXTRAS", "MissingExtra", "missing_extra"]

#: extra → (distribution, what needs it).
EXTRAS: dict[str, tuple[str, str]] = {
    "viz": ("rerun-sdk", "the Rerun viewer (mobman view, mobman bag to-rerun)"),
    "foxglove": ("foxglove-sdk", "the Foxglove server (mobman view --foxglove)"),
}


class MissingExtra(MobmanError):
    """An optional dependency (a pip extra of mobman) is not installed."""


def missing_extra(exc: ImportError, extra: str) -> MissingExtra:
    """The error to raise when importing the dependency of ``extra`` failed with ``exc``.

    Args:
        exc: The ``ImportError`` of the failed import (its ``name`` is the missing module).
        extra: Name of the extra, a key of :data:`EXTRAS`.

    Returns:
        An exception naming the feature, the missing module and the ``pip install`` that fixes it.
    """
    distribution, feature = EXTRAS[extra]
    missing = exc.name or distribution
    return MissingExtra(
        f"{feature} needs {distribution}, which is not installed (no module {missing!r})",
        hint=f"pip install 'mobman[{extra}]'",
        extra=extra,
        module=missing,
    )
