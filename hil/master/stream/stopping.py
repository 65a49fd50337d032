"""The stop path: every stop watched against the time the drive's own limits give.

A quick stop or fault reaction ramps at the drive's quick stop deceleration
(0x6085, at most its a_max 0x2010; ours states its own bound on any stop's
time too, 0x2014).  The bridge reads them before anything moves
(:func:`read_stop_limits`), refuses a drive whose stop from the table's peak
velocity would take longer than it allows, and after every stop command
waits for rest as long as a stop from the velocity it saw may take
(:meth:`StopLimits.seconds`), both in the drive's cycles (its TPDO1 answers:
the time of a drive clocked by SYNC) and in wall time plus the feedback
timeout (the time of a drive that stops on its own clock, as real drives and
ours do).  A stop past both is not waited out quietly:
:class:`StopNotFinished`, then disable voltage (a real drive's power stage off
and its brake in), and the summary names the drive's state and velocity after
it.

A drive that left NMT operational mid-move (no PDOs) is confirmed at rest by
SDO in pre-operational while the bridge keeps the SYNC going
(:func:`confirm_rest_by_sdo`), against the same budget.

The signals that ask for a stop (SIGINT, SIGTERM, SIGHUP) only set an
:class:`Interrupt` (:func:`stop_signals`): the bridge stops at a clean point (both live in
:mod:`msic_hil.master.stream.stops`, free of canopen, and are importable from here).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Protocol

import can
import numpy as np
from canopen.sdo import SdoAbortedError, SdoCommunicationError

from msic_hil.master.commission.link import DriveLink
from msic_hil.master.commission.table import StreamTable
from msic_hil.master.stream.feedback import Feedback
from msic_hil.master.stream.stops import (
    StreamStopped,
)
from msic_hil.protocol import cia402
from msic_hil.protocol import od as O
from msic_hil.protocol.cia402 import State

__all__ = ["STOP_MARGIN", "STOP_MARGIN_S", "StopLimits", "StopNotFinished", "Stopper",
           "confirm_rest_by_sdo", "escalate", "read_stop_limits", "read_velocity", "stop_to_rest"]

STOP_MARGIN = 1.25
"""A stop may take this much longer than its ramp (rounding, a drive's own ramp shape)."""
STOP_MARGIN_S = 1.0
"""And this much drive time more: the position loop settling after the ramp (a 10 rad/s
loop settles a 1 m/s^2 ramp to half a count in about 1 s)."""

_AT_REST = (State.FAULT, State.SWITCH_ON_DISABLED, State.QUICK_STOP_ACTIVE,
            State.READY_TO_SWITCH_ON, State.SWITCHED_ON)


class StopNotFinished(Exception):
    """The drive was not at rest within the cycles its own limits give; ``reason`` says
    where it was."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


@dataclass(frozen=True)
class StopLimits:
    """What the drive's configuration says of its stops (read before it moves)."""

    decel: float
    """Counts/s^2 its quick stop and fault reaction ramp at."""
    source: str
    """Where ``decel`` came from (the objects read, or the table's own)."""
    rate: float
    """Drive cycles per second (0x60C2)."""
    bound_s: float | None = None
    """The drive's own bound on any stop's time (0x2014), where it states one."""

    def seconds(self, velocity: float) -> float:
        """Drive time a stop from ``velocity`` (counts/s) to rest may take.

        Parameters
        ----------
        velocity : float
            Counts/s (either sign).

        Returns
        -------
        float
            The ramp at ``decel`` times :data:`STOP_MARGIN`, plus :data:`STOP_MARGIN_S`;
            at least the drive's own bound.
        """
        ramp = STOP_MARGIN * abs(velocity) / self.decel if self.decel > 0 else float("inf")
        return max(ramp + STOP_MARGIN_S, self.bound_s or 0.0)

    def cycles(self, velocity: float) -> int:
        """:meth:`seconds` in drive cycles (SYNCs)."""
        return math.ceil(self.seconds(velocity) * self.rate)


class Stopper(Protocol):
    """What the stop path needs of the master that streams (the bridge is one): its
    drive's feedback and link, its cycle, its stop limits."""

    fb: Feedback
    link: DriveLink
    table: StreamTable
    opt: Any
    """Its options: ``node``, ``sync``, ``feedback_timeout_s``."""
    bus: can.BusABC
    n: int
    wall_period: float
    stop_limits: StopLimits
    peak_velocity: float
    figures: dict[int, int | None]

    def cycle(self, controlword: int, target: int, ff: float | None = None) -> None:
        """Send one cycle (RPDO, and SYNC where the master makes it)."""

    def hold_target(self) -> int:
        """The target that keeps the drive where it is."""

    def check_nmt(self) -> None:
        """Raise StreamStopped if the drive has left NMT operational."""

    def wait_feedback(self, cycle: int, timeout: float) -> None:
        """Until the drive's feedback of ``cycle`` is in."""

    def take_frame(self, msg: can.Message, sent: bool) -> None:
        """Count, log and decode a frame."""


def read_stop_limits(link: Any, counts: np.ndarray, rate: float) -> StopLimits:
    """The drive's stop deceleration: 0x6085, capped by its a_max 0x2010 (inside
    ``link.reading()``); where it states neither, the table's own peak acceleration.

    Parameters
    ----------
    link : DriveLink
        The drive, by SDO.
    counts : ndarray
        The table's targets.
    rate : float
        Its ticks per second.

    Returns
    -------
    StopLimits
        The deceleration (0 when 0x6085 says 0: a stop that never ends).
    """
    quick, a_max = link.read_optional(O.QUICK_STOP_DECEL), link.read_optional(O.ACCEL_LIMIT)
    bound_ms = link.read_optional(O.STOP_TIME_BOUND)
    bound = None if bound_ms is None else bound_ms / 1000.0
    known = [(float(v), f"0x{i:04X}") for v, i in ((quick, O.QUICK_STOP_DECEL),
                                                   (a_max, O.ACCEL_LIMIT)) if v is not None]
    if known:
        decel, source = min(known, key=lambda k: k[0])    # 0x6085 on a tie: what ramps
        return StopLimits(decel, source + " = " + f"{decel:.0f} counts/s^2", rate, bound)
    peak = float(np.abs(np.diff(counts, 2)).max(initial=0)) * rate * rate
    return StopLimits(max(peak, 1.0), f"the table's peak acceleration {peak:.0f} counts/s^2 "
                      "(the drive states no 0x6085)", rate, bound)


def _velocity(bridge: Stopper) -> float | None:
    return bridge.fb.velocity(bridge.table.rate)


def read_velocity(bridge: Stopper) -> float | None:
    """The drive's velocity as the drive itself reports it.

    A drive that stops on its own clock moves between SYNCs, so positions by SYNC are not
    its velocity.

    Parameters
    ----------
    bridge : Stopper
        The master whose drive is asked.

    Returns
    -------
    float or None
        Velocity actual (0x606C by SDO, counts/s), else the TPDOs' estimate (None if
        there is none).
    """
    try:
        with bridge.link.reading():
            v = bridge.link.read_optional(O.VELOCITY_ACTUAL)
    except (can.CanError, OSError):
        v = None
    if v is not None:
        bridge.figures[O.VELOCITY_ACTUAL] = v
        return float(v)
    return _velocity(bridge)


def _holding_at_rest(bridge: Stopper) -> bool:
    """Quick stop active and at rest (0x605A = 6): the ramp is over."""
    fb = bridge.fb
    if fb.state is not State.QUICK_STOP_ACTIVE or not (fb.statusword or 0) \
            & cia402.SW_TARGET_REACHED:
        return False
    last = [fb.positions.get(fb.last_cycle - i) for i in range(3)]
    return None not in last and len(set(last)) == 1


def stop_to_rest(bridge: Stopper, controlword: int, want: tuple[State, ...], what: str) -> None:
    """Cycle with ``controlword`` until the drive reports one of ``want`` (or holds at rest
    in quick stop active), within the drive cycles its limits give from the velocity seen.

    Parameters
    ----------
    bridge : Stopper
        The bridge, cycling.
    controlword : int
        Sent every cycle with the hold target (quick stop).
    want : tuple of State
        The states that end the stop.
    what : str
        Named in the failure.

    Raises
    ------
    StopNotFinished
        Not at rest within :meth:`StopLimits.cycles` of the drive's cycles.
    StreamStopped
        No feedback (a hang), or the drive left NMT operational.
    """
    limits = bridge.stop_limits
    v0 = max(abs(_velocity(bridge) or 0.0), bridge.peak_velocity)
    budget, wall = limits.cycles(v0), _wall_budget(bridge, v0)
    c0, t0 = bridge.n, time.monotonic()
    while bridge.fb.state not in want and not _holding_at_rest(bridge):
        bridge.check_nmt()
        if bridge.fb.last_cycle - c0 > budget and time.monotonic() - t0 > wall:
            v = read_velocity(bridge)
            state = bridge.fb.state.value if bridge.fb.state else "no feedback"
            raise StopNotFinished(
                f"drive {bridge.opt.node} did not reach {what} within the "
                f"{limits.seconds(v0):.3g} s its limits give ({v0:.0f} counts/s at "
                f"{limits.source}; waited {budget} cycles and {wall:.3g} s); it is {state}"
                + (f" at {v:.0f} counts/s" if v is not None else ""))
        bridge.cycle(controlword, bridge.hold_target())


def _wall_budget(bridge: Stopper, v0: float) -> float:
    """Wall seconds a stop from ``v0`` may take on the drive's own clock: its drive time
    plus the feedback timeout (the host's and the bus's share; raised for slow hosts)."""
    return bridge.stop_limits.seconds(v0) + bridge.opt.feedback_timeout_s


def escalate(bridge: Stopper, cycles: int = 10) -> str:
    """A stop that did not finish: disable voltage (the power stage off, a real drive's
    brake in) for ``cycles``, and what the drive says after it.

    Parameters
    ----------
    bridge : Stopper
        The bridge, cycling.
    cycles : int
        Cycles of disable voltage sent.

    Returns
    -------
    str
        "disable voltage sent: now <state> at <v> counts/s".
    """
    try:
        for _ in range(cycles):
            bridge.cycle(cia402.DISABLE_VOLTAGE, bridge.hold_target())
        bridge.wait_feedback(bridge.n - 1, bridge.opt.feedback_timeout_s)
    except (StreamStopped, can.CanError, OSError):
        pass
    v = read_velocity(bridge)
    state = bridge.fb.state.value if bridge.fb.state else "no feedback"
    return f"disable voltage sent: now {state}" + (f" at {v:.0f} counts/s" if v is not None
                                                    else "")


def confirm_rest_by_sdo(bridge: Stopper, polls_every: int = 20) -> None:
    """Keep SYNC going and read the drive by SDO until it is stopped and at rest.

    Parameters
    ----------
    bridge : Stopper
        The bridge whose drive left NMT operational.
    polls_every : int
        SYNCs between two SDO reads (bridge SYNC), or periods slept (kernel SYNC).

    Raises
    ------
    StopNotFinished
        Not at rest within the SYNCs (drive cycles) its limits give, after disable
        voltage by SDO.
    """
    link = bridge.link
    limits = bridge.stop_limits
    v0 = max(abs(_velocity(bridge) or 0.0), bridge.peak_velocity)
    budget = limits.cycles(v0)
    # both clocks, as stop_to_rest: the SYNCs sent (kernel SYNC: the periods slept) and wall
    # time (a drive stopping on its own clock)
    end = time.monotonic() + max(_wall_budget(bridge, v0), budget * bridge.wall_period)
    syncs = 0
    last: int | None = None
    with link.reading():
        link.node.nmt.send_command(0x80)          # enter pre-operational: SDO again
        while syncs <= budget or time.monotonic() < end:
            syncs += polls_every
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
            if last is not None:
                bridge.fb.sdo_velocity = (pos - last) * bridge.table.rate / polls_every
            if cia402.state_of(sw) in _AT_REST and pos == last:
                bridge.fb.sdo_velocity = 0.0
                return
            last = pos
        state = bridge.fb.state.value if bridge.fb.state else "no answer"
        v = bridge.fb.sdo_velocity
        where = f"it is {state}" + (f" at {v:.0f} counts/s" if v is not None else "")
        try:
            link.node.sdo[O.CONTROLWORD].raw = cia402.DISABLE_VOLTAGE
            after = "disable voltage sent by SDO"
        except (SdoAbortedError, SdoCommunicationError, can.CanError) as exc:
            after = f"disable voltage by SDO failed ({exc})"
    raise StopNotFinished(f"drive {bridge.opt.node} was not at rest within the "
                          f"{limits.seconds(v0):.3g} s its limits give ({v0:.0f} counts/s at "
                          f"{limits.source}) after leaving NMT operational; {where}; {after}")
