"""A master that is not our bridge runs our drive: canopen's own RemoteNode / BaseNode402.

Everything on the master side here is the canopen library's unmodified code
(its SDO client, PDO maps saved by SDO, NMT master, EMCY consumer, the CiA 402
state machine of ``BaseNode402``, its SYNC producer); the drive is
``msic-drive``'s :class:`msic_hil.drive.node.CanopenDrive` on the other end of a
python-can virtual bus.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import canopen
import numpy as np
import pytest
from canopen.sdo import SdoAbortedError, SdoCommunicationError

from msic_hil.drive.axis import DriveConfig
from msic_hil.drive.node import CanopenDrive
from msic_hil.master.commission.table import load_table
from msic_hil.protocol import od as O
from msic_hil.run.testing import canopen_master, default_plant
from msic_hil.sim.residual import predict_residual


@dataclass
class Rig:
    net: canopen.Network
    node: canopen.BaseNode402
    drive: CanopenDrive


@pytest.fixture
def rig() -> Iterator[Rig]:
    drive = CanopenDrive(DriveConfig(), default_plant())
    with canopen_master(drive, response_timeout=2.0,
                        node_class=canopen.BaseNode402) as (net, node, _bus):
        # the library's own timeouts (0.2-0.8 s) are for a real bus; a loaded CI host with
        # three Python threads needs more: its documented knobs, not a change of its code
        node.TIMEOUT_SWITCH_STATE_FINAL = node.TIMEOUT_SWITCH_OP_MODE = 5.0
        node.TIMEOUT_SWITCH_STATE_SINGLE = node.TIMEOUT_CHECK_TPDO = 2.0
        yield Rig(net, node, drive)


def _abort(fn: object) -> int:
    with pytest.raises(SdoAbortedError) as exc:
        fn()  # type: ignore[operator]
    return exc.value.code


def test_canopen_base_node_402_configures_and_streams_the_default_table(
        rig: Rig, header: Path) -> None:
    net, node, drive = rig.net, rig.node, rig.drive
    tab = load_table(header)
    assert node.sdo[0x1000].raw == O.DEVICE_TYPE_SERVO
    assert node.sdo[0x1008].raw == "msic virtual crane drive"       # segmented upload
    # TPDO mappings and transmission types by SDO, with the library's PdoMap.save()
    node.tpdo.read()
    node.rpdo.read()
    for n, objs in ((1, (0x6041, 0x6064)), (2, (0x2000,)), (3, (0x2001,))):
        tp = node.tpdo[n]
        tp.clear()
        for index in objs:
            tp.add_variable(index)
        tp.trans_type, tp.enabled = 1, True
        tp.cob_id = 0x80 + 0x100 * n + 1
    node.tpdo[4].enabled = False
    node.tpdo.save()
    node.rpdo[1].trans_type = 1
    node.rpdo.save()
    assert [v.index for v in node.rpdo[1]] == [0x6040, 0x607A]      # the EDS default RPDO
    node.setup_402_state_machine()
    node.op_mode = "CYCLIC SYNCHRONOUS POSITION"
    assert node.sdo[0x6061].raw == 8 and node.is_op_mode_supported(
        "CYCLIC SYNCHRONOUS POSITION")
    value, index = O.interpolation_period(tab.rate)
    node.sdo[0x60C2][1].raw, node.sdo[0x60C2][2].raw = value, index
    node.nmt.state = "OPERATIONAL"
    # the library's own CiA 402 walk, with periodic RPDO and SYNC
    node.rpdo[1]["Target position"].raw = int(tab.position_counts[0])
    net.sync.start(0.001)
    node.rpdo[1].start(0.001)
    node.state = "OPERATION ENABLED"
    net.sync.stop()                    # SYNC first: no SYNC may find the drive without a target
    node.rpdo[1].stop()
    assert node.state == "OPERATION ENABLED"
    time.sleep(0.05)
    # two timer threads (RPDO, SYNC) are not in lockstep: a window may have had no RPDO
    walk_missing = drive.axis.missing_setpoints
    swing: list[float] = []
    slosh: list[float] = []
    node.tpdo[2].add_callback(lambda m: swing.append(m[0].raw))
    node.tpdo[3].add_callback(lambda m: slosh.append(m[0].raw))
    # stream in lockstep: RPDO n, then SYNC n (the drive applies the RPDO at that SYNC)
    S = 1000
    targets = np.concatenate((tab.position_counts, np.full(S, tab.position_counts[-1])))
    rp = node.rpdo[1]
    for k, x in enumerate(targets):
        rp["Controlword"].raw = 0x0F
        rp["Target position"].raw = int(x)
        rp.transmit()
        net.sync.transmit()
        if k % 50 == 49:                   # flow control: let the drive catch up
            end = time.monotonic() + 10
            while len(swing) < k - 40 and time.monotonic() < end:
                time.sleep(0.001)
    end = time.monotonic() + 20
    while (len(swing) < targets.size or len(slosh) < targets.size) and time.monotonic() < end:
        time.sleep(0.01)
    assert len(swing) == len(slosh) == targets.size
    assert node.tpdo[1]["Position actual value"].raw == tab.position_counts[-1]
    assert node.state == "OPERATION ENABLED" and drive.axis.missing_setpoints == walk_missing
    K = tab.ticks_total
    pred = predict_residual(default_plant(), tab.position_counts, tab.counts_per_m, tab.rate, S)
    theta = np.max(np.abs(swing[K + 1:K + 1 + S]))
    eta = np.max(np.abs(slosh[K + 1:K + 1 + S]))
    assert abs(theta - pred.theta) <= 1e-9 and abs(eta - pred.eta) <= 1e-9
    assert theta > 1e-9 and eta > 1e-8            # the crane really swings and sloshes


def test_sdo_writes_get_cia301_abort_codes(rig: Rig) -> None:
    sdo = rig.node.sdo
    assert _abort(lambda: setattr(sdo[0x6041], "raw", 1)) == 0x06010002      # read-only
    assert _abort(lambda: sdo.download(0x6001, 0, b"\x00")) == 0x06020000     # no object
    assert _abort(lambda: sdo.download(0x1018, 9, b"\0\0\0\0")) == 0x06090011  # no sub
    assert _abort(lambda: sdo.download(0x6040, 0, b"\x01")) == 0x06070010     # length
    assert _abort(lambda: setattr(sdo[0x6060], "raw", 3)) == 0x06090030      # mode: 0 / 8
    assert _abort(lambda: setattr(sdo[0x605A], "raw", 0)) == 0x06090032      # would coast
    assert _abort(lambda: setattr(sdo[0x6007], "raw", 2)) == 0x06090030      # would coast
    a_max = sdo[0x2010].raw
    assert _abort(lambda: setattr(sdo[0x6085], "raw", a_max + 1)) == 0x06090031
    sdo[0x6085].raw = a_max // 2                                             # gentler: fine
    assert _abort(lambda: setattr(sdo[0x1006], "raw", 2_000_000)) == 0x06090031
    assert _abort(lambda: setattr(sdo[0x1800][2], "raw", 250)) == 0x06090030  # reserved type
    # mapping: a non-mappable object, and more than 64 bits
    m = sdo[0x1A01]
    m[0].raw = 0
    m[1].raw = 0x10000020
    assert _abort(lambda: setattr(m[0], "raw", 1)) == 0x06040041
    m[1].raw, m[2].raw = 0x20000040, 0x20010040
    assert _abort(lambda: setattr(m[0], "raw", 2)) == 0x06040042
    m[1].raw = 0x20000040
    m[0].raw = 1
    assert sdo[0x2010].raw == a_max                # the drive's own limit did not move


def test_nmt_states_gate_sdo_and_pdo_and_resets_boot_again(rig: Rig) -> None:
    node, drive = rig.node, rig.drive
    node.sdo[0x1017].raw = 40
    node.nmt.state = "STOPPED"
    time.sleep(0.2)
    assert drive.nmt_state == "STOPPED"
    with pytest.raises(SdoCommunicationError):     # no SDO server in stopped
        node.sdo.upload(0x1000, 0)
    beats = []
    node.nmt.add_heartbeat_callback(lambda st: beats.append((time.monotonic(), st)))
    time.sleep(0.5)
    assert beats and all(st == 4 for _, st in beats)
    dt = np.diff([t for t, _ in beats])
    assert 0.02 < np.median(dt) < 0.08                 # 0x1017 = 40 ms
    node.nmt.state = "PRE-OPERATIONAL"
    time.sleep(0.1)
    rig.net.send_message(0x201, b"\x06\x00\x00\x00\x00\x00")      # RPDO: ignored in pre-op
    rig.net.sync.transmit()
    time.sleep(0.1)
    assert drive.axis.cw == 0
    node.sdo[0x6065].raw = 1234
    node.nmt.state = "RESET COMMUNICATION"
    assert node.nmt.wait_for_heartbeat(2) in ("INITIALISING", "PRE-OPERATIONAL")
    time.sleep(0.2)
    assert node.sdo[0x1017].raw == 100              # communication objects from the EDS
    assert node.sdo[0x6065].raw == 1234              # application objects kept
    node.nmt.state = "RESET"
    time.sleep(0.3)
    assert node.sdo[0x6065].raw == 50000             # reset node: application too


def test_a_wrong_rpdo_length_is_an_emcy_the_library_receives(rig: Rig) -> None:
    node = rig.node
    node.nmt.state = "OPERATIONAL"
    time.sleep(0.1)
    rig.net.send_message(0x201, b"\x06\x00\x00")
    err = node.emcy.wait(0x8210, timeout=2)
    assert err is not None and err.code == 0x8210
    assert node.sdo[0x2006].raw == 1                 # counted as rejected
    assert rig.drive.stats.rejected_by == {"rpdo1:length": 1}
