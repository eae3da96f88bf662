"""The recorder as a service of the stack: parse options, open the bus, record until SIGTERM.

Same options as ``mobman bag record``; on SIGTERM/SIGINT it finishes the file (summary,
indexes, final lost counts). A SIGKILL leaves a file readable up to the last flush (~0.5 s).
"""

from __future__ import annotations

from pathlib import Path

import typer

from mobman.bus import Bus
from mobman.record.recorder import RECEIVE_TIMESTAMPING, run_recording
from mobman.runtime.service import (
    BusOptions,
    setup_logging,
    stop_event_on_signals,
    with_bus_options,
)


@with_bus_options
def record_command(
    key_exprs: list[str] | None = typer.Argument(
        None, help="Key expressions under the prefix (default: all)."
    ),
    all_keys: bool = typer.Option(False, "-a", "--all", help="Record every key under the prefix."),
    exclude: str | None = typer.Option(
        None, "-x", "--exclude", help="Regex of key expressions not to record."
    ),
    output: Path = typer.Option(
        ..., "-o", "--output", help="Output FILE.mcap (split parts FILE_1.mcap …)."
    ),
    split_size: int = typer.Option(
        0, "--split-size", help="Start a new file after this many bytes (0 = never)."
    ),
    split_duration: float = typer.Option(
        0.0, "--split-duration", help="Start a new file after this many seconds (0 = never)."
    ),
    flush_period: float = typer.Option(
        0.5, "--flush-period", help="Flush to disk at least this often [s]."
    ),
    compression: str = typer.Option("zstd", "--compression", help="zstd, lz4 or none."),
    attach: list[Path] | None = typer.Option(
        None, "--attach", help="Extra file to attach (stack config; repeatable)."
    ),
    duration: float = typer.Option(
        0.0, "--duration", help="Stop after this many seconds (0 = until SIGINT/SIGTERM)."
    ),
    world: str = typer.Option(
        "twil_wam",
        "--world",
        envvar="MOBMAN_WORLD",
        help="Robot file (a packaged robot's name, e.g. twil_wam, or a FILE.yaml) whose "
        "simulated URDF the Foxglove link transforms follow.",
    ),
    urdf: Path | None = typer.Option(
        None, "--urdf", help="URDF of the link transforms instead of the world's."
    ),
    tf_rate: float = typer.Option(
        30.0, "--tf-rate", help="Per-link Foxglove transforms per second of sim time [Hz]."
    ),
    pose_rate: float | None = typer.Option(
        None,
        "--pose-rate",
        help="Foxglove PoseInFrame/FrameTransform copies of each base pose per second of sim "
        "time [Hz] (default: --tf-rate; 0: every pose). The poses themselves are recorded in full.",
    ),
    *,
    bus_options: BusOptions,
) -> None:
    """Record key expressions to MCAP (json messages, jsonschema schemas, URDFs attached)."""
    log = setup_logging("recorder")
    stop = stop_event_on_signals()
    keys = [] if all_keys else list(key_exprs or [])
    # timestamping on: the session stamps each sample's receive time as it arrives (no Python per message)
    with Bus(bus_options.config(), zenoh_overrides=RECEIVE_TIMESTAMPING) as bus:
        log.info("recording %s to %s", ", ".join(keys) or bus.key("**"), output)
        stats, paths = run_recording(
            bus,
            output,
            keys,
            exclude=exclude,
            split_size_bytes=split_size,
            split_duration_s=split_duration,
            flush_period_s=flush_period,
            compression=compression,
            extra_attachments=attach or (),
            stop=stop,
            duration_s=duration,
            world=world,
            urdf=urdf,
            tf_rate_hz=tf_rate,
            pose_copies_rate_hz=pose_rate,
        )
    log.info(
        "wrote %d messages to %s in %.1f s (%.0f msgs/s), lost %d, rejected %d, dropped %d",
        stats.messages,
        ", ".join(map(str, paths)),
        stats.wall_s,
        stats.messages / max(stats.wall_s, 1e-9),
        stats.lost_total,
        stats.rejected,
        stats.dropped,
    )


cli_app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)
cli_app.command()(record_command)

__all__ = ["record_command", "cli_app"]
