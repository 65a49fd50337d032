"""SDO aborts and timeouts named: which drive, which object, which value, which CiA 301 code.

canopen raises ``SdoAbortedError(code)`` for an abort the drive sent and
``SdoCommunicationError`` for no answer (its client aborts the transfer with 0x05040000
then).  A master's user needs neither a traceback nor a bare code but one line:
``drive 3 0x1800:01 = 0x40000183: abort 0x06090030 (Value range of parameter exceeded)``
for a write, ``drive 3 0x6502:00 read: abort ...`` for a read.  :class:`SdoFailure` is that
line as a :class:`LinkError` (a :class:`~msic.errors.BusError`: the CLIs print ``error:
<line>``, exit 2); :func:`named_sdo` turns canopen's exceptions into it around one transfer.
The texts are canopen's own table (``SdoAbortedError.CODES``), imported only when a
failure is named, so any module may import this one without canopen.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from msic.errors import BusError

__all__ = ["ABORT_NO_OBJECT", "ABORT_NO_SUBINDEX", "ABORT_TIMEOUT", "LinkError",
           "SdoFailure", "abort_code", "abort_text", "named_sdo", "sdo_failure"]

ABORT_TIMEOUT = 0x05040000
ABORT_NO_OBJECT = 0x06020000
ABORT_NO_SUBINDEX = 0x06090011


class LinkError(BusError):
    """The drive does not answer, or not as the bridge needs; the message names the node
    and the cause (and is the whole text: the bridge reports it as its stop reason)."""

    def __init__(self, node: int, message: str, parameter: str = "node",
                 value: object = None) -> None:
        super().__init__(parameter, node if value is None else value, message)
        self.node, self.message = node, message
        self.args = (message,)

    def __reduce__(self) -> tuple[object, ...]:
        return (LinkError, (self.node, self.message, self.parameter, self.value))


def abort_text(code: int) -> str:
    """The CiA 301 text of SDO abort code ``code`` (canopen's table).

    Parameters
    ----------
    code : int
        An SDO abort code.

    Returns
    -------
    str
        Its meaning, or that CiA 301 does not define it (a vendor's own code).
    """
    from canopen.sdo import SdoAbortedError

    return SdoAbortedError.CODES.get(code, "not a CiA 301 abort code: the vendor's own")


def abort_code(exc: BaseException) -> int | None:
    """The abort code of canopen's SDO exception (a timeout: 0x05040000); None otherwise.

    Parameters
    ----------
    exc : BaseException
        What an SDO transfer raised.

    Returns
    -------
    int or None
        The code; None for an exception that is not an SDO failure.
    """
    from canopen.sdo import SdoAbortedError, SdoCommunicationError

    if isinstance(exc, SdoAbortedError):
        return int(exc.code)
    if isinstance(exc, SdoCommunicationError):
        return ABORT_TIMEOUT        # canopen's client aborts with it after no answer
    return None


class SdoFailure(LinkError):
    """An SDO transfer the drive aborted or never answered.

    Its text is the whole line: ``drive N 0xIIII:SS = VALUE: abort 0xCCCCCCCC (text)`` for
    a write, ``drive N 0xIIII:SS read: abort ...`` for a read; a timeout adds how long
    the master waited.  ``parameter`` is ``sdo`` (the stream CLI prints the line alone).

    Parameters
    ----------
    node, index, sub, code : int
        The drive, the object, the abort code.
    value : object, optional
        What was written (None: a read).
    waited_s : float, optional
        The response timeout, for a transfer that was not answered.
    """

    def __init__(self, node: int, index: int, sub: int, code: int,
                 value: object = None, waited_s: float | None = None) -> None:
        shown = " read" if value is None else f" = {_show(value)}"
        text = abort_text(code)
        if code == ABORT_TIMEOUT and waited_s is not None:
            text += f"; no answer within {waited_s:g} s"
        line = f"drive {node} 0x{index:04X}:{sub:02X}{shown}: abort 0x{code:08X} ({text})"
        super().__init__(node, line, parameter="sdo", value=f"0x{index:04X}:{sub:02X}")
        self.index, self.sub, self.code = index, sub, code
        self.written, self.waited_s = value, waited_s

    def __reduce__(self) -> tuple[object, ...]:
        return (SdoFailure, (self.node, self.index, self.sub, self.code, self.written,
                             self.waited_s))


def _show(value: object) -> str:
    if isinstance(value, bool) or not isinstance(value, int):
        return str(value)
    # COB-IDs and mapping entries read as hex; a negative one as the 32 bits it is sent as
    return f"0x{value & 0xFFFFFFFF:08X}" if abs(value) > 0xFFFF else str(value)


def sdo_failure(node: int, index: int, sub: int, exc: BaseException,
                value: object = None, waited_s: float | None = None) -> SdoFailure | None:
    """``exc`` as an :class:`SdoFailure` (None if it is no SDO abort or timeout).

    Parameters
    ----------
    node, index, sub : int
        The drive and the object.
    exc : BaseException
        What the transfer raised.
    value : object, optional
        What was written.
    waited_s : float, optional
        The response timeout (named for a transfer not answered).

    Returns
    -------
    SdoFailure or None
    """
    code = abort_code(exc)
    return None if code is None else SdoFailure(node, index, sub, code, value, waited_s)


@contextmanager
def named_sdo(node: int, index: int, sub: int = 0, value: object = None,
              waited_s: float | None = None) -> Iterator[None]:
    """Around one SDO transfer: an abort or timeout leaves it as :class:`SdoFailure`.

    Parameters
    ----------
    node, index, sub : int
        The drive and the object.
    value : object, optional
        What is written (None: a read).
    waited_s : float, optional
        The response timeout.

    Returns
    -------
    contextmanager
        Yields nothing; the block is the transfer.

    Raises
    ------
    SdoFailure
        The drive aborted the transfer or did not answer.
    """
    try:
        yield
    except SdoFailure:
        raise
    except Exception as exc:
        failure = sdo_failure(node, index, sub, exc, value, waited_s)
        if failure is None:
            raise
        raise failure from None
