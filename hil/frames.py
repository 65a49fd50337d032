"""The link's frames, from ``msic.dbc``: encode and check them with cantools.

The DBC is the one definition of every frame.  End-to-end protection is
AUTOSAR E2E profile 2: the DBC names the profile and the 16 data IDs of each
frame (attributes ``E2EProfile`` / ``E2EDataIDs``); cantools reads those only
from ARXML, so they are attached here to each message's ``autosar.e2e``, and
the CRC itself is cantools' ``apply_profile2_crc`` / ``check_profile2_crc``.

Node ``n`` uses the DBC's (node 1) IDs plus ``n - 1``, as CANopen COB-IDs do;
SYNC is shared.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from enum import IntEnum
from pathlib import Path
from typing import Any

import can
import cantools
from cantools.autosar.end_to_end import (
    apply_profile2_crc,
    check_profile2_crc,
    compute_profile2_crc,
)
from cantools.database.can.formats.arxml.end_to_end_properties import AutosarEnd2EndProperties
from cantools.database.can.formats.arxml.message_specifics import AutosarMessageSpecifics
from cantools.database.can.message import Message

from msic.errors import DesignError

COUNTER_MOD = 16
MAX_DELTA_COUNTER = 8
"""A counter jump of 2..8 reads as lost frames; a larger one as an old frame replayed."""

SYNC = "SYNC"
SETPOINT = "SETPOINT"
SETPOINT_FF = "SETPOINT_FF"
FEEDBACK = "FEEDBACK"
SWING = "FEEDBACK_SWING"
SLOSH = "FEEDBACK_SLOSH"
DIAG = "DIAG"
DOWNLINK = (SYNC, SETPOINT, SETPOINT_FF)
UPLINK = (FEEDBACK, SWING, SLOSH, DIAG)


class Check(IntEnum):
    """Outcome of receiving one frame (values double as drive fault reasons)."""

    OK = 0
    CRC = 1
    LOST = 2
    REPLAYED = 3
    LENGTH = 4


def dbc_path() -> Path:
    return Path(__file__).with_name("msic.dbc")   # package data, installed beside this file


@functools.lru_cache(maxsize=8)
def load_database(path: str | Path | None = None) -> cantools.database.can.Database:
    """The DBC with each message's E2E profile 2 properties attached for cantools.

    Cached: codecs only read the database, so every node end can share it.
    """
    db = cantools.database.load_file(str(path or dbc_path()), strict=True)
    for msg in db.messages:
        attrs = msg.dbc.attributes if msg.dbc else {}
        if "E2EProfile" not in attrs or attrs["E2EProfile"].value != "Profile2":
            continue
        ids = [int(x) for x in attrs["E2EDataIDs"].value.split(",")]
        if len(ids) != COUNTER_MOD:
            raise DesignError(f"{msg.name}.E2EDataIDs", ids, "16 data IDs (one per counter)")
        e2e = AutosarEnd2EndProperties()
        e2e.category = "Profile2"
        e2e.data_ids = ids
        e2e.payload_length = msg.length
        spec = AutosarMessageSpecifics()
        spec.e2e = e2e
        msg.autosar = spec
    return db


@dataclass(frozen=True)
class Received:
    """A frame off the bus: its name, decoded values (if it passed) and the check result."""

    name: str
    check: Check
    values: dict[str, Any] = field(default_factory=dict)
    lost: int = 0
    """Frames missing before this one (counter gap), for Check.LOST."""

    @property
    def ok(self) -> bool:
        return self.check == Check.OK


class Codec:
    """Encode with a running E2E counter per frame; decode with a counter check per frame.

    One Codec per node end: its transmit counters and receive expectations are state.
    """

    def __init__(self, node: int = 1, db: cantools.database.can.Database | None = None) -> None:
        if not 1 <= node <= 127:
            raise DesignError("node", node, "a CANopen node ID from 1 to 127")
        self.node = node
        self.db = db or load_database()
        self._by_name: dict[str, Message] = {m.name: m for m in self.db.messages}
        self._id_of = {n: self._frame_id(m) for n, m in self._by_name.items()}
        self._name_of = {i: n for n, i in self._id_of.items()}
        self._tx_counter: dict[str, int] = {}
        self._rx_counter: dict[str, int | None] = {}
        self._fast: dict[str, _FastMessage] = {
            n: _fast_message(m) for n, m in self._by_name.items()}

    def _frame_id(self, msg: Message) -> int:
        return msg.frame_id if msg.name == SYNC else msg.frame_id + self.node - 1

    def frame_id(self, name: str) -> int:
        return self._id_of[name]

    def name_of(self, arbitration_id: int) -> str | None:
        return self._name_of.get(arbitration_id)

    def message(self, name: str) -> Message:
        return self._by_name[name]

    def encode(self, name: str, **values: Any) -> can.Message:
        """The protected frame ``name`` with the next counter and its CRC."""
        fm = self._fast[name]
        ctr = self._tx_counter.get(name, 0)
        self._tx_counter[name] = (ctr + 1) % COUNTER_MOD
        values["Counter"] = ctr
        values["CRC"] = 0
        data = fm.encode(values)
        return can.Message(arbitration_id=self._id_of[name], data=data, is_extended_id=False)

    def reset_rx(self, name: str | None = None) -> None:
        """Forget the expected counter (the next frame is accepted as the start of a stream)."""
        for n in [name] if name else list(self._rx_counter):
            self._rx_counter[n] = None

    def decode(self, frame: can.Message) -> Received | None:
        """Check length, CRC and counter; None for a frame that is not ours."""
        name = self._name_of.get(frame.arbitration_id)
        if name is None or frame.is_extended_id or frame.is_remote_frame or frame.is_error_frame:
            return None
        fm = self._fast[name]
        data = bytes(frame.data)
        if len(data) != fm.length or frame.dlc != fm.length:
            return Received(name, Check.LENGTH)
        if not fm.check(data):
            return Received(name, Check.CRC)
        ctr = data[1] & 0x0F
        last = self._rx_counter.get(name)
        if last is not None:
            delta = (ctr - last) % COUNTER_MOD
            if delta == 0 or delta > MAX_DELTA_COUNTER:
                return Received(name, Check.REPLAYED)     # expectation unchanged
            if delta > 1:
                self._rx_counter[name] = ctr              # resync after the gap
                return Received(name, Check.LOST, fm.decode(data), lost=delta - 1)
        self._rx_counter[name] = ctr
        return Received(name, Check.OK, fm.decode(data))


def _decode(msg: Message, data: bytes) -> dict[str, Any]:
    return dict(msg.decode(data, decode_choices=False, scaling=True))


def _saturate(msg: Message, values: dict[str, Any]) -> dict[str, Any]:
    """Clip each signal to its DBC range: a sensor beyond range saturates, not raises."""
    out = {}
    for s in msg.signals:
        v = values[s.name]
        lo, hi = s.minimum, s.maximum
        if lo is not None and v < lo:
            v = lo
        elif hi is not None and v > hi:
            v = hi
        out[s.name] = int(round(v)) if s.scale == 1 and s.offset == 0 else float(v)
    return out


_CRC_MEMO: dict[bytes, int] = {}
_CRC_MEMO_SIZE = 4096


def _profile2_crc(payload: bytes, data_id: int) -> int:
    """cantools' profile 2 CRC of ``payload`` (length >= 2) with ``data_id``, memoized.

    The key is exactly the CRC's input (bytes 1.. and the data ID), so a hit is the value
    cantools computed for the same input: in one process (embedded drive) the receiver's
    check of a frame reuses the sender's CRC instead of computing it a second time.
    """
    key = payload[1:] + bytes((data_id,))
    crc = _CRC_MEMO.get(key)
    if crc is None:
        crc = compute_profile2_crc(payload, data_id)
        assert crc is not None
        if len(_CRC_MEMO) >= _CRC_MEMO_SIZE:
            _CRC_MEMO.clear()
        _CRC_MEMO[key] = crc
    return crc


class _FastMessage:
    """One message's codec, derived once from its cantools ``Message`` (the DBC's layout).

    Little-endian, non-multiplexed integer frames (all of ``msic.dbc``) are packed and
    unpacked as one little-endian integer, with each signal's DBC range, scale and
    cantools conversion; anything else, or a layout whose fast result differs from
    cantools' own on the probe values checked at build, goes through cantools.  The E2E
    CRC is always cantools.autosar's profile 2 CRC, with the data ID looked up here.
    """

    def __init__(self, msg: Message) -> None:
        self.msg = msg
        self.length = msg.length
        e2e = msg.autosar.e2e if msg.autosar is not None else None
        ids = e2e.data_ids if e2e is not None else None
        self._ids: tuple[int, ...] | None = None
        if ids is not None and len(ids) == COUNTER_MOD and e2e is not None \
                and e2e.payload_length == msg.length and msg.length >= 2:
            self._ids = tuple(ids)
        self._enc: list[tuple[Any, ...]] = []
        self._dec: list[tuple[Any, ...]] = []
        self.fast = self._build() and self._probe()
        if not self.fast:
            self.encode = self._slow_encode          # type: ignore[method-assign]
            self.decode = self._slow_decode          # type: ignore[method-assign]
        if self._ids is None:
            self.check = self._slow_check            # type: ignore[method-assign]

    def _build(self) -> bool:
        msg = self.msg
        if msg.is_multiplexed() or msg.is_container or self._ids is None:
            return False
        for s in msg.signals:
            if s.byte_order != "little_endian" or s.is_float or s.is_multiplexer \
                    or s.multiplexer_ids:
                return False
            n = s.length
            mask = (1 << n) - 1
            if s.is_signed:
                rlo, rhi, signbit = -(1 << (n - 1)), (1 << (n - 1)) - 1, 1 << (n - 1)
            else:
                rlo, rhi, signbit = 0, mask, 0
            ident = s.scale == 1 and s.offset == 0
            conv = s.conversion
            self._enc.append((s.name, s.start, mask, s.minimum, s.maximum, ident,
                              conv.numeric_scaled_to_raw, rlo, rhi))
            self._dec.append((s.name, s.start, mask, signbit, ident, conv.raw_to_scaled))
        return True

    def _probe(self) -> bool:
        """The fast path must give cantools' bytes and values on the DBC's range corners."""
        sigs = [s for s in self.msg.signals if s.name not in ("CRC", "Counter")]
        probes: list[dict[str, Any]] = [{}]
        for k, pick in enumerate((lambda s: s.minimum, lambda s: s.maximum,
                                  lambda s: 0, lambda s: -1, lambda s: 3.7)):
            for ctr in (k, 15 - k):
                v = {s.name: (pick(s) if pick(s) is not None else 0) for s in sigs}
                v["Counter"] = ctr
                v["CRC"] = 0
                probes.append(v)
        try:
            for v in probes:
                v.setdefault("Counter", 0)
                v.setdefault("CRC", 0)
                fast = self.encode(dict(v))
                if fast != self._slow_encode(dict(v)):
                    return False
                if self.decode(fast) != self._slow_decode(fast) or not self.check(fast) \
                        or self.check(bytes([fast[0] ^ 1]) + fast[1:]):
                    return False
        except Exception:
            return False
        return True

    def encode(self, values: dict[str, Any]) -> bytes:
        """The payload of ``values`` (saturated to the DBC range), CRC in byte 0."""
        raw = 0
        for name, start, mask, lo, hi, ident, to_raw, rlo, rhi in self._enc:
            v = values.get(name, 0)
            if lo is not None and v < lo:
                v = lo
            elif hi is not None and v > hi:
                v = hi
            r = int(round(v)) if ident else to_raw(float(v))
            if r < rlo or r > rhi:
                return self._slow_encode(values)
            raw |= (r & mask) << start
        payload = raw.to_bytes(self.length, "little")
        assert self._ids is not None
        return bytes((_profile2_crc(payload, self._ids[payload[1] & 0x0F]),)) + payload[1:]

    def decode(self, data: bytes) -> dict[str, Any]:
        raw = int.from_bytes(data, "little")
        out: dict[str, Any] = {}
        for name, start, mask, signbit, ident, to_scaled in self._dec:
            r = (raw >> start) & mask
            if r & signbit:
                r -= mask + 1
            out[name] = r if ident else to_scaled(r, False)
        return out

    def check(self, data: bytes) -> bool:
        assert self._ids is not None
        return _profile2_crc(data, self._ids[data[1] & 0x0F]) == data[0]

    def _slow_encode(self, values: dict[str, Any]) -> bytes:
        msg = self.msg
        sig = {s.name: 0 for s in msg.signals}
        sig.update(values)
        raw = msg.encode(_saturate(msg, sig), scaling=True, strict=False)  # saturated above
        data = apply_profile2_crc(raw, msg)
        assert data is not None
        return bytes(data)

    def _slow_decode(self, data: bytes) -> dict[str, Any]:
        return _decode(self.msg, data)

    def _slow_check(self, data: bytes) -> bool:
        return bool(check_profile2_crc(data, self.msg))


@functools.lru_cache(maxsize=256)
def _fast_message(msg: Message) -> _FastMessage:
    return _FastMessage(msg)
