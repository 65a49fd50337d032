"""``msic-hil stream drive_table.h``: stream a generated table to a drive over CAN.

Signals: from the first line of this module on, SIGINT, SIGTERM and SIGHUP before the
bus is open end the process at once and quietly (nothing moves yet: exit 128 + the
signal); while streaming they run the stop sequence (:mod:`msic_hil.master.stopping`).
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
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import can  # noqa: E402
import click  # noqa: E402

from msic.cli.tools import Group  # noqa: E402
from msic.errors import BusError, InputError, MsicError  # noqa: E402
from msic.io.atomic import check_output_path  # noqa: E402
from msic_hil.cli.calibrate import calibrate_cmd  # noqa: E402
from msic_hil.cli.probe import probe_cmd, scale_options  # noqa: E402
from msic_hil.drive.axis import DriveConfig  # noqa: E402
from msic_hil.drive.embedded import EmbeddedDrive  # noqa: E402
from msic_hil.master.bridge import SYNC_SOURCES, Bridge, BridgeOptions  # noqa: E402
from msic_hil.master.report import Summary, summary_text  # noqa: E402
from msic_hil.master.resident import STREAM_MODES  # noqa: E402
from msic_hil.master.stopping import Interrupt, signal_exit_code, stop_signals  # noqa: E402
from msic_hil.master.table import StreamTable, load_table  # noqa: E402
from msic_hil.protocol import od as O  # noqa: E402
from msic_hil.protocol.busload import cycle_load  # noqa: E402
from msic_hil.protocol.busopen import DEFAULT_BITRATE, choose_bus  # noqa: E402
from msic_hil.protocol.conet import library_log  # noqa: E402
from msic_hil.sim.plant_config import config_from_options, plant_options  # noqa: E402

__all__ = ["EXIT_INTERRUPTED", "EXIT_STOPPED", "EXIT_STOP_FAILED", "EXIT_USAGE", "LOAD_WARN",
           "LOG_SUFFIXES", "MAX_HEARTBEAT_S", "MAX_SYNC_PERIOD_S", "TEXT_LOGS", "main",
           "stream_cmd"]

LOG_SUFFIXES = (".blf", ".asc", ".log", ".csv", ".trc")
"""python-can's writers that need no extra package (its .mf4 needs asammdf: not offered)."""

EXIT_STOPPED = 1
EXIT_USAGE = 2
EXIT_STOP_FAILED = 3
"""The drive was not at rest within the time its own limits give (named in the summary)."""
EXIT_INTERRUPTED = 130
"""SIGINT; SIGTERM 143, SIGHUP 129 (128 + the signal), after the same stop sequence."""
LOAD_WARN = 0.7
MAX_HEARTBEAT_S = 65.535
MAX_SYNC_PERIOD_S = 60.0
"""A stream stretched further would outlast every hang guard (and a real drive needs the
table's period anyway)."""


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
              help="The drive's EDS (CiA 306) [hil/protocol/msic_drive.eds, the virtual drive's].")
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
@plant_options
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
        if log_path and Path(log_path).suffix.lower() not in LOG_SUFFIXES:
            raise InputError("log", log_path, "a file ending in " + ", ".join(LOG_SUFFIXES))
        if log_path:
            check_output_path(log_path, "log")
        if plot_path:
            check_output_path(plot_path, "plot")      # now, not after the whole stream
        if not 1 <= node <= 127:
            raise BusError("node", node, "a CANopen node ID 1..127")
        if not 0 < response_timeout <= 3600:      # NaN fails too
            raise InputError("response-timeout", response_timeout, "seconds in (0, 3600]")
        if settle is not None and not 0 < settle <= 600:
            raise InputError("settle", settle, "seconds in (0, 600]")
        image = None
        if mode == "resident":
            from msic_codegen.header.reader import header_text
            from msic_hil.master.resident import resident_table

            image = header_text(table).encode("utf-8")
            tab = resident_table(image, distance_counts, name=table)[0]
        elif distance_counts is not None:
            raise InputError("distance", distance_counts, "a distance only with --mode "
                             "resident (a CSP stream plays the table's own move)")
        if mode == "resident" and drive_mode is not None:
            raise InputError("drive-mode", drive_mode, "a drive mode only with --mode csp "
                             "(the resident move runs in the msic drive's own mode)")
        else:
            tab = load_table(table)
        od = O.load_od(node, eds)
        from msic_hil.master.link import eds_mode

        eds_mode(od, drive_mode)                 # a drive of neither mode: 0x6502 named first
        O.check_objects(od)
        plant = config_from_options(crane, n_slosh, zeta, freqs).build()
        choice = choose_bus(interface, channel, bitrate)
        sync = sync or ("kernel" if choice.interface == "socketcan" else "bridge")
        if sync_period is not None and not 0 < sync_period <= MAX_SYNC_PERIOD_S:
            raise InputError("sync-period", sync_period,
                             f"a period in (0, {MAX_SYNC_PERIOD_S:g}] s")
        if not 0 < heartbeat_timeout <= MAX_HEARTBEAT_S:    # 0x1016 holds 16-bit ms
            raise InputError("heartbeat-timeout", heartbeat_timeout,
                             f"a time in (0, {MAX_HEARTBEAT_S:g}] s (0x1016's 16-bit ms)")
        wall = sync_period or tab.period
        rate_bits = float(choice.bitrate or DEFAULT_BITRATE)
        load = _stream_load(tab, od, node, velocity_ff, rate_bits, wall)
        if load > 1.0:
            raise BusError("bitrate", int(rate_bits), "a bitrate the stream fits in",
                              f"{load:.0%} bus load at {1 / wall:g} SYNC/s")
        warnings = [f"bus load {load:.0%} at {rate_bits / 1e3:g} kbit/s (over "
                    f"{LOAD_WARN:.0%}: little room for SDO, EMCY and other nodes)"] \
            if load > LOAD_WARN else []
        opts = BridgeOptions(node=node, settle_s=settle, sync=sync, speedup=tab.period / wall,
                             heartbeat_timeout_s=heartbeat_timeout,
                             bitrate=float(choice.bitrate or DEFAULT_BITRATE),
                             velocity_ff=velocity_ff, reset_fault=reset_fault, relative=relative,
                             counts_per_m=counts_per_m, feed=feed, drive_mode=drive_mode,
                             handshake_timeout_s=response_timeout,
                             feedback_timeout_s=response_timeout,
                             ramp_timeout_s=max(30.0, 6 * response_timeout))
        # the drive's limits are its own configuration, never the table's
        drive_cfg = DriveConfig(node=node, rate=tab.rate, counts_per_m=tab.counts_per_m,
                                a_max=drive_a_max, v_max=drive_v_max, bandwidth=bandwidth)
    except MsicError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(EXIT_USAGE)
    # from here on a stop signal only sets a flag: the bridge stops at a clean point, says
    # at which tick, and the log holds every frame counted
    interrupt = Interrupt()
    with stop_signals(interrupt), library_log() as library:
        click.echo(f"streaming {tab.ticks_total + 1} ticks at {tab.rate:g} Hz over "
                   f"{choice.description} (CANopen, node {node}, SYNC by {sync})",
                   err=True)   # stderr: --json output stays one object
        for w in warnings:
            click.echo(f"warning: {w}", err=True)
        summary, bridge = _run(choice, drive_cfg, plant, tab, image, distance_counts, opts,
                               log_path, interrupt, od, sync)
        summary.warnings.extend(warnings + library)
        summary.bus_load_estimate = load
        if summary.refused:
            param, value = bridge.refusal
            shown = {"table": table, "eds": eds or str(O.eds_path())}.get(str(value), value) \
                if param in ("table", "eds") else value
            # an SDO failure is its own line: drive N 0xIIII:SS = VALUE: abort 0x... (text)
            click.echo(f"error: {summary.stop_reason}" if param == "sdo" else
                       f"error: {param}={shown}: {summary.stop_reason} (nothing moved)",
                       err=True)
            if as_json:
                click.echo(json.dumps(summary.to_json()))
            sys.exit(EXIT_USAGE)
        if plot_path:
            from msic_hil.master.plot import plot_run

            plot_run(bridge, plot_path)
        _report(summary, as_json)
        code = _exit_code(summary, interrupt)
        if summary.stop_failed:
            v = summary.drive_velocity_counts_per_s
            click.echo(f"error: drive={node}: its stop did not finish within the "
                       f"{summary.stop_budget_s:.3g} s its limits give; it is "
                       f"{summary.drive_state} at "
                       f"{'an unknown velocity' if v is None else f'{v:.0f} counts/s'} "
                       "(see the summary's stop_reason)", err=True)
    if code:
        sys.exit(code)


def _run(choice: Any, drive_cfg: DriveConfig, plant: Any, tab: StreamTable,
         image: bytes | None, distance: int | None, opts: BridgeOptions,
         log_path: str | None, interrupt: Interrupt, od: Any,
         sync: str) -> tuple[Summary, Bridge]:
    """Open the bus (or the in-process drive), run the bridge, close the log on every path."""
    try:
        logger = can.Logger(log_path) if log_path else None
    except (OSError, ValueError) as exc:
        click.echo(f"error: log={log_path}: a file python-can can write ({exc})", err=True)
        sys.exit(EXIT_USAGE)
    close_error: str | None = None
    try:
        try:
            summary, bridge = _stream(choice, drive_cfg, plant, tab, image, distance, opts,
                                      logger, interrupt, od, sync)
        finally:
            close_error = _close_log(logger, log_path)
    except (can.CanError, OSError) as exc:
        click.echo(f"error: bus {choice.description}: {exc}", err=True)
        sys.exit(EXIT_STOPPED)
    summary.log = log_path
    if close_error and not summary.log_error:
        summary.log_error = close_error
    if summary.log_error and log_path:
        _salvage_log(log_path)
    return summary, bridge


def _stream(choice: Any, drive_cfg: DriveConfig, plant: Any, tab: StreamTable,
            image: bytes | None, distance: int | None, opts: BridgeOptions,
            logger: can.Listener | None, interrupt: Interrupt, od: Any,
            sync: str) -> tuple[Summary, Bridge]:
    """The bridge's run on the bus ``choice`` names (or with the drive in this process)."""
    if choice.embedded:
        emb = EmbeddedDrive(drive_cfg, plant, channel=choice.channel)
        with emb as bus:
            bridge = _bridge(bus, tab, image, distance, plant, opts, logger,
                             interrupt=interrupt, od=od,
                             sync_bus=emb.sync_bus() if sync == "kernel" else None)
            return bridge.run(), bridge
    bus = choice.open()
    try:
        bridge = _bridge(bus, tab, image, distance, plant, opts, logger, interrupt=interrupt,
                         od=od)
        return bridge.run(), bridge
    finally:
        bus.shutdown()


def _exit_code(s: Summary, interrupt: Interrupt) -> int:
    """3 for a stop that did not finish, 128 + the signal for an interrupted run, 1 for
    another stop, 0 for a run to the end."""
    if s.stop_failed:
        return EXIT_STOP_FAILED
    if s.stop_reason is None:
        return 0
    if s.stop_reason.startswith("interrupted (") and interrupt.signum is not None:
        return signal_exit_code(interrupt.signum)
    return EXIT_STOPPED


main.add_command(calibrate_cmd)
main.add_command(probe_cmd)


def _bridge(bus: can.BusABC, tab: StreamTable, image: bytes | None, distance: int | None,
            *args: Any, **kwargs: Any) -> Bridge:
    """The CSP bridge, or with a table image the resident one."""
    if image is None:
        return Bridge(bus, tab, *args, **kwargs)
    from msic_hil.master.resident import ResidentBridge

    return ResidentBridge(bus, image, distance, *args, **kwargs)


TEXT_LOGS = (".asc", ".log", ".csv", ".trc")


def _close_log(logger: can.Listener | None, path: str | None) -> str | None:
    """Flush and close the log on every path; say why if that fails."""
    if logger is None or path is None:
        return None
    try:
        logger.stop()
        return None
    except (OSError, ValueError) as exc:
        return f"{type(exc).__name__}: {exc}"


def _salvage_log(path: str) -> None:
    """A log that failed (a full disk) keeps what it wrote readable: a text log is cut back
    to its last whole line (a binary BLF keeps its whole containers)."""
    if Path(path).suffix.lower() not in TEXT_LOGS:
        return
    try:
        with open(path, "rb+") as f:
            data = f.read()
            f.truncate(data.rfind(b"\n") + 1)
    except OSError:
        pass


def _report(s: Summary, as_json: bool) -> None:
    click.echo(json.dumps(s.to_json()) if as_json else summary_text(s))


def _stream_load(tab: StreamTable, od: object, node: int, velocity_ff: bool, bitrate: float,
                 sync_period: float) -> float:
    """The stream's bus load before it starts: SYNC, RPDO(s), TPDOs of one cycle."""
    sensors = O.is_msic(*O.eds_identity(od)) and O.has_sensors(od)  # type: ignore[arg-type]
    ahead = sensors and all(i in od for i in O.AHEAD_OBJECTS)  # type: ignore[operator]
    frames = [(0x80, 0), (0x200 + node, 8 if ahead else 6), (0x180 + node, 8 if sensors else 6)]
    if velocity_ff:
        frames.append((0x300 + node, 4))
    if sensors:
        frames += [(0x280 + node, 8), (0x380 + node, 8)]
    return cycle_load(frames, 1.0 / sync_period, bitrate)


_restore_signals(_IMPORTING)       # importing is over: whoever imported us keeps its handlers
