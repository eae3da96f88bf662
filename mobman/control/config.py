"""Loader of ``config/controllers.yaml``: typed, frozen, validated; errors name the bad key.

Layout (ros2_control-like)::

    controller_manager: {update_rate: 1000}
    <controller name>:
      type: <registered type>       # required
      robot: <robot>                # required
      host: <controller host>       # required
      joints: [...]                 # optional: the type's default joints
      params: {...}                 # the type's parameters, checked against its params dataclass
      update_rate: <Hz>             # optional; 0 = every tick; must divide the manager's rate
      fallback_controllers: [...]   # names of other controllers, same robot
      active: <bool>                # start active

Checks: unknown keys, types, that ``type`` is registered, that ``params`` (with ``joints``)
configure the type (parsed by :func:`mobman.control.interface.parse_params`, no model is
loaded), that fallbacks exist and are not the controller itself, and that no two controllers
that start active claim the same joint.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from mobman.control.interface import controller_types, parse_params
from mobman.errors import ConfigError, ControllerError
from mobman.resources import config_file, config_path

__all__ = [
    "ControllerManagerConfig",
    "ControllerConfig",
    "ControllersConfig",
    "load_controllers_config",
    "parse_controllers_config",
]

DEFAULT_PATH = config_file("controllers.yaml")


@dataclass(frozen=True)
class ControllerManagerConfig:
    """``controller_manager`` section. update_rate [Hz]: the simulator's control rate."""

    update_rate: float = 1000.0


@dataclass(frozen=True)
class ControllerConfig:
    """One controller entry (see the module docstring)."""

    name: str
    type: str
    robot: str
    host: str
    joints: tuple[str, ...] = ()
    params: Mapping[str, Any] = field(default_factory=dict)
    update_rate: float = 0.0
    fallback_controllers: tuple[str, ...] = ()
    active: bool = False

    def configure_params(self) -> dict[str, Any]:
        """The dict to pass to ``Controller.configure`` (params + joints)."""
        out = dict(self.params)
        if self.joints:
            out["joints"] = list(self.joints)
        return out


@dataclass(frozen=True)
class ControllersConfig:
    """The whole file."""

    controller_manager: ControllerManagerConfig
    controllers: Mapping[str, ControllerConfig]

    def for_host(self, host: str) -> dict[str, ControllerConfig]:
        """Controllers run by ``host``."""
        return {n: c for n, c in self.controllers.items() if c.host == host}

    def initially_active(self) -> tuple[str, ...]:
        """Names of the controllers that start active."""
        return tuple(n for n, c in self.controllers.items() if c.active)


_ENTRY_KEYS = (
    "type",
    "robot",
    "host",
    "joints",
    "params",
    "update_rate",
    "fallback_controllers",
    "active",
)


def _str(value: Any, key: str, source: str) -> str:
    if not isinstance(value, str) or not value:
        raise ConfigError(key, "a non-empty string", value, source=source)
    return value


def _str_list(value: Any, key: str, source: str) -> tuple[str, ...]:
    if value is None:
        return ()
    if not isinstance(value, (list, tuple)):
        raise ConfigError(key, "a list of strings", value, source=source)
    return tuple(_str(v, f"{key}[{i}]", source) for i, v in enumerate(value))


def _rate(value: Any, key: str, source: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value < 0:
        raise ConfigError(key, "a number >= 0 [Hz]", value, source=source)
    return float(value)


def parse_controllers_config(data: Mapping[str, Any], source: str = "") -> ControllersConfig:
    """Validate a parsed YAML mapping.

    Raises:
        ConfigError: Naming the offending dotted key.
    """
    if not isinstance(data, Mapping):
        raise ConfigError("<root>", "a mapping", type(data).__name__, source=source)
    manager_data = data.get("controller_manager", {}) or {}
    if not isinstance(manager_data, Mapping):
        raise ConfigError("controller_manager", "a table", manager_data, source=source)
    unknown = sorted(set(manager_data) - {"update_rate"})
    if unknown:
        raise ConfigError(
            f"controller_manager.{unknown[0]}",
            "update_rate only",
            manager_data[unknown[0]],
            source=source,
        )
    rate = _rate(manager_data.get("update_rate", 1000.0), "controller_manager.update_rate", source)
    if rate <= 0:
        raise ConfigError("controller_manager.update_rate", "a rate > 0 [Hz]", rate, source=source)
    manager = ControllerManagerConfig(update_rate=rate)
    types_ = controller_types()
    controllers: dict[str, ControllerConfig] = {}
    for name, entry in data.items():
        if name == "controller_manager":
            continue
        if not isinstance(entry, Mapping):
            raise ConfigError(str(name), "a table of controller settings", entry, source=source)
        unknown = sorted(set(entry) - set(_ENTRY_KEYS))
        if unknown:
            raise ConfigError(
                f"{name}.{unknown[0]}",
                "one of " + ", ".join(_ENTRY_KEYS),
                entry[unknown[0]],
                source=source,
            )
        for required in ("type", "robot", "host"):
            if required not in entry:
                raise ConfigError(f"{name}.{required}", "a non-empty string", None, source=source)
        type_name = _str(entry["type"], f"{name}.type", source)
        if type_name not in types_:
            raise ConfigError(
                f"{name}.type", "one of " + ", ".join(sorted(types_)), type_name, source=source
            )
        params = entry.get("params", {}) or {}
        if not isinstance(params, Mapping):
            raise ConfigError(f"{name}.params", "a table", params, source=source)
        if "joints" in params:
            raise ConfigError(
                f"{name}.params.joints",
                "joints at the controller level (name.joints)",
                params["joints"],
                source=source,
            )
        cfg = ControllerConfig(
            name=str(name),
            type=type_name,
            robot=_str(entry["robot"], f"{name}.robot", source),
            host=_str(entry["host"], f"{name}.host", source),
            joints=_str_list(entry.get("joints"), f"{name}.joints", source),
            params=dict(params),
            update_rate=_rate(entry.get("update_rate", 0.0), f"{name}.update_rate", source),
            fallback_controllers=_str_list(
                entry.get("fallback_controllers"), f"{name}.fallback_controllers", source
            ),
            active=entry.get("active", False),
        )
        if not isinstance(cfg.active, bool):
            raise ConfigError(f"{name}.active", "a boolean", cfg.active, source=source)
        if (
            cfg.update_rate > 0
            and abs(rate / cfg.update_rate - round(rate / cfg.update_rate)) > 1e-9
        ):
            raise ConfigError(
                f"{name}.update_rate", f"a divisor of {rate:g} Hz", cfg.update_rate, source=source
            )
        try:
            parse_params(types_[type_name].params_type, cfg.configure_params())
        except ControllerError as exc:
            bad = exc.data.get("key")
            key = (
                f"{name}.params.{bad}"
                if bad and bad != "joints"
                else (f"{name}.joints" if bad == "joints" else f"{name}.params")
            )
            raise ConfigError(
                key, exc.hint or "a valid value", exc.message, source=source
            ) from None
        controllers[cfg.name] = cfg
    for name, cfg in controllers.items():
        for i, fb in enumerate(cfg.fallback_controllers):
            if fb not in controllers or fb == name:
                raise ConfigError(
                    f"{name}.fallback_controllers[{i}]",
                    "the name of another configured controller",
                    fb,
                    source=source,
                )
            if controllers[fb].robot != cfg.robot:
                raise ConfigError(
                    f"{name}.fallback_controllers[{i}]",
                    f"a controller of robot '{cfg.robot}'",
                    fb,
                    source=source,
                )
    owners: dict[tuple[str, str], str] = {}
    for name, cfg in controllers.items():
        if not cfg.active:
            continue
        joints = (
            cfg.joints
            or types_[cfg.type](name).default_joints()
            or tuple(getattr(types_[cfg.type].params_type(), "joints", ()))
        )
        for j in joints:
            if (cfg.robot, j) in owners:
                raise ConfigError(
                    f"{name}.active",
                    f"false: joint '{j}' is already claimed by active '{owners[(cfg.robot, j)]}'",
                    True,
                    source=source,
                )
            owners[(cfg.robot, j)] = name
    return ControllersConfig(manager, controllers)


def load_controllers_config(path: str | Path = DEFAULT_PATH) -> ControllersConfig:
    """Read and validate a controllers YAML file (default ``config/controllers.yaml``).

    Raises:
        ConfigError: Missing/unreadable file or any bad key (named, with the file).
    """
    p = config_path(path)
    if not p.is_file():
        raise ConfigError("<file>", "an existing controllers YAML file", str(p))
    try:
        data = yaml.safe_load(p.read_text()) or {}
    except yaml.YAMLError as exc:
        raise ConfigError("<file>", "valid YAML", f"{p}: {exc}") from None
    return parse_controllers_config(data, source=str(p))
