"""The drive's PDOs (CiA 301): tables read off the dictionary, RPDOs in, TPDOs out.

A PDO is read off the dictionary (communication 0x14xx / 0x18xx, mapping
0x16xx / 0x1Axx) whenever one of those objects is written (the checks are
:mod:`msic_hil.drive.sdo`'s).  RPDOs and TPDOs run only in NMT operational.
Synchronous RPDOs (transmission type 0..240) are held and applied at the next
SYNC, the rest at once (a controlword or mode among them taken by the state machine
at once); an RPDO mapping 0x2007 (the SYNC it is for) is held
until that SYNC, and dropped if it comes late (a target is never applied at a
later SYNC than meant).  TPDOs of type 1..240 go out every n-th SYNC, 0 / 254 /
255 when their data change.  A wrong RPDO length is rejected (EMCY 0x8210
short, 0x8220 long) and, while operation is enabled, a fault.

A service of the drive (:mod:`msic_hil.drive.node` composes it): it is given the
dictionary and its accessors, canopen's NMT slave and data store of the drive's
``LocalNode``, the axis, its EMCY reporter and counters, and where the received objects
go, never the drive itself.  Each cycle costs it one call out per PDO: a TPDO's values are
read by one reader the drive made for its mapping when the tables were read, an RPDO's
objects handed over at once.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

from canopen.nmt import NmtBase
from canopen.objectdictionary import ObjectDictionary, ODVariable

from msic_hil.drive.emcy import EMCY_CODES, EMCY_PDO_TOO_LONG, EmcyReporter
from msic_hil.protocol import od as O
from msic_hil.protocol.cia402 import State
from msic_hil.protocol.reasons import Reason

if TYPE_CHECKING:
    from msic_hil.drive.axis import Axis
    from msic_hil.protocol.conet import BusNetwork

__all__ = ["AHEAD_MAX", "SYNCHRONOUS", "Pdo", "PdoEngine", "Reader", "Rejections",
           "configured"]

AHEAD_MAX = 64
"""RPDOs held for a later SYNC (0x2007), at most."""
SYNCHRONOUS = range(241)


@dataclass
class Pdo:
    """One valid PDO: number 1..4, COB-ID, transmission type and mapped objects."""

    number: int
    cob: int
    trans_type: int
    entries: list[ODVariable]
    length: int
    fmt: struct.Struct
    last: bytes | None = None
    cycle_at: int | None = None
    """Where 0x2007 (the SYNC this RPDO is for) sits among the entries, if mapped."""


Reader = Callable[[Sequence[ODVariable]], Callable[[], Sequence[Any]]]
"""``reader(entries)``: a function that reads the present values of ``entries`` at once."""


class Rejections(Protocol):
    """Where rejected frames are counted (the drive's ``DriveStats``)."""

    rejected_by: dict[str, int]

    def reject(self, key: str) -> None:
        """Count one rejected frame under ``key``."""


def configured(od: ObjectDictionary, value: Callable[[int, int], Any], comm: int,
               mapping: int) -> list[Pdo]:
    """The valid PDOs of one direction, as the dictionary now says.

    Parameters
    ----------
    od : ObjectDictionary
        The drive's dictionary.
    value : callable
        ``value(index, sub)``: an object's present value.
    comm, mapping : int
        First communication and mapping object of the direction (0x1400 / 0x1600 RPDO,
        0x1800 / 0x1A00 TPDO).

    Returns
    -------
    list of Pdo
        The PDOs whose COB-ID is valid (bit 31 clear), in number order.
    """
    out = []
    for n in range(4):
        cob = value(comm + n, 1)
        if cob & 0x80000000:
            continue
        entries = []
        for sub in range(1, value(mapping + n, 0) + 1):
            e = value(mapping + n, sub)
            entries.append(O.var_of(od, e >> 16, (e >> 8) & 0xFF))
        fmt = struct.Struct("<" + "".join(v.STRUCT_TYPES[v.data_type].format[-1]
                                          for v in entries))
        at = [i for i, v in enumerate(entries) if v.index == O.TARGET_CYCLE]
        out.append(Pdo(n + 1, cob & 0x7FF, value(comm + n, 2), entries, fmt.size, fmt,
                       cycle_at=at[0] if at else None))
    return out


class PdoEngine:
    """The PDOs of one drive: subscriptions, RPDOs held for their SYNC, TPDOs sent.

    Nothing is subscribed or sent before :meth:`attach`.

    Parameters
    ----------
    od : ObjectDictionary
        The drive's dictionary.
    value : callable
        ``value(index, sub)``: an object's present value (the tables are read with it).
    reader : Reader
        ``reader(entries)``: one function reading a TPDO's mapped objects.
    store : dict
        The ``LocalNode``'s data store, where an RPDO's objects are stored raw.
    take : callable
        ``take(pairs)``: the (index, value) pairs an RPDO brought, for the axis.
    take_control : callable
        The state machine takes the controlword and mode now (event-driven RPDO).
    nmt : canopen.nmt.NmtBase
        The drive's ``LocalNode.nmt``: RPDOs only in operational.
    axis : Axis
        A wrong RPDO length while enabled is its fault.
    emcy : EmcyReporter
        The wrong length's EMCY otherwise.
    stats : Rejections
        Rejected and late RPDOs counted.
    """

    def __init__(self, od: ObjectDictionary, value: Callable[[int, int], Any], reader: Reader,
                 store: dict[int, dict[int, bytes]],
                 take: Callable[[list[tuple[int, Any]]], None],
                 take_control: Callable[[], None], nmt: NmtBase, axis: Axis,
                 emcy: EmcyReporter, stats: Rejections) -> None:
        self.od = od
        self.value = value
        self.reader = reader
        self.store = store
        self.take = take
        self.take_control = take_control
        self.nmt = nmt
        self.axis = axis
        self.emcy = emcy
        self.stats = stats
        self.network: BusNetwork | None = None
        self.rpdos: dict[int, Pdo] = {}
        self.tpdos: list[Pdo] = []
        self._reads: list[Callable[[], Sequence[Any]]] = []
        """Each TPDO's reader, in the order of ``tpdos``."""
        self.pending: dict[int, bytes] = {}
        """Synchronous RPDO data by COB-ID, for the next SYNC (the last one received)."""
        self.ahead: dict[tuple[int, int], bytes] = {}
        """RPDO data by (SYNC count named by 0x2007, COB-ID)."""

    def attach(self, network: BusNetwork) -> None:
        """The drive is on ``network``: the tables read again and the RPDOs subscribed.

        Parameters
        ----------
        network : BusNetwork
            The network the drive's node is on.
        """
        self.network = network
        self.rebuild()

    def rebuild(self) -> None:
        """Tables as the dictionary now says; the RPDOs subscribed on the drive's network."""
        net = self.network
        for cob in self.rpdos:
            if net is not None and cob in net.subscribers:
                net.unsubscribe(cob, self.on_rpdo)
        self.rpdos = {p.cob: p for p in configured(self.od, self.value, O.RPDO_COMM,
                                                   O.RPDO_MAP)}
        self.tpdos = configured(self.od, self.value, O.TPDO_COMM, O.TPDO_MAP)
        self._reads = [self.reader(p.entries) for p in self.tpdos]
        self.pending.clear()
        self.ahead.clear()
        if net is not None:
            for cob in self.rpdos:
                net.subscribe(cob, self.on_rpdo)

    def restart(self) -> None:
        """Entering operational: nothing held, every TPDO sent afresh."""
        self.pending.clear()
        self.ahead.clear()
        for p in self.tpdos:
            p.last = None

    def on_rpdo(self, can_id: int, data: bytearray, ts: float) -> None:
        """An RPDO frame (operational only): rejected, held for its SYNC, or applied now.

        Parameters
        ----------
        can_id : int
            Its COB-ID.
        data : bytearray
            Its data.
        ts : float
            When it came (unused).
        """
        if self.nmt.state != "OPERATIONAL":
            return
        pdo = self.rpdos[can_id]
        if len(data) != pdo.length:
            self.stats.reject(f"rpdo{pdo.number}:length")
            code = EMCY_PDO_TOO_LONG if len(data) > pdo.length else EMCY_CODES[Reason.PDO_LENGTH]
            self.emcy.pdo_length_code = code
            if self.axis.state is State.OPERATION_ENABLED:
                self.axis.fault(Reason.PDO_LENGTH)
            else:
                self.emcy.send(code, Reason.PDO_LENGTH)
            return
        if pdo.cycle_at is not None:            # 0x2007 mapped: for the SYNC it names
            cyc = pdo.fmt.unpack(data)[pdo.cycle_at]
            self.ahead[(cyc, can_id)] = bytes(data)
            while len(self.ahead) > AHEAD_MAX:
                del self.ahead[next(iter(self.ahead))]
        elif pdo.trans_type in SYNCHRONOUS:
            self.pending[can_id] = bytes(data)
        else:
            self._apply(pdo, bytes(data))
            if any(v.index in (O.CONTROLWORD, O.MODES) for v in pdo.entries):
                self.take_control()            # event-driven: no SYNC to wait for

    def _apply(self, pdo: Pdo, data: bytes) -> None:
        store = self.store
        taken = []
        for var, value in zip(pdo.entries, pdo.fmt.unpack(data), strict=True):
            store.setdefault(var.index, {})[var.subindex] = var.encode_raw(value)
            taken.append((var.index, value))
        self.take(taken)

    def apply_due(self, sync_count: int) -> None:
        """At SYNC ``sync_count``: the synchronous RPDOs held, and those naming this SYNC."""
        for cob, data in self.pending.items():
            self._apply(self.rpdos[cob], data)
        self.pending.clear()
        if self.ahead:
            self._apply_ahead(sync_count & 0xFFFF)

    def _apply_ahead(self, cycle: int) -> None:
        """RPDOs naming their SYNC (0x2007): this one's applied, late ones dropped, early
        ones kept for theirs."""
        rejected = self.stats.rejected_by
        for key in list(self.ahead):
            age = (cycle - key[0]) & 0xFFFF
            if age == 0:
                self._apply(self.rpdos[key[1]], self.ahead.pop(key))
            elif age < 0x8000:
                del self.ahead[key]
                name = f"rpdo{self.rpdos[key[1]].number}:late" if key[1] in self.rpdos \
                    else "rpdo:late"
                rejected[name] = rejected.get(name, 0) + 1

    def send_tpdos(self, sync_count: int) -> None:
        """The TPDOs due at SYNC ``sync_count``."""
        net = self.network
        assert net is not None
        for p, read in zip(self.tpdos, self._reads, strict=True):
            tt = p.trans_type
            if 1 <= tt <= 240 and sync_count % tt:
                continue
            data = p.fmt.pack(*read())
            if (tt == 0 or tt >= 254) and data == p.last:
                continue
            p.last = data
            net.send_message(p.cob, data)
