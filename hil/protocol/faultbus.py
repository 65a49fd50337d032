"""A python-can bus wrapper that drops, delays, corrupts, truncates or replays frames.

For fault-injection tests: wrap either end's bus; each :class:`Fault` picks
frames by arbitration ID and by their index among the frames of that ID
passing through the wrapper (in the given direction), so an injected fault is
exactly reproducible.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import can

__all__ = ["Fault", "FaultBus", "FaultLog"]

Action = Literal["drop", "delay", "corrupt", "truncate", "replay"]


@dataclass(frozen=True)
class Fault:
    action: Action
    arbitration_id: int
    start: int
    """Index (0-based) of the first affected frame of this ID."""
    count: int = 1
    bit: int = 13
    """corrupt: the bit to flip (0 = LSB of byte 0; default one in the data, not the CRC)."""
    lag: int = 1
    """delay: frames (of any ID) sent before it goes out; replay: how far back to resend.

    rx supports drop, corrupt and truncate."""
    direction: Literal["tx", "rx"] = "tx"

    def hits(self, index: int) -> bool:
        return self.start <= index < self.start + self.count


@dataclass
class FaultLog:
    events: list[tuple[str, int, int]] = field(default_factory=list)
    """(action, arbitration_id, index) of every fault applied."""


class FaultBus(can.BusABC):
    """Delegates to ``bus``, applying ``faults`` to frames sent (tx) or received (rx)."""

    def __init__(self, bus: can.BusABC, faults: list[Fault] | tuple[Fault, ...] = (),
                 armed: bool = True, **kwargs: Any) -> None:
        self._bus = bus
        self.armed = armed
        self.faults = list(faults)
        self.log = FaultLog()
        self._seen: dict[tuple[str, int], int] = {}
        self._history: dict[tuple[str, int], list[can.Message]] = {}
        self._held: list[tuple[int, can.Message]] = []
        self.channel_info = f"faults on {getattr(bus, 'channel_info', bus)}"
        super().__init__(channel=None, **kwargs)

    def arm(self) -> None:
        """Start (or restart) injecting: a fault's ``start`` counts frames from here."""
        self._seen.clear()
        self.armed = True

    def _apply(self, msg: can.Message, direction: str) -> list[can.Message]:
        key = (direction, msg.arbitration_id)
        idx = self._seen.get(key, 0)
        self._seen[key] = idx + 1
        hist = self._history.get(key)
        if hist is None:
            hist = self._history[key] = []
        hist.append(msg)            # frames are not changed once sent/received; copied on replay
        if len(hist) > 32:
            del hist[0]
        out = [msg]
        for f in self.faults if self.armed else ():
            if f.direction != direction or f.arbitration_id != msg.arbitration_id \
                    or not f.hits(idx):
                continue
            self.log.events.append((f.action, msg.arbitration_id, idx))
            if f.action == "drop":
                return []
            if f.action == "delay":
                self._held.append((f.lag, msg))
                return []
            if f.action == "corrupt":
                data = bytearray(msg.data)
                data[f.bit // 8] ^= 1 << (f.bit % 8)
                out = [_copy(msg, bytes(data))]
            elif f.action == "truncate":
                out = [_copy(msg, bytes(msg.data)[:-1])]
            elif f.action == "replay" and len(hist) > f.lag:
                out = [msg, _copy(hist[-1 - f.lag])]
        return out

    def _release(self) -> list[can.Message]:
        """Held frames whose delay has run out (counted in frames passed since)."""
        due, keep = [], []
        for n, m in self._held:
            if n <= 1:
                due.append(m)
            else:
                keep.append((n - 1, m))
        self._held = keep
        return due

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        # a delayed frame goes out after the frame that ran its delay out
        due = self._release()
        for m in self._apply(msg, "tx") + due:
            self._bus.send(m, timeout)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        msg = self._bus.recv(timeout)
        if msg is None:
            return None, True
        out = self._apply(msg, "rx")
        return (out[0] if out else None), True

    def shutdown(self) -> None:
        super().shutdown()
        self._bus.shutdown()


def _copy(msg: can.Message, data: bytes | None = None) -> can.Message:
    d = bytes(msg.data) if data is None else data
    return can.Message(timestamp=msg.timestamp, arbitration_id=msg.arbitration_id, data=d,
                       dlc=len(d), is_extended_id=msg.is_extended_id,
                       is_remote_frame=msg.is_remote_frame, is_fd=msg.is_fd,
                       channel=msg.channel)
