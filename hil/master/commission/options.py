"""The bridge's options and the choices the CLIs offer (SYNC source, stream mode).

Plain data, free of canopen: a CLI builds its ``--help`` and its options from these
without loading the CANopen stack (:mod:`msic_hil.master.stream.bridge` uses them).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["BridgeOptions", "STREAM_MODES", "SYNC_SOURCES", "StreamMode"]

SYNC_SOURCES = {"bridge": "the bridge sends SYNC after each RPDO at absolute deadlines",
                "kernel": "a periodic task of the bus (SocketCAN: the kernel's broadcast "
                          "manager) sends SYNC; the bridge follows it"}
"""Who sends SYNC (``--sync``): see :mod:`msic_hil.master.stream.bridge`."""

@dataclass(frozen=True)
class StreamMode:
    """One ``--mode`` of ``msic-hil stream``: its help and the bridge that runs it."""

    help: str
    bridge: str
    """``module:Class``, imported when a stream starts (``--help`` imports no canopen)."""
    image: bool = False
    """The bridge takes the table's image and a distance (the drive plays its own move),
    not the table's setpoints."""

    def __str__(self) -> str:
        return self.help

    def load(self) -> type:
        """The bridge class.

        Returns
        -------
        type
            The class ``bridge`` names.
        """
        import importlib

        module, name = self.bridge.split(":")
        return getattr(importlib.import_module(module), name)


STREAM_MODES = {
    "csp": StreamMode("cyclic synchronous position: the bridge sends every setpoint, one per "
                      "SYNC", "msic_hil.master.stream.bridge:Bridge"),
    "resident": StreamMode("the drive plays the move from its own loaded table (mode -1), on "
                           "its own tick; the bridge downloads the table, commands the "
                           "distance and monitors",
                           "msic_hil.master.stream.resident:ResidentBridge", image=True),
}
"""``msic-hil stream --mode``."""


@dataclass(frozen=True)
class BridgeOptions:
    """What a bridge run is asked: the drive's node, timing, timeouts, checks."""

    node: int = 1
    settle_s: float | None = None
    """Settle window after the move (s); default one period of the slowest mode."""
    bitrate: float = 1e6
    velocity_ff: bool = False
    max_lead: int = 50
    handshake_timeout_s: float = 5.0
    feedback_timeout_s: float = 2.0
    reset_fault: bool = False
    relative: bool = False
    missed_fraction: float = 0.5
    """bridge SYNC: a cycle sent later than this fraction of a period after its deadline is
    missed (kernel SYNC: an RPDO sent after the SYNC it was meant for)."""
    speedup: float = 1.0
    """Cycles go out every period / speedup of wall time (inf: as fast as flow control
    allows).  The drive runs in virtual time, so this changes timing figures only."""
    ramp_timeout_s: float = 30.0
    """Resident moves: added to the bound on the move's wall time."""
    max_stop_s: float = 10.0
    """The longest stop (drive time) from the table's peak velocity at the drive's quick stop
    deceleration the bridge streams to; a drive whose 0x6085 (or own bound 0x2014) gives
    longer is refused before it moves."""
    sync: str = "bridge"
    heartbeat_timeout_s: float = 1.0
    master_id: int = 0x7F
    sensor_objects: tuple[int, ...] | None = None
    """Objects recorded as the sensor signals (TPDO2, TPDO3) [the crane's, where present]."""
    counts_per_m: float | None = None
    feed: float | None = None
    """The user's scale and metres per motor revolution, checked against the drive's
    position factor group before it moves (None: not given)."""
    drive_mode: str | None = None
    """"csp" or "ip" forced; None: CSP where the drive's 0x6502 offers it, else IP."""
