"""Helpers for tests and benchmarks: small tables, default headers, embedded runs."""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import can

from msic.core.move import plan_move
from msic.core.nominal import NOMINAL_A_MAX, NOMINAL_FREQS, NOMINAL_V_MAX
from msic_hil.drive.axis import DriveConfig
from msic_hil.drive.embedded import EmbeddedDrive
from msic_hil.drive.node import CanopenDrive
from msic_hil.master.commission.options import BridgeOptions
from msic_hil.master.commission.table import StreamTable, table_from_profile
from msic_hil.master.stream.bridge import Bridge
from msic_hil.master.summary.report import Summary
from msic_hil.protocol.faultbus import Fault, FaultBus
from msic_hil.protocol.od import load_od
from msic_hil.sim.plant_config import PlantConfig
from msic_hil.sim.plant_stepper import ModalPlant

__all__ = ["Run", "canopen_master", "default_plant", "fast", "held_clock", "move_table",
           "plain_eds",
           "run_embedded", "write_default_header"]


def move_table(distance: float = 0.3, rate: float = 1000.0, counts_per_m: float = 1e6,
               freqs: Sequence[float] = NOMINAL_FREQS) -> StreamTable:
    """An MSIC move for the nominal modes, sampled to counts at ``rate``.

    Parameters
    ----------
    distance : float
        Travel, m.
    rate, counts_per_m : float
        Ticks per second, position scale.
    freqs : sequence of float
        Modes, rad/s.

    Returns
    -------
    StreamTable
        The move's table.
    """
    mv = plan_move(tuple(freqs), NOMINAL_A_MAX, NOMINAL_V_MAX, distance)
    return table_from_profile(mv.profile, rate, counts_per_m, NOMINAL_A_MAX, NOMINAL_V_MAX,
                              f"msic move {distance:g} m")


def write_default_header(path: Path) -> Path:
    """What ``msic-codegen --rate 1000 -o path`` writes (its CLI, in a process of its own).

    Parameters
    ----------
    path : Path
        The header written.

    Returns
    -------
    Path
        ``path``.
    """
    subprocess.run([sys.executable, "-m", "msic_codegen", "--rate", "1000", "-o", str(path)],
                   check=True, capture_output=True, text=True, timeout=120)
    return path


def plain_eds(path: Path) -> Path:
    """The virtual drive's EDS without its own objects 0x2000-0x2012 (the crane's sensors,
    the SYNC counter, its diagnostics): what a vendor's plain CiA 402 drive describes.

    Parameters
    ----------
    path : Path
        The EDS written.

    Returns
    -------
    Path
        ``path``.
    """
    import re

    from msic_hil.protocol import od as O

    text = O.eds_path().read_text()
    for index in range(0x2000, 0x2013):
        text = re.sub(rf"\[{index:04X}(sub\d+)?\][^\[]*", "", text)
        text = re.sub(rf"^\d+=0x{index:04X}\r?\n", "", text, flags=re.M)
    path.write_text(text)
    return path


_PLANT: dict[PlantConfig, ModalPlant] = {}


def default_plant(cfg: PlantConfig | None = None) -> ModalPlant:
    """The plant of ``cfg`` [the default crane], built once per configuration.

    Parameters
    ----------
    cfg : PlantConfig, optional
        The plant's configuration.

    Returns
    -------
    ModalPlant
        Shared between calls with equal configurations.
    """
    key = cfg or PlantConfig()
    if key not in _PLANT:
        _PLANT[key] = key.build()
    return _PLANT[key]


@dataclass
class Run:
    """What :func:`run_embedded` ran: the summary, both ends, the fault wrappers."""

    summary: Summary
    bridge: Bridge
    drive: CanopenDrive
    drive_faults: FaultBus | None
    bridge_faults: FaultBus | None


def run_embedded(table: StreamTable, *, downlink: Sequence[Fault] = (),
                 uplink: Sequence[Fault] = (), options: BridgeOptions | None = None,
                 drive: DriveConfig | None = None, plant: ModalPlant | None = None,
                 logger: can.Listener | None = None,
                 on_cycle: Callable[[int], None] | None = None,
                 before: Callable[[Bridge], None] | None = None,
                 eds: str | None = None,
                 drive_clock: Callable[[], float] | None = None,
                 image: bytes | None = None, distance: int | None = None) -> Run:
    """Bridge and virtual drive in this process; faults on the way down or up; ``eds``:
    another EDS, served by the drive and read by the bridge; ``drive_clock``: the drive's
    supervision clock (:func:`held_clock`: none of its wall-clock checks can trip).

    Parameters
    ----------
    table : StreamTable
        What to stream.
    downlink, uplink : sequence of Fault
        Faults on the bridge's and the drive's sends, counted from stream tick 0.
    options : BridgeOptions, optional
        [settle 0.3 s, real time].
    drive : DriveConfig, optional
        [the table's rate and scale].
    plant : ModalPlant, optional
        [the default crane].
    logger : can.Listener, optional
        Every frame.
    on_cycle, before : callable, optional
        Called at each stream tick / with the bridge before it runs.
    eds : str, optional
        Another EDS.
    drive_clock : callable, optional
        [time.monotonic; a resident move needs a clock that advances].
    image, distance : bytes, int, optional
        A header with a planner: a resident move of ``distance`` counts instead of the
        CSP stream of ``table`` (:class:`msic_hil.master.stream.resident.ResidentBridge`).

    Returns
    -------
    Run
        The run.
    """
    pl = plant or default_plant()
    cfg = drive or DriveConfig(rate=table.rate, counts_per_m=table.counts_per_m)
    opts = options or BridgeOptions(settle_s=0.3)
    holder: dict[str, FaultBus] = {}

    def wrap(bus: can.BusABC) -> can.BusABC:
        holder["up"] = FaultBus(bus, list(uplink), armed=False)
        return holder["up"]

    emb = EmbeddedDrive(cfg, pl, wrap_drive_bus=wrap, eds=eds,
                        clock=drive_clock or time.monotonic)
    with emb as bus:
        down = FaultBus(bus, list(downlink), armed=False)

        def tick(k: int) -> None:
            if k == 0:          # fault indices count stream ticks, not handshake cycles
                down.arm()
                holder["up"].arm()
            if on_cycle is not None:
                on_cycle(k)

        sync_bus = emb.sync_bus() if opts.sync == "kernel" else None
        od = None if eds is None else load_od(cfg.node, eds)
        if image is None:
            bridge = Bridge(down, table, pl, opts, logger, tick, sync_bus=sync_bus, od=od)
        else:
            from msic_hil.master.stream.resident import ResidentBridge

            bridge = ResidentBridge(down, image, distance, pl, opts, logger, tick,
                                    sync_bus=sync_bus, od=od)
        if before is not None:
            before(bridge)
        try:
            summary = bridge.run()
        finally:
            down.shutdown()
    return Run(summary, bridge, emb.drive, holder.get("up"), down)


def held_clock() -> float:
    """A drive clock that never advances: the drive moves by SYNC alone (virtual time).

    So a stalled host cannot look like a silent bus or a lost heartbeat to it.

    Returns
    -------
    float
        Always 0.0, s.
    """
    return 0.0


def fast(options: BridgeOptions | None = None, **changes: object) -> BridgeOptions:
    """Options that stream as fast as flow control allows (tests: virtual time is exact).

    Parameters
    ----------
    options : BridgeOptions, optional
        [settle 0.3 s; the drive's timeout for the master's heartbeat 10 s: its supervision
        runs on the wall clock, and a loaded host starves the heartbeat thread for a second
        at times (seen: a heartbeat fault in a test about a lost TPDO)].
    **changes
        Other fields replaced.

    Returns
    -------
    BridgeOptions
        With ``speedup`` inf.
    """
    base = options or BridgeOptions(settle_s=0.3, heartbeat_timeout_s=10.0)
    return replace(base, speedup=float("inf"), **changes)


@contextmanager
def canopen_master(drive: CanopenDrive, faults: Sequence[Fault] = (),
                   response_timeout: float = 5.0,
                   node_class: Callable[..., Any] | None = None
                   ) -> Iterator[tuple[Any, Any, FaultBus]]:
    """``drive`` served on a fresh virtual bus, and the canopen library's own master on it.

    Parameters
    ----------
    drive : CanopenDrive
        The drive (its loop runs in a thread until the block ends).
    faults : sequence of Fault
        On the drive's end of the bus.
    response_timeout : float
        The master's SDO timeout, s.
    node_class : callable, optional
        The master's node [canopen.RemoteNode; e.g. canopen.BaseNode402].

    Yields
    ------
    (canopen.Network, canopen.RemoteNode, FaultBus)
        The master's network and node (pre-operational), the drive's bus.
    """
    import threading
    import uuid

    import canopen

    from msic_hil.drive.loop import run_drive
    from msic_hil.protocol.od import eds_path

    channel = f"co-{uuid.uuid4().hex[:8]}-virtual"
    drive_bus = FaultBus(can.Bus(interface="virtual", channel=channel), list(faults))
    stop = threading.Event()
    thread = threading.Thread(target=run_drive, args=(drive_bus, drive, stop), daemon=True)
    net = canopen.Network(can.Bus(interface="virtual", channel=channel))
    net.connect()
    node = (node_class or canopen.RemoteNode)(drive.cfg.node, str(eds_path()))
    node.sdo.RESPONSE_TIMEOUT = response_timeout
    net.add_node(node)
    thread.start()
    try:
        if node.nmt.wait_for_heartbeat(5) != "PRE-OPERATIONAL":
            raise RuntimeError("the drive did not boot")
        yield net, node, drive_bus
    finally:
        net.sync.stop()
        stop.set()
        thread.join(timeout=5)
        net.disconnect()
        drive_bus.shutdown()
