"""``mobman ident run FILE``.

The identification of K5...K8 offline, over a saved log; and the ``identification`` scenario command
for the ``mobman scenario`` group.

FILE is either an MCAP recording (``.mcap``, ``mobman bag record``: its ``mobman.JointState``
messages of the robot, in file order = receive order, read by :mod:`mobman.record.reader`; split
parts and unfinished files included) or JSON lines (anything else, below).

The log is JSON lines as ``mobman echo`` prints them: one object per line with keys ``key``,
``type`` and ``message``; lines of type ``mobman.JointState`` for the robot are used, others are
skipped. :func:`joint_states_from_jsonl` yields validated :class:`~mobman.msgs.JointState`, and the
estimator takes any iterator of them, so an MCAP reader only needs to yield the same.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import typer

from mobman.errors import MessageError, MobmanError
from mobman.resources import robots_dir

if TYPE_CHECKING:  # imported where used: the command group loads without the message types
    from mobman.msgs import JointState

_ROBOTS = robots_dir()


def joint_states_from_jsonl(
    path: str | Path, robot: str = "twil", skipped: list[int] | None = None
) -> Iterator[JointState]:
    """Validated JointStates of ``robot`` from a JSON-lines log, in file order.

    Args:
        path: The log (``mobman echo 'twil/joint_states' > FILE``).
        robot: Keep the states of this robot.
        skipped: If given, receives the numbers of lines that were not valid JointStates.

    Raises:
        MobmanError: The file cannot be read.
    """
    import msgspec

    from mobman.msgs import JointState

    try:
        handle = open(path, encoding="utf-8")  # noqa: SIM115 (closed by the with below)
    except OSError as exc:
        raise MobmanError(
            f"cannot read {path}: {exc}", hint="pass a JSON-lines file written by mobman echo"
        ) from None
    with handle:
        for number, line in enumerate(handle, 1):
            line = line.strip()
            if not line:
                continue
            try:
                record = json.loads(line)
                if record.get("type") != JointState.schema_name:
                    continue
                state = msgspec.convert(record["message"], JointState)
            except (
                json.JSONDecodeError,
                KeyError,
                TypeError,
                AttributeError,
                msgspec.ValidationError,
                ValueError,
                MessageError,
            ):
                if skipped is not None:
                    skipped.append(number)
                continue
            if state.robot == robot:
                yield state


def joint_states_from_mcap(
    path: str | Path, robot: str = "twil", skipped: list[int] | None = None
) -> Iterator[JointState]:
    """Validated JointStates of ``robot`` from an MCAP recording, in file (= receive) order.

    Args:
        path: The recording (first file; ``run_1.mcap`` … parts follow).
        robot: Keep the states of this robot.
        skipped: If given, receives the 1-based indexes (among the file's JointState messages)
            of payloads that did not validate.

    Raises:
        MobmanError: The file cannot be read (``RecordingError``).
    """
    from mobman.msgs import JointState, codec
    from mobman.record.reader import read_messages

    index = 0
    for m in read_messages(path, include_derived=False):
        if m.schema_name != JointState.schema_name:
            continue
        index += 1
        try:
            state = codec.decode(m.payload, JointState, key_expr=m.key_expr)
        except MessageError:
            if skipped is not None:
                skipped.append(index)
            continue
        if state.robot == robot:
            yield state


def joint_states_from_file(
    path: str | Path, robot: str = "twil", skipped: list[int] | None = None
) -> Iterator[JointState]:
    """:func:`joint_states_from_mcap` for ``.mcap`` files, :func:`joint_states_from_jsonl` otherwise."""
    if Path(path).suffix == ".mcap":
        return joint_states_from_mcap(path, robot, skipped)
    return joint_states_from_jsonl(path, robot, skipped)


def write_jsonl(states, path: str | Path, key: str = "mobman/twil/joint_states") -> None:  # type: ignore[no-untyped-def]
    """Write messages as ``mobman echo`` prints them (for tests and tools)."""
    import msgspec

    with open(path, "w", encoding="utf-8") as f:
        for s in states:
            f.write(
                json.dumps({"key": key, "type": s.schema_name, "message": msgspec.to_builtins(s)})
                + "\n"
            )


def run_offline_file(
    path: str | Path,
    urdf: Path,
    arm_q: list[float] | None,
    robot: str = "twil",
    history_every: int = 0,
) -> dict:
    """Identify over a log; the summary with the keys of the scenario's (no on-line parts)."""
    import numpy as np

    from mobman.ident.estimator import run_offline
    from mobman.ident.regressors import PARAM_NAMES
    from mobman.models.twil import twil_parameters_from_urdf
    from services.ident.service import make_identifier

    ident = make_identifier(urdf)
    skipped: list[int] = []
    history = run_offline(ident, joint_states_from_file(path, robot, skipped), history_every)
    params = twil_parameters_from_urdf(urdf, arm_q)
    model = np.array([params.K5, params.K6, params.K7, params.K8])
    values, std = ident.values, ident.std
    names = list(PARAM_NAMES)
    return {
        "file": str(path),
        "urdf": str(urdf),
        "arm_q": arm_q,
        "names": names,
        "estimates": dict(zip(names, values.tolist())),
        "model": dict(zip(names, model.tolist())),
        "covariance": dict(zip(names, ident.covariance.tolist())),
        "p_diagonal": dict(zip(names, ident.p_diagonal.tolist())),
        "std": dict(zip(names, std.tolist())),
        "relative_error": dict(zip(names, ((values - model) / np.abs(model)).tolist())),
        "sigma_error": dict(
            zip(names, (np.abs(values - model) / np.maximum(std, 1e-300)).tolist())
        ),
        "noise_variance": list(ident.noise_variance),
        "samples": ident.samples,
        "rejected": ident.rejected,
        "converged": ident.converged,
        "stats": ident.stats(),
        "skipped_lines": len(skipped),
        "history": history,
    }


def register(app: typer.Typer) -> None:
    """Add the ``mobman ident`` group (``run``)."""
    ident_app = typer.Typer(
        help="Parameter identification of the Twil base (thesis 3.2.5).", no_args_is_help=True
    )
    app.add_typer(ident_app, name="ident")

    @ident_app.command("run")
    def run(
        file: Path = typer.Argument(
            ...,
            help="MCAP recording (.mcap, mobman bag record) or JSON-lines log (mobman echo output).",
        ),
        json_out: Path | None = typer.Option(None, "--json", help="Write the summary JSON here."),
        robot: str = typer.Option("twil", "--robot", help="Robot whose states to use."),
        urdf: Path = typer.Option(
            _ROBOTS / "twil.urdf", "--urdf", help="URDF for r, b and the model values."
        ),
        arm: tuple[float, float, float, float, float, float, float] | None = typer.Option(
            None, "--arm", help="Arm pose Q1..Q7 for the model values (twil_wam.urdf)."
        ),
    ) -> None:
        """Run the RLS identifier over a saved log and print a table like thesis Table 4."""
        from mobman.scenarios.identification import print_table, write_summary

        try:
            summary = run_offline_file(file, urdf, list(arm) if arm else None, robot)
        except MobmanError as exc:
            typer.secho(f"error: {exc}", fg="red", err=True)
            raise typer.Exit(1) from None
        summary["world"] = urdf.stem
        print_table(summary, title=f"Identified parameters from {file.name} — cf. thesis Table 4")
        typer.echo(
            f"samples {summary['samples']}, rejected {summary['rejected']}, "
            f"skipped lines {summary['skipped_lines']}, converged {summary['converged']}"
        )
        if json_out is not None:
            write_summary(summary, json_out)


def register_scenario(scenario_app: typer.Typer) -> None:
    """Add ``identification`` to a ``mobman scenario`` group (for mobman/cli/scenario.py)."""

    @scenario_app.command("identification")
    def identification(
        world: str = typer.Option("twil", "--world", help="twil or twil_wam (arm held forward)."),
        duration: float = typer.Option(30.0, "--duration", help="Simulated time [s]."),
        json_out: Path | None = typer.Option(None, "--json", help="Write the summary JSON here."),
        plot: Path | None = typer.Option(
            None, "--plot", help="Directory for the PNG plots (Figs. 50-57)."
        ),
        decimation: int = typer.Option(
            100, "--decimation", help="Estimate published every N ticks."
        ),
    ) -> None:
        """Thesis 5.3: identify K5...K8 on line over Zenoh (sim + excitation + ident service)."""
        from mobman.scenarios.identification import print_table, run_identification, write_summary

        if world not in ("twil", "twil_wam"):
            typer.secho("error: --world must be twil or twil_wam", fg="red", err=True)
            raise typer.Exit(2)
        summary = run_identification(world, duration, decimation=decimation, plot_dir=plot)
        print_table(summary)
        typer.echo(
            f"samples {summary['samples']}, rejected {summary['rejected']}, "
            f"online-offline max |diff| {summary['online_offline_max_abs_diff']:.3g}, wall {summary['wall_s']:.1f} s"
        )
        if json_out is not None:
            write_summary(summary, json_out)
