"""The stop path for a drive that left NMT operational: no PDOs, so SYNC and SDO.

A drive stopped (or sent to pre-operational) by NMT mid-move reacts as its
0x6007 says: our virtual drive ramps to rest on the quick-stop ramp, clocked
by SYNC (or its own clock when SYNC stops).  The bridge keeps the SYNC
going, puts the drive in pre-operational (SDO is not served in stopped;
pre-operational moves nothing: no PDOs), and reads 0x6041 / 0x6064 until
the drive reports a stopped state and the position stays put.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import can
from canopen.sdo import SdoAbortedError, SdoCommunicationError

from . import cia402
from . import od as O
from .cia402 import State

if TYPE_CHECKING:
    from .bridge import Bridge

__all__ = ["confirm_rest_by_sdo"]

_AT_REST = (State.FAULT, State.SWITCH_ON_DISABLED, State.QUICK_STOP_ACTIVE,
            State.READY_TO_SWITCH_ON, State.SWITCHED_ON)


def confirm_rest_by_sdo(bridge: Bridge, polls_every: int = 20) -> None:
    """Keep SYNC going and read the drive by SDO until it is stopped and at rest.

    Parameters
    ----------
    bridge : Bridge
        The bridge whose drive left NMT operational.
    polls_every : int
        SYNCs between two SDO reads (bridge SYNC), or periods slept (kernel SYNC).
    """
    link = bridge.link
    end = time.monotonic() + bridge.opt.ramp_timeout_s
    last: int | None = None
    with link.reading():
        link.node.nmt.send_command(0x80)          # enter pre-operational: SDO again
        while time.monotonic() < end:
            if bridge.opt.sync == "bridge":
                for _ in range(polls_every):
                    msg = link.sync_message()
                    msg.timestamp = time.time()
                    bridge.bus.send(msg)
                    bridge.take_frame(msg, True)
            else:
                time.sleep(polls_every * bridge.wall_period)
            try:
                sw = link.read(O.STATUSWORD)
                pos = link.read(O.POSITION_ACTUAL)
            except (SdoAbortedError, SdoCommunicationError, can.CanError):
                continue
            bridge.fb.statusword, bridge.fb.position = sw, pos
            bridge.fb.nmt_state = 127             # it answers SDO: pre-operational, as told
            if cia402.state_of(sw) in _AT_REST and pos == last:
                return
            last = pos
