"""``msic-drive``: the virtual CiA 402 drive as a CANopen node on any python-can bus."""

from __future__ import annotations

import gc
import json
import signal
import sys
import threading
import time
from types import FrameType

import can
import click

from msic.errors import BusError, InputError, MsicError
from msic.io.commandline import Command
from msic_hil.drive.axis import DriveConfig
from msic_hil.drive.sensor_log import open_sensor_log, sensor_log_options
from msic_hil.drive.sensors import noise_pair
from msic_hil.protocol import od as O
from msic_hil.protocol.busopen import choose_bus
from msic_hil.protocol.cia402 import State
from msic_hil.sim.plant_config import config_from_options, plant_options

__all__ = ["ONCE_QUIET_S", "main"]

ONCE_QUIET_S = 1.0


@click.command(cls=Command, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--interface", default=None,
              help="python-can interface, e.g. socketcan. Default: python-can's configuration.")
@click.option("--channel", default=None, help="Channel, e.g. vcan0.")
@click.option("--bitrate", type=int, default=None, help="Bus bitrate (bit/s), if it needs one.")
@click.option("--node", type=int, default=1, show_default=True, help="CANopen node ID.")
@click.option("--rate", type=float, default=1000.0, show_default=True,
              help="Drive cycle rate at power-on, Hz (0x60C2, a master may set it): one SYNC "
                   "advances the crane by one interpolation period.")
@click.option("--counts-per-m", type=float, default=DriveConfig.counts_per_m, show_default=True,
              help="Position scale of the targets.")
@click.option("--a-max", type=float, default=DriveConfig.a_max, show_default=True,
              help="Drive acceleration limit, m/s^2 (also the quick-stop deceleration at "
                   "power-on, 0x6085's ceiling).")
@click.option("--stop-decel-min", type=float, default=None,
              help="The drive's minimum stop deceleration, m/s^2 (0x2013: the floor of "
                   "0x6085 and of every stop ramp; a stop from v_max takes at most "
                   "v_max / this) [a_max / 2].")
@click.option("--v-max", type=float, default=DriveConfig.v_max, show_default=True,
              help="Drive velocity limit, m/s.")
@click.option("--watchdog", type=int, default=DriveConfig.watchdog_cycles, show_default=True,
              help="SYNCs without a target (RPDO) before the drive faults and ramps to rest.")
@click.option("--eds", type=click.Path(dir_okay=False), default=None,
              help="Serve another EDS [hil/msic_drive.eds].")
@click.option("--bandwidth", type=float, default=None,
              help="Position-loop bandwidth, rad/s [ideal following].")
@click.option("--sensor-noise", default=None, metavar="THETA,ETA",
              help="White noise of the sensor objects: std of the swing angle (rad) and the "
                   "wall elevation (m) [none: exact].")
@click.option("--noise-seed", type=int, default=0, show_default=True,
              help="Seed of the sensor noise.")
@sensor_log_options("", "Also write")
@click.option("--sync-timeout", type=float, default=0.1, show_default=True,
              help="Seconds without SYNC after which a moving drive runs on its own clock.")
@click.option("--once", is_flag=True,
              help="Exit when the drive is disabled (or in fault) after having been enabled.")
@click.option("--timeout", type=float, default=None, help="Exit after this many seconds.")
@click.option("--json", "as_json", is_flag=True, help="Print the final state as JSON on exit.")
@plant_options
def main(interface: str | None, channel: str | None, bitrate: int | None, node: int,
         eds: str | None,
         rate: float, counts_per_m: float, a_max: float, stop_decel_min: float | None,
         v_max: float, watchdog: int,
         bandwidth: float | None, sensor_noise: str | None, noise_seed: int,
         sensor_log: str | None, sensor_log_rate: float, sensor_log_clock: float | None,
         sensor_log_noise: str | None, sensor_log_drift: float, sensor_log_jitter: float,
         sync_timeout: float, once: bool, timeout: float | None,
         as_json: bool, crane: tuple[str, ...], n_slosh: int, zeta: str | None,
         freqs: str | None) -> None:
    """Run a virtual CiA 402 servo drive whose axis moves the simulated crane.

    A CANopen slave (CiA 301/402, hil/msic_drive.eds): boot-up, NMT, SDO
    server, PDOs mapped by the master, heartbeat, EMCY.  In cyclic
    synchronous position mode it follows the RPDO target applied at each
    SYNC and advances the crane one interpolation period per SYNC (virtual
    time), answering with its TPDOs.  Stop it with Ctrl-C.
    """
    # canopen comes with the node and its loop: here, so --help does not import it
    from msic_hil.drive.loop import run_drive
    from msic_hil.drive.node import CanopenDrive

    try:
        if not 0 < sync_timeout <= 3600:
            raise InputError("sync-timeout", sync_timeout, "seconds in (0, 3600]")
        if timeout is not None and not 0 < timeout < float("inf"):
            raise InputError("timeout", timeout, "seconds > 0")
        cfg = DriveConfig(node=node, rate=rate, counts_per_m=counts_per_m, a_max=a_max,
                          v_max=v_max, watchdog_cycles=watchdog, bandwidth=bandwidth,
                          stop_decel_min=stop_decel_min,
                          sensor_noise=noise_pair(sensor_noise), noise_seed=noise_seed)
        drive = CanopenDrive(cfg, config_from_options(crane, n_slosh, zeta, freqs).build(),
                             eds)
        plant = drive.axis.plant
        choice = choose_bus(interface, channel, bitrate)
        if choice.embedded and choice.interface != "virtual":
            raise BusError("interface", interface, "a python-can interface (e.g. "
                              "--interface socketcan --channel vcan0) or python-can's "
                              "configuration naming one")
        if sensor_log is not None:
            drive.loggers.append(open_sensor_log(sensor_log, sensor_log_rate,
                                                 sensor_log_clock, sensor_log_noise,
                                                 noise_seed + 1, sensor_log_jitter,
                                                 sensor_log_drift))
    except MsicError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(2)
    node_ = drive
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    try:
        bus = choice.open()
    except (can.CanError, OSError, ValueError) as exc:
        click.echo(f"error: cannot open {choice.description}: {exc}", err=True)
        for log in node_.loggers:
            log.close()
        sys.exit(1)
    click.echo(f"msic-drive node {node} on {choice.description} ({plant.source} plant, "
               f"{plant.freqs.size} modes; CANopen, EDS {eds or O.eds_path().name})", err=True)
    gc.freeze()   # what start-up built is never collected: no long gen-2 pauses mid-stream
    worker = threading.Thread(target=run_drive, args=(bus, node_, stop, sync_timeout),
                              daemon=True)
    worker.start()
    t_end = None if timeout is None else time.monotonic() + timeout
    was_enabled = False
    quiet_since, seen = time.monotonic(), -1
    try:
        while worker.is_alive() and not stop.is_set():
            time.sleep(0.02)
            now = time.monotonic()
            if node_.stats.frames_received != seen:
                seen, quiet_since = node_.stats.frames_received, now
            state = node_.axis.state
            was_enabled |= state is State.OPERATION_ENABLED
            done = was_enabled and state in (State.SWITCH_ON_DISABLED, State.FAULT)
            # --once: still answer the cycles the bridge sent before it saw us disabled
            if once and done and now - quiet_since > ONCE_QUIET_S:
                break
            if t_end is not None and now > t_end:
                break
    finally:
        stop.set()
        worker.join(timeout=2)
        bus.shutdown()
    for log in node_.loggers:
        log.close()
    summary = node_.summary()
    if as_json:
        click.echo(json.dumps(summary))
    else:
        click.echo(f"drive {node}: {summary['state']} ({summary['nmt_state']}) at "
                   f"{summary['position_counts']:.0f} counts after {summary['cycles']} cycles; "
                   f"rejected {summary['frames_rejected']}, missed RPDOs {summary['frames_lost']}"
                   f", fault {str(summary['fault_reason']).lower()}, EMCY "
                   f"{' '.join(summary['emcy']) or 'none'}", err=True)
