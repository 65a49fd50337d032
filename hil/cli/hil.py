"""``msic-hil stream drive_table.h``: stream a generated table to a drive over CAN.

Signals: from the first line of this module on, SIGINT, SIGTERM and SIGHUP before the
bus is open end the process at once and quietly (nothing moves yet: exit 128 + the
signal); while streaming they run the stop sequence (:mod:`msic_hil.master.stream.stopping`).
"""

from __future__ import annotations

import os
import signal
import sys

_QUIT_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def _quit_quietly(signum: int, _frame: object) -> None:
    """A stop signal while no drive moves: leave now, one line, no traceback (os.write: a
    signal may land inside a buffered write to stderr)."""
    name = "Ctrl-C" if signum == signal.SIGINT else signal.Signals(signum).name
    os.write(2, f"interrupted ({name}) while no drive was moving\n".encode())
    raise SystemExit(128 + signum)


def _quiet_signals() -> dict[int, object]:
    return {s: signal.signal(s, _quit_quietly) for s in _QUIT_SIGNALS}


def _restore_signals(previous: dict[int, object]) -> None:
    for s, handler in previous.items():
        signal.signal(s, handler)       # type: ignore[arg-type]


# the imports below take about half a second; a Ctrl-C in them must not print a traceback
_IMPORTING = _quiet_signals()

import json  # noqa: E402
from typing import Any  # noqa: E402

import click  # noqa: E402

from msic.errors import MsicError  # noqa: E402
from msic.io.commandline import Group  # noqa: E402
from msic_hil.cli.calibrate import calibrate_cmd  # noqa: E402
from msic_hil.cli.exits import (  # noqa: E402
    EXIT_INTERRUPTED,
    EXIT_STOP_FAILED,
    EXIT_STOPPED,
    EXIT_USAGE,
    bus_failed,
    exit_code,
    fail,
    stop_failed_line,
)
from msic_hil.cli.probe import probe_cmd, scale_options  # noqa: E402
from msic_hil.drive.axis import DriveConfig  # noqa: E402
from msic_hil.master.commission.options import STREAM_MODES, SYNC_SOURCES  # noqa: E402
from msic_hil.master.stream.stops import Interrupt  # noqa: E402
from msic_hil.master.summary.report import Summary, summary_text  # noqa: E402
from msic_hil.protocol import od as O  # noqa: E402
from msic_hil.protocol.busopen import DEFAULT_BITRATE, choose_bus  # noqa: E402
from msic_hil.run.session import (  # noqa: E402
    TEXT_LOGS,
    BusFailed,
    LogNotOpened,
    signals_and_library_log,
)
from msic_hil.run.stream import (  # noqa: E402
    LOAD_WARN,
    LOG_SUFFIXES,
    MAX_HEARTBEAT_S,
    MAX_SYNC_PERIOD_S,
    StreamResult,
    run_stream,
    stream_spec,
)
from msic_hil.sim.plant_config import stream_plant_options  # noqa: E402

__all__ = ["EXIT_INTERRUPTED", "EXIT_STOPPED", "EXIT_STOP_FAILED", "EXIT_USAGE", "LOAD_WARN",
           "LOG_SUFFIXES", "MAX_HEARTBEAT_S", "MAX_SYNC_PERIOD_S", "TEXT_LOGS", "main",
           "stream_cmd"]

class _HilGroup(Group):
    """The group whose invocation keeps the quiet exit on signals until a command takes
    them over (the stream's or the calibration's stop sequence)."""

    def main(self, *args: Any, **kwargs: Any) -> Any:
        previous = _quiet_signals()
        try:
            return super().main(*args, **kwargs)
        finally:
            _restore_signals(previous)


@click.group(cls=_HilGroup, context_settings={"help_option_names": ["-h", "--help"]})
def main() -> None:
    """Hardware-in-the-loop over CAN: stream drive tables to a CiA 402 drive."""


@main.command("stream")
@click.argument("table", type=click.Path(dir_okay=False))
@click.option("--interface", default=None,
              help="python-can interface (socketcan, pcan, ...). Default: python-can's "
                   "configuration, else the virtual drive in this process.")
@click.option("--channel", default=None, help="Channel, e.g. vcan0.")
@click.option("--bitrate", type=int, default=None,
              help=f"Bus bitrate (bit/s), also the bus-load reference [{DEFAULT_BITRATE}].")
@click.option("--node", type=int, default=1, show_default=True, help="Drive node ID.")
@click.option("--eds", type=click.Path(dir_okay=False), default=None,
              help="The drive's EDS (CiA 306) [hil/msic_drive.eds, the virtual drive's].")
@scale_options
@click.option("--sync", "sync", type=click.Choice(sorted(SYNC_SOURCES)), default=None,
              help="Who sends SYNC: " + "; ".join(f"{k}: {v}" for k, v in
                                                  sorted(SYNC_SOURCES.items()))
              + " [kernel on socketcan, else bridge].")
@click.option("--sync-period", type=float, default=None,
              help="Wall seconds between SYNCs [the table's period]. Longer slows the stream "
                   "for slow hosts: the virtual drive steps its own period (0x60C2) per SYNC; a "
                   "real drive needs the table's period.")
@click.option("--heartbeat-timeout", type=float, default=1.0, show_default=True,
              help="The drive's consumer time for the bridge's heartbeat, s (0x1016).")
@click.option("--log", "log_path", type=click.Path(dir_okay=False), default=None,
              help="Log every frame; format by suffix (" + ", ".join(LOG_SUFFIXES) + "), "
                   "readable with can.LogReader.")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), default=None,
              help="PNG of the sensor frames against the offline prediction.")
@click.option("--settle", type=float, default=None,
              help="Settle window after the move, s, where the residual is measured "
                   "[one period of the slowest mode].")
@click.option("--velocity-ff", is_flag=True, help="Also send the velocity feed-forward frame.")
@click.option("--reset-fault", is_flag=True, help="Reset a drive found in fault, then stream.")
@click.option("--relative", is_flag=True,
              help="Start from wherever the drive is (offset the table), not the table's start.")
@click.option("--bandwidth", type=float, default=None,
              help="In-process drive: position-loop bandwidth rad/s [ideal following].")
@click.option("--drive-a-max", type=float, default=DriveConfig.a_max, show_default=True,
              help="In-process drive: its acceleration limit, m/s^2 (its own, not the table's).")
@click.option("--drive-v-max", type=float, default=DriveConfig.v_max, show_default=True,
              help="In-process drive: its velocity limit, m/s.")
@click.option("--response-timeout", type=float, default=5.0, show_default=True,
              help="Seconds to wait for the drive's answer (state change, feedback) before "
                   "giving up; raise it for slow (emulated) hosts.")
@click.option("--mode", type=click.Choice(list(STREAM_MODES)), default="csp", show_default=True,
              help="; ".join(f"{k}: {v}" for k, v in STREAM_MODES.items()) + ".")
@click.option("--distance", "distance_counts", type=int, default=None,
              help="With --mode resident: the move, counts (either sign) [the table's own].")
@click.option("--drive-mode", type=click.Choice(["csp", "ip"]), default=None,
              help="The drive's mode for the stream: csp (cyclic synchronous position, 8) or "
                   "ip (interpolated position, 7) [csp where the drive's 0x6502 offers it, "
                   "else ip].")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as one JSON object.")
@stream_plant_options
def stream_cmd(table: str, interface: str | None, channel: str | None, bitrate: int | None,
               node: int, eds: str | None, counts_per_m: float | None, feed: float | None,
               sync: str | None, sync_period: float | None,
               heartbeat_timeout: float, log_path: str | None, plot_path: str | None,
               settle: float | None,
               velocity_ff: bool, reset_fault: bool, relative: bool, bandwidth: float | None,
               drive_a_max: float, drive_v_max: float,
               response_timeout: float, mode: str, distance_counts: int | None,
               drive_mode: str | None, as_json: bool, crane: tuple[str, ...], n_slosh: int,
               zeta: str | None, freqs: str | None) -> None:
    """Stream TABLE (a drive_table.h from msic-codegen) one setpoint per tick.

    A CANopen master (CiA 301/402): boots and checks the drive, configures its
    PDOs by SDO, sets cyclic synchronous position mode (or interpolated position
    where the drive lacks CSP, or with --drive-mode ip), starts it by NMT,
    walks the CiA 402 states, then sends one target per SYNC by RPDO, holds
    the final target for the settle window, and prints a summary: frames,
    losses, jitter, bus load, final error, EMCYs, and the residual swing and
    sloshing from the drive's sensor objects beside the offline prediction.
    On Ctrl-C (SIGINT, also SIGTERM and SIGHUP), an error, a drive fault or an NMT change
    it quick-stops the drive to rest, disables it, closes the log and says at which tick it
    stopped (exit 1; a signal 128 + its number). A stop the drive does not finish within
    the time its own limits give is escalated (disable voltage) and named: exit 3. A drive
    refused before anything moved is an error line, exit 2.
    """
    try:
        spec, choice = stream_spec(locals(), lambda: choose_bus(interface, channel, bitrate))
    except MsicError as exc:
        fail(str(exc), EXIT_USAGE)
    # from here on a stop signal only sets a flag: the bridge stops at a clean point, says
    # at which tick, and the log holds every frame counted
    interrupt = Interrupt()
    with signals_and_library_log(interrupt) as library:
        click.echo(f"streaming {spec.table.ticks_total + 1} ticks at {spec.table.rate:g} Hz "
                   f"over {choice.description} (CANopen, node {node}, SYNC by "
                   f"{spec.options.sync})", err=True)   # stderr: --json output stays one object
        for w in spec.warnings:
            click.echo(f"warning: {w}", err=True)
        try:
            result = run_stream(spec, choice, interrupt)
        except LogNotOpened as exc:
            fail(str(exc), EXIT_USAGE)
        except BusFailed as exc:
            bus_failed(exc.description, exc.cause)
        summary = result.summary
        summary.warnings.extend(library)
        if summary.refused:
            fail(_refusal(result, table, eds), EXIT_USAGE, summary.to_json() if as_json else None)
        if plot_path:
            from msic_hil.master.summary.plot import plot_run

            plot_run(result.bridge, plot_path)
        _report(summary, as_json)
        code = exit_code(summary, interrupt.signum)
        if summary.stop_failed:
            click.echo(f"error: {stop_failed_line(node, summary, see_summary=True)}", err=True)
    if code:
        sys.exit(code)


def _refusal(result: StreamResult, table: str, eds: str | None) -> str:
    """A refused stream's line: an SDO failure is its own (drive N 0xIIII:SS = VALUE: abort
    0x... (text)); else the parameter refused, its value, why (nothing moved)."""
    param, value = result.refusal
    reason = result.summary.stop_reason
    if param == "sdo":
        return f"{reason}"
    shown = {"table": table, "eds": eds or str(O.eds_path())}.get(str(value), value) \
        if param in ("table", "eds") else value
    return f"{param}={shown}: {reason} (nothing moved)"


main.add_command(calibrate_cmd)
main.add_command(probe_cmd)


def _report(s: Summary, as_json: bool) -> None:
    click.echo(json.dumps(s.to_json()) if as_json else summary_text(s))


_restore_signals(_IMPORTING)       # importing is over: whoever imported us keeps its handlers
