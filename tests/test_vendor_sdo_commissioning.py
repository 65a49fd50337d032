"""The virtual drive answers a master that commissions it by SDO alone (issue 25, item 8).

A configuration tool or a CiA 309 gateway walks a drive with SDO writes of the
controlword and reads the statusword back after each, with no SYNC and no PDO.
The drive's state machine is its own: it leaves "not ready to switch on" by itself at
boot and follows each controlword as it is written; SYNC only clocks the motion.  The
master here is canopen's unmodified SDO client (``canopen.RemoteNode``).
"""

from __future__ import annotations

import time

import canopen

from msic_hil.drive.axis import DriveConfig
from msic_hil.drive.node import CanopenDrive
from msic_hil.protocol import od as O
from msic_hil.protocol.cia402 import (
    DISABLE_VOLTAGE,
    ENABLE_OPERATION,
    MODE_CSP,
    SHUTDOWN,
    SW_REMOTE,
    SWITCH_ON,
    State,
    state_of,
)
from msic_hil.protocol.reasons import Reason
from msic_hil.run.testing import canopen_master, default_plant

HOLD_S = 0.6
"""Enabled at rest with no SYNC for this long: several times the drive's SYNC timeout
(0.1 s in ``canopen_master``'s loop), after which a moving axis would run on its own clock."""


def _state(node: canopen.RemoteNode) -> State:
    return state_of(int(node.sdo[O.STATUSWORD].raw))


def test_power_on_statusword_is_switch_on_disabled_without_any_command() -> None:
    drive = CanopenDrive(DriveConfig(), default_plant())
    with canopen_master(drive) as (_net, node, _bus):
        sw = int(node.sdo[O.STATUSWORD].raw)   # the first frame the master sends after boot
        assert state_of(sw) is State.SWITCH_ON_DISABLED, hex(sw)
        assert sw & 0x6F == 0x40 and sw & SW_REMOTE          # CiA 402 table 30, remote
        assert drive.sync_count == 0 and drive.axis.cycles == 0    # no SYNC brought it there


def test_sdo_alone_walks_power_on_to_operation_enabled_and_back_to_switch_on_disabled() -> None:
    drive = CanopenDrive(DriveConfig(), default_plant())
    with canopen_master(drive) as (_net, node, _bus):
        assert node.nmt.state == "PRE-OPERATIONAL"      # no PDO is served before operational
        node.sdo[O.MODES].raw = MODE_CSP
        assert int(node.sdo[O.MODES_DISPLAY].raw) == MODE_CSP
        seen = [_state(node)]
        for cw, want in ((SHUTDOWN, State.READY_TO_SWITCH_ON), (SWITCH_ON, State.SWITCHED_ON),
                         (ENABLE_OPERATION, State.OPERATION_ENABLED)):
            node.sdo[O.CONTROLWORD].raw = cw
            seen.append(_state(node))                  # read back at once, no polling
            assert seen[-1] is want, (hex(cw), seen)
        start = int(node.sdo[O.POSITION_ACTUAL].raw)
        # a tool that pauses with the drive enabled: at rest, it holds, with no SYNC to clock it
        time.sleep(HOLD_S)
        assert _state(node) is State.OPERATION_ENABLED
        assert int(node.sdo[O.POSITION_ACTUAL].raw) == start
        assert int(node.sdo[O.FAULT_REASON].raw) == int(Reason.NONE)
        node.sdo[O.CONTROLWORD].raw = DISABLE_VOLTAGE
        assert _state(node) is State.SWITCH_ON_DISABLED
        assert node.nmt.state == "PRE-OPERATIONAL"
    assert seen == [State.SWITCH_ON_DISABLED, State.READY_TO_SWITCH_ON, State.SWITCHED_ON,
                    State.OPERATION_ENABLED]
    # the whole walk took no SYNC and no cycle of the axis: the crane never stepped
    assert drive.sync_count == 0 and drive.axis.cycles == 0
    assert drive.stats.emcy == [] and drive.axis.fault_reason is Reason.NONE
    assert [p for _, _, p in drive.axis.trace] == []


def test_a_fault_reset_by_sdo_is_taken_once_without_sync() -> None:
    """A drive faulted by a refused enable (no mode): the reset edge by SDO alone clears it."""
    drive = CanopenDrive(DriveConfig(), default_plant())
    with canopen_master(drive) as (_net, node, _bus):
        node.sdo[O.CONTROLWORD].raw = SHUTDOWN
        node.sdo[O.CONTROLWORD].raw = SWITCH_ON
        node.sdo[O.CONTROLWORD].raw = ENABLE_OPERATION   # modes of operation still 0
        end = time.monotonic() + 5
        while _state(node) is not State.FAULT:            # the reaction ramps from rest
            assert time.monotonic() < end, _state(node)
            time.sleep(0.01)
        assert int(node.sdo[O.FAULT_REASON].raw) == int(Reason.MODE)
        node.sdo[O.CONTROLWORD].raw = 0x80                # fault reset: the rising edge
        assert _state(node) is State.SWITCH_ON_DISABLED
        node.sdo[O.CONTROLWORD].raw = 0x80                # held high: no second edge
        assert _state(node) is State.SWITCH_ON_DISABLED
        assert int(node.sdo[O.FAULT_REASON].raw) == int(Reason.NONE)
    assert drive.sync_count == 0
