"""``msic-hil calibrate``: excite, record, identify, design, write the table, verify, in one go."""

from __future__ import annotations

import json
import math
import sys
from typing import Any, NoReturn

import click

from msic.core.robust import ROBUST_VARIANTS
from msic.errors import InputError, MsicError, check_positive
from msic.io.atomic import check_output_path
from msic.studies.calibration import CALIBRATE_RULE
from msic.studies.excitation import EXCITATIONS
from msic.studies.still import STILL_FRACTION
from msic_hil.calibrate.csv_tail import CsvTail
from msic_hil.calibrate.result import CalibrateOptions
from msic_hil.calibrate.signals import SIGNALS, check_signals
from msic_hil.cli.exits import (
    EXIT_STOP_FAILED,
    EXIT_STOPPED,
    EXIT_USAGE,
    bus_failed,
    error_fields,
    exit_code,
    fail,
    interrupted_before_motion,
    refuse,
    stop_failed_line,
)
from msic_hil.drive.axis import DriveConfig
from msic_hil.drive.sensor_log import open_sensor_log, sensor_log_options
from msic_hil.drive.sensors import noise_pair
from msic_hil.master.commission.options import BridgeOptions
from msic_hil.master.stream.stops import Interrupt, StopReason, describe_signal
from msic_hil.protocol import od as O
from msic_hil.protocol.busopen import DEFAULT_BITRATE, choose_bus
from msic_hil.run.calibrate import CalibrateSpec, run_calibration
from msic_hil.run.session import BusFailed, signals_and_library_log
from msic_hil.sim.plant_config import config_from_options, plant_options

__all__ = ["calibrate_cmd"]


def _drive(*args: Any, **kwargs: Any) -> Any:
    """The in-process drive, imported on first use (it loads canopen: ``--help`` stays
    light); looked up in its own module each time, where a test may replace it."""
    from msic_hil.drive import embedded

    return embedded.EmbeddedDrive(*args, **kwargs)


class _CalibrateCommand(click.Command):
    """With --json a usage error (a value click itself refuses) is a JSON object too."""

    def make_context(self, info_name: str | None, args: list[str],
                     parent: click.Context | None = None, **extra: Any) -> click.Context:
        argv = list(args)
        try:
            return super().make_context(info_name, args, parent=parent, **extra)
        except click.ClickException as exc:
            if "--json" in argv:
                from msic.io.commandline import usage_message

                click.echo(json.dumps({"error": usage_message(exc, argv)}))
            raise                      # the group prints the error line, exit 2


@click.command("calibrate", cls=_CalibrateCommand)
@click.option("--interface", default=None,
              help="python-can interface (socketcan, ...). Default: the virtual drive in this "
                   "process.")
@click.option("--channel", default=None, help="Channel, e.g. vcan0.")
@click.option("--bitrate", type=int, default=None, help=f"Bus bitrate [{DEFAULT_BITRATE}].")
@click.option("--node", type=int, default=1, show_default=True, help="Drive node ID.")
@click.option("--eds", type=click.Path(dir_okay=False), default=None,
              help="The drive's EDS [hil/msic_drive.eds]; its sensor objects are what is "
                   "recorded.")
@click.option("--rate", type=float, default=1000.0, show_default=True,
              help="Drive ticks per second (the table's rate).")
@click.option("--counts-per-m", type=float, default=DriveConfig.counts_per_m,
              show_default=True, help="The drive's position scale.")
@click.option("--a-max", type=float, default=1.0, show_default=True,
              help="Acceleration of every move, m/s^2 (the drive's own limit still guards).")
@click.option("--v-max", type=float, default=0.4, show_default=True,
              help="Velocity of every move, m/s.")
@click.option("--distance", type=float, default=1.5, show_default=True,
              help="The excitation's and the shaped move's travel, m.")
@click.option("--excitation", type=click.Choice(list(EXCITATIONS)), default="trapezoid",
              show_default=True,
              help="; ".join(f"{k}: {v.description}" for k, v in EXCITATIONS.items()) + ".")
@click.option("--record", "record_s", type=float, default=8.0, show_default=True,
              help="Seconds of free response recorded after the excitation.")
@click.option("--window", "window_s", type=float, default=None,
              help="Residual window after each move, s [two periods of the slowest mode].")
@click.option("--signal", "signals", multiple=True,
              help="What is recorded, once or twice [theta and eta]: " + "; ".join(
                  f"{k}: {v[1]}" for k, v in SIGNALS.items()) + "; or an object index 0xIIII "
                  "of the drive's EDS (numeric, PDO-mappable: a drive without the crane's "
                  "sensors that has, say, an inclinometer on an analog input).")
@click.option("--csv", "csv_path", type=click.Path(dir_okay=False), default=None,
              help="Record an external sensor's live CSV log instead of the drive's objects: "
                   "a first line naming its columns, then one sample a line, appended while "
                   "the session runs; its time column on the logger's own clock (any origin: "
                   "where the move began is found from the data). --signal names its columns "
                   "[every one but the time].")
@click.option("--csv-time", default="t", show_default=True, help="The CSV's time column (s).")
@click.option("--csv-lag", type=float, default=2.0, show_default=True,
              help="The most the CSV log trails the drive (its logger's write latency), s: "
                   "bounds the search for its clock.")
@click.option("--fmin", type=float, default=2.0, show_default=True,
              help="Lowest mode looked for, rad/s: --record must hold two periods of it.")
@click.option("--fmax", type=float, default=60.0, show_default=True,
              help="Highest mode looked for, rad/s.")
@click.option("--robust", type=click.Choice(["auto", *ROBUST_VARIANTS]), default="auto",
              show_default=True,
              help="auto: the fastest whose 5 % insensitive range covers the modes' 90 % "
                   "uncertainty (ZV, then ZVD, then EI over it).")
@click.option("--max-modes", type=int, default=None,
              help="Most modes designed for (the strongest) [no cap: the rule decides].  The "
                   "rule: " + CALIBRATE_RULE.format(pct=100 * STILL_FRACTION) + ".")
@click.option("-o", "--output", "table", default="drive_table.h", show_default=True,
              type=click.Path(dir_okay=False), help="The drive table written.")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), default=None,
              help="PNG: the record's spectrum with the modes, the residuals before and after.")
@click.option("--sync-period", type=float, default=None,
              help="Wall seconds between SYNCs [the rate's period; the in-process drive: as "
                   "fast as it answers]. Longer slows the session for slow hosts: the virtual "
                   "drive steps its own period per SYNC; a real drive needs the rate's.")
@click.option("--velocity-ff", is_flag=True,
              help="Also send the velocity feed-forward (0x60B1) with each target: a drive's "
                   "position loop then does not lag the moves.")
@click.option("--response-timeout", type=float, default=5.0, show_default=True,
              help="Seconds to wait for the drive's answers.")
@click.option("--drive-a-max", type=float, default=DriveConfig.a_max, show_default=True,
              help="In-process drive: its own acceleration limit, m/s^2.")
@click.option("--drive-v-max", type=float, default=DriveConfig.v_max, show_default=True,
              help="In-process drive: its own velocity limit, m/s.")
@click.option("--drive-bandwidth", type=float, default=None,
              help="In-process drive: its position loop's bandwidth, rad/s [ideal following]: "
                   "the axis then lags its targets, as a real drive's does.")
@click.option("--drive-sensor-noise", default=None, metavar="THETA,ETA",
              help="In-process drive: white noise of its sensors, std rad and m [none].")
@sensor_log_options("drive-", "In-process drive:")
@click.option("--json", "as_json", is_flag=True, help="Print the result as one JSON object.")
@plant_options
def calibrate_cmd(interface: str | None, channel: str | None, bitrate: int | None, node: int,
                  eds: str | None, rate: float, counts_per_m: float, a_max: float,
                  v_max: float, distance: float, excitation: str, record_s: float,
                  window_s: float | None, signals: tuple[str, ...], csv_path: str | None,
                  csv_time: str, csv_lag: float, fmin: float, fmax: float,
                  robust: str,
                  max_modes: int | None, table: str, plot_path: str | None,
                  sync_period: float | None, velocity_ff: bool, response_timeout: float,
                  drive_a_max: float, drive_v_max: float, drive_bandwidth: float | None,
                  drive_sensor_noise: str | None,
                  sensor_log: str | None, sensor_log_rate: float,
                  sensor_log_clock: float | None, sensor_log_noise: str | None,
                  sensor_log_drift: float, sensor_log_jitter: float,
                  as_json: bool,
                  crane: tuple[str, ...], n_slosh: int, zeta: str | None,
                  freqs: str | None) -> None:
    """From an unknown load to a still one, through the drive, in one stream.

    Plays an excitation move, records the drive's sensor objects (swing angle,
    wall elevation), identifies the modes and their uncertainty, chooses the
    robust variant that covers it, writes the drive table (-o), brings the load
    back to rest at the start, plays the table and reports the residual after
    the excitation and after the shaped move, measured by the drive (or, with
    --csv, by an external sensor's live log on its own clock).  Nothing of the
    crane is told to it: the --crane options only set up the in-process virtual
    drive's simulated crane (its "unknown" load).

    Exit codes: 0 verified; 1 stopped (the drive brought to rest) or not verified;
    2 refused before anything moved (an `error:` line; with --json also a JSON
    object); 3 a stop the drive did not finish in the time its limits give; a
    signal (SIGINT, SIGTERM, SIGHUP: the same stop sequence) 128 + its number.
    """
    interrupt = Interrupt()
    # from the first line on a stop signal only sets the flag: never a traceback, and
    # once the drive runs, the stop sequence
    with signals_and_library_log(interrupt) as library:
        try:
            spec = _spec(locals())
        except MsicError as exc:
            refuse(exc, as_json)
        try:
            if interrupt.is_set():
                interrupted_before_motion(interrupt.signum, as_json)
            click.echo(f"calibrating over {spec.choice.description}: {excitation} excitation "
                       f"over {distance:g} m, {record_s:g} s of {', '.join(spec.o.signals)} "
                       "recorded" + (f" (from the log {csv_path})" if csv_path else ""),
                       err=True)
            run = run_calibration(spec, interrupt, _progress, _drive)
        except KeyboardInterrupt:                 # the worker's start-up: nothing moved
            interrupted_before_motion(interrupt.signum, as_json)
        except BusFailed as exc:
            bus_failed(exc.description, exc.cause)
        finally:
            spec.close()
        _finish(run.result, run.summary, run.bridge, spec.o, interrupt, library, node,
                plot_path, as_json)


def _spec(v: dict[str, Any]) -> CalibrateSpec:
    """The session the options ``v`` (the command's parameters by name) ask for, every
    check made before anything moves (a sensor log opened meanwhile is closed again)."""
    log = None
    try:
        _check_bounds(v)
        check_output_path(v["table"], "output")
        if v["plot_path"]:
            check_output_path(v["plot_path"], "plot")
        interface, channel, bitrate = v["interface"], v["channel"], v["bitrate"]
        choice = None
        signals = v["signals"]
        if v["sensor_log"] is not None:
            choice = choose_bus(interface, channel, bitrate)
            if not choice.embedded:
                raise InputError("drive-sensor-log", v["sensor_log"], "the in-process drive's "
                                 "(a drive on a bus: msic-drive --sensor-log)")
            log = open_sensor_log(v["sensor_log"], v["sensor_log_rate"],
                                  v["sensor_log_clock"], v["sensor_log_noise"],
                                  jitter=v["sensor_log_jitter"],
                                  drift_ppm=v["sensor_log_drift"])
        tail = None
        if v["csv_path"] is not None:
            tail = CsvTail(v["csv_path"], v["csv_time"], signals or None)  # before motion
            signals = tail.names
        rate, a_max, v_max, robust = v["rate"], v["a_max"], v["v_max"], v["robust"]
        o = CalibrateOptions(rate=rate, counts_per_m=v["counts_per_m"], a_max=a_max,
                             v_max=v_max, distance=v["distance"], excitation=v["excitation"],
                             record_s=v["record_s"], window_s=v["window_s"],
                             signals=signals or tuple(SIGNALS), fmin=v["fmin"], fmax=v["fmax"],
                             robust=None if robust == "auto" else robust,
                             max_modes=v["max_modes"], table=v["table"])
        node = v["node"]
        od = O.load_od(node, v["eds"])
        if tail is None:
            check_signals(o.signals, od)                     # before anything moves
        choice = choice or choose_bus(interface, channel, bitrate)
        if not choice.embedded:
            _no_drive_options(v)
        plant = config_from_options(v["crane"], v["n_slosh"], v["zeta"], v["freqs"]).build() \
            if choice.embedded else None
        drive_a_max, drive_v_max = v["drive_a_max"], v["drive_v_max"]
        if choice.embedded and a_max > drive_a_max:
            raise InputError("a-max", a_max, f"at most the drive's own limit "
                             f"{drive_a_max:g} m/s^2 (--drive-a-max)")
        if choice.embedded and v_max > drive_v_max:
            raise InputError("v-max", v_max, f"at most the drive's own limit "
                             f"{drive_v_max:g} m/s (--drive-v-max)")
        sync_period, response_timeout = v["sync_period"], v["response_timeout"]
        opts = BridgeOptions(node=node, sync="kernel" if choice.interface == "socketcan"
                             else "bridge",
                             speedup=(1.0 / rate) / sync_period if sync_period
                             else float("inf") if choice.embedded else 1.0,
                             bitrate=float(choice.bitrate or DEFAULT_BITRATE),
                             velocity_ff=v["velocity_ff"],
                             handshake_timeout_s=response_timeout,
                             feedback_timeout_s=response_timeout,
                             # in virtual time the master's heartbeat is a thread of
                             # this process that a loaded host starves, not a lost master
                             heartbeat_timeout_s=max(1.0, response_timeout)
                             if choice.embedded and not sync_period else 1.0,
                             ramp_timeout_s=max(30.0, 6 * response_timeout))
        drive_cfg = DriveConfig(node=node, rate=rate, counts_per_m=v["counts_per_m"],
                                a_max=drive_a_max, v_max=drive_v_max,
                                bandwidth=v["drive_bandwidth"],
                                sensor_noise=noise_pair(v["drive_sensor_noise"]))
    except MsicError:
        if log is not None:
            log.close()
        raise
    return CalibrateSpec(o, opts, drive_cfg, plant, od, choice, v["eds"], tail, v["csv_lag"],
                         response_timeout, log)


def _finish(result: Any, summary: Any, br: Any, o: CalibrateOptions, interrupt: Interrupt,
            library: list[str], node: int, plot_path: str | None, as_json: bool) -> None:
    """Print what the session did and exit with its code."""
    summary.warnings.extend(library)
    err = br.planner_error
    if summary.refused and not result.table_summary:
        param, value = getattr(br, "refusal", ("node", node))
        refuse(MsicError(param, value, f"{summary.stop_reason} (nothing moved)"), as_json,
               stream=summary.to_json())
    if isinstance(err, MsicError) and not interrupt.is_set():
        # the design's refusal: its line first; the stream's stop after it
        tail = (f"stopped at tick {summary.stopped_at_tick} (the drive was brought to rest); "
                + (f"the table {o.table} was written" if result.table_summary
                   else "no table written")) if summary.stop_reason else None
        _design_refused(err, as_json, summary.to_json(), tail,
                        EXIT_STOP_FAILED if summary.stop_failed else EXIT_USAGE)
    if err is not None and not summary.stop_reason:
        raise err
    signalled = interrupt.is_set() or summary.stop_kind is StopReason.INTERRUPTED
    if plot_path and result.record is not None and not signalled:
        from msic_hil.calibrate.plot import plot_calibration

        plot_calibration(result, plot_path)
    out = result.to_json()
    out["plot"] = plot_path
    out["stream"] = {k: v for k, v in summary.to_json().items()
                     if not k.startswith(("residual", "predicted", "table_residual"))}
    out["signal"] = describe_signal(interrupt.signum) if signalled else None
    click.echo(json.dumps(out) if as_json else _text(out))
    code = exit_code(summary, interrupt.signum, signalled)
    if summary.stop_failed:
        fail(stop_failed_line(node, summary), code)
    if summary.stop_reason:
        why = f"interrupted ({describe_signal(interrupt.signum)})" if signalled \
            else summary.stop_reason
        click.echo(f"stopped: {why} (at tick {summary.stopped_at_tick}; the drive was "
                   "brought to rest)", err=True)
        sys.exit(code)
    if not out["verified"]:
        click.echo(f"not verified: the shaped move left more than {1 - o.min_reduction:.0%} "
                   "of the excitation's residual in the identified modes (see reduction); the "
                   f"table {o.table} is what was designed", err=True)
        sys.exit(EXIT_STOPPED)


RECORD_MAX_S = 120.0
"""The longest free response recorded (a 2 min record resolves modes down to 0.1 rad/s)."""
WINDOW_MAX_S = 60.0
"""The longest residual window."""
MOVE_MAX_S = 600.0
"""The longest excitation or shaped move (distance / v_max + v_max / a_max)."""
SESSION_MAX_S = 3600.0
"""The most wall time a session may take at its --sync-period."""

_ONLY_WITH = {"csv_time": ("csv-time", "csv_path", "--csv"),
              "csv_lag": ("csv-lag", "csv_path", "--csv"),
              **{f"sensor_log_{k}": (f"drive-sensor-log-{k}", "sensor_log",
                                     "--drive-sensor-log")
                 for k in ("rate", "clock", "noise", "drift", "jitter")}}
"""Options that act only with another (given alone they would do nothing)."""


def _given(name: str) -> bool:
    """Whether the option ``name`` was given (not its default)."""
    from click.core import ParameterSource

    src = click.get_current_context().get_parameter_source(name)
    return src not in (None, ParameterSource.DEFAULT, ParameterSource.DEFAULT_MAP)


def _check_bounds(v: dict[str, Any]) -> None:
    """Every number within its range, before anything else is opened."""
    from msic.grid.tick_timing import check_rate

    for key, (flag, needs, needs_flag) in _ONLY_WITH.items():
        if _given(key) and v[needs] is None:
            raise InputError(flag, v[key], f"only with {needs_flag} (alone it does nothing)")
    if not 1 <= v["node"] <= 127:
        raise InputError("node", v["node"], "a CANopen node ID 1..127")
    rate = check_rate(v["rate"])
    for name, unit in (("a_max", "m/s^2"), ("v_max", "m/s"), ("distance", "m"),
                       ("record_s", "s"), ("fmin", "rad/s"), ("fmax", "rad/s"),
                       ("counts_per_m", "counts/m"), ("drive_a_max", "m/s^2"),
                       ("drive_v_max", "m/s"), ("csv_lag", "s")):
        check_positive(_flag(name), v[name], unit)
    for name in ("window_s", "sync_period", "drive_bandwidth"):
        if v[name] is not None:
            check_positive(_flag(name), v[name])
    if v["max_modes"] is not None and v["max_modes"] < 1:
        raise InputError("max-modes", v["max_modes"], "at least 1 mode to design for")
    fmin, fmax = v["fmin"], v["fmax"]
    if fmin >= fmax:
        raise InputError("fmin", fmin, f"below fmax={fmax:g} rad/s")
    if v["csv_path"] is None and fmax >= math.pi * rate:
        raise InputError("fmax", fmax, f"below the Nyquist frequency of the drive's rate "
                         f"{rate} Hz: pi x rate = {math.pi * rate:.4g} rad/s")
    if v["record_s"] > RECORD_MAX_S:
        raise InputError("record", f"{v['record_s']:g} s", f"at most {RECORD_MAX_S:g} s")
    if v["record_s"] < 4 * math.pi / fmin * (1 - 1e-9):
        raise InputError("record", f"{v['record_s']:g} s", f"at least two periods of fmin="
                         f"{fmin:g} rad/s: {4 * math.pi / fmin:.3g} s",
                         "record longer, or raise --fmin if no mode is that slow")
    if v["window_s"] is not None and v["window_s"] > WINDOW_MAX_S:
        raise InputError("window", f"{v['window_s']:g} s", f"at most {WINDOW_MAX_S:g} s")
    d, a, vm = v["distance"], v["a_max"], v["v_max"]
    move = d / vm + vm / a if d >= vm * vm / a else 2 * math.sqrt(d / a)
    if move > MOVE_MAX_S:
        raise InputError("distance", d, f"a move of at most {MOVE_MAX_S:g} s at v-max="
                         f"{vm:g} m/s, a-max={a:g} m/s^2 (it takes {move:.3g} s)")
    if d * v["counts_per_m"] >= 2**31 - 1:
        raise InputError("counts-per-m", v["counts_per_m"], f"a scale that keeps distance="
                         f"{d:g} m within int32 counts")
    if not 0 < v["response_timeout"] <= 3600:
        raise InputError("response-timeout", v["response_timeout"], "seconds in (0, 3600]")
    if v["sync_period"] is not None:
        session = 2 * move + 10.0 + v["record_s"] + 3 * (v["window_s"] or 2 * 2 * math.pi / fmin)
        wall = session * rate * v["sync_period"]
        if wall > SESSION_MAX_S:
            raise InputError("sync-period", v["sync_period"], f"a period that keeps the "
                             f"session within {SESSION_MAX_S:g} s of wall time (it would take "
                             f"about {wall:.3g} s)")
    for name in ("sensor_log_rate", "sensor_log_jitter", "sensor_log_drift"):
        if not math.isfinite(v[name]):
            raise InputError(_flag(name), v[name], "a finite number")


def _flag(name: str) -> str:
    return {"record_s": "record", "window_s": "window"}.get(
        name, name.replace("sensor_log", "drive-sensor-log").replace("_", "-"))


def _no_drive_options(v: dict[str, Any]) -> None:
    """The in-process drive's options with a drive on a bus: they would do nothing."""
    for name in ("drive_a_max", "drive_v_max", "drive_bandwidth", "drive_sensor_noise",
                 "crane", "n_slosh", "zeta", "freqs"):
        if _given(name):
            raise InputError(_flag(name), v[name], "only for the in-process drive (a drive "
                             "on a bus has its own configuration)")


def _design_refused(err: MsicError, as_json: bool, stream: dict[str, Any], tail: str | None,
                    code: int) -> NoReturn:
    """The design's refusal line (and with --json its object), then where the stream
    stopped, if it did; exit ``code``."""
    click.echo(f"error: {err}", err=True)
    if as_json:
        click.echo(json.dumps({"error": str(err), **error_fields(err), "stream": stream}))
    if tail is not None:
        click.echo(tail, err=True)
    sys.exit(code)


def _progress(line: str) -> None:
    click.echo(line, err=True)           # stderr: --json output stays one object


def _text(j: dict) -> str:
    lines = []
    m, d = j["modes"], j["design"]
    if m:
        u = j["uncertainty"]["relative_90"]
        lines.append("identified: " + ", ".join(
            f"{f:.4f} rad/s (zeta {z:.3g}, +-{x * 100:.3g} %)" if x is not None else
            f"{f:.4f} rad/s (zeta {z:.3g})" for f, z, x in zip(m["freqs"], m["zeta"], u,
                                                             strict=True)))
    if d:
        lines.append(f"design: {d['robust']} on {len(d['freqs'])} modes, tau_a "
                     f"{d['tau_a']:.3f} s, T {d['T']:.3f} s ({d['reason']})")
        if d.get("left_out") is not None:
            lines.append(f"modes: designed {d['modes_used']}, "
                         + ("the rule met" if d["mode_rule_met"] else "the rule NOT met")
                         + f" ({d['mode_rule']})")
            for lo in d["left_out"]:
                lines.append(f"  left out: mode {lo['mode']} ({lo['freq']:.4f} rad/s), predicted "
                             "to keep " + ", ".join(f"{k} {v:.3g}" for k, v in
                                                    lo["predicted_residual"].items()))
        lines.append(f"table: {j['table']}")
    b, a, r = j["residual_before"], j["residual_after"], j["reduction"]
    if b and a and r:
        for k in j["record"]["signals"]:
            unit = {"theta": " rad", "eta": " m"}.get(k, "")
            if k in b:
                lines.append(f"residual {k}: {b[k]:.4g}{unit} after the excitation, "
                             f"{a[k]:.4g}{unit} after the shaped move ({r[k]:.1%} less)")
    rest = j["rest_before_shaped"]
    if rest:
        lines.append("at rest before the shaped move: " + ", ".join(
            f"{k} {rest[k]:.3g}" for k in j["record"]["signals"] if k in rest))
    src = j.get("signal_source") or {}
    if src.get("source") == "csv" and src.get("delay_s") is not None:
        sd = src.get("delay_std_s")
        lines.append(f"log {src['path']}: stream tick 0 at its t = {src['delay_s']:.4f} s"
                     + (f" (+-{sd * 1e3:.2g} ms)" if sd is not None else "")
                     + (f", {src['log_rate_hz']:.4g} Hz" if src.get("log_rate_hz") else ""))
    lines += [f"warning: {w}" for w in j["warnings"]]
    return "\n".join(lines)
