"""Drive-resident moves (issue 14, first part): the virtual drive runs the generated firmware.

The drive builds a downloaded header into a shared object and plans and plays its moves
with that C (``msic_hil.drive.firmware``); the Python planner is only the reference here.  The
download goes through canopen's own SDO client (segmented, as any master would send it).
"""

from __future__ import annotations

import threading
import zlib
from pathlib import Path

import numpy as np
import pytest
from canopen.sdo import SdoAbortedError

from msic_codegen.header.reader import read_header
from msic_codegen.planner.stages import plan_counts, play_counts
from msic_hil.drive.axis import DriveConfig
from msic_hil.drive.firmware import Firmware
from msic_hil.drive.node import CanopenDrive
from msic_hil.drive.resident import (
    ABORT_STATE,
    ABORT_STORE,
    EMCY_MOVE_REFUSED,
    EMCY_TABLE,
    ResidentState,
)
from msic_hil.protocol import od as O
from msic_hil.protocol.cia402 import MODE_RESIDENT
from msic_hil.run.testing import canopen_master, default_plant
from msic_hil.sim.residual import predict_residual, predicted_outputs


@pytest.fixture(scope="module")
def planner_image(tmp_path_factory) -> tuple[bytes, Path]:
    from click.testing import CliRunner

    from msic_codegen.cli.main import main

    out = tmp_path_factory.mktemp("fw") / "p.h"
    r = CliRunner().invoke(main, ["--rate", "1000", "--units", "counts", "--distance-range",
                                  "0.005,1.5", "-o", str(out)])
    assert r.exit_code == 0, r.output
    return out.read_bytes(), out


def test_firmware_setpoints_are_the_python_reference(planner_image) -> None:
    image, path = planner_image
    st = read_header(path).stages
    fw = Firmware(image)
    try:
        assert fw.crc_ok and (fw.dist_min, fw.dist_max) == (st.dist_min, st.dist_max)
        rng = np.random.default_rng(14)
        ds = [st.dist_min, -st.dist_max, *(int(x) for x in rng.integers(
            st.dist_min, st.dist_max + 1, 100) * rng.choice([-1, 1], 100))]
        for d in ds:
            ref = play_counts(plan_counts(st, d)).pos.astype(np.int64)
            assert np.array_equal(fw.play(d), ref), d
        assert fw.plan(0) == 1 and fw.plan(st.dist_max + 1) == 1
    finally:
        fw.close()


def walk(drive: CanopenDrive, target: int) -> None:
    drive.take_rx(O.MODES, MODE_RESIDENT)
    drive.take_rx(O.TARGET_POSITION, target)
    for cw in (0x06, 0x06, 0x07, 0x0F, 0x0F, 0x1F):
        drive.take_rx(O.CONTROLWORD, cw)
        drive.own_cycle()


def test_resident_move_ends_on_target_with_the_predicted_residual(planner_image) -> None:
    image, path = planner_image
    drive = CanopenDrive(DriveConfig(), default_plant())
    drive.resident.load(image, zlib.crc32(image))
    d = 777_777
    start = round(drive.axis.demand)
    walk(drive, start + d)
    first = len(drive.axis.trace) - 1              # the cycle that took setpoint 0
    ref = play_counts(plan_counts(read_header(path).stages, d)).pos.astype(np.int64)
    settle = 1000                                  # 0x2105's default
    for k in range(ref.size + settle):
        drive.own_cycle()
        if k == 100:                               # no new firmware under a playing move
            with pytest.raises(SdoAbortedError) as exc:
                drive.resident.load(image, zlib.crc32(image))
            assert exc.value.code == ABORT_STATE
    demand = np.array([p for _, _, p in drive.axis.trace[first:first + ref.size]])
    assert np.array_equal(demand - start, ref)     # the drive followed the firmware exactly
    assert round(drive.axis.position) == start + d and drive.axis.fault_reason.name == "NONE"
    # the drive's own residual figure over its settle window equals the offline prediction
    assert drive.resident.state is ResidentState.SETTLED
    pred = predict_residual(default_plant(), ref, 1e6, 1000.0, settle)
    assert drive.resident.theta == pytest.approx(pred.theta, rel=1e-9)
    assert drive.resident.eta == pytest.approx(pred.eta, rel=1e-9)


@pytest.mark.parametrize("loaded,distance", [(False, 100_000), (True, 1), (True, 2_000_000)])
def test_refused_moves_send_emcy_and_do_not_move(planner_image, loaded: bool,
                                                 distance: int) -> None:
    image, _ = planner_image
    drive = CanopenDrive(DriveConfig(), default_plant())
    if loaded:
        drive.resident.load(image, zlib.crc32(image))
    start = round(drive.axis.demand)
    walk(drive, start + distance)
    for _ in range(50):
        drive.own_cycle()
    assert drive.resident.state is ResidentState.REFUSED
    assert drive.emcy.history[0] == EMCY_MOVE_REFUSED          # 0x1003, as sent on a bus
    assert all(p == start for _, _, p in drive.axis.trace)


def test_table_download_by_sdo_and_a_corrupted_one_refused(drive_master, planner_image) -> None:
    node, drive, emcys = drive_master
    image, _ = planner_image
    assert node.sdo[O.TABLE_LOADED].raw == 0
    node.sdo[O.TABLE_IMAGE_CRC].raw = zlib.crc32(image)
    node.sdo[O.TABLE_IMAGE].raw = image                     # segmented download, 21 KB
    assert node.sdo[O.TABLE_LOADED].raw == 1
    crc = node.sdo[O.TABLE_CRC].raw
    assert crc == read_header(planner_image[1]).crc32()
    bad = bytearray(image)
    bad[len(bad) // 2] ^= 0x01                               # one flipped bit
    with pytest.raises(SdoAbortedError) as exc:
        node.sdo[O.TABLE_IMAGE].raw = bytes(bad)
    assert exc.value.code == ABORT_STORE
    assert node.sdo[O.TABLE_LOADED].raw == 1 and node.sdo[O.TABLE_CRC].raw == crc  # kept
    for _ in range(50):
        if any(e.code == EMCY_TABLE for e in emcys):
            break
        threading.Event().wait(0.02)
    assert any(e.code == EMCY_TABLE for e in emcys)
    # a CRC that matches a corrupted image: the table's own CRC catches the edit
    node.sdo[O.TABLE_IMAGE_CRC].raw = zlib.crc32(bytes(bad))
    with pytest.raises(SdoAbortedError):
        node.sdo[O.TABLE_IMAGE].raw = bytes(bad)
    assert node.sdo[O.TABLE_CRC].raw == crc


def test_resident_move_over_canopen_is_exact_under_sync_and_tpdo_faults(planner_image) -> None:
    """SYNC (monitoring only) dropped a third of the time, TPDO1 10 % dropped and 10 % delayed:
    the move, on the drive's own tick, still ends on target with the offline residual."""
    import time

    from msic_hil.protocol.faultbus import Fault

    image, path = planner_image
    faults = ([Fault("drop", 0x80, k, direction="rx") for k in range(1, 3000, 3)]
              + [Fault("drop", 0x181, k) for k in range(0, 3000, 10)]
              + [Fault("delay", 0x181, k, lag=4) for k in range(5, 3000, 10)])
    drive = CanopenDrive(DriveConfig(), default_plant())
    seen: list[int] = []
    with canopen_master(drive, faults) as (net, node, drive_bus):
        node.sdo[O.TABLE_IMAGE_CRC].raw = zlib.crc32(image)
        node.sdo[O.TABLE_IMAGE].raw = image
        node.tpdo.read()
        node.tpdo[1].add_callback(lambda m: seen.append(int(m[1].raw)))
        node.sdo[0x6060].raw = MODE_RESIDENT
        node.nmt.state = "OPERATIONAL"
        net.sync.start(0.004)                       # 250 Hz, for monitoring only
        for cw in (0x06, 0x07, 0x0F):
            node.sdo[0x6040].raw = cw
            time.sleep(0.05)
        start = int(node.sdo[0x6064].raw)
        d = -654_321
        node.sdo[0x607A].raw = start + d
        node.sdo[0x6040].raw = 0x1F
        deadline = time.monotonic() + 60
        while node.sdo[O.RESIDENT_STATE].raw not in (ResidentState.DONE, ResidentState.SETTLED):
            assert time.monotonic() < deadline and drive.axis.fault_reason.name == "NONE"
            time.sleep(0.1)
        time.sleep(0.2)
        assert int(node.sdo[0x6064].raw) == start + d
        assert any(f[0] == "drop" and f[1] == 0x80 for f in drive_bus.log.events)
        assert start + d in seen                    # the monitoring saw the end, despite loss
    ref = play_counts(plan_counts(read_header(path).stages, d)).pos.astype(np.int64)
    trace = np.array([p for _, _, p in drive.axis.trace]) - start
    k0 = int(np.flatnonzero(trace)[0]) - int(np.flatnonzero(ref)[0])   # setpoint 0's cycle
    assert np.array_equal(trace[k0:k0 + ref.size], ref)   # every tick the firmware's
    # the drive's crane now equals the offline model driven by the same ticks
    th, et = predicted_outputs(default_plant(), trace[k0:], 1e6, 1000.0,
                               np.array([trace.size - k0 - 1]))
    theta, eta = drive.axis.outputs()
    # to rounding on the scale of the move (peaks ~1e-2 rad, ~1e-3 m): the residual a table
    # from six modes leaves is ~5e-8 rad, so a bound relative to it alone would be 1e-9 of a
    # figure that is itself rounding-sized next to the move (1.35e-15 rad seen)
    assert theta == pytest.approx(float(th[-1]), rel=1e-9, abs=1e-12)
    assert eta == pytest.approx(float(et[-1]), rel=1e-9, abs=1e-12)


def test_bridge_resident_mode_under_faults_ends_exact_where_csp_does_not(planner_image) -> None:
    """Our bridge (``msic-hil stream --mode resident``) against the same faults as a CSP
    stream: RPDO1 and SYNC delayed, 10 % of the monitoring TPDOs dropped, host stalls."""
    import time

    from msic_hil.master.commission.options import BridgeOptions
    from msic_hil.master.commission.table import load_table
    from msic_hil.protocol.faultbus import Fault
    from msic_hil.run.testing import run_embedded

    image, path = planner_image

    def faults() -> tuple[list[Fault], list[Fault]]:
        down = [Fault("delay", c, k, lag=3) for c in (0x201, 0x80) for k in range(25, 8000, 50)]
        up = [Fault("drop", c, k) for c in (0x181, 0x281, 0x381) for k in range(3, 8000, 10)]
        return down, up

    def stall(k: int) -> None:
        if k == 1500:
            time.sleep(0.04)                         # 40 periods of the host away

    opts = BridgeOptions(settle_s=0.5)
    down, up = faults()
    res = run_embedded(load_table(path), downlink=down, uplink=up, on_cycle=stall,
                       options=opts, image=image).summary
    assert res.stop_reason is None and res.final_position_error_counts == 0
    assert res.drive_mode == "resident"
    assert res.residual_theta == pytest.approx(res.predicted_residual_theta, rel=1e-9)
    assert res.residual_eta == pytest.approx(res.predicted_residual_eta, rel=1e-9)
    assert res.frames_lost > 0                       # the faults were there
    down, up = faults()
    csp = run_embedded(load_table(path), downlink=down, uplink=up, on_cycle=stall,
                       options=opts).summary
    assert csp.stop_reason is not None or csp.final_position_error_counts != 0 or \
        csp.residual_theta is None


def test_cli_resident_stream_of_a_given_distance_reports_that_move(planner_image) -> None:
    """``--mode resident --distance D``: the stream's figures are the move of D counts the
    drive plans (the table's own move replaced the resident one when --drive-mode was
    not given: 5081 ticks announced for a 3331-tick move)."""
    import json

    from click.testing import CliRunner

    from msic_hil.cli.hil import main

    _, path = planner_image
    r = CliRunner().invoke(main, ["stream", str(path), "--mode", "resident", "--distance",
                                  "800000", "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    assert s["target_position_counts"] == s["final_position_counts"] == 800000
    assert s["drive_mode"] == "resident"
    ticks = plan_counts(read_header(path).stages, 800000).ticks
    assert s["ticks_total"] == ticks, (s["ticks_total"], ticks)
    assert f"streaming {ticks + 1} ticks" in r.stderr
