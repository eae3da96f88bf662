"""Configuration: defaults, then a file, then environment, then CLI; errors name the key."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import pytest

from mobman.bus import BusConfig, bus_config_from_env
from mobman.errors import ConfigError
from mobman.runtime.config import load_config, parse_override
from mobman.runtime.service import bus_config


@dataclass(frozen=True)
class Example:
    rate_hz: float = 1000.0
    mode: Literal["lockstep", "realtime"] = "lockstep"
    joints: tuple[str, ...] = ()
    bus: BusConfig = field(default_factory=BusConfig)


def test_layers_apply_in_order(tmp_path):
    """File overrides defaults, environment overrides the file, CLI overrides the environment."""
    path = tmp_path / "c.toml"
    path.write_text('[svc]\nrate_hz = 500\nmode = "realtime"\n[svc.bus]\nprefix = "file"\n')
    env = {"MOBMAN_SVC_BUS__PREFIX": "env", "MOBMAN_SVC_RATE_HZ": "250"}
    c = load_config(
        Example,
        path,
        section="svc",
        env_prefix="MOBMAN_SVC_",
        environ=env,
        overrides={"bus.prefix": "cli"},
    )
    assert (c.rate_hz, c.mode, c.bus.prefix) == (250.0, "realtime", "cli")


def test_yaml_file_loads(tmp_path):
    """A YAML file fills nested dataclasses and lists."""
    path = tmp_path / "c.yaml"
    path.write_text("joints: [a, b]\nbus:\n  connect: [tcp/127.0.0.1:7447]\n")
    c = load_config(Example, path)
    assert c.joints == ("a", "b") and c.bus.connect == ("tcp/127.0.0.1:7447",)


@pytest.mark.parametrize(
    "overrides, key",
    [
        ({"rate_hz": "fast"}, "rate_hz"),
        ({"mode": "sometimes"}, "mode"),
        ({"bus.mode": "mesh"}, "bus.mode"),
        ({"rat_hz": 1}, "rat_hz"),
        ({"bus.lease_ms": 5}, "bus.lease_ms"),
        ({"bus.listen": ["7447"]}, "bus.listen"),
    ],
)
def test_bad_values_name_the_key_and_what_was_expected(overrides, key):
    """Each bad value raises ConfigError whose key is the offending dotted key and whose text says what is expected."""
    with pytest.raises(ConfigError) as info:
        load_config(Example, overrides=overrides)
    assert info.value.key == key
    assert "expected" in str(info.value)


def test_bus_environment_variables(monkeypatch):
    """MOBMAN_BUS_* variables set the bus config and the CLI still wins."""
    env = {
        "MOBMAN_BUS_CONNECT": "tcp/127.0.0.1:1,tcp/127.0.0.1:2",
        "MOBMAN_BUS_MULTICAST": "true",
        "MOBMAN_BUS_PREFIX": "robot2",
    }
    c = bus_config_from_env(environ=env)
    assert (
        c.connect == ("tcp/127.0.0.1:1", "tcp/127.0.0.1:2") and c.multicast and c.prefix == "robot2"
    )
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    assert bus_config(prefix="cli").prefix == "cli"


def test_bad_bus_environment_value_names_the_variable():
    """A non-boolean MOBMAN_BUS_MULTICAST raises naming the variable."""
    with pytest.raises(ConfigError) as info:
        bus_config_from_env(environ={"MOBMAN_BUS_MULTICAST": "maybe"})
    assert info.value.key == "MOBMAN_BUS_MULTICAST"


def test_override_parsing():
    """--set KEY=VALUE parses JSON values and falls back to strings."""
    assert parse_override("a.b=3") == ("a.b", 3)
    assert parse_override("a=[1,2]") == ("a", [1, 2])
    assert parse_override("a=hello") == ("a", "hello")
    with pytest.raises(ConfigError):
        parse_override("novalue")
