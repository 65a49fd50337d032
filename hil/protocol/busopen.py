"""Which bus to open: the options, else python-can's own configuration, else embedded.

python-can's configuration (``CAN_INTERFACE`` / ``CAN_CHANNEL`` /
``CAN_BITRATE``, ``~/.canrc``, ``can.ini``) is honoured through
``can.util.load_config``.  No interface anywhere, or the ``virtual``
interface, means the drive runs in this process on a virtual bus; an
interface python-can does not know is an error naming those it does.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import can

from msic.errors import BusError, InputError

__all__ = ["BusChoice", "DEFAULT_BITRATE", "MAX_BITRATE", "RECEIVE_BUFFER", "choose_bus"]

DEFAULT_BITRATE = 1_000_000
MAX_BITRATE = 1_000_000
"""Classic CAN's (and CAN FD's nominal) highest bitrate: the bus-load reference above it
would make any stream look light."""


@dataclass(frozen=True)
class BusChoice:
    """A bus to open: python-can's interface, channel and bitrate."""

    interface: str | None
    channel: Any
    bitrate: int | None
    embedded: bool

    @property
    def description(self) -> str:
        """How the CLIs name the bus."""
        if self.embedded:
            return f"virtual bus {self.channel or ''} with the drive in this process".replace(
                "bus  ", "bus ")
        return f"{self.interface} {self.channel}"

    def open(self) -> can.BusABC:
        """The python-can bus (raises what python-can raises: CanError, OSError), a
        SocketCAN socket with a receive buffer of :data:`RECEIVE_BUFFER` bytes."""
        kw: dict[str, Any] = {"interface": self.interface, "channel": self.channel}
        if self.bitrate is not None:
            kw["bitrate"] = self.bitrate
        bus = can.Bus(**kw)
        _enlarge_receive_buffer(bus)
        return bus


RECEIVE_BUFFER = 8 << 20
"""Bytes a SocketCAN socket may hold unread.  The kernel's default (rmem_default, ~200 KB:
a few hundred frames) overflows while a node is busy: seen in the emulated guest, where
the virtual drive building a downloaded table held its frame loop for 29 s, the SYNCs
filled the queue and the master's next SDO request was dropped (no answer, a 120 s
time-out).  8 MB holds about 10 000 frames."""


def _enlarge_receive_buffer(bus: can.BusABC) -> None:
    """Raise a SocketCAN socket's receive buffer (root may pass rmem_max: SO_RCVBUFFORCE);
    any other bus, or a kernel that refuses, is left as it is."""
    import socket

    sock = getattr(bus, "socket", None)
    if not isinstance(sock, socket.socket):
        return
    for opt in (getattr(socket, "SO_RCVBUFFORCE", None), socket.SO_RCVBUF):
        if opt is None:
            continue
        try:
            sock.setsockopt(socket.SOL_SOCKET, opt, RECEIVE_BUFFER)
            return
        except OSError:
            continue


def choose_bus(interface: str | None, channel: str | None, bitrate: int | None) -> BusChoice:
    """The bus the options (or python-can's configuration) name, else the embedded drive.

    Parameters
    ----------
    interface, channel : str, optional
        python-can interface and channel.
    bitrate : int, optional
        Bit/s.

    Returns
    -------
    BusChoice
        What to open (``embedded``: the drive in this process on a virtual bus).

    Raises
    ------
    InputError
        A bitrate <= 0 or one python-can cannot parse.
    BusError
        An interface python-can does not know.
    """
    given: dict[str, Any] = {}
    if interface:
        given["interface"] = interface
    if channel:
        given["channel"] = channel
    if bitrate:
        given["bitrate"] = bitrate
    if bitrate is not None and not 0 < bitrate <= MAX_BITRATE:
        raise InputError("bitrate", bitrate, f"a bitrate in (0, {MAX_BITRATE}] bit/s (CAN's "
                         "nominal rate), e.g. 500000 or 1000000")
    named = given.get("interface") or can.util.load_environment_config().get("interface") \
        or can.util.load_file_config().get("interface")
    if not named:
        return BusChoice(None, channel, bitrate, True)
    try:
        cfg = can.util.load_config(config=given)
    except can.CanInterfaceNotImplementedError as exc:
        # a mistyped interface (here or in CAN_INTERFACE / can.ini) must not quietly
        # stream to the simulation: the embedded drive is for no interface or "virtual"
        raise BusError("interface", named,
                          "one of " + ", ".join(sorted(can.interfaces.VALID_INTERFACES)),
                          str(exc)) from None
    except ValueError as exc:              # e.g. a bitrate python-can cannot parse
        raise InputError("bitrate", bitrate, "a bitrate python-can accepts",
                          str(exc)) from None
    iface = cfg.get("interface")
    if iface in (None, "virtual"):
        return BusChoice("virtual", cfg.get("channel") or channel, cfg.get("bitrate"), True)
    return BusChoice(iface, cfg.get("channel"), cfg.get("bitrate"), False)
