"""A drive's PDO set-up from its own EDS, for any vendor's drive.

PDOs are mapped from the drive's own EDS: checked against it before any frame is sent
(:func:`check_mappings`), their COB-IDs read before they are written, bits 29 and 30 kept
(:func:`configure_pdo`).  Every SDO transfer goes through
:meth:`msic_hil.master.commission.link.DriveLink.read` / ``write``: an abort or a timeout is
:class:`~msic_hil.protocol.sdo_abort.SdoFailure`.  Whether 0x2000-0x2FFF are the project's objects
is the drive's identity's question (:func:`msic_hil.protocol.od.is_msic`).
"""

from __future__ import annotations

from typing import Any

from canopen.objectdictionary import ObjectDictionary

from msic_hil.protocol import od as O
from msic_hil.protocol.sdo_abort import LinkError

__all__ = ["COB_KEPT_BITS", "MANUFACTURER", "PDO_INVALID", "Entry", "Plan", "check_mappings",
           "configure_pdo"]

PDO_INVALID = 1 << 31
COB_KEPT_BITS = (1 << 30) | (1 << 29)
"""A PDO COB-ID's RTR-not-allowed and 29-bit-frame bits: kept as the drive has them (a
drive that serves no RTR aborts a write that clears bit 30 with 0x06090030)."""
MANUFACTURER = range(0x2000, 0x3000)


Entry = int | tuple[int, int]
"""An object mapped: its index (subindex 0), or (index, subindex)."""
Plan = list[tuple[str, int, int, tuple[Entry, ...] | None]]
"""(name, communication index, COB-ID, objects mapped; None: disabled) of each PDO."""


def _split(entry: Entry) -> tuple[int, int]:
    return entry if isinstance(entry, tuple) else (entry, 0)


def _eds_refuses(node: int, why: str) -> None:
    raise LinkError(node, f"drive {node}: {why}", parameter="eds", value="eds")


def check_mappings(od: ObjectDictionary, node: int, plan: Plan) -> None:
    """Every mapping of ``plan`` against the EDS: the PDO exists, each object is
    PDO-mappable, the entries fit the number the drive offers and 64 bits.

    Parameters
    ----------
    od : ObjectDictionary
        The drive's EDS.
    node : int
        Named in the error.
    plan : list
        The PDOs the bridge will configure.

    Raises
    ------
    LinkError
        The first mapping the EDS does not allow (``parameter`` eds).
    """
    for name, comm, _, objects in plan:
        mapping = comm + (O.RPDO_MAP - O.RPDO_COMM)
        if not objects:
            continue
        if comm not in od or mapping not in od:
            _eds_refuses(node, f"the EDS has no {name} (0x{comm:04X} / 0x{mapping:04X})")
        offered = max((k for k in od[mapping].subindices if k), default=0)
        if len(objects) > offered:
            _eds_refuses(node, f"{name} needs {len(objects)} entries; the EDS's "
                         f"0x{mapping:04X} offers {offered}")
        bits = 0
        for entry in objects:
            index, sub = _split(entry)
            if index not in od:
                _eds_refuses(node, f"the EDS has no 0x{index:04X}; the bridge maps it into "
                             f"{name}")
            var = O.var_of(od, index, sub)
            if not var.pdo_mappable:
                where = f"0x{index:04X}:{sub:02X}" if sub else f"0x{index:04X}"
                _eds_refuses(node, f"{where} ({var.name}) is not PDO-mappable in the "
                             f"EDS (PDOMapping=0); the bridge maps it into {name}")
            bits += len(var)
        if bits > 64:
            _eds_refuses(node, f"{name} would carry {bits} bits (at most 64)")


def configure_pdo(link: Any, comm: int, cob: int, objects: tuple[Entry, ...] | None) -> None:
    """One PDO by SDO: its COB-ID read first, then disabled, mapped (a map the EDS marks
    fixed is only read: rewritten only if it differs), synchronous and enabled with bits
    29 and 30 as the drive has them; a PDO not used is only disabled.

    Parameters
    ----------
    link : DriveLink
        The drive (``read`` / ``write``, ``od``).
    comm : int
        Its communication parameter index (0x1400.. / 0x1800..).
    cob : int
        The COB-ID it gets.
    objects : tuple of int or (int, int), or None
        Mapped in order (an index alone: subindex 0); None: disabled.

    Raises
    ------
    SdoFailure
        A transfer aborted or unanswered.
    """
    if comm not in link.od:
        return
    mapping = comm + (O.RPDO_MAP - O.RPDO_COMM)
    now = link.read(comm, 1)
    if not objects:
        if not now & PDO_INVALID:
            link.write(comm, 1, now | PDO_INVALID)
        return
    want = cob | (now & COB_KEPT_BITS)
    entries = [(i << 16) | (k << 8) | len(O.var_of(link.od, i, k))
               for i, k in map(_split, objects)]
    if now != want | PDO_INVALID:
        link.write(comm, 1, want | PDO_INVALID)
    link.write(comm, 2, 1)                    # synchronous, every SYNC
    fixed = not link.od[mapping][0].writable
    if not fixed or [link.read(mapping, k + 1) for k in range(link.read(mapping, 0))] \
            != entries:                       # a fixed map holding ours is left as it is
        link.write(mapping, 0, 0)
        for k, e in enumerate(entries):
            link.write(mapping, k + 1, e)
        link.write(mapping, 0, len(entries))
    link.write(comm, 1, want)
