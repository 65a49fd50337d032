"""What a CiA 402 drive says of itself over SDO: identity, modes, PDOs, units, limits.

:func:`read_facts` reads a booted drive with canopen's SDO client into a frozen
:class:`DriveFacts`.  Every object CiA 301 / 402 make optional is asked whether its EDS
lists it or not (EDS files are often incomplete, and an upload changes nothing; the msic
drive, whose EDS is its dictionary, is asked only what its EDS lists); one the drive
lacks or refuses is None, with the abort code kept in ``aborts``.  The mandatory
ones (0x1000, 0x1018:1, 0x6041, 0x6502) raise :class:`~msic_hil.protocol.sdo_abort.SdoFailure`.
Objects 0x2000-0x2FFF are the vendor's: they are read only when 0x1018 names the msic
drive (:func:`msic_hil.protocol.od.is_msic`), whose 0x2010-0x2014 are its own limits.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from msic_hil.protocol.od import is_msic
from msic_hil.protocol.sdo_abort import abort_code, sdo_failure

__all__ = ["MODE_BITS", "DriveFacts", "Identity", "Limits", "MsicLimits", "PdoSide", "Units",
           "facts_json", "mode_names", "read_facts"]

MODE_BITS = {0: "pp", 1: "vl", 2: "pv", 3: "tq", 5: "hm", 6: "ip", 7: "csp", 8: "csv",
             9: "cst"}
"""0x6502's bits (CiA 402-2): profile position, velocity, profile velocity, torque,
homing, interpolated position, cyclic synchronous position / velocity / torque."""
_MANDATORY = ((0x1000, 0), (0x1018, 1), (0x6041, 0), (0x6502, 0))
_STD: dict[int, tuple[int, bool]] = {
    0x1000: (4, False), 0x1005: (4, False), 0x1006: (4, False), 0x1014: (4, False),
    0x1015: (2, False), 0x1016: (4, False), 0x1017: (2, False), 0x1018: (4, False),
    0x6007: (2, True), 0x6041: (2, False), 0x605A: (2, True), 0x605E: (2, True),
    0x6064: (4, True), 0x6065: (4, False), 0x607D: (4, True), 0x607E: (1, False),
    0x607F: (4, False), 0x6080: (4, False), 0x6085: (4, False), 0x608F: (4, False),
    0x6091: (4, False), 0x6092: (4, False), 0x6093: (4, False), 0x60C0: (2, True),
    0x60C5: (4, False), 0x60C6: (4, False), 0x6502: (4, False)}
"""(bytes, signed) of each object by CiA 301 / 402, for a drive whose EDS omits it."""


def mode_names(modes: int | None) -> tuple[str, ...]:
    """0x6502 decoded: the CiA 402 modes, then manufacturer bits 16-31 as ``mfr<bit>``.

    Parameters
    ----------
    modes : int or None
        0x6502's value.

    Returns
    -------
    tuple of str
    """
    if modes is None:
        return ()
    out = [name for bit, name in MODE_BITS.items() if modes >> bit & 1]
    return tuple(out + [f"mfr{bit}" for bit in range(16, 32) if modes >> bit & 1])


@dataclass(frozen=True)
class Identity:
    """0x1018: vendor ID, product code, revision, serial number (None: not served)."""

    vendor: int | None
    product: int | None
    revision: int | None
    serial: int | None


@dataclass(frozen=True)
class PdoSide:
    """One direction's PDOs (RPDO or TPDO): channels and entries per mapping."""

    eds_channels: int
    """Communication objects with their mapping object in the EDS."""
    eds_entries: int
    """Most entries one mapping object of the EDS holds."""
    drive_channels: int
    """Communication objects the drive answered (0x1400+n / 0x1800+n sub 1)."""
    drive_entries: int
    """Most mapping sub-indices one mapping object of the drive answered."""
    cob_ids: tuple[int, ...]
    """Each channel's COB-ID as the drive has it (bit 31 invalid, bit 30 no RTR kept)."""


@dataclass(frozen=True)
class Units:
    """The position factor group and the polarity (each pair None where not served)."""

    encoder: tuple[int, int] | None
    """0x608F: encoder increments per motor revolutions."""
    gear: tuple[int, int] | None
    """0x6091: motor revolutions per shaft revolutions."""
    feed: tuple[int, int] | None
    """0x6092: feed (position units) per shaft revolutions."""
    factor: tuple[int, int] | None
    """0x6093: position factor numerator, divisor (increments per position unit)."""
    polarity: int | None
    """0x607E: bit 7 position, bit 6 velocity reversed."""

    def counts_per_rev(self) -> tuple[float | None, str]:
        """Position units (the table's counts) per motor revolution, and from what.

        0x6093 with 0x608F where the drive has both (increments per revolution over
        increments per unit), else 0x6092 with 0x6091 (units per shaft revolution times
        shaft revolutions per motor revolution), else 0x608F alone (the unit is the
        increment).

        Returns
        -------
        (float or None, str)
            None where the group does not say.
        """
        def ratio(pair: tuple[int, int] | None) -> float | None:
            return None if pair is None or not pair[1] else pair[0] / pair[1]

        enc, fac, feed, gear = (ratio(self.encoder), ratio(self.factor), ratio(self.feed),
                                ratio(self.gear))
        if enc is not None and fac:
            return enc / fac, "0x608F / 0x6093"
        if feed is not None:
            return feed / (gear or 1.0), "0x6092 / 0x6091" if gear else "0x6092"
        if enc is not None:
            return enc, "0x608F"
        have = [i for i, p in (("0x608F", self.encoder), ("0x6091", self.gear),
                               ("0x6092", self.feed), ("0x6093", self.factor)) if p]
        return None, ("only " + ", ".join(have) + ": not enough" if have else "none") + \
            " of the position factor group (0x608F with 0x6093, or 0x6092)"


@dataclass(frozen=True)
class Limits:
    """The drive's CiA 402 limits and stop behaviour (None: not served)."""

    position_min: int | None
    position_max: int | None
    """0x607D:1 / :2, position units."""
    max_profile_velocity: int | None
    """0x607F, velocity units."""
    max_motor_speed: int | None
    """0x6080, rpm."""
    max_acceleration: int | None
    max_deceleration: int | None
    """0x60C5 / 0x60C6, acceleration units."""
    following_window: int | None
    """0x6065, position units."""
    quick_stop_decel: int | None
    """0x6085."""
    quick_stop_option: int | None
    fault_reaction: int | None
    abort_connection: int | None
    """0x605A, 0x605E, 0x6007 option codes."""


@dataclass(frozen=True)
class MsicLimits:
    """The msic drive's own limits (0x2010-0x2014), read only from that drive."""

    accel: int | None
    velocity: int | None
    watchdog_cycles: int | None
    stop_decel_min: int | None
    stop_bound_ms: int | None


@dataclass(frozen=True)
class DriveFacts:
    """Everything :func:`read_facts` read from one drive."""

    node: int
    identity: Identity
    device_type: int
    modes: int
    statusword: int
    position: int | None
    """0x6064, where the drive serves it."""
    interpolation: tuple[int, int] | None
    """0x60C2 (value, index): period value * 10**index s."""
    ip_submode: int | None
    """0x60C0."""
    rpdo: PdoSide
    tpdo: PdoSide
    units: Units
    limits: Limits
    heartbeat_ms: int | None
    """0x1017, the drive's producer time."""
    heartbeat_consumers: tuple[tuple[int, int], ...] | None
    """0x1016: (node, ms) of each entry that monitors a node."""
    emcy_cob: int | None
    emcy_inhibit: int | None
    """0x1014, 0x1015 (100 us)."""
    sync_cob: int | None
    cycle_period_us: int | None
    """0x1005, 0x1006 (None: the drive has no 0x1006)."""
    msic: MsicLimits | None
    """The manufacturer limits: only when 0x1018 names the msic drive."""
    aborts: tuple[tuple[int, int, int], ...] = field(default=())
    """(index, sub, abort code) of every optional read the drive refused."""

    @property
    def mode_names(self) -> tuple[str, ...]:
        return mode_names(self.modes)

    @property
    def is_msic(self) -> bool:
        return is_msic(self.identity.vendor, self.identity.product)

    def abort_of(self, index: int, sub: int = 0) -> int | None:
        """The abort code of an optional read (None: answered, or never asked)."""
        return next((c for i, s, c in self.aborts if (i, s) == (index, sub)), None)


class _Reader:
    """SDO uploads decoded by the EDS (or CiA's type where the EDS omits the object)."""

    def __init__(self, node: Any, od: Any) -> None:
        self.node, self.od = node, od
        self.aborts: list[tuple[int, int, int]] = []
        self.eds_only = False
        """Ask only what the EDS lists (the msic drive: its EDS is its dictionary)."""

    def _decode(self, index: int, sub: int, data: bytes) -> int:
        var = None
        if index in self.od:
            obj = self.od[index]
            var = obj if not hasattr(obj, "subindices") else obj.subindices.get(sub)
        if var is not None:
            return int(var.decode_raw(data))
        size, signed = _std_type(index, sub)
        return int.from_bytes(data[:size], "little", signed=signed)

    def optional(self, index: int, sub: int = 0) -> int | None:
        if self.eds_only and index not in self.od:
            return None
        try:
            return self._decode(index, sub, self.node.sdo.upload(index, sub))
        except Exception as exc:
            code = abort_code(exc)
            if code is None and not isinstance(exc, (ValueError, KeyError, struct.error)):
                raise
            # a value that does not decode as its type counts as CiA 301's type mismatch
            self.aborts.append((index, sub, 0x06070010 if code is None else code))
            return None

    def mandatory(self, index: int, sub: int = 0) -> int:
        try:
            return self._decode(index, sub, self.node.sdo.upload(index, sub))
        except Exception as exc:
            failure = sdo_failure(self.node.id, index, sub, exc)
            if failure is None:
                raise
            raise failure from None

    def exists(self, index: int, sub: int) -> bool:
        """Whether the drive has ``index:sub`` (an abort other than "no such object or
        sub-index" still says it has; nothing is recorded: a capacity scan)."""
        try:
            self.node.sdo.upload(index, sub)
            return True
        except Exception as exc:
            code = abort_code(exc)
            if code is None:
                raise
            return code not in (0x06020000, 0x06090011, 0x05040000)

    def pair(self, index: int) -> tuple[int, int] | None:
        a = self.optional(index, 1)
        b = None if a is None else self.optional(index, 2)
        return None if a is None or b is None else (a, b)


_RECORDS = frozenset((0x1016, 0x1018, 0x607D, 0x608F, 0x6091, 0x6092, 0x6093, 0x60C2))


def _std_type(index: int, sub: int) -> tuple[int, bool]:
    """(bytes, signed) of an object by CiA 301 / 402, for a drive whose EDS omits it."""
    if 0x1400 <= index < 0x1C00:                 # PDO communication / mapping records
        mapping = 0x1600 <= index < 0x1800 or 0x1A00 <= index < 0x1C00
        if sub == 0 or (not mapping and sub == 2):
            return 1, False                      # count; transmission type
        return (4, False) if mapping or sub == 1 else (2, False)
    if index == 0x60C2 and sub:
        return (1, sub == 2)                     # value u8, index i8
    if index in _RECORDS and sub == 0:
        return 1, False
    return _STD.get(index, (4, False))


def _pdo_side(r: _Reader, comm: int, mapping: int) -> PdoSide:
    od = r.od
    eds = [n for n in range(512) if comm + n in od and mapping + n in od]
    eds_entries = max((len(od[mapping + n].subindices) - 1 for n in eds), default=0)
    cobs, entries = [], 0
    for n in range(max(8, max(eds, default=-1) + 1)):
        cob = r.optional(comm + n, 1)
        if cob is None:
            continue
        cobs.append(cob)
        top = max(8, len(od[mapping + n].subindices) - 1 if mapping + n in od else 0)
        k = 0
        while k < top and r.exists(mapping + n, k + 1):
            k += 1
        entries = max(entries, k)
    return PdoSide(len(eds), eds_entries, len(cobs), entries, tuple(cobs))


def read_facts(node: Any, od: Any | None = None,
               progress: Callable[[str], None] | None = None, full: bool = True) -> DriveFacts:
    """Read one booted drive (its SDO server answering) into :class:`DriveFacts`.

    Parameters
    ----------
    node : canopen.RemoteNode
        The drive, on a connected network (its SDO client is used as is).
    od : canopen.ObjectDictionary, optional
        Its EDS [the node's own dictionary].
    progress : callable, optional
        Told what is being read (a CLI's ``--verbose``).
    full : bool
        Also the PDO capacity scan (some 100 uploads) and the heartbeat, EMCY and SYNC
        settings; False: identity, modes, units and limits only, what a table is judged
        on (the bridge's start-up: it checks its mappings against the EDS and writes the
        rest itself).

    Returns
    -------
    DriveFacts

    Raises
    ------
    SdoFailure
        A mandatory object (0x1000, 0x1018:1, 0x6041, 0x6502) aborted or unanswered.
    """
    r = _Reader(node, od if od is not None else node.object_dictionary)
    say = progress or (lambda _s: None)
    say("identity, device type, modes")
    device_type, vendor = r.mandatory(0x1000), r.mandatory(0x1018, 1)
    identity = Identity(vendor, r.optional(0x1018, 2), r.optional(0x1018, 3),
                        r.optional(0x1018, 4))
    r.eds_only = is_msic(identity.vendor, identity.product)
    statusword, modes = r.mandatory(0x6041), r.mandatory(0x6502)
    say("PDO capacity")
    none = PdoSide(0, 0, 0, 0, ())
    rpdo, tpdo = (_pdo_side(r, 0x1400, 0x1600), _pdo_side(r, 0x1800, 0x1A00)) if full \
        else (none, none)
    say("units and limits")
    units = Units(r.pair(0x608F), r.pair(0x6091), r.pair(0x6092), r.pair(0x6093),
                  r.optional(0x607E))
    limits = Limits(r.optional(0x607D, 1), r.optional(0x607D, 2), r.optional(0x607F),
                    r.optional(0x6080), r.optional(0x60C5), r.optional(0x60C6),
                    r.optional(0x6065), r.optional(0x6085), r.optional(0x605A),
                    r.optional(0x605E), r.optional(0x6007))
    say("heartbeat, EMCY, SYNC")
    n_consumers = r.optional(0x1016, 0) if full else None
    consumers = None if n_consumers is None else tuple(
        ((v >> 16) & 0x7F, v & 0xFFFF) for v in
        (r.optional(0x1016, k) for k in range(1, min(n_consumers, 127) + 1))
        if v is not None and (v >> 16) & 0x7F and v & 0xFFFF)
    comm = {i: r.optional(i) if full else None for i in (0x1017, 0x1014, 0x1015, 0x1005,
                                                         0x1006)}
    ip = r.pair(0x60C2)
    msic = None
    if is_msic(identity.vendor, identity.product):
        say("the msic drive's own limits")
        msic = MsicLimits(*(r.optional(i) for i in range(0x2010, 0x2015)))
    return DriveFacts(
        node=int(node.id), identity=identity, device_type=device_type, modes=modes,
        statusword=statusword, position=r.optional(0x6064), interpolation=ip,
        ip_submode=r.optional(0x60C0), rpdo=rpdo, tpdo=tpdo, units=units, limits=limits,
        heartbeat_ms=comm[0x1017], heartbeat_consumers=consumers, emcy_cob=comm[0x1014],
        emcy_inhibit=comm[0x1015], sync_cob=comm[0x1005], cycle_period_us=comm[0x1006],
        msic=msic,
        aborts=tuple(r.aborts))


def _hex(v: int | None) -> str | None:
    return None if v is None else f"0x{v:08X}"


def _pair(p: tuple[int, int] | None, a: str, b: str) -> dict[str, int] | None:
    return None if p is None else {a: p[0], b: p[1]}


def facts_json(f: DriveFacts) -> dict[str, Any]:
    """``f`` as ``msic-hil probe --json`` prints it (its keys are a contract).

    Parameters
    ----------
    f : DriveFacts

    Returns
    -------
    dict
        identity, device_type, modes, pdo, units, limits, heartbeat, emcy, sync,
        msic_drive, and node, statusword, position, interpolation, aborts.
    """
    per_rev, src = f.units.counts_per_rev()
    lim = f.limits

    def entry(index: int, value: int | None, sub: int = 0) -> dict[str, Any]:
        code = f.abort_of(index, sub)
        return {"object": f"0x{index:04X}" + (f":{sub:02X}" if sub else ""), "value": value,
                "abort": _hex(code)}

    def pdo(side: PdoSide) -> dict[str, Any]:
        return {"eds": {"channels": side.eds_channels, "entries": side.eds_entries},
                "drive": {"channels": side.drive_channels, "entries": side.drive_entries,
                          "cob_ids": [_hex(c) for c in side.cob_ids]}}

    ident = f.identity
    return {
        "node": f.node,
        "identity": {"vendor": _hex(ident.vendor), "product": _hex(ident.product),
                     "revision": _hex(ident.revision), "serial": _hex(ident.serial)},
        "device_type": _hex(f.device_type),
        "modes": {"value": _hex(f.modes), "names": list(f.mode_names)},
        "statusword": f"0x{f.statusword:04X}", "position": f.position,
        "interpolation": None if f.interpolation is None else
        {"value": f.interpolation[0], "index": f.interpolation[1],
         "period_s": f.interpolation[0] * 10.0 ** f.interpolation[1], "submode": f.ip_submode},
        "pdo": {"rpdo": pdo(f.rpdo), "tpdo": pdo(f.tpdo)},
        "units": {"position_encoder_resolution": _pair(f.units.encoder, "increments",
                                                       "motor_revolutions"),
                  "gear_ratio": _pair(f.units.gear, "motor_revolutions", "shaft_revolutions"),
                  "feed_constant": _pair(f.units.feed, "feed", "shaft_revolutions"),
                  "position_factor": _pair(f.units.factor, "numerator", "divisor"),
                  "polarity": f.units.polarity, "counts_per_motor_rev": per_rev,
                  "counts_per_motor_rev_from": src},
        "limits": {
            "software_position_min": entry(0x607D, lim.position_min, 1),
            "software_position_max": entry(0x607D, lim.position_max, 2),
            "max_profile_velocity": entry(0x607F, lim.max_profile_velocity),
            "max_motor_speed": entry(0x6080, lim.max_motor_speed),
            "max_acceleration": entry(0x60C5, lim.max_acceleration),
            "max_deceleration": entry(0x60C6, lim.max_deceleration),
            "following_error_window": entry(0x6065, lim.following_window),
            "quick_stop_deceleration": entry(0x6085, lim.quick_stop_decel),
            "quick_stop_option": entry(0x605A, lim.quick_stop_option),
            "fault_reaction_option": entry(0x605E, lim.fault_reaction),
            "abort_connection_option": entry(0x6007, lim.abort_connection)},
        "heartbeat": {"producer_ms": f.heartbeat_ms,
                      "consumers": None if f.heartbeat_consumers is None else
                      [{"node": n, "ms": ms} for n, ms in f.heartbeat_consumers]},
        "emcy": {"cob_id": _hex(f.emcy_cob), "inhibit_100us": f.emcy_inhibit},
        "sync": {"cob_id": _hex(f.sync_cob), "has_1006": f.cycle_period_us is not None,
                 "cycle_period_us": f.cycle_period_us},
        "msic_drive": {"identified": f.is_msic, "limits": None if f.msic is None else
                       {"accel_limit": f.msic.accel, "velocity_limit": f.msic.velocity,
                        "watchdog_cycles": f.msic.watchdog_cycles,
                        "stop_decel_min": f.msic.stop_decel_min,
                        "stop_bound_ms": f.msic.stop_bound_ms}},
        "aborts": [{"object": f"0x{i:04X}:{s:02X}", "abort": _hex(c)} for i, s, c in f.aborts],
    }
