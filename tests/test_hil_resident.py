"""Drive-resident moves (issue 14, first part): the virtual drive runs the generated firmware.

The drive builds a downloaded header into a shared object and plans and plays its moves
with that C (``msic_hil.firmware``); the Python planner is only the reference here.  The
download goes through canopen's own SDO client (segmented, as any master would send it).
"""

from __future__ import annotations

import threading
import uuid
import zlib
from collections.abc import Iterator
from pathlib import Path

import can
import canopen
import numpy as np
import pytest
from canopen.sdo import SdoAbortedError

from msic_codegen.planner import plan_counts, play_counts
from msic_codegen.reader import read_header
from msic_hil import od as O
from msic_hil.axis import DriveConfig
from msic_hil.cia402 import MODE_RESIDENT
from msic_hil.drive import CanopenDrive
from msic_hil.drive_loop import run_drive
from msic_hil.drive_resident import ABORT_STORE, EMCY_MOVE_REFUSED, EMCY_TABLE, ResidentState
from msic_hil.firmware import Firmware
from msic_hil.residual import predict_residual, predicted_outputs
from msic_hil.testing import default_plant


@pytest.fixture(scope="module")
def planner_image(tmp_path_factory) -> tuple[bytes, Path]:
    from click.testing import CliRunner

    from msic_codegen.cli import main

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
    settle = 2000
    for _ in range(ref.size - 1 + settle):
        drive.own_cycle()
    demand = np.array([p for _, _, p in drive.axis.trace[first:first + ref.size]])
    assert np.array_equal(demand - start, ref)     # the drive followed the firmware exactly
    assert drive.resident.state is ResidentState.DONE
    assert round(drive.axis.position) == start + d and drive.axis.fault_reason.name == "NONE"
    pred = predict_residual(default_plant(), ref, 1e6, 1000.0, settle)    # offline
    # the drive's crane over the settle window, from its trace of positions
    traced = np.array([p for _, _, p in drive.axis.trace[first:]]) - start
    th, et = predicted_outputs(default_plant(), traced, 1e6, 1000.0,
                               np.arange(ref.size - 1, traced.size))
    theta, eta = np.max(np.abs(th)), np.max(np.abs(et))
    assert theta == pytest.approx(pred.theta, rel=1e-9) and eta == pytest.approx(pred.eta,
                                                                                 rel=1e-9)
    out_theta, out_eta = drive.axis.outputs()
    assert abs(out_theta) <= pred.theta * (1 + 1e-9) and abs(out_eta) <= pred.eta * (1 + 1e-9)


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


@pytest.fixture
def master() -> Iterator[tuple[canopen.RemoteNode, CanopenDrive, list]]:
    channel = f"res-{uuid.uuid4().hex[:8]}-virtual"
    drive_bus = can.Bus(interface="virtual", channel=channel)
    drive = CanopenDrive(DriveConfig(), default_plant())
    stop = threading.Event()
    thread = threading.Thread(target=run_drive, args=(drive_bus, drive, stop), daemon=True)
    net = canopen.Network(can.Bus(interface="virtual", channel=channel))
    net.connect()
    node = canopen.RemoteNode(1, str(O.eds_path()))
    node.sdo.RESPONSE_TIMEOUT = 5.0
    net.add_node(node)
    emcys: list = []
    node.emcy.add_callback(emcys.append)
    thread.start()
    try:
        assert node.nmt.wait_for_heartbeat(5) == "PRE-OPERATIONAL"
        yield node, drive, emcys
    finally:
        stop.set()
        thread.join(timeout=5)
        net.disconnect()
        drive_bus.shutdown()


def test_table_download_by_sdo_and_a_corrupted_one_refused(master, planner_image) -> None:
    node, drive, emcys = master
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
