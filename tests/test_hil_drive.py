"""CiA 402 state machine, the ZOH crane stepper and the drive's axis, without a bus."""

from __future__ import annotations

import numpy as np
import pytest

from msic.errors import BusError, InputError
from msic.plant.model.simulate import modal_response
from msic_hil.drive.axis import Axis, DriveConfig
from msic_hil.protocol import cia402
from msic_hil.protocol.cia402 import State
from msic_hil.protocol.reasons import Reason
from msic_hil.run.testing import default_plant
from msic_hil.sim.plant_stepper import ModalPlant, PlantStepper
from msic_hil.sim.residual import axis_profile, predicted_outputs


def test_state_machine_enable_sequence_and_statusword_round_trip() -> None:
    s = cia402.transition(State.NOT_READY_TO_SWITCH_ON, 0, 0)
    assert s is State.SWITCH_ON_DISABLED
    for cw, want in ((cia402.SWITCH_ON, State.SWITCH_ON_DISABLED),   # needs shutdown first
                     (cia402.SHUTDOWN, State.READY_TO_SWITCH_ON),
                     (cia402.SWITCH_ON, State.SWITCHED_ON),
                     (cia402.ENABLE_OPERATION, State.OPERATION_ENABLED),
                     (cia402.QUICK_STOP, State.QUICK_STOP_ACTIVE)):
        s = cia402.transition(s, cw, 0)
        assert s is want
    assert cia402.ramp_done(s) is State.SWITCH_ON_DISABLED
    assert cia402.ramp_done(State.FAULT_REACTION_ACTIVE) is State.FAULT
    for st in State:
        assert cia402.state_of(cia402.statusword(st, True, True)) is st


def test_fault_needs_a_reset_edge_and_mode_csp() -> None:
    assert cia402.transition(State.FAULT, cia402.ENABLE_OPERATION, 0) is State.FAULT
    assert cia402.transition(State.FAULT, cia402.FAULT_RESET, cia402.FAULT_RESET) is State.FAULT
    assert cia402.transition(State.FAULT, cia402.FAULT_RESET, 0) is State.SWITCH_ON_DISABLED
    assert cia402.transition(State.SWITCHED_ON, cia402.ENABLE_OPERATION, 0, mode=1) \
        is State.SWITCHED_ON


def test_zoh_stepper_equals_the_closed_form() -> None:
    plant = default_plant()
    damped = ModalPlant(plant.freqs, np.full_like(plant.freqs, 0.02), plant.p,
                        plant.c_theta, plant.c_eta, plant.d_theta, plant.d_eta)
    rng = np.random.default_rng(3)
    rate = 1000.0
    counts = np.concatenate(([0, 0], np.cumsum(np.cumsum(rng.integers(-3, 4, 3000)))))
    for pl in (plant, damped):
        st = PlantStepper(pl, 1 / rate)
        prof = axis_profile(counts, 1e6, rate)
        th = []
        for a in prof.a:
            st.step(a)
            th.append(st.outputs()[0])
        ticks = np.arange(counts.size)
        ref_th, _ = predicted_outputs(pl, counts, 1e6, rate, ticks)
        q, _ = modal_response(prof, pl.freqs, pl.zetas, pl.p, ticks / rate)
        np.testing.assert_allclose(st.q, q[:, -1], rtol=0, atol=1e-12 * np.abs(q).max())
        np.testing.assert_allclose(th, ref_th, rtol=0, atol=1e-12)


class Master:
    """Drives an Axis cycle by cycle, as the CANopen layer applies each SYNC's RPDO."""

    def __init__(self, axis: Axis) -> None:
        self.node, self.n = axis, 0
        self.feedback: list[dict[str, float]] = []
        self._cw = 0

    def cycle(self, cw: int, target: int | None, send_setpoint: bool = True) -> None:
        if send_setpoint:
            self._cw = cw
        self.n += 1
        self.node.cycle(self.n, self._cw, 8, target if send_setpoint else None)
        self.feedback.append({"StatusWord": self.node.statusword(),
                              "PositionActual": round(self.node.position)})

    @property
    def state(self) -> State:
        return cia402.state_of(int(self.feedback[-1]["StatusWord"]))

    def enable(self) -> None:
        for cw in (0, cia402.SHUTDOWN, cia402.SWITCH_ON, cia402.ENABLE_OPERATION):
            self.cycle(cw, 0)
        assert self.state is State.OPERATION_ENABLED


def _accelerating(node: Axis, ticks: int) -> tuple[Master, int]:
    """Enable, then speed up by one count per tick per tick (1 m/s^2 at 1 kHz)."""
    m = Master(node)
    m.enable()
    x = 0
    for k in range(ticks):
        x += k
        m.cycle(cia402.ENABLE_OPERATION, x)
    return m, x


def _node(**kw: object) -> Axis:
    return Axis(DriveConfig(**kw), default_plant())  # type: ignore[arg-type]


def _ramp_checks(node: Axis, a_max: float) -> None:
    x = np.array([p for _, _, p in node.trace])
    d2 = np.abs(np.diff(x, 2)) / 1e6 * 1e6          # counts per tick^2 -> m/s^2 at 1 kHz
    assert d2.max() <= a_max + 2e-6                   # never jumps
    assert x[-1] == x[-2]                             # at rest


def test_ideal_following_and_a_target_step_beyond_v_max_quick_stops() -> None:
    node = _node()
    m = Master(node)
    m.enable()
    x = 0
    for k in range(200):                               # 0.3 m/s: 300 counts per tick
        x += k
        m.cycle(cia402.ENABLE_OPERATION, x)
        assert m.feedback[-1]["PositionActual"] == x
    m.cycle(cia402.ENABLE_OPERATION, x + 5000)       # 5 m/s step
    for _ in range(600):
        m.cycle(cia402.ENABLE_OPERATION, x + 5000)
    assert node.state is State.FAULT and node.fault_reason is Reason.V_MAX
    assert node.fault_cycle == 4 + 200 + 1   # the 205th SYNC (the drive counts from 1)
    _ramp_checks(node, 1.0)
    # in fault: enabling is refused until a reset edge
    for cw in (cia402.SHUTDOWN, cia402.SWITCH_ON, cia402.ENABLE_OPERATION):
        m.cycle(cw, 0)
    assert m.state is State.FAULT
    m.cycle(cia402.FAULT_RESET, 0)
    assert m.state is State.SWITCH_ON_DISABLED and node.fault_reason is Reason.NONE


def test_watchdog_counts_cycles_without_setpoint() -> None:
    node = _node(watchdog_cycles=3)
    m, x = _accelerating(node, 100)
    m.cycle(0, None, send_setpoint=False)
    m.cycle(0, None, send_setpoint=False)
    assert node.state is State.OPERATION_ENABLED          # 2 missing: still following
    m.cycle(0, None, send_setpoint=False)
    assert node.state is State.FAULT_REACTION_ACTIVE and node.fault_reason is Reason.WATCHDOG
    for _ in range(300):
        m.cycle(0, None, send_setpoint=False)
    assert node.state is State.FAULT
    _ramp_checks(node, 1.0)


def test_bad_config_is_an_input_or_bus_error() -> None:

    with pytest.raises(InputError, match="a_max"):
        DriveConfig(a_max=-1)
    with pytest.raises(BusError, match="node"):
        DriveConfig(node=0)
    with pytest.raises(InputError, match="watchdog_cycles"):
        DriveConfig(watchdog_cycles=0)


def test_quick_stop_option_6_holds_and_reenables_at_rest() -> None:
    node = _node()
    node.quick_stop_option = 6
    m, x = _accelerating(node, 150)
    m.cycle(cia402.QUICK_STOP, x)
    assert node.state is State.QUICK_STOP_ACTIVE
    m.cycle(cia402.ENABLE_OPERATION, x)                 # not while ramping (transition 16)
    assert node.state is State.QUICK_STOP_ACTIVE
    for _ in range(400):
        m.cycle(cia402.QUICK_STOP, x)
    assert node.state is State.QUICK_STOP_ACTIVE        # held at rest, not disabled
    _ramp_checks(node, 1.0)
    here = round(node.position)
    m.cycle(cia402.ENABLE_OPERATION, here)
    assert node.state is State.OPERATION_ENABLED and node.fault_reason is Reason.NONE


def test_a_communication_fault_ramps_to_rest_or_quick_stops() -> None:
    for quick, final in ((False, State.FAULT), (True, State.SWITCH_ON_DISABLED)):
        node = _node()
        m, x = _accelerating(node, 150)
        node.fault(Reason.HEARTBEAT, quick_stop=quick)
        for _ in range(500):
            m.cycle(cia402.ENABLE_OPERATION, x)         # the master still asks: ignored
        assert node.state is final and node.fault_reason is Reason.HEARTBEAT
        _ramp_checks(node, 1.0)


def _trapezoid_counts(rate: float, a: float, v: float = 0.4, cruise_s: float = 0.1,
                      cpm: float = 1e6) -> np.ndarray:
    """Exact samples of a rest-to-rest trapezoid at acceleration a, rounded to counts."""
    ta = v / a
    t = np.arange(int(np.ceil((2 * ta + cruise_s) * rate)) + 50) / rate
    t1, t2, t3 = ta, ta + cruise_s, 2 * ta + cruise_s
    x = np.where(t < t1, 0.5 * a * t * t,
                 np.where(t < t2, 0.5 * a * t1 * t1 + v * (t - t1),
                          0.5 * a * t1 * t1 + v * cruise_s + v * (np.minimum(t, t3) - t2)
                          - 0.5 * a * (np.minimum(t, t3) - t2) ** 2))
    return np.rint(x * cpm)


@pytest.mark.parametrize("rate", [100.0, 250.0, 1000.0, 4000.0, 10000.0])
def test_the_acceleration_limit_holds_to_the_counts_rounding_at_every_rate(rate: float) -> None:
    """1 % over a_max faults (it did not: 2 counts of slack per tick let 3 a_max through at
    1 kHz, 200 a_max at 10 kHz); legal tables at exactly a_max never do."""
    from msic_hil.run.testing import move_table

    def play(counts: np.ndarray) -> Axis:
        node = _node(rate=rate, v_max=0.41)
        m = Master(node)
        m.enable()
        for x in counts:
            m.cycle(cia402.ENABLE_OPERATION, int(x))
        return node

    for legal in (_trapezoid_counts(rate, 1.0), move_table(0.3, rate=rate).position_counts,
                  _trapezoid_counts(rate, 1.0, cruise_s=0.0), _trapezoid_counts(rate, 0.5)):
        node = play(legal)
        assert node.state is State.OPERATION_ENABLED and node.fault_reason is Reason.NONE
    for over in (1.01, 1.5, 3.0):
        node = play(_trapezoid_counts(rate, over))
        assert node.fault_reason is Reason.A_MAX, over
        _ramp_checks_at(node, rate)


def _ramp_checks_at(node: Axis, rate: float) -> None:
    x = np.array([p for _, _, p in node.trace])
    a = np.abs(np.diff(x, 2)) * rate * rate / 1e6          # m/s^2
    assert x[-1] == x[-2]
    assert a[-50:].max() <= 1.0 + 1e-9                     # the ramp itself within a_max
