"""``msic-hil stream`` as a service: a frozen :class:`StreamSpec` from the command's
options (:func:`stream_spec`, every check before the bus is opened), then
:func:`run_stream` on a bus or with the virtual drive in this process, to a
:class:`StreamResult`.

Importing this module loads no CANopen stack (canopen is loaded by :func:`run_stream`
and by the EDS checks in :func:`stream_spec`), so the CLI's ``--help`` stays light.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from msic.errors import BusError, InputError, check_choice
from msic.io.atomic import check_output_path
from msic_hil.drive.axis import DriveConfig
from msic_hil.master.commission.options import STREAM_MODES, BridgeOptions
from msic_hil.master.commission.table import StreamTable, TablePlant, load_table
from msic_hil.master.stream.stops import Interrupt
from msic_hil.master.summary.report import Summary
from msic_hil.protocol import od as O
from msic_hil.protocol.busload import cycle_load
from msic_hil.protocol.busopen import DEFAULT_BITRATE, BusChoice
from msic_hil.run.session import FrameLog, on_bus
from msic_hil.sim.plant_config import PlantConfig, config_from_options

__all__ = ["LOAD_WARN", "LOG_SUFFIXES", "MAX_HEARTBEAT_S", "MAX_SYNC_PERIOD_S", "StreamResult",
           "StreamSpec", "run_stream", "stream_load", "stream_plant", "stream_spec"]

LOG_SUFFIXES = (".blf", ".asc", ".log", ".csv", ".trc")
"""python-can's writers that need no extra package (its .mf4 needs asammdf: not offered)."""
LOAD_WARN = 0.7
MAX_HEARTBEAT_S = 65.535
MAX_SYNC_PERIOD_S = 60.0
"""A stream stretched further would outlast every hang guard (and a real drive needs the
table's period anyway)."""


@dataclass(frozen=True)
class StreamSpec:
    """Everything one stream is, checked: the table, the bridge's options, the drive."""

    table: StreamTable
    options: BridgeOptions
    drive: DriveConfig
    """The in-process drive's configuration (its limits its own, never the table's)."""
    plant: Any
    """The in-process drive's crane (and the prediction's)."""
    od: Any
    """The drive's object dictionary (its EDS)."""
    image: bytes | None = None
    """``--mode resident``: the table image the drive plays (None: CSP)."""
    distance: int | None = None
    """``--mode resident``: the move, counts [the table's own]."""
    log_path: str | None = None
    load: float = float("nan")
    """The stream's bus load estimated before it starts."""
    warnings: tuple[str, ...] = ()
    """Said before the stream starts, and kept in the summary."""
    plant_info: dict[str, Any] | None = None
    """Which crane ``plant`` is (:func:`stream_plant`): the summary's ``plant``."""
    mode: str = "csp"
    """``--mode``: a key of :data:`~msic_hil.master.commission.options.STREAM_MODES`."""


@dataclass(frozen=True)
class StreamResult:
    """A stream's outcome: its summary and the bridge after its run (for a plot)."""

    summary: Summary
    bridge: Any

    @property
    def refusal(self) -> tuple[str, object]:
        """What a refusal names: its parameter and value."""
        return self.bridge.refusal          # type: ignore[no-any-return]


def stream_spec(p: dict[str, Any],
                choose: Callable[[], BusChoice]) -> tuple[StreamSpec, BusChoice]:
    """The stream the options ``p`` ask for, every check made before the bus is opened.

    Parameters
    ----------
    p : dict
        ``msic-hil stream``'s parameters by their names (``table``, ``node``, ``eds``, ...).
    choose : callable
        The bus the options name (python-can's configuration, else the virtual drive).

    Returns
    -------
    (StreamSpec, BusChoice)
        The stream and its bus.

    Raises
    ------
    MsicError
        An option that cannot be used (the CLI's ``error:`` line, exit 2).
    """
    table, node, mode = p["table"], p["node"], p["mode"]
    log_path, response_timeout, settle = p["log_path"], p["response_timeout"], p["settle"]
    if log_path and Path(log_path).suffix.lower() not in LOG_SUFFIXES:
        raise InputError("log", log_path, "a file ending in " + ", ".join(LOG_SUFFIXES))
    if log_path:
        check_output_path(log_path, "log")
    if p["plot_path"]:
        check_output_path(p["plot_path"], "plot")      # now, not after the whole stream
    if not 1 <= node <= 127:
        raise BusError("node", node, "a CANopen node ID 1..127")
    if not 0 < response_timeout <= 3600:      # NaN fails too
        raise InputError("response-timeout", response_timeout, "seconds in (0, 3600]")
    if settle is not None and not 0 < settle <= 600:
        raise InputError("settle", settle, "seconds in (0, 600]")
    image = None
    check_choice("mode", mode, STREAM_MODES)
    plays_image = STREAM_MODES[mode].image
    if plays_image and p["drive_mode"] is not None:
        raise InputError("drive-mode", p["drive_mode"], "a drive mode only with --mode csp "
                         "(the resident move runs in the msic drive's own mode)")
    if plays_image:
        from msic_codegen.header.reader import header_text, parse_header
        from msic_codegen.planner.image import IMAGE_MAGIC
        from msic_hil.master.commission.table import table_plant
        from msic_hil.master.stream.resident import resident_table

        try:
            with open(table, "rb") as fh:
                raw = fh.read()
        except OSError as exc:
            raise InputError("table", table, f"a readable header or table image ({exc.strerror})"
                             ) from None
        if int.from_bytes(raw[:4], "little") == IMAGE_MAGIC:     # an image: the default crane
            image = raw
            tab = resident_table(image, p["distance_counts"], name=table)[0]
        else:
            text = header_text(table)
            image = text.encode("utf-8")
            tab = resident_table(image, p["distance_counts"], name=table)[0]
            tab = replace(tab, plant=table_plant(parse_header(text)[0], text))
    elif p["distance_counts"] is not None:
        raise InputError("distance", p["distance_counts"], "a distance only with --mode "
                         "resident (a CSP stream plays the table's own move)")
    else:
        tab = load_table(table)
    od = O.load_od(node, p["eds"])
    from msic_hil.master.commission.link import eds_mode

    eds_mode(od, p["drive_mode"])            # a drive of neither mode: 0x6502 named first
    O.check_objects(od)
    given = config_from_options(p["crane"], p["n_slosh"], p["zeta"], p["freqs"])
    plant = given.build()                 # the options' own errors first, as ever
    choice = choose()
    config, plant_info = stream_plant(given, tab, choice.embedded)
    if config != given:
        plant = config.build()
    sync = p["sync"] or ("kernel" if choice.interface == "socketcan" else "bridge")
    sync_period, heartbeat_timeout = p["sync_period"], p["heartbeat_timeout"]
    if sync_period is not None and not 0 < sync_period <= MAX_SYNC_PERIOD_S:
        raise InputError("sync-period", sync_period, f"a period in (0, {MAX_SYNC_PERIOD_S:g}] s")
    if not 0 < heartbeat_timeout <= MAX_HEARTBEAT_S:    # 0x1016 holds 16-bit ms
        raise InputError("heartbeat-timeout", heartbeat_timeout,
                         f"a time in (0, {MAX_HEARTBEAT_S:g}] s (0x1016's 16-bit ms)")
    wall = sync_period or tab.period
    rate_bits = float(choice.bitrate or DEFAULT_BITRATE)
    load = stream_load(tab, od, node, p["velocity_ff"], rate_bits, wall)
    if load > 1.0:
        raise BusError("bitrate", int(rate_bits), "a bitrate the stream fits in",
                       f"{load:.0%} bus load at {1 / wall:g} SYNC/s")
    warnings = (f"bus load {load:.0%} at {rate_bits / 1e3:g} kbit/s (over {LOAD_WARN:.0%}: "
                "little room for SDO, EMCY and other nodes)",) if load > LOAD_WARN else ()
    opts = BridgeOptions(node=node, settle_s=settle, sync=sync, speedup=tab.period / wall,
                         heartbeat_timeout_s=heartbeat_timeout,
                         bitrate=float(choice.bitrate or DEFAULT_BITRATE),
                         velocity_ff=p["velocity_ff"], reset_fault=p["reset_fault"],
                         relative=p["relative"], counts_per_m=p["counts_per_m"],
                         feed=p["feed"], drive_mode=p["drive_mode"],
                         handshake_timeout_s=response_timeout,
                         feedback_timeout_s=response_timeout,
                         ramp_timeout_s=max(30.0, 6 * response_timeout))
    # the drive's limits are its own configuration, never the table's
    drive = DriveConfig(node=node, rate=tab.rate, counts_per_m=tab.counts_per_m,
                        a_max=p["drive_a_max"], v_max=p["drive_v_max"],
                        bandwidth=p["bandwidth"])
    return StreamSpec(tab, opts, drive, plant, od, image, p["distance_counts"], log_path, load,
                      warnings, plant_info, mode), choice


def stream_plant(given: PlantConfig, tab: StreamTable,
                 embedded: bool) -> tuple[PlantConfig, dict[str, Any]]:
    """The crane the stream simulates and predicts for, and what the summary says of it.

    The drive in this process moves the crane the table was designed for
    (:attr:`StreamTable.plant`) unless ``--crane`` or ``--freqs`` name another;
    ``--n-slosh`` and ``--zeta`` set its model either way.  A drive on a bus (another
    process, a real drive) moves its own crane, which the stream cannot know: the
    prediction is then for the one the options name [the default crane], as before.

    Parameters
    ----------
    given : PlantConfig
        The plant options' configuration (:func:`~msic_hil.sim.plant_config.config_from_options`).
    tab : StreamTable
        The table.
    embedded : bool
        The drive runs in this process.

    Returns
    -------
    (PlantConfig, dict)
        The plant's configuration and the summary's ``plant``: ``h_over_w``, ``l_over_h``
        (null for bare ``--freqs``) and ``source`` (``table``, ``options``, ``default``:
        :data:`msic_hil.master.commission.table.PLANT_SOURCES`; ``given``: ``--crane`` /
        ``--freqs``).

    Raises
    ------
    DesignError
        ``--crane`` values the crane model refuses.
    """
    if given.crane or given.freqs is not None:
        bare = given.freqs is not None
        return given, {"h_over_w": None if bare else given.h_over_w,
                       "l_over_h": None if bare else given.l_over_h, "source": "given"}
    design = tab.plant if embedded and tab.plant is not None else TablePlant()
    if design.source == "default":        # Table 1 itself, as the options give it
        return given, design.to_json()
    return replace(given, ratios=(design.h_over_w, design.l_over_h)), design.to_json()


def run_stream(spec: StreamSpec, choice: BusChoice, interrupt: Interrupt) -> StreamResult:
    """Run the stream on the bus ``choice`` names (or with the drive in this process); the
    frame log closed on every path (a failed text log cut back to its last whole line).

    Parameters
    ----------
    spec : StreamSpec
        The stream.
    choice : BusChoice
        Its bus.
    interrupt : Interrupt
        Set by a stop signal: the bridge stops at a clean point.

    Returns
    -------
    StreamResult
        The summary (its log, its warnings and bus-load estimate) and the bridge.

    Raises
    ------
    LogNotOpened
        python-can cannot open the log.
    BusFailed
        The bus failed under the run.
    """
    from msic_hil.drive.embedded import EmbeddedDrive

    log = FrameLog(spec.log_path)

    def run(bus: Any, emb: Any) -> tuple[Summary, Any]:
        kw: dict[str, Any] = {"interrupt": interrupt, "od": spec.od}
        if emb is not None:
            kw["sync_bus"] = emb.sync_bus() if spec.options.sync == "kernel" else None
        bridge = _bridge(bus, spec, log.logger, **kw)
        return bridge.run(), bridge

    with log:
        summary, bridge = on_bus(
            choice, lambda: EmbeddedDrive(spec.drive, spec.plant, channel=choice.channel), run)
    summary.log = spec.log_path
    summary.log_error = log.finish(summary.log_error)
    summary.warnings.extend(spec.warnings)
    summary.bus_load_estimate = spec.load
    summary.plant = spec.plant_info
    return StreamResult(summary, bridge)


def _bridge(bus: Any, spec: StreamSpec, logger: Any, **kwargs: Any) -> Any:
    """The bridge of the stream's mode
    (:data:`~msic_hil.master.commission.options.STREAM_MODES`)."""
    mode = STREAM_MODES[spec.mode]
    what = (spec.image, spec.distance) if mode.image else (spec.table,)
    return mode.load()(bus, *what, spec.plant, spec.options, logger, **kwargs)


def stream_load(tab: StreamTable, od: object, node: int, velocity_ff: bool, bitrate: float,
                sync_period: float) -> float:
    """The stream's bus load before it starts: SYNC, RPDO(s), TPDOs of one cycle.

    Parameters
    ----------
    tab : StreamTable
        The table.
    od : ObjectDictionary
        The drive's EDS (its sensor and buffering objects set the frames).
    node : int
        The drive's node ID.
    velocity_ff : bool
        The velocity feed-forward frame is sent too.
    bitrate : float
        bit/s.
    sync_period : float
        Wall seconds between SYNCs.

    Returns
    -------
    float
        The fraction of the bus one cycle's frames take.
    """
    sensors = O.is_msic(*O.eds_identity(od)) and O.has_sensors(od)  # type: ignore[arg-type]
    ahead = sensors and all(i in od for i in O.AHEAD_OBJECTS)  # type: ignore[operator]
    frames = [(0x80, 0), (0x200 + node, 8 if ahead else 6), (0x180 + node, 8 if sensors else 6)]
    if velocity_ff:
        frames.append((0x300 + node, 4))
    if sensors:
        frames += [(0x280 + node, 8), (0x380 + node, 8)]
    return cycle_load(frames, 1.0 / sync_period, bitrate)
