"""Every stop of the axis ends within the bound its own limits give (issue 24), for any rate,
position-loop bandwidth, deceleration written and velocity, and whatever a caller asks."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from msic.errors import InputError
from msic_hil.drive.axis import Axis, DriveConfig
from msic_hil.protocol import cia402
from msic_hil.protocol.cia402 import MODE_CSP, RAMPING, State
from msic_hil.protocol.reasons import Reason
from msic_hil.sim.plant_stepper import ModalPlant

PLANT = ModalPlant.from_freqs([2.0, 6.0])
TRIGGERS = ("quick stop", "shutdown while moving", "watchdog", "heartbeat", "nmt stop",
            "v_max jump")


def _enabled(cfg: DriveConfig) -> Axis:
    axis = Axis(cfg, PLANT)
    for n, cw in enumerate((0x06, 0x06, 0x07, 0x0F)):
        axis.cycle(n, cw, MODE_CSP, axis.position)
    assert axis.state is State.OPERATION_ENABLED
    return axis


def _accelerate(axis: Axis, v_tick: float) -> float:
    """At a_max to ``v_tick`` counts per cycle (within the drive's checks); the last target."""
    cfg = axis.cfg
    a = cfg.a_max * axis.period ** 2 * cfg.counts_per_m
    x, v = axis.position, 0.0
    while v < v_tick:
        v = min(v + a, v_tick)
        x += v
        axis.cycle(axis.cycles, 0x0F, MODE_CSP, round(x))
    for _ in range(3):
        x += v
        axis.cycle(axis.cycles, 0x0F, MODE_CSP, round(x))
    assert axis.state is State.OPERATION_ENABLED, axis.fault_reason
    return x


@settings(max_examples=40, deadline=None)
@given(rate=st.sampled_from([100.0, 250.0, 1000.0, 4000.0]),
       bandwidth=st.one_of(st.none(), st.floats(30.0, 2000.0)),
       watchdog=st.integers(1, 10),
       decel=st.one_of(st.sampled_from([0.0, 1.0]), st.floats(0.0, 1.0)),
       written=st.sampled_from([None, 1.0, 0.0, -5.0]),
       speed=st.floats(0.0, 1.0),
       trigger=st.sampled_from(TRIGGERS))
def test_any_stop_from_any_velocity_ends_within_the_bound_whatever_0x6085_says(
        rate: float, bandwidth: float | None, watchdog: int, decel: float,
        written: float | None, speed: float, trigger: str) -> None:
    cfg = DriveConfig(rate=rate, bandwidth=bandwidth, watchdog_cycles=watchdog)
    axis = _enabled(cfg)
    lo, hi = cfg.stop_decel_min_counts, cfg.a_max_counts
    # a value in the drive's range, or one a hostile caller forces past the SDO check
    axis.set_quick_stop_decel(lo + decel * (hi - lo) if written is None else written)
    assert lo <= axis.stop_decel <= cfg.a_max * cfg.counts_per_m
    bound = axis.stop_cycles_bound()
    worst = axis.stop_cycles_bound(lo)
    assert bound <= worst
    # the worst case is the physics of the limits (v_max and the count a cycle a target may
    # round by, over the floor), plus the loop's settling if it has one
    ramp = (cfg.v_max * cfg.counts_per_m / rate + 1) / (cfg.decel_min * cfg.counts_per_m) \
        * rate ** 2
    assert ramp < worst
    if bandwidth is None:
        assert worst <= ramp + watchdog + 4
    x = _accelerate(axis, speed * cfg.v_max_counts / rate)
    n0 = len(axis.trace)
    v = axis.velocity / rate
    if trigger in ("heartbeat", "nmt stop"):
        axis.fault(Reason.HEARTBEAT if trigger == "heartbeat" else Reason.NMT_STOPPED,
                   quick_stop=trigger == "nmt stop")
    cw = {"quick stop": cia402.QUICK_STOP, "shutdown while moving": cia402.SHUTDOWN}.get(
        trigger, cia402.ENABLE_OPERATION)
    for k in range(worst + 2):
        x += v
        target = None if trigger == "watchdog" else round(x)
        if trigger == "v_max jump" and k == 0:
            target = round(x + 10 * cfg.v_max_counts / rate)
        axis.cycle(axis.cycles, cw, MODE_CSP, target)
        if axis.state is not State.OPERATION_ENABLED and not axis.stopping:
            break
    cycles = len(axis.trace) - n0
    # (a shutdown at rest is no stop: ready to switch on at once)
    assert axis.state in (State.FAULT, State.SWITCH_ON_DISABLED, State.READY_TO_SWITCH_ON), \
        (trigger, axis.state)
    assert axis.at_rest and cycles <= bound, (cycles, bound, trigger)
    # never a jump: each ramp cycle decelerates by the deceleration in force, no more
    p = [q for _, s, q in axis.trace[n0:] if s in {r.value for r in RAMPING}]
    if bandwidth is None and len(p) >= 3:
        dv = [abs((p[i] - p[i - 1]) - (p[i - 1] - p[i - 2])) for i in range(2, len(p))]
        assert max(dv) <= axis.stop_decel / rate ** 2 * (1 + 1e-9) + 1e-9


def test_a_velocity_offset_beyond_v_max_is_a_fault_not_a_jump() -> None:
    cfg = DriveConfig(bandwidth=200.0)
    axis = _enabled(cfg)
    x = _accelerate(axis, 100.0)
    before = axis.position
    axis.cycle(axis.cycles, 0x0F, MODE_CSP, round(x + 100), velocity_offset=2.0 ** 31 - 1)
    assert axis.state is State.FAULT_REACTION_ACTIVE and axis.fault_reason is Reason.V_MAX
    assert abs(axis.position - before) <= 2 * 100 + 1          # followed the demand, no jump
    n0 = len(axis.trace)
    for _ in range(axis.stop_cycles_bound()):
        axis.cycle(axis.cycles, 0x0F, MODE_CSP, None, velocity_offset=2.0 ** 31 - 1)
        if axis.state is State.FAULT:
            break
    assert axis.state is State.FAULT and axis.at_rest
    assert len(axis.trace) - n0 <= axis.stop_cycles_bound()


def test_the_minimum_stop_deceleration_is_configuration_within_a_max() -> None:
    assert DriveConfig().stop_decel_min_counts == math.ceil(0.5e6)      # a_max / 2
    assert DriveConfig(stop_decel_min=0.3).stop_decel_min_counts == 300_000
    assert DriveConfig(stop_decel_min=1.0).stop_decel_min_counts == DriveConfig().a_max_counts
    for bad in (0.0, -1.0, 1.5, float("nan"), float("inf")):
        with pytest.raises(InputError, match="stop_decel_min"):
            DriveConfig(stop_decel_min=bad)
