"""Simulator configuration loading and loop pacing."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from mobman.errors import ConfigError
from mobman.runtime.pacing import Pacer, RealTimeFactor
from services.sim.config import SimConfig, load_sim_config


def test_layers_apply_in_order(tmp_path: Path) -> None:
    """Defaults, then the [sim] file section, then MOBMAN_SIM_* variables, then overrides."""
    path = tmp_path / "stack.toml"
    path.write_text(
        '[sim]\nworld = "wam"\nwatchdog_ticks = 20\nmode = "realtime"\n[sim.claims]\n"wam_joint_1/effort" = "ct"\n'
    )
    env = {"MOBMAN_SIM_WATCHDOG_TICKS": "30", "MOBMAN_SIM_BUS__PREFIX": "other"}
    cfg = load_sim_config(path, {"mode": "lockstep"}, environ=env)
    assert (cfg.world, cfg.watchdog_ticks, cfg.mode, cfg.bus.prefix) == (
        "wam",
        30,
        "lockstep",
        "other",
    )
    assert cfg.claims == {"wam_joint_1/effort": "ct"}
    assert SimConfig().physics_dt_s == 0.001


def test_bad_values_name_their_key() -> None:
    """An invalid value raises ConfigError naming the key."""
    with pytest.raises(ConfigError, match="world"):
        load_sim_config(None, {"world": "moon"}, environ={})
    with pytest.raises(ConfigError, match="control_period_ticks"):
        load_sim_config(None, {"control_period_ticks": 0}, environ={})


def test_command_age_must_stay_below_the_watchdog_window() -> None:
    """max_command_age_ticks >= watchdog_ticks (or negative) is refused, naming the key."""
    with pytest.raises(ConfigError, match="max_command_age_ticks"):
        load_sim_config(None, {"max_command_age_ticks": 10, "watchdog_ticks": 10}, environ={})
    with pytest.raises(ConfigError, match="max_command_age_ticks"):
        load_sim_config(None, {"max_command_age_ticks": -1}, environ={})
    assert (
        load_sim_config(
            None, {"max_command_age_ticks": 9, "watchdog_ticks": 10}, environ={}
        ).max_command_age_ticks
        == 9
    )


def test_pacer_keeps_an_absolute_schedule() -> None:
    """Twenty 5 ms periods with 2 ms of work take 100 ms in total, not 140 ms."""
    pacer = Pacer(0.005)
    start = time.monotonic()
    for _ in range(20):
        time.sleep(0.002)
        pacer.wait()
    elapsed = time.monotonic() - start
    assert 0.095 <= elapsed < 0.13


def test_real_time_factor_counts_running_time_only() -> None:
    """Time spent stopped (paused) does not enter the real-time factor."""
    rtf = RealTimeFactor()
    rtf.start()
    time.sleep(0.02)
    rtf.stop()
    time.sleep(0.05)
    rtf.advance(40_000_000)
    assert 1.2 < rtf.factor <= 2.05
