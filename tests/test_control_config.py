"""config/controllers.yaml and its loader."""

from __future__ import annotations

import copy

import pytest
import yaml

from mobman.control.config import DEFAULT_PATH, load_controllers_config, parse_controllers_config
from mobman.errors import ConfigError


def test_shipped_controllers_yaml_loads_and_configures() -> None:
    """The shipped file validates and every controller in it configures with its own parameters."""
    from mobman.control import create_controller

    config = load_controllers_config()
    assert config.controller_manager.update_rate == 1000.0
    assert set(config.for_host("wam_ctrl")) == {
        "wam_effort",
        "wam_computed_torque",
        "wam_trajectory",
        "wam_cartesian",
        "wam_gravity_hold",
        "wam_reach",
    }
    for name, entry in config.controllers.items():
        c = create_controller(entry.type, name)
        c.configure(entry.configure_params())
        assert c.command_interfaces


@pytest.mark.parametrize(
    ("path", "value", "key"),
    [
        (("wam_computed_torque", "params", "kp"), "high", "wam_computed_torque.params.kp"),
        (("twil_backstepping", "type"), "nope", "twil_backstepping.type"),
        (
            ("wam_trajectory", "fallback_controllers"),
            ["ghost"],
            "wam_trajectory.fallback_controllers[0]",
        ),
        (("wam_cartesian", "colour"), "red", "wam_cartesian.colour"),
        (("wam_computed_torque", "active"), True, "wam_gravity_hold.active"),
        (("controller_manager", "update_rate"), -1, "controller_manager.update_rate"),
        (("twil_backstepping", "update_rate"), 300, "twil_backstepping.update_rate"),
    ],
)
def test_bad_entries_name_the_key(path: tuple[str, ...], value: object, key: str) -> None:
    """Each kind of bad entry raises ConfigError whose key is the dotted path of the culprit."""
    data = yaml.safe_load(DEFAULT_PATH.read_text())
    bad = copy.deepcopy(data)
    node = bad
    for part in path[:-1]:
        node = node[part]
    node[path[-1]] = value
    with pytest.raises(ConfigError) as info:
        parse_controllers_config(bad)
    assert info.value.key == key
