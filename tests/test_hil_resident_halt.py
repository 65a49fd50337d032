"""Halt during a drive-resident move: the firmware's shaped stop (issue 28 item 2, in the drive).

Controlword bit 8 (halt) in mode -1 stops the playing move with the generated C's
``<p>_move_stop``: the drive follows the stopped move setpoint for setpoint as the Python
twin plays it, rests where the stop said, and its own residual figure equals the offline
prediction; the drive's quick stop (its own ramp) from the same tick leaves the load
swinging many times more.  The drive's a_max guard sees nothing to clamp.
"""

from __future__ import annotations

import zlib
from pathlib import Path

import numpy as np
import pytest

from msic_codegen.header.reader import read_header
from msic_codegen.planner.stages import plan_counts
from msic_codegen.planner.stop import play_stop, stop_counts
from msic_hil.drive.axis import DriveConfig
from msic_hil.drive.node import CanopenDrive
from msic_hil.drive.resident import CW_HALT, ResidentState
from msic_hil.protocol import od as O
from msic_hil.protocol.cia402 import MODE_RESIDENT
from msic_hil.run.testing import default_plant
from msic_hil.sim.residual import predict_residual

SETTLE = 1000
"""0x2105's default: the drive's residual window after the move, ticks."""


@pytest.fixture(scope="module")
def planner_image(planner_header: Path) -> tuple[bytes, Path]:
    return planner_header.read_bytes(), planner_header


def _started(image: bytes, d: int) -> tuple[CanopenDrive, int, int]:
    drive = CanopenDrive(DriveConfig(), default_plant())
    drive.resident.load(image, zlib.crc32(image))
    start = round(drive.axis.demand)
    drive.take_rx(O.MODES, MODE_RESIDENT)
    drive.take_rx(O.TARGET_POSITION, start + d)
    for cw in (0x06, 0x06, 0x07, 0x0F, 0x0F, 0x1F):
        drive.take_rx(O.CONTROLWORD, cw)
        drive.own_cycle()
    return drive, start, len(drive.axis.trace) - 1      # the cycle that took setpoint 0


def _ringing(trace: np.ndarray, start: int, stop_at: int) -> float:
    """max |eta| after the axis has come to rest (the drive's demand, held), m."""
    rest = int(np.flatnonzero(np.abs(np.diff(trace)) > 0)[-1]) + 1 if np.any(np.diff(trace)) \
        else stop_at
    return predict_residual(default_plant(), trace[:rest + 1], 1e6, 1000.0, SETTLE).eta


@pytest.mark.parametrize("at", [700, 2600])      # in the acceleration, in the cruise
def test_halt_stops_shaped_where_the_quick_stop_leaves_the_load_swinging(
        planner_image: tuple[bytes, Path], at: int) -> None:
    image, path = planner_image
    d = 1_200_000
    plan = plan_counts(read_header(path).stages, d)
    ref = play_stop(stop_counts(plan, at))
    drive, start, first = _started(image, d)
    for _ in range(at - 1):
        drive.own_cycle()
    drive.take_rx(O.CONTROLWORD, 0x1F | CW_HALT)
    for _ in range(ref.pos.size - at + SETTLE + 5):
        drive.own_cycle()
    demand = np.array([p for _, _, p in drive.axis.trace[first:first + ref.pos.size]])
    assert np.array_equal(demand - start, ref.pos.astype(np.int64))
    assert drive.resident.halts == 1 and drive.resident.state is ResidentState.SETTLED
    assert round(drive.axis.position) == start + int(ref.pos[-1])
    assert drive.axis.fault_reason.name == "NONE"
    pred = predict_residual(default_plant(), ref.pos.astype(np.int64), 1e6, 1000.0, SETTLE)
    assert drive.resident.eta == pytest.approx(pred.eta, rel=1e-9)
    assert drive.resident.theta == pytest.approx(pred.theta, rel=1e-9)
    # the drive's own quick stop from the same tick: its ramp, then disabled
    quick, start_q, first_q = _started(image, d)
    for _ in range(at - 1):
        quick.own_cycle()
    quick.take_rx(O.CONTROLWORD, 0x0B)                    # quick stop (bit 2 cleared)
    for _ in range(ref.pos.size + SETTLE):
        quick.own_cycle()
    ramp = np.array([p for _, _, p in quick.axis.trace[first_q:]], dtype=np.int64) - start_q
    assert quick.axis.state.name != "OPERATION_ENABLED"
    shaped, ramped = pred.eta, _ringing(ramp, start_q, at)
    assert shaped * 20 < ramped, (shaped, ramped)


def test_no_move_starts_while_halt_is_set(planner_image: tuple[bytes, Path]) -> None:
    image, _ = planner_image
    drive = CanopenDrive(DriveConfig(), default_plant())
    drive.resident.load(image, zlib.crc32(image))
    start = round(drive.axis.demand)
    drive.take_rx(O.MODES, MODE_RESIDENT)
    drive.take_rx(O.TARGET_POSITION, start + 100_000)
    for cw in (0x06, 0x07, 0x0F, 0x0F | CW_HALT, 0x1F | CW_HALT):
        drive.take_rx(O.CONTROLWORD, cw)
        drive.own_cycle()
    for _ in range(20):
        drive.own_cycle()
    assert drive.resident.state is ResidentState.IDLE
    assert all(p == start for _, _, p in drive.axis.trace)
