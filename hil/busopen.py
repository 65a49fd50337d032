"""Which bus to open: the options, else python-can's own configuration, else embedded.

python-can's configuration (``CAN_INTERFACE`` / ``CAN_CHANNEL`` /
``CAN_BITRATE``, ``~/.canrc``, ``can.ini``) is honoured through
``can.util.load_config``.  No interface anywhere, or the ``virtual``
interface, means the drive runs in this process on a virtual bus.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import can

DEFAULT_BITRATE = 1_000_000


@dataclass(frozen=True)
class BusChoice:
    interface: str | None
    channel: Any
    bitrate: int | None
    embedded: bool

    @property
    def description(self) -> str:
        if self.embedded:
            return f"virtual bus {self.channel or ''} with the drive in this process".replace(
                "bus  ", "bus ")
        return f"{self.interface} {self.channel}"

    def open(self) -> can.BusABC:
        kw: dict[str, Any] = {"interface": self.interface, "channel": self.channel}
        if self.bitrate is not None:
            kw["bitrate"] = self.bitrate
        return can.Bus(**kw)


def choose_bus(interface: str | None, channel: str | None, bitrate: int | None) -> BusChoice:
    given: dict[str, Any] = {}
    if interface:
        given["interface"] = interface
    if channel:
        given["channel"] = channel
    if bitrate:
        given["bitrate"] = bitrate
    try:
        cfg = can.util.load_config(config=given)
    except can.CanInterfaceNotImplementedError:
        return BusChoice(None, channel, bitrate, True)
    iface = cfg.get("interface")
    if iface in (None, "virtual"):
        return BusChoice("virtual", cfg.get("channel") or channel, cfg.get("bitrate"), True)
    return BusChoice(iface, cfg.get("channel"), cfg.get("bitrate"), False)
