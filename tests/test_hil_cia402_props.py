"""Property tests of the CiA 402 state machine (msic_hil.protocol.cia402) and the axis
(msic_hil.drive.axis).

Random controlword sequences, with faults, quick stops, missing and out-of-limit
targets interleaved: every state reached is a successor the CiA 402 table of
transitions (0-16, IEC 61800-7-201) allows under the controlword given, so
operation enabled is never reached but by shutdown (2) -> switch on (3) ->
enable operation (4), the direct 3 + 4 the standard allows from ready to
switch on (both in cyclic synchronous position mode only: the drive refuses to
enable in a mode it does not have), or 16 from a held quick stop (the mode it
was enabled in); and the axis never jumps: its second
difference stays within a_max (the counts' rounding allowed while following,
exactly within the quick-stop deceleration on both ramps).

The table is written out here from the standard, not taken from the code under test.
"""

from __future__ import annotations

import numpy as np
from hypothesis import event, given, settings
from hypothesis import strategies as st

from msic_hil.drive.axis import Axis, DriveConfig
from msic_hil.protocol import cia402
from msic_hil.protocol.accel_guard import ROUNDING
from msic_hil.protocol.cia402 import State
from msic_hil.protocol.reasons import Reason
from msic_hil.sim.plant_stepper import ModalPlant

NR, SOD, RTSO, SO, OE, QSA, FRA, F = (
    State.NOT_READY_TO_SWITCH_ON, State.SWITCH_ON_DISABLED, State.READY_TO_SWITCH_ON,
    State.SWITCHED_ON, State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE,
    State.FAULT_REACTION_ACTIVE, State.FAULT)
CSP = 8


def command(cw: int) -> str:
    """CiA 402 table 31 (device control commands) by bits 0-3 of the controlword."""
    if not cw & 0b0010:
        return "disable voltage"        # xx0x
    if not cw & 0b0100:
        return "quick stop"             # x01x
    if not cw & 0b0001:
        return "shutdown"               # x110
    if not cw & 0b1000:
        return "switch on"              # 0111 (also disable operation)
    return "enable operation"           # 1111


def commanded(state: State, cw: int, prev_cw: int, mode: int, holding: bool,
              moving: bool = False) -> set[State]:
    """Where the table lets ``state`` go in one cycle under ``cw`` (staying included where
    no transition applies).  ``moving``: the drive's choice for leaving operation enabled
    mid-motion, the quick stop ramp first (11), never a stop by disabling."""
    cmd = command(cw)
    reset_edge = bool(cw & 0x80 and not prev_cw & 0x80)
    if state is NR:
        return {SOD}                                         # 1
    if state is SOD:
        return {RTSO} if cmd == "shutdown" else {SOD}        # 2
    if state is RTSO:
        return {"switch on": {SO},                           # 3
                "enable operation": {OE} if mode == CSP else {SO},   # 3 + 4
                "disable voltage": {SOD}, "quick stop": {SOD},       # 7
                "shutdown": {RTSO}}[cmd]
    if state is SO:
        return {"enable operation": {OE} if mode == CSP else {SO},   # 4
                "shutdown": {RTSO},                                  # 6
                "disable voltage": {SOD}, "quick stop": {SOD},       # 10
                "switch on": {SO}}[cmd]
    if state is OE:
        if cmd == "enable operation":
            return {OE}
        if cmd == "quick stop" or moving:
            return {QSA}                                     # 11
        return {"switch on": {SO}, "shutdown": {RTSO},       # 5, 8
                "disable voltage": {SOD}}[cmd]               # 9
    if state is QSA:
        if holding and cmd == "enable operation":
            return {OE}                                      # 16
        if holding and cmd == "disable voltage":
            return {SOD}                                     # 12
        return {QSA}
    if state is FRA:
        return {FRA}
    return {SOD} if reset_edge else {F}                      # 15


def automatic(state: State, quick_fault: bool) -> set[State]:
    """Successors no command asks for: a fault (13; a quick stop, 11, where 0x6007 = 3
    says so), the end of a ramp (12, 14)."""
    out = set()
    if state not in (F, FRA, NR):
        out.add(FRA)                                         # 13
    if state is OE and quick_fault:
        out.add(QSA)                                         # 11 by 0x6007
    if state is QSA:
        out.add(SOD)                                         # 12: ramp done (option 2)
    if state is FRA:
        out.add(F)                                           # 14
    return out


def legal_successors(state: State, cw: int, prev_cw: int, mode: int, holding: bool,
                     moving: bool, quick_fault: bool) -> set[State]:
    """The commanded step, then what the cycle's events may add (a fault, a ramp ending)."""
    reach = commanded(state, cw, prev_cw, mode, holding, moving)
    for _ in range(3):
        reach |= {t for s in reach for t in automatic(s, quick_fault)}
    return reach


# ---- the pure state machine ----------------------------------------------------------

controlwords = st.one_of(
    st.sampled_from([cia402.SHUTDOWN, cia402.SWITCH_ON, cia402.ENABLE_OPERATION,
                     cia402.DISABLE_VOLTAGE, cia402.QUICK_STOP, cia402.DISABLE_OPERATION,
                     cia402.FAULT_RESET, 0]),
    st.integers(0, 0xFFFF))


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(controlwords, st.sampled_from([CSP, CSP, CSP, 0, 1]),
                          st.booleans()), min_size=1, max_size=60),
       st.sampled_from(list(State)))
def test_every_transition_is_one_the_table_allows(steps: list[tuple[int, int, bool]],
                                                   start: State) -> None:
    state, prev = start, 0
    for cw, mode, holding in steps:
        holding = holding and state is QSA
        after = cia402.transition(state, cw, prev, mode, holding)
        assert after in commanded(state, cw, prev, mode, holding), (state, hex(cw), mode)
        if after is OE and state is not OE:
            assert command(cw) == "enable operation"
            assert (state in (SO, RTSO) and mode == CSP) or (state is QSA and holding)
        state, prev = after, cw
        if state in cia402.RAMPING:
            option = 6 if holding else 2
            state = cia402.ramp_done(state, option)
            assert state in ({QSA} if option == 6 and after is QSA else {SOD, F})


@given(st.sampled_from(list(State)))
def test_statusword_names_its_state(state: State) -> None:
    for reached in (False, True):
        assert cia402.state_of(cia402.statusword(state, reached, state is OE)) is state


# ---- the axis: state machine, motion and faults together -----------------------------

RATE, CPM, A_MAX, V_MAX = 1000.0, 1e6, 1.0, 0.1
A = A_MAX * CPM / RATE**2                   # counts per tick^2 at a_max
V_TICK = V_MAX * CPM / RATE                 # counts per tick at v_max
PLANT = ModalPlant.from_freqs([2.0])

TARGETS = ["follow"] * 6 + ["miss", "silent", "jump", "overshoot"]
FAULTS = [None] * 8 + [(Reason.HEARTBEAT, False), (Reason.NMT_STOPPED, True)]


def steps_of(cw: st.SearchStrategy[int], cycles: st.SearchStrategy[int]) -> st.SearchStrategy:
    return st.fixed_dictionaries({
        "cw": cw,
        "mode": st.sampled_from([CSP] * 7 + [0]),
        "cycles": cycles,
        "accel": st.sampled_from([-1, 0, 0, 1]),      # counts/tick^2: within a_max exactly
        "target": st.sampled_from(TARGETS),
        "fault": st.sampled_from(FAULTS),
    })


def _command_step(cw: int) -> dict:
    return {"cw": cw, "mode": CSP, "cycles": 1, "accel": 0, "target": "follow", "fault": None}


ENABLE_PATHS = [(cia402.SHUTDOWN, cia402.SWITCH_ON, cia402.ENABLE_OPERATION),
                (cia402.SHUTDOWN, cia402.ENABLE_OPERATION),                  # 3 + 4
                (0, cia402.FAULT_RESET, cia402.SHUTDOWN, cia402.SWITCH_ON,
                 cia402.ENABLE_OPERATION)]
moving = steps_of(st.sampled_from([cia402.ENABLE_OPERATION] * 8 + [
    cia402.QUICK_STOP, cia402.SHUTDOWN, cia402.DISABLE_VOLTAGE, cia402.DISABLE_OPERATION]),
    st.integers(1, 80))
phrase = st.one_of(
    steps_of(controlwords, st.integers(1, 40)).map(lambda s: [s]),
    st.tuples(st.sampled_from(ENABLE_PATHS), st.lists(moving, min_size=1, max_size=6))
    .map(lambda t: [_command_step(c) for c in t[0]] + t[1]))
sequences = st.lists(phrase, min_size=1, max_size=8).map(lambda ps: [s for p in ps for s in p])


@settings(max_examples=120, deadline=None)
@given(sequences, st.sampled_from([2, 6]),
       st.floats(0.5, 1.0))             # the drive takes 0x6085 in [a_max / 2, a_max]
def test_the_axis_never_jumps_and_enables_only_by_the_legal_path(
        steps: list[dict], option: int, decel: float) -> None:
    axis = Axis(DriveConfig(rate=RATE, counts_per_m=CPM, a_max=A_MAX, v_max=V_MAX,
                            watchdog_cycles=3), PLANT)
    axis.quick_stop_option = option
    axis.set_quick_stop_decel(decel * A_MAX * CPM)
    ramp = decel * A                                  # counts per tick^2 on both ramps
    n, prev_cw, x, v = 0, 0, 0.0, 0.0

    def cycle(cw: int, mode: int, target: float | None, fault: tuple | None) -> None:
        nonlocal n, prev_cw
        before, holding = axis.state, axis.holding
        p = [q for _, _, q in axis.trace[-2:]]
        moving = len(p) == 2 and p[1] != p[0]
        if fault is not None:
            axis.fault(*fault)
        n += 1
        axis.cycle(n, cw, mode, target)
        quick = fault is not None and fault[1]
        assert axis.state in legal_successors(before, cw, prev_cw, mode, holding, moving,
                                              quick), (before, hex(cw), axis.state)
        if axis.state is OE and before is not OE:          # never but by 4, 3 + 4 or 16
            assert command(cw) == "enable operation"
            assert (before in (SO, RTSO) and mode == CSP) or (before is QSA and holding)
        prev_cw = cw

    for s in steps:
        for i in range(s["cycles"]):
            if axis.state is not OE:                 # a master holds where the drive is
                x, v = axis.position, 0.0
                target: float | None = x
            else:
                v = float(np.clip(v + s["accel"], -V_TICK + 1, V_TICK - 1))
                x += v
                target = x
                if s["target"] == "silent" or (i == 0 and s["target"] == "miss"):
                    target = None
                elif i == 0 and s["target"] == "jump":
                    target = x + 50 * V_TICK          # beyond v_max: a V_MAX fault
                elif i == 0 and s["target"] == "overshoot":
                    target = x + 4 * A                # beyond a_max: an A_MAX fault
            cycle(s["cw"], s["mode"], target, s["fault"] if i == 0 else None)
    for _ in range(int(2 * V_TICK / ramp) + 10):     # a quick stop to rest, whatever it was
        cycle(cia402.QUICK_STOP, CSP, axis.position, None)
    assert axis.state in (SOD, QSA, F)
    states = {st_ for _, st_, _ in axis.trace}
    event(f"operation enabled: {OE.value in states}, ramps: "
          f"{sorted(st_ for st_ in states if st_ in (QSA.value, FRA.value))}, "
          f"fault: {axis.fault_reason.name}")

    trace = axis.trace
    x_all = np.array([p for _, _, p in trace])
    d1 = np.diff(x_all, prepend=x_all[0])
    d2 = np.diff(d1, prepend=0.0)
    assert np.abs(d1).max() <= V_TICK + 1                   # v_max, + 1 count of rounding
    for (_, state, _), acc in zip(trace, d2, strict=True):
        if state in (QSA.value, FRA.value):
            assert abs(acc) <= ramp * (1 + 1e-12) + 1e-9, state    # the ramps: exactly
        elif state == OE.value:
            assert abs(acc) <= A + ROUNDING                         # rounding allowed
        else:
            assert abs(acc) <= 1e-9, state                          # standing still
    assert x_all[-1] == x_all[-2]                                   # at rest
