"""``msic-hil probe`` against the shelf's vendor-like slaves and our own virtual drive.

Each shelf EDS is used unedited (``tests/eds/``); the slave is ``tests/vendor_slave.py``'s
canopen ``LocalNode``.  The CLI's bus is pointed at the slave's virtual channel by
replacing ``choose_bus`` (the ``virtual`` interface would start our own drive instead);
everything from opening the bus on is the command's own code.
"""

from __future__ import annotations

import json
import sys
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import can
import pytest
from canopen.objectdictionary import UNSIGNED32, ODVariable
from canopen.sdo import SdoAbortedError
from click.testing import CliRunner

from msic.errors import BusError, InputError, TableError
from msic_hil.cli.hil import main as hil_main
from msic_hil.cli.probe import probe_cmd
from msic_hil.master.commission.facts import Units
from msic_hil.master.commission.table import load_table, table_from_ticks
from msic_hil.master.commission.verdict import check_table_against_drive, judge_table, table_peaks
from msic_hil.protocol import busopen
from msic_hil.protocol.busopen import BusChoice
from msic_hil.protocol.od import load_od
from msic_hil.protocol.sdo_abort import SdoFailure, named_sdo
from msic_hil.run.probe import probe_drive, probe_network
from msic_hil.run.testing import move_table, write_default_header

sys.path.insert(0, str(Path(__file__).parent))
from vendor_slave import REFUSED, SHELF, ShelfEds, SlaveConfig, VendorSlave  # noqa: E402

NODE = 3
LIMITS = {"software_position_min": (0x607D, 1), "software_position_max": (0x607D, 2),
          "max_profile_velocity": (0x607F, 0), "max_motor_speed": (0x6080, 0),
          "max_acceleration": (0x60C5, 0), "max_deceleration": (0x60C6, 0),
          "following_error_window": (0x6065, 0), "quick_stop_deceleration": (0x6085, 0),
          "quick_stop_option": (0x605A, 0), "fault_reaction_option": (0x605E, 0),
          "abort_connection_option": (0x6007, 0)}


@contextmanager
def _slave(entry: ShelfEds, monkeypatch: pytest.MonkeyPatch,
           cfg: SlaveConfig | None = None) -> Iterator[VendorSlave]:
    channel = f"probe-{uuid.uuid4().hex[:8]}-virtual"
    slave = VendorSlave(entry.path, can.Bus(interface="virtual", channel=channel),
                        cfg or SlaveConfig(node=NODE))
    slave.boot()
    monkeypatch.setattr(busopen, "choose_bus",
                        lambda *a: BusChoice("virtual", channel, None, False))
    try:
        yield slave
    finally:
        slave.close()


def _served(slave: VendorSlave, index: int, sub: int) -> int | None:
    try:
        return int(slave._get(index, sub))
    except (KeyError, SdoAbortedError):
        return None


def _probe(*args: str) -> tuple[int, str, str]:
    r = CliRunner().invoke(probe_cmd, [*args, "--response-timeout", "5"])
    assert r.exception is None or isinstance(r.exception, SystemExit), r.exception
    assert "Traceback" not in r.stdout + r.stderr
    return r.exit_code, r.stdout, r.stderr


@pytest.fixture(scope="module")
def header(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_default_header(tmp_path_factory.mktemp("probe") / "drive_table.h")


def _add(slave: VendorSlave, index: int, name: str, value: int) -> None:
    """A firmware object the EDS does not list (the slave's dictionary, not the file)."""
    var = ODVariable(name, index)
    var.data_type, var.access_type, var.default = UNSIGNED32, "rw", value
    slave.od.add_object(var)


@pytest.mark.parametrize("entry", SHELF, ids=lambda e: e.vendor.split()[0])
def test_probe_json_lists_each_shelf_drives_modes_units_and_limits_as_served(
        entry: ShelfEds, monkeypatch: pytest.MonkeyPatch) -> None:
    with _slave(entry, monkeypatch) as slave:
        asked: list[int] = []
        slave.net.subscribe(0x600 + NODE, lambda i, d, t: asked.append(
            int.from_bytes(d[1:3], "little")))
        code, out, err = _probe("--eds", str(entry.path), "--node", str(NODE), "--json")
        assert code == 0, err
        got = json.loads(out)
        assert got["modes"]["value"] == f"0x{entry.modes:08X}"
        assert ("csp" in got["modes"]["names"]) is bool(entry.modes & 0x80)
        assert ("ip" in got["modes"]["names"]) is bool(entry.modes & 0x40)
        assert got["identity"]["vendor"] == f"0x{_served(slave, 0x1018, 1):08X}"
        assert got["identity"]["serial"] == f"0x{slave.cfg.serial:08X}"
        for key, (index, sub) in LIMITS.items():
            assert got["limits"][key]["value"] == _served(slave, index, sub), key
        for key, index in (("position_factor", 0x6093), ("feed_constant", 0x6092),
                           ("position_encoder_resolution", 0x608F)):
            pair = got["units"][key]
            want = [_served(slave, index, 1), _served(slave, index, 2)]
            assert (list(pair.values()) if pair else None) == (want if None not in want
                                                               else None), key
        assert got["units"]["polarity"] == _served(slave, 0x607E, 0)
        assert got["sync"]["has_1006"] is entry.has_1006
        n_rpdo = sum(1 for n in range(8) if 0x1400 + n in slave.od)
        assert got["pdo"]["rpdo"]["drive"]["channels"] == n_rpdo
        tpdo = got["pdo"]["tpdo"]["drive"]["cob_ids"]
        assert tpdo and all(int(c, 16) & 0x40000000 for c in tpdo)   # as served: no RTR
        assert got["msic_drive"] == {"identified": False, "limits": None}
        assert not [i for i in asked if 0x2000 <= i < 0x3000]    # the vendor's: left alone


def test_probe_identifies_the_msic_drive_and_reads_its_own_limits() -> None:
    code, out, err = _probe("--json")                 # the virtual drive in this process
    assert code == 0, err
    got = json.loads(out)
    od = load_od(1)
    assert got["msic_drive"]["identified"] is True
    assert got["msic_drive"]["limits"]["accel_limit"] == int(od[0x2010].default)
    assert got["msic_drive"]["limits"]["velocity_limit"] == int(od[0x2011].default)
    assert got["modes"]["names"][0] == "csp" and got["sync"]["has_1006"] is True
    assert got["answered_by"] == "boot-up"


@pytest.mark.parametrize("index, name, over", [(0x607F, "max profile velocity", "velocity"),
                                               (0x60C5, "max acceleration", "acceleration")])
def test_a_table_over_the_drives_0x607f_or_0x60c5_is_refused_naming_both_values(
        index: int, name: str, over: str, header: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    peaks = table_peaks(load_table(header))
    table_value = peaks.velocity if index == 0x607F else peaks.accel
    small = int(table_value * 0.8)
    with _slave(SHELF[0], monkeypatch) as slave:
        _add(slave, index, name, small)
        code, out, err = _probe(str(header), "--eds", str(SHELF[0].path), "--node",
                                str(NODE), "--json")
    assert code == 1
    assert err.startswith("error: table=peak ") and err.count("\n") == 1
    assert f"0x{index:04X}" in err and str(small) in err and f"{table_value:.0f}" in err
    assert over in err
    verdict = json.loads(out)["verdict"]
    row = next(r for r in verdict["rows"] if r["object"] == f"0x{index:04X}")
    assert row["ok"] is False and row["drive"] == small and verdict["ok"] is False


def test_a_table_within_the_limits_runs_with_its_margins(header: Path,
                                                        monkeypatch: pytest.MonkeyPatch
                                                        ) -> None:
    peaks = table_peaks(load_table(header))
    with _slave(SHELF[0], monkeypatch) as slave:
        _add(slave, 0x607F, "max profile velocity", 2 * round(peaks.velocity))
        code, out, err = _probe(str(header), "--eds", str(SHELF[0].path), "--node",
                                str(NODE))
    assert code == 0, err
    assert "table: runs in mode csp" in out
    assert f"margin {2 * round(peaks.velocity) - peaks.velocity:.6g}" in out


def test_an_eds_with_neither_csp_nor_ip_is_refused_naming_0x6502s_value(
        header: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    entry = REFUSED[0]
    with _slave(entry, monkeypatch):
        code, out, err = _probe(str(header), "--eds", str(entry.path), "--node", str(NODE))
    assert code == 1
    assert err.startswith("error: 0x6502=0x00000025 (pp, pv, hm): ")
    assert "cannot run in mode none" in out
    with _slave(SHELF[1], monkeypatch):              # Technosoft: ip, and no csp to force
        code, out, err = _probe(str(header), "--eds", str(SHELF[1].path), "--node",
                                str(NODE), "--mode", "csp")
    assert code == 1 and "bit 7 (csp)" in err and "0x6502=0x001F0065" in err


def test_an_abort_on_a_mandatory_object_is_one_named_line_and_exit_2(
        monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(index: int, subindex: int, od: object) -> None:
        if index == 0x6502:
            raise SdoAbortedError(0x06060000)

    with _slave(SHELF[0], monkeypatch) as slave:
        slave.local.add_read_callback(refuse)
        code, out, err = _probe("--eds", str(SHELF[0].path), "--node", str(NODE))
    assert (code, out) == (2, "")
    assert err == "error: drive 3 0x6502:00 read: abort 0x06060000 (Access failed due to a " \
                  "hardware error)\n"


def test_a_silent_drive_is_named_and_exit_2(monkeypatch: pytest.MonkeyPatch) -> None:
    channel = f"probe-{uuid.uuid4().hex[:8]}-virtual"
    monkeypatch.setattr(busopen, "choose_bus",
                        lambda *a: BusChoice("virtual", channel, None, False))
    r = CliRunner().invoke(probe_cmd, ["--node", "5", "--response-timeout", "0.3"])
    assert r.exit_code == 2 and "Traceback" not in r.stderr
    assert r.stderr.startswith("error: node=5: a drive that answers: no boot-up")


def test_a_write_abort_names_drive_object_value_and_cia301_text(
        monkeypatch: pytest.MonkeyPatch) -> None:
    with _slave(SHELF[0], monkeypatch):
        bus = can.Bus(interface="virtual", channel=busopen.choose_bus().channel)
        try:
            with probe_network(bus, load_od(NODE, SHELF[0].path), NODE) as node:
                with pytest.raises(SdoFailure) as exc, named_sdo(NODE, 0x1800, 1, 0x183):
                    node.sdo.download(0x1800, 1, (0x183).to_bytes(4, "little"))   # RTR
        finally:
            bus.shutdown()
    assert str(exc.value) == ("drive 3 0x1800:01 = 387: abort 0x06090030 (Value range of "
                              "parameter exceeded)")
    assert isinstance(exc.value, BusError)


@pytest.fixture(scope="module")
def ros_facts() -> object:
    """The ROS-Industrial slave's facts, with 4096 encoder increments per revolution."""
    channel = f"probe-{uuid.uuid4().hex[:8]}-virtual"
    slave = VendorSlave(SHELF[0].path, can.Bus(interface="virtual", channel=channel),
                        SlaveConfig(node=NODE))
    slave._put(0x608F, 1, 4096)
    slave.boot()
    bus = can.Bus(interface="virtual", channel=channel)
    try:
        with probe_network(bus, load_od(NODE, SHELF[0].path), NODE) as node:
            return probe_drive(node)[0]
    finally:
        bus.shutdown()
        slave.close()


def test_feed_gives_counts_per_m_from_the_factor_group_and_a_mismatch_names_both(
        ros_facts: object) -> None:
    tab = move_table(counts_per_m=1e6)
    assert ros_facts.units.counts_per_rev() == (4096.0, "0x608F")   # 0x608F:2 = 1 (EDS)
    v = judge_table(ros_facts, tab, feed=4096 / 1e6)
    assert v.ok and v.counts_per_m == pytest.approx(1e6) and "0x608F" in v.counts_per_m_from
    wrong = judge_table(ros_facts, tab, feed=0.01)
    assert not wrong.ok
    with pytest.raises(TableError, match=r"table=1000000 counts/m: drive 3's 409600 counts/m "
                       r"\(0x608F with --feed 0.01 m/rev\)"):
        check_table_against_drive(wrong, NODE)
    with pytest.raises(InputError, match=r"counts-per-m=2000000: drive 3's 1000000 counts/m"):
        check_table_against_drive(judge_table(ros_facts, tab, 2e6, 4096 / 1e6), NODE)
    geared = replace(ros_facts, units=Units((10000, 1), (3, 1), (1000, 1), (30, 1), 0))
    assert geared.units.counts_per_rev() == (pytest.approx(10000 / 30), "0x608F / 0x6093")
    plain = replace(ros_facts, units=Units(None, (3, 1), (2000, 1), None, None))
    assert plain.units.counts_per_rev()[0] == pytest.approx(2000 / 3)
    with pytest.raises(InputError, match="feed=0.01: a drive with a position factor"):
        judge_table(replace(ros_facts, units=Units(None, None, None, (1, 1), 0)), tab,
                    feed=0.01)


def test_software_limits_are_judged_on_the_travel_from_the_current_position(
        ros_facts: object) -> None:
    tab = move_table(distance=0.3, counts_per_m=1e6)
    here = 1_000_000
    lim = replace(ros_facts.limits, position_min=0, position_max=here + 250_000)
    v = judge_table(replace(ros_facts, limits=lim, position=here), tab)
    row = next(r for r in v.rows if r.object == "0x607D")
    assert row.table == (here, here + 300_000) and row.margin == -50_000 and not v.ok
    with pytest.raises(TableError, match=r"travel 1000000\.\.1300000 counts: within drive "
                       r"3's 0x607D software position limits 0\.\.1250000"):
        check_table_against_drive(v, NODE)
    ok = judge_table(replace(ros_facts, limits=lim, position=0), tab)
    assert ok.ok and next(r for r in ok.rows if r.object == "0x607D").margin == 0


def test_peaks_from_counts_alone_bound_the_tables_own_from_below() -> None:
    tab = move_table(distance=0.3, counts_per_m=1e6)
    exact = table_peaks(tab)
    assert exact.source == "profile" and exact.accel == pytest.approx(1e6, rel=1e-3)
    bare = table_peaks(replace(tab, profile=None))
    assert bare.source == "counts"
    for got, want in ((bare.velocity, exact.velocity), (bare.accel, exact.accel),
                      (bare.decel, exact.decel)):
        assert want * 0.97 <= got <= want * (1 + 1e-9) + 1.0
    ramp = table_from_ticks([2.0] * 400 + [-2.0] * 400, 1000.0, 1e6)   # 2 m/s^2, no profile
    p = table_peaks(ramp)
    assert p.accel == pytest.approx(2e6, rel=0.01) and p.decel == pytest.approx(2e6, rel=0.01)


def test_probe_is_an_msic_hil_subcommand_and_identifies_the_in_process_drive(
        header: Path) -> None:
    """`msic-hil probe` was not in the group: `No such command 'probe'`."""
    r = CliRunner().invoke(hil_main, ["probe", "--help"])
    assert r.exit_code == 0 and "Usage: " in r.stdout and "probe [OPTIONS] [TABLE]" in r.stdout
    r = CliRunner().invoke(hil_main, ["probe", str(header), "--json"])
    assert r.exit_code == 0, r.stderr
    got = json.loads(r.stdout)
    assert got["msic_drive"]["identified"] is True
    assert got["msic_drive"]["limits"]["accel_limit"] is not None
    assert got["verdict"]["mode"] == "csp" and got["verdict"]["ok"] is True
