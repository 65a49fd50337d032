"""``msic-hil stream drive_table.h``: stream a generated table to a drive over CAN."""

from __future__ import annotations

import json
import signal
import sys
import threading
from pathlib import Path

import can
import click

from msic.errors import DesignError

from .bridge import Bridge, BridgeOptions, Summary
from .busopen import DEFAULT_BITRATE, choose_bus
from .drive import DriveConfig
from .embedded import EmbeddedDrive
from .plant_config import config_from_options, plant_options
from .table import load_table

LOG_SUFFIXES = (".blf", ".asc", ".log", ".csv", ".trc", ".mf4")

EXIT_STOPPED = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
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
@click.option("--log", "log_path", type=click.Path(dir_okay=False), default=None,
              help="Log every frame; format by suffix (.blf, .asc, .log), readable with "
                   "can.LogReader.")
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
@click.option("--response-timeout", type=float, default=5.0, show_default=True,
              help="Seconds to wait for the drive's answer (state change, feedback) before "
                   "giving up; raise it for slow (emulated) hosts.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as one JSON object.")
@plant_options
def stream_cmd(table: str, interface: str | None, channel: str | None, bitrate: int | None,
               node: int, log_path: str | None, plot_path: str | None, settle: float | None,
               velocity_ff: bool, reset_fault: bool, relative: bool, bandwidth: float | None,
               response_timeout: float, as_json: bool, crane: tuple[str, ...], n_slosh: int,
               zeta: str | None, freqs: str | None) -> None:
    """Stream TABLE (a drive_table.h from msic-codegen) one setpoint per tick.

    Takes the drive to operation enabled, streams on an absolute-deadline
    schedule, holds the final target for the settle window, and prints a
    summary: frames, losses, jitter, bus load, final error, and the residual
    swing and sloshing from the sensor frames beside the offline prediction.
    On Ctrl-C, an error or a drive fault it quick-stops the drive, disables
    it, closes the log and says at which tick it stopped.
    """
    try:
        if log_path and Path(log_path).suffix.lower() not in LOG_SUFFIXES:
            raise DesignError("log", log_path, "a file ending in " + ", ".join(LOG_SUFFIXES))
        tab = load_table(table)
        plant = config_from_options(crane, n_slosh, zeta, freqs).build()
        choice = choose_bus(interface, channel, bitrate)
        opts = BridgeOptions(node=node, settle_s=settle,
                             bitrate=float(choice.bitrate or DEFAULT_BITRATE),
                             velocity_ff=velocity_ff, reset_fault=reset_fault, relative=relative,
                             handshake_timeout_s=response_timeout,
                             feedback_timeout_s=response_timeout,
                             ramp_timeout_s=max(30.0, 6 * response_timeout))
        drive_cfg = DriveConfig(node=node, rate=tab.rate, counts_per_m=tab.counts_per_m,
                                a_max=tab.a_max or DriveConfig.a_max,
                                v_max=tab.v_max or DriveConfig.v_max, bandwidth=bandwidth)
    except DesignError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(EXIT_USAGE)
    # from here on Ctrl-C only sets a flag: the bridge stops at a clean point, says at which
    # tick, and the log holds every frame counted
    interrupt = threading.Event()
    previous = signal.signal(signal.SIGINT, lambda *_: interrupt.set())
    click.echo(f"streaming {tab.ticks_total + 1} ticks at {tab.rate:g} Hz over "
               f"{choice.description}", err=True)   # stderr: --json output stays one object
    logger = can.Logger(log_path) if log_path else None
    bridge: Bridge | None = None
    try:
        if choice.embedded:
            with EmbeddedDrive(drive_cfg, plant, channel=choice.channel) as bus:
                bridge = Bridge(bus, tab, plant, opts, logger, interrupt=interrupt)
                summary = bridge.run()
        else:
            bus = choice.open()
            try:
                bridge = Bridge(bus, tab, plant, opts, logger, interrupt=interrupt)
                summary = bridge.run()
            finally:
                bus.shutdown()
    except (can.CanError, OSError) as exc:
        click.echo(f"error: bus {choice.description}: {exc}", err=True)
        sys.exit(EXIT_STOPPED)
    finally:
        signal.signal(signal.SIGINT, previous)
        if logger is not None:
            logger.stop()   # flushed and closed on every path
    summary.log = log_path
    if plot_path and bridge is not None:
        from .plot import plot_run

        plot_run(bridge, plot_path)
    _report(summary, as_json)
    if summary.stop_reason is not None:
        sys.exit(EXIT_INTERRUPTED if "Ctrl-C" in summary.stop_reason else EXIT_STOPPED)


def _report(s: Summary, as_json: bool) -> None:
    if as_json:
        click.echo(json.dumps(s.to_json()))
        return
    lines = [
        f"frames       sent {s.frames_sent}, received {s.frames_received}, lost "
        f"{s.frames_lost}, rejected {s.frames_rejected}",
        f"timing       jitter p50 {_us(s.jitter_p50_s)}, p99 {_us(s.jitter_p99_s)}, max "
        f"{_us(s.jitter_max_s)}; missed deadlines {s.missed_deadlines}",
        f"bus load     {s.bus_load * 100:.1f} % at {s.bitrate / 1e3:g} kbit/s",
        f"final        position {s.final_position_counts} counts (target "
        f"{s.target_position_counts}, error {s.final_position_error_counts}), following "
        f"error {s.final_following_error_counts}",
        f"residual     swing {_g(s.residual_theta)} rad (predicted "
        f"{_g(s.predicted_residual_theta)}), sloshing {_g(s.residual_eta)} m (predicted "
        f"{_g(s.predicted_residual_eta)}) over {s.residual_samples} samples",
        f"drive        {s.drive_state}" + (f", fault: {s.drive_fault_reason}"
                                          + (f" at tick {s.drive_fault_tick}"
                                             if s.drive_fault_tick is not None else "")
                                          if s.drive_fault_reason else ""),
    ]
    if s.stop_reason is not None:
        lines.append(f"STOPPED      at tick {s.stopped_at_tick}: {s.stop_reason}")
    if s.log:
        lines.append(f"log          {s.log}")
    click.echo("\n".join(lines))


def _us(x: float) -> str:
    return "n/a" if x != x else f"{x * 1e6:.0f} us"


def _g(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.6g}"
