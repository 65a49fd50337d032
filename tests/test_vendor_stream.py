"""The bridge runs a vendor's CSP drive from its published EDS, unedited (issue 25).

The drive is ``tests/vendor_slave.py``'s slave (canopen's ``LocalNode`` serving a shelf
EDS, not msic-drive): no 0x1006, no RTR on its TPDOs (a COB-ID written with bit 30 clear
is aborted), the EDS's own quick-stop option, statusword bit 12 low for a while after
enabling with the target ignored, a following lag, manufacturer bytes in its EMCY.  A spy
on the same virtual bus records every frame, so what the bridge sent is checked on the
wire: the NMT command's node, each SDO request's object and value.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import can
import pytest
from canopen.objectdictionary import UNSIGNED32, ODVariable
from click.testing import CliRunner

from msic_hil.cli import hil as cli
from msic_hil.master.commission.options import BridgeOptions
from msic_hil.master.commission.table import StreamTable, load_table
from msic_hil.master.commission.verdict import table_peaks
from msic_hil.master.stream.bridge import Bridge
from msic_hil.master.stream.stops import Interrupt
from msic_hil.master.summary.report import Summary, summary_text
from msic_hil.protocol import od as O
from msic_hil.protocol.busopen import BusChoice
from msic_hil.run.testing import fast, move_table

sys.path.insert(0, str(Path(__file__).parent))
from vendor_slave import CSP_BIT, REFUSED, SHELF, ShelfEds, SlaveConfig, VendorSlave  # noqa: E402

NODE = 3
ROS = SHELF[0]            # ROS-Industrial CIA402VTD: CSP, no 0x1006, 0x605A = 2
TECHNOSOFT = SHELF[1]     # its EDS has manufacturer objects all over 0x2000-0x2108
RATE = 100.0              # the ROS-I EDS's own 0x60C2 default is 10 ms
STOP_S = 2.0
"""Ctrl-C to at rest and disabled (issue 25's bound)."""


@dataclass
class Spy:
    """Every frame on the bus, as a third node sees it."""

    bus: can.BusABC
    frames: list[can.Message] = field(default_factory=list)

    def drain(self) -> list[can.Message]:
        while (msg := self.bus.recv(timeout=0.0)) is not None:
            self.frames.append(msg)
        return self.frames

    def sdo_requests(self) -> list[tuple[str, int, int, int | None]]:
        """(``read`` or ``write``, index, subindex, expedited value) the master asked."""
        out = []
        for m in self.drain():
            if m.arbitration_id != 0x600 + NODE or len(m.data) != 8:
                continue
            ccs, d = m.data[0] >> 5, bytes(m.data)
            index, sub = d[1] | d[2] << 8, d[3]
            if ccs == 2:
                out.append(("read", index, sub, None))
            elif ccs == 1:
                n = 4 - ((d[0] >> 2) & 3) if d[0] & 1 else 4
                out.append(("write", index, sub, int.from_bytes(d[4:4 + n], "little")))
        return out


@dataclass
class Rig:
    slave: VendorSlave
    bus: can.BusABC
    spy: Spy
    channel: str


@contextmanager
def _rig(entry: ShelfEds, cfg: SlaveConfig | None = None) -> Iterator[Rig]:
    channel = f"vendor-{uuid.uuid4().hex[:8]}"
    slave = VendorSlave(entry.path, can.Bus(interface="virtual", channel=channel),
                        cfg or SlaveConfig(node=NODE))
    spy = Spy(can.Bus(interface="virtual", channel=channel))
    bus = can.Bus(interface="virtual", channel=channel)
    slave.boot()
    try:
        yield Rig(slave, bus, spy, channel)
    finally:
        slave.close()
        for b in (bus, spy.bus):
            b.shutdown()


def _bridge(rig: Rig, entry: ShelfEds, table: StreamTable, eds: Path | None = None,
            on_cycle: Callable[[int], None] | None = None,
            interrupt: threading.Event | None = None, **opts: object) -> Bridge:
    options = fast(BridgeOptions(node=NODE, settle_s=0.3, heartbeat_timeout_s=10.0), **opts)
    return Bridge(rig.bus, table, None, options, od=O.load_od(NODE, eds or entry.path),
                  on_cycle=on_cycle, interrupt=interrupt)


def _at_rest_and_disabled(slave: VendorSlave) -> bool:
    with slave.lock:
        return slave.state == "switch on disabled" and slave.p[0] == slave.p[1] \
            and slave.d[0] == slave.d[1]


@pytest.fixture(scope="module")
def table() -> StreamTable:
    return move_table(0.3, rate=RATE)


@pytest.fixture(scope="module")
def ros_run(table: StreamTable) -> Iterator[tuple[Summary, Rig]]:
    """One whole stream to the ROS-Industrial slave, the spy's record kept."""
    with _rig(ROS) as rig:
        s = _bridge(rig, ROS, table).run()
        rig.spy.drain()
        yield s, rig


def test_a_drive_without_0x1006_streams_to_the_end_the_sync_period_the_bridges(
        ros_run: tuple[Summary, Rig], table: StreamTable) -> None:
    """Refused before a frame was sent: `error: eds=0x1006 missing`."""
    s, rig = ros_run
    assert 0x1006 not in O.load_od(NODE, ROS.path)
    assert s.stop_reason is None and not s.refused, s.stop_reason
    assert s.final_position_counts == s.target_position_counts == table.position_counts[-1]
    assert not any(i == 0x1006 for _, i, _, _ in rig.spy.sdo_requests())
    assert _at_rest_and_disabled(rig.slave)


def test_nmt_reset_communication_is_addressed_to_the_drive_alone(
        ros_run: tuple[Summary, Rig]) -> None:
    """It went to every node on the bus (`000 82 00`)."""
    nmt = [bytes(m.data) for m in ros_run[1].spy.frames if m.arbitration_id == 0]
    assert bytes([0x82, NODE]) in nmt
    assert all(d[1] == NODE for d in nmt)


def test_tpdo_cob_ids_are_read_first_and_written_with_the_drives_rtr_bit(
        ros_run: tuple[Summary, Rig]) -> None:
    """Written with bit 30 clear without reading them: the drive aborts 0x06090030."""
    s, rig = ros_run
    req = rig.spy.sdo_requests()
    cob_writes = [(i, v) for kind, i, sub, v in req
                  if kind == "write" and 0x1800 <= i < 0x1804 and sub == 1]
    assert cob_writes and all(v is not None and v & 1 << 30 for _, v in cob_writes)
    for i, _ in cob_writes:      # each read before its first write
        first_write = next(k for k, r in enumerate(req) if r[:3] == ("write", i, 1))
        assert ("read", i, 1, None) in req[:first_write]
    assert int(rig.slave._get(0x1800, 1)) == 0x40000180 + NODE      # valid, no RTR


def test_the_interpolation_period_is_written_in_milliseconds(
        ros_run: tuple[Summary, Rig]) -> None:
    """0x60C2 went out as (1, -2) for a 100 Hz table; drives that take only (x, -3) refuse
    it."""
    rig = ros_run[1]
    writes = {(i, sub): v for kind, i, sub, v in rig.spy.sdo_requests() if kind == "write"}
    assert writes[(0x60C2, 1)] == 10 and writes[(0x60C2, 2)] == 0xFD      # 10 x 10^-3 s
    assert rig.slave.period == pytest.approx(1 / RATE)


def test_vendor_objects_at_0x2000_are_neither_read_nor_written(table: StreamTable) -> None:
    """The bridge read 0x2005, 0x2006, 0x2010 of a Technosoft drive with our meanings (its
    0x2010 is not an acceleration limit).  This slave's firmware offers CSP (0x6502 bit 7,
    as later iPOS firmware does); its EDS is the published one."""
    od = O.load_od(NODE, TECHNOSOFT.path)
    assert {0x2002, 0x2005, 0x2006, 0x2010, 0x2100} <= set(od.indices)
    with _rig(TECHNOSOFT) as rig:
        rig.slave.modes |= CSP_BIT
        rig.slave._put(0x6502, 0, TECHNOSOFT.modes | CSP_BIT)
        s = _bridge(rig, TECHNOSOFT, table).run()
        touched = sorted({i for _, i, _, _ in rig.spy.sdo_requests() if 0x2000 <= i < 0x3000})
        assert s.stop_reason is None, s.stop_reason
        assert touched == []
        assert s.final_position_counts == s.target_position_counts
        assert _at_rest_and_disabled(rig.slave)


def test_an_object_the_eds_marks_not_pdo_mappable_is_refused_before_a_frame(
        tmp_path: Path, table: StreamTable) -> None:
    """0x607A with PDOMapping=0 was mapped anyway."""
    text = ROS.path.read_bytes().decode("latin-1")
    edited, n = re.subn(r"(\[607A\][^\[]*?PDOMapping=)1", r"\g<1>0", text)
    assert n == 1
    eds = tmp_path / "not_mappable.eds"
    eds.write_bytes(edited.encode("latin-1"))
    with _rig(ROS) as rig:
        rig.spy.drain()
        s = _bridge(rig, ROS, table, eds=eds).run()
        assert s.refused and s.ticks_streamed == 0
        assert "0x607A" in s.stop_reason and "PDOMapping=0" in s.stop_reason
        sent = [m for m in rig.spy.drain() if m.arbitration_id != 0x700 + NODE]
        assert sent == []                                  # not one frame
        assert rig.slave.history == ["not ready to switch on", "switch on disabled"]


def test_a_drive_that_ignores_its_target_for_200_cycles_after_enable_is_waited_for(
        table: StreamTable) -> None:
    """Bit 12 was not waited for: streamed at once, the targets ignored, then a step the
    size of the move and a following-error fault."""
    cfg = SlaveConfig(node=NODE, bit12_cycles=200, following_window=50_000)
    with _rig(ROS, cfg) as rig:
        b = _bridge(rig, ROS, table)
        s = b.run()
        assert s.stop_reason is None and s.emcy == [], s.stop_reason
        assert b.stream_cycle0 is not None and b.stream_cycle0 >= 200
        assert s.final_position_counts == s.target_position_counts
        assert rig.slave.emcys == []


def test_a_manufacturer_emcy_byte_is_reported_raw_never_as_our_reason(
        table: StreamTable) -> None:
    """EMCY 0x8611 with manufacturer byte 05 was reported as `reason v_max`, tick -9."""
    k_fault = table.ticks_total // 2
    with _rig(ROS) as rig:
        def fault(k: int) -> None:
            if k == k_fault:
                with rig.slave.lock:
                    rig.slave.fault()

        s = _bridge(rig, ROS, table, on_cycle=fault).run()
        assert s.emcy == ["0x8611"] and s.emcy_manufacturer == ["05 00 00 00 00"]
        assert s.drive_fault_reason is None
        assert s.drive_fault_tick is not None
        assert k_fault - BridgeOptions().max_lead - 1 <= s.drive_fault_tick <= k_fault + 1
        assert "EMCY 0x8611 [05 00 00 00 00]" in (s.stop_reason or "")
        assert s.drive_state == "fault" and not s.stop_failed
        text = summary_text(s)
        assert "[05 00 00 00 00]" in text and "v_max" not in text


@pytest.mark.parametrize("option", range(9))
def test_ctrl_c_mid_move_ends_at_rest_and_disabled_within_2_s_on_every_quick_stop_option(
        table: StreamTable, option: int) -> None:
    """Option 6 (stay in quick stop active at rest): the bridge waited 3 x 30 s for a state
    that never came and never disabled the drive.  The slave's stop ramps run on its own
    clock (real time); the bridge's cycles as fast as flow control allows."""
    cfg = SlaveConfig(node=NODE, quick_stop_option=option)
    interrupt = Interrupt()
    t: dict[str, float] = {}
    with _rig(ROS, cfg) as rig:
        def ctrl_c(k: int) -> None:
            if k == table.ticks_total // 3:
                t["asked"] = time.monotonic()
                interrupt.request(2)

        s = _bridge(rig, ROS, table, on_cycle=ctrl_c, interrupt=interrupt).run()
        took = time.monotonic() - t["asked"]
        assert s.stop_reason == "interrupted (Ctrl-C)" and not s.stop_failed
        assert _at_rest_and_disabled(rig.slave), rig.slave.history
        assert took <= STOP_S, f"{took:.2f} s"
        assert ("quick stop active" in rig.slave.history) is (option != 0)
        assert rig.slave.history[-1] == "switch on disabled"


@pytest.fixture(scope="module")
def counts_header(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("vendor") / "counts.h"
    subprocess.run([sys.executable, "-m", "msic_codegen", "--rate", f"{RATE:g}", "--units",
                    "counts", "--distance", "0.2", "-o", str(path)], check=True,
                   capture_output=True, timeout=120)
    return path


def _cli(rig: Rig, monkeypatch: pytest.MonkeyPatch, *args: str) -> tuple[int, str, str]:
    """``msic-hil stream`` in this process on the rig's virtual bus (python-can's virtual
    interface lives in one process; the CLI's own for it is the in-process msic drive)."""
    monkeypatch.setattr(cli, "choose_bus", lambda *a: BusChoice("virtual", rig.channel,
                                                                 None, False))
    r = CliRunner().invoke(cli.main, ["stream", *args, "--node", str(NODE), "--eds",
                                      str(ROS.path)])
    assert r.exception is None or isinstance(r.exception, SystemExit), r.exception
    return r.exit_code, r.stdout, r.stderr


def test_cli_streams_an_int32_counts_table_to_the_vendor_drive_and_leaves_it_disabled(
        counts_header: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with _rig(ROS) as rig:
        code, out, err = _cli(rig, monkeypatch, str(counts_header), "--json", "--settle",
                              "0.3", "--sync-period", "0.002")
        assert code == 0, err
        s = json.loads(out)
        window = int(rig.slave._get(0x6065))
        assert s["stop_reason"] is None and s["frames_lost"] == 0
        assert abs(s["final_position_counts"] - s["target_position_counts"]) <= window
        assert s["target_position_counts"] != 0 and s["drive_mode"] == "csp"
        assert s["drive_state"] == "switch on disabled" and _at_rest_and_disabled(rig.slave)
        assert "Traceback" not in err


def test_an_sdo_abort_during_configuration_is_one_named_line_and_exit_2(
        counts_header: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A bare traceback naming no node, object or value."""
    cfg = SlaveConfig(node=NODE, refuse=((0x60C2, 2, 0x06090030),))
    with _rig(ROS, cfg) as rig:
        code, out, err = _cli(rig, monkeypatch, str(counts_header))
        assert code == 2 and out == "" and "Traceback" not in err
        assert err.strip().splitlines()[-1] == (
            f"error: drive {NODE} 0x60C2:02 = -3: abort 0x06090030 (Value range of "
            "parameter exceeded)")
        assert rig.slave.history == ["not ready to switch on", "switch on disabled"]


@pytest.mark.parametrize("index, name, quantity", [(0x607F, "max profile velocity", "velocity"),
                                                   (0x60C5, "max acceleration", "acceleration")])
def test_a_table_over_the_drives_0x607f_or_0x60c5_is_refused_by_stream_before_any_rpdo(
        counts_header: Path, monkeypatch: pytest.MonkeyPatch, index: int, name: str,
        quantity: str) -> None:
    """The drive's own limits (0x607F, 0x60C5) were never read: the table was streamed into
    them.  The firmware serves the object, its EDS does not list it (the slave's
    dictionary, not the file)."""
    peaks = table_peaks(load_table(counts_header))
    table_value = peaks.velocity if index == 0x607F else peaks.accel
    small = int(table_value * 0.8)
    with _rig(ROS) as rig:
        var = ODVariable(name, index)
        var.data_type, var.access_type, var.default = UNSIGNED32, "rw", small
        rig.slave.od.add_object(var)
        rig.spy.drain()
        code, out, err = _cli(rig, monkeypatch, str(counts_header), "--settle", "0.3")
        assert code == 2 and out == "" and "Traceback" not in err
        line = err.strip().splitlines()[-1]
        assert line.startswith(f"error: table={counts_header}: the table's peak {quantity} "
                               f"{table_value:.0f} ")
        assert f"exceeds drive {NODE}'s limit {small} " in line and f"0x{index:04X}" in line
        assert line.endswith("(nothing moved)")
        rpdo = {0x200 + NODE, 0x300 + NODE, 0x400 + NODE, 0x500 + NODE}
        assert not [m for m in rig.spy.drain() if m.arbitration_id in rpdo]
        assert ("read", index, 0, None) in rig.spy.sdo_requests()
        assert rig.slave.history == ["not ready to switch on", "switch on disabled"]


def test_stream_to_a_drive_with_neither_csp_nor_ip_is_refused_naming_0x6502(
        counts_header: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The Faulhaber MCDC's EDS, unedited (0x6502 = 0x25: pp, pv, hm)."""
    entry = REFUSED[0]
    with _rig(entry) as rig:
        rig.spy.drain()
        monkeypatch.setattr(cli, "choose_bus", lambda *a: BusChoice("virtual", rig.channel,
                                                                     None, False))
        r = CliRunner().invoke(cli.main, ["stream", str(counts_header), "--node", str(NODE),
                                          "--eds", str(entry.path)])
        assert r.exception is None or isinstance(r.exception, SystemExit), r.exception
        assert r.exit_code == 2 and r.stdout == "" and "Traceback" not in r.stderr
        line = r.stderr.strip().splitlines()[-1]
        assert line.startswith("error: 0x6502=0x00000025 "), line
        assert "csp" in line and "ip" in line
        rpdo = {0x200 + NODE, 0x300 + NODE, 0x400 + NODE, 0x500 + NODE}
        assert not [m for m in rig.spy.drain() if m.arbitration_id in rpdo]
        assert rig.slave.history == ["not ready to switch on", "switch on disabled"]
