"""The CiA 402 drive state machine, pure: controlword in, state and statusword out.

States and bits follow CiA 402 (IEC 61800-7-201).  The drive reaches
operation enabled only by shutdown (transition 2) -> switch on (3) -> enable
operation (4), or 3 + 4 in one step from ready to switch on, both only in
cyclic synchronous position mode (8, CSP); or by enable operation from a quick
stop held at rest (16, option code 6).  Quick stop (option code 2 or 6) and the
fault reaction both decelerate on the quick-stop ramp; the drive leaves them
when the axis is at rest, for switch on disabled or fault respectively.  A
fault is left only by a rising edge of the fault-reset bit.
"""

from __future__ import annotations

from enum import Enum

__all__ = ["CW_ENABLE_OPERATION", "CW_ENABLE_VOLTAGE", "CW_FAULT_RESET", "CW_HALT", "CW_QUICK_STOP",
           "CW_SWITCH_ON", "DISABLE_OPERATION", "DISABLE_VOLTAGE", "ENABLE_OPERATION",
           "FAULT_RESET", "MODE_CSP", "MODE_RESIDENT", "MOTION_MODES", "QUICK_STOP",
           "QUICK_STOP_OPTIONS", "RAMPING", "SHUTDOWN",
           "SWITCH_ON", "SW_FOLLOWING_ERROR", "SW_FOLLOWS_COMMAND", "SW_REMOTE",
           "SW_TARGET_REACHED", "State", "command_of", "ramp_done", "state_of", "statusword",
           "transition"]

MODE_CSP = 8
MODE_RESIDENT = -1
"""Manufacturer-specific (CiA 402 allows negative modes): the drive plays a move of its own
loaded table (msic_hil.drive.resident), on its own clock."""
MOTION_MODES = (MODE_CSP, MODE_RESIDENT)
"""Modes in which operation may be enabled."""


class State(Enum):
    """The CiA 402 drive states (their values are the names the summaries print)."""

    NOT_READY_TO_SWITCH_ON = "not ready to switch on"
    SWITCH_ON_DISABLED = "switch on disabled"
    READY_TO_SWITCH_ON = "ready to switch on"
    SWITCHED_ON = "switched on"
    OPERATION_ENABLED = "operation enabled"
    QUICK_STOP_ACTIVE = "quick stop active"
    FAULT_REACTION_ACTIVE = "fault reaction active"
    FAULT = "fault"


# controlword bits
CW_SWITCH_ON = 1 << 0
CW_ENABLE_VOLTAGE = 1 << 1
CW_QUICK_STOP = 1 << 2        # active low: 0 requests a quick stop
CW_ENABLE_OPERATION = 1 << 3
CW_FAULT_RESET = 1 << 7
CW_HALT = 1 << 8

# the device-control commands (CiA 402 table 31), as controlword values
SHUTDOWN = 0x06
SWITCH_ON = 0x07
ENABLE_OPERATION = 0x0F
DISABLE_VOLTAGE = 0x00
QUICK_STOP = 0x02
DISABLE_OPERATION = 0x07
FAULT_RESET = 0x80

# statusword bits
SW_TARGET_REACHED = 1 << 10
SW_FOLLOWS_COMMAND = 1 << 12  # CSP: drive follows the command value
SW_FOLLOWING_ERROR = 1 << 13
SW_REMOTE = 1 << 9

_STATE_BITS = {
    State.NOT_READY_TO_SWITCH_ON: 0x00,
    State.SWITCH_ON_DISABLED: 0x40,
    State.READY_TO_SWITCH_ON: 0x31,
    State.SWITCHED_ON: 0x33,
    State.OPERATION_ENABLED: 0x37,
    State.QUICK_STOP_ACTIVE: 0x17,
    State.FAULT_REACTION_ACTIVE: 0x1F,
    State.FAULT: 0x08,
}
_STATE_MASKS = (  # (mask, value, state) in decode order (CiA 402 table 30)
    (0x4F, 0x00, State.NOT_READY_TO_SWITCH_ON),
    (0x4F, 0x40, State.SWITCH_ON_DISABLED),
    (0x6F, 0x21, State.READY_TO_SWITCH_ON),
    (0x6F, 0x23, State.SWITCHED_ON),
    (0x6F, 0x27, State.OPERATION_ENABLED),
    (0x6F, 0x07, State.QUICK_STOP_ACTIVE),
    (0x4F, 0x0F, State.FAULT_REACTION_ACTIVE),
    (0x4F, 0x08, State.FAULT),
)
RAMPING = (State.QUICK_STOP_ACTIVE, State.FAULT_REACTION_ACTIVE)


def statusword(state: State, target_reached: bool = False, following: bool = False,
               following_error: bool = False) -> int:
    """The statusword (0x6041) of ``state`` (CiA 402 table 30) with the mode bits.

    Parameters
    ----------
    state : State
        The drive state.
    target_reached, following, following_error : bool
        Bits 10, 12 (CSP: drive follows the command value) and 13.

    Returns
    -------
    int
        The statusword, remote bit (9) set.
    """
    sw = _STATE_BITS[state] | SW_REMOTE
    if target_reached:
        sw |= SW_TARGET_REACHED
    if following:
        sw |= SW_FOLLOWS_COMMAND
    if following_error:
        sw |= SW_FOLLOWING_ERROR
    return sw


def state_of(sw: int) -> State:
    """The state a statusword reports.

    Parameters
    ----------
    sw : int
        A statusword (0x6041).

    Returns
    -------
    State
        The state its bits 0-3, 5, 6 encode.

    Raises
    ------
    ValueError
        Bits that name no state.
    """
    for mask, value, state in _STATE_MASKS:
        if sw & mask == value:
            return state
    raise ValueError(f"statusword 0x{sw:04x} names no CiA 402 state")


def command_of(cw: int) -> str:
    """The device-control command a controlword encodes (fault reset checked by the caller).

    Parameters
    ----------
    cw : int
        A controlword (0x6040).

    Returns
    -------
    str
        ``"disable voltage"``, ``"quick stop"``, ``"shutdown"``, ``"switch on"`` (also
        disable operation) or ``"enable operation"`` (CiA 402 table 31, bits 0-3).
    """
    if not cw & CW_ENABLE_VOLTAGE:
        return "disable voltage"
    if not cw & CW_QUICK_STOP:
        return "quick stop"
    if not cw & CW_SWITCH_ON:
        return "shutdown"
    if not cw & CW_ENABLE_OPERATION:
        return "switch on"
    return "enable operation"


QUICK_STOP_OPTIONS = (2, 6)
"""0x605A values this drive supports: the quick-stop ramp (0x6085), then switch on disabled
(2) or stay in quick stop active (6).  The others (0: disable the drive, 1/5: the slow-down
ramp, 3/4/7/8: current or voltage limit) are refused: a crane must come to rest on a known
ramp."""


def transition(state: State, cw: int, prev_cw: int, mode: int = MODE_CSP,
               holding: bool = False) -> State:
    """The state after one cycle with controlword ``cw`` (``prev_cw`` for the reset edge).

    Ramps (quick stop, fault reaction) are left by :func:`ramp_done`, not here; a quick
    stop that has come to rest under option 6 (``holding``) is left by enable operation
    (transition 16) or disable voltage.

    Parameters
    ----------
    state : State
        The state before the cycle.
    cw, prev_cw : int
        This cycle's and the previous cycle's controlword.
    mode : int
        Modes of operation (0x6060); enabling needs CSP (8).
    holding : bool
        In quick stop active at rest under option 6.

    Returns
    -------
    State
        The state after the cycle's transition (at most one, or 3 + 4).
    """
    if state is State.QUICK_STOP_ACTIVE and holding:
        cmd = command_of(cw)
        if cmd == "enable operation":
            return State.OPERATION_ENABLED
        if cmd == "disable voltage":
            return State.SWITCH_ON_DISABLED
        return state
    if state is State.NOT_READY_TO_SWITCH_ON:
        return State.SWITCH_ON_DISABLED
    if state is State.FAULT:
        if cw & CW_FAULT_RESET and not prev_cw & CW_FAULT_RESET:
            return State.SWITCH_ON_DISABLED
        return state
    if state in RAMPING:
        return state
    cmd = command_of(cw)
    if state is State.SWITCH_ON_DISABLED:
        return State.READY_TO_SWITCH_ON if cmd == "shutdown" else state
    if state is State.READY_TO_SWITCH_ON:
        if cmd in ("disable voltage", "quick stop"):
            return State.SWITCH_ON_DISABLED
        if cmd == "switch on":
            return State.SWITCHED_ON
        if cmd == "enable operation":  # 3 + 4 in one step, as CiA 402 allows
            return State.OPERATION_ENABLED if mode in MOTION_MODES else State.SWITCHED_ON
        return state
    if state is State.SWITCHED_ON:
        if cmd in ("disable voltage", "quick stop"):
            return State.SWITCH_ON_DISABLED
        if cmd == "shutdown":
            return State.READY_TO_SWITCH_ON
        if cmd == "enable operation" and mode in MOTION_MODES:
            return State.OPERATION_ENABLED
        return state
    # operation enabled
    if cmd == "quick stop":
        return State.QUICK_STOP_ACTIVE
    if cmd == "disable voltage":
        return State.SWITCH_ON_DISABLED
    if cmd == "shutdown":
        return State.READY_TO_SWITCH_ON
    if cmd == "switch on":
        return State.SWITCHED_ON
    return state


def ramp_done(state: State, quick_stop_option: int = 2) -> State:
    """Where a ramp ends once the axis is at rest (option 6: quick stop active, held).

    Parameters
    ----------
    state : State
        Quick stop active or fault reaction active (others are returned as they are).
    quick_stop_option : int
        0x605A: 2 ends in switch on disabled (transition 12), 6 stays in quick stop.

    Returns
    -------
    State
        The state at rest (fault reaction: fault, transition 14).
    """
    if state is State.QUICK_STOP_ACTIVE:
        return state if quick_stop_option == 6 else State.SWITCH_ON_DISABLED
    if state is State.FAULT_REACTION_ACTIVE:
        return State.FAULT
    return state
