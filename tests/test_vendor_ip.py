"""Interpolated position mode (7) for drives that offer it and lack CSP (issue 25, item 4).

The Technosoft iPOS EDS (0x6502 = 0x001F0065) and the Pilz PRBT DCF (0x43) offer IP, not
CSP: the bridge used to refuse both naming 0x6502.  It now chooses CSP where 0x6502 offers
it, else IP, and ``--drive-mode csp|ip`` forces one.  In IP the target goes in 0x60C1:1,
controlword bit 4 (enable ip mode) is set after operation enabled and statusword bit 12
(ip mode active) waited for before the first target, and bit 4 is cleared before the
drive is disabled.  The drive is ``tests/vendor_slave.py``'s slave serving the file
unedited; a spy on the bus records what the bridge sent.
"""

from __future__ import annotations

import json
import re
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from msic_hil.cli import hil as cli
from msic_hil.master.commission.table import StreamTable
from msic_hil.master.stream.stops import Interrupt
from msic_hil.protocol.busopen import BusChoice
from msic_hil.run.testing import move_table

sys.path.insert(0, str(Path(__file__).parent))
from test_vendor_stream import (  # noqa: E402
    NODE,
    STOP_S,
    Rig,
    _at_rest_and_disabled,
    _bridge,
    _rig,
)
from vendor_slave import CSP_BIT, IP_BIT, MODE_IP, SHELF, ShelfEds, SlaveConfig  # noqa: E402

TECHNOSOFT, PILZ = SHELF[1], SHELF[2]
IP_DRIVES = pytest.mark.parametrize("entry", [TECHNOSOFT, PILZ], ids=["technosoft", "pilz"])
RATE = 100.0
IP_DATA_ENTRY = 0x60C10120          # 0x60C1:1, 32 bits, as a PDO mapping entry
CW_IP = 1 << 4


@pytest.fixture(scope="module")
def counts_header(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("vendor_ip") / "counts.h"
    subprocess.run([sys.executable, "-m", "msic_codegen", "--rate", f"{RATE:g}", "--units",
                    "counts", "--distance", "0.2", "-o", str(path)], check=True,
                   capture_output=True, timeout=120)
    return path


def _cli(rig: Rig, entry: ShelfEds, monkeypatch: pytest.MonkeyPatch, eds: Path | None,
         *args: str) -> tuple[int, str, str]:
    """``msic-hil stream`` in this process on the rig's virtual bus."""
    monkeypatch.setattr(cli, "choose_bus", lambda *a: BusChoice("virtual", rig.channel,
                                                                 None, False))
    r = CliRunner().invoke(cli.main, ["stream", *args, "--node", str(NODE), "--eds",
                                      str(eds or entry.path)])
    assert r.exception is None or isinstance(r.exception, SystemExit), r.exception
    return r.exit_code, r.stdout, r.stderr


def _rpdos(rig: Rig) -> list[tuple[int, int]]:
    """(controlword, target) of every RPDO1 the bridge sent."""
    return [struct.unpack("<Hi", bytes(m.data[:6])) for m in rig.spy.drain()
            if m.arbitration_id == 0x200 + NODE and len(m.data) == 6]


def _writes(rig: Rig) -> dict[tuple[int, int], int | None]:
    return {(i, sub): v for kind, i, sub, v in rig.spy.sdo_requests() if kind == "write"}


def _check_ip_handshake(rig: Rig) -> None:
    """Target in 0x60C1:1, bit 4 set before the first target moved, cleared before the
    disable."""
    writes = _writes(rig)
    assert writes[(0x6060, 0)] == MODE_IP and int(rig.slave._get(0x6061)) == MODE_IP
    assert writes[(0x1600, 2)] == IP_DATA_ENTRY
    if 0x60C0 in rig.slave.od:
        assert writes[(0x60C0, 0)] == 0                     # linear interpolation
    frames = _rpdos(rig)
    first_ip = next(k for k, (cw, _) in enumerate(frames) if cw & CW_IP)
    start = frames[0][1]
    moved = next(k for k, (_, t) in enumerate(frames) if t != start)
    assert first_ip < moved
    last_ip = max(k for k, (cw, _) in enumerate(frames) if cw & CW_IP)
    assert frames[last_ip + 1][0] == 0x0F                   # bit 4 cleared, still enabled
    assert frames[-1][0] & 0x0F != 0x0F                     # then disabled


@IP_DRIVES
def test_cli_streams_a_counts_table_in_ip_to_a_drive_without_csp(
        counts_header: Path, monkeypatch: pytest.MonkeyPatch, entry: ShelfEds) -> None:
    """Refused before: `error: 0x6502=...: drive 3 offering bit 7 (csp) or bit 6 (ip)`
    never came; the bridge offered CSP only."""
    assert entry.modes & IP_BIT and not entry.modes & CSP_BIT
    with _rig(entry) as rig:
        code, out, err = _cli(rig, entry, monkeypatch, None, str(counts_header), "--json",
                              "--settle", "0.3", "--sync-period", "0.002")
        assert code == 0, err
        s = json.loads(out)
        window = int(rig.slave._get(0x6065))
        assert s["stop_reason"] is None and s["frames_lost"] == 0
        assert s["target_position_counts"] != 0 and s["drive_mode"] == "ip"
        assert abs(s["final_position_counts"] - s["target_position_counts"]) <= window
        assert s["drive_state"] == "switch on disabled" and _at_rest_and_disabled(rig.slave)
        assert "Traceback" not in err
        _check_ip_handshake(rig)


@pytest.fixture(scope="module")
def table() -> StreamTable:
    return move_table(0.3, rate=RATE)


@pytest.mark.parametrize("entry, option", [*((TECHNOSOFT, o) for o in range(9)),
                                           (PILZ, None)],
                         ids=[*(f"technosoft-{o}" for o in range(9)), "pilz-no-0x605a"])
def test_ctrl_c_mid_move_in_ip_ends_at_rest_and_disabled_within_2_s_on_every_option(
        table: StreamTable, entry: ShelfEds, option: int | None) -> None:
    """Every quick-stop option the drive can hold (0x605A 0-8 on the iPOS); the PRBT has
    no 0x605A: its firmware's own stop (option 2's ramp to switch on disabled)."""
    interrupt = Interrupt()
    t: dict[str, float] = {}
    with _rig(entry, SlaveConfig(node=NODE, quick_stop_option=option)) as rig:
        def ctrl_c(k: int) -> None:
            if k == table.ticks_total // 3:
                t["asked"] = time.monotonic()
                interrupt.request(2)

        s = _bridge(rig, entry, table, on_cycle=ctrl_c, interrupt=interrupt).run()
        took = time.monotonic() - t["asked"]
        assert s.stop_reason == "interrupted (Ctrl-C)" and not s.stop_failed
        assert int(rig.slave._get(0x6061)) == MODE_IP
        assert _at_rest_and_disabled(rig.slave), rig.slave.history
        assert ("quick stop active" in rig.slave.history) is (option != 0)
        assert took <= STOP_S, f"{took:.2f} s"
        moved = [t for cw, t in _rpdos(rig) if cw & CW_IP]
        assert moved and max(abs(t - moved[0]) for t in moved) > 0     # it was mid-move


def test_drive_mode_csp_on_a_drive_without_csp_is_refused_naming_0x6502(
        counts_header: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with _rig(TECHNOSOFT) as rig:
        rig.spy.drain()
        code, out, err = _cli(rig, TECHNOSOFT, monkeypatch, None, str(counts_header),
                              "--drive-mode", "csp")
        assert code == 2 and out == "" and "Traceback" not in err
        line = err.strip().splitlines()[-1]
        assert line.startswith("error: 0x6502=0x001F0065 ") and "bit 7 (csp)" in line
        assert not _rpdos(rig)                                   # nothing moved
        assert rig.slave.history == ["not ready to switch on", "switch on disabled"]


def test_drive_mode_ip_streams_in_ip_on_a_drive_that_offers_csp_too(
        counts_header: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """This firmware offers CSP and IP (0x6502 bits 7 and 6; its EDS is the published
    one): left to itself the bridge takes CSP, ``--drive-mode ip`` takes IP."""
    with _rig(TECHNOSOFT) as rig:
        rig.slave.modes |= CSP_BIT
        rig.slave._put(0x6502, 0, TECHNOSOFT.modes | CSP_BIT)
        code, out, err = _cli(rig, TECHNOSOFT, monkeypatch, None, str(counts_header),
                              "--json", "--settle", "0.3", "--drive-mode", "ip")
        assert code == 0, err
        s = json.loads(out)
        assert s["stop_reason"] is None and s["drive_mode"] == "ip"
        assert abs(s["final_position_counts"] - s["target_position_counts"]) \
            <= int(rig.slave._get(0x6065))
        assert _at_rest_and_disabled(rig.slave)
        _check_ip_handshake(rig)


def test_an_ip_target_the_eds_marks_not_pdo_mappable_is_refused_before_a_frame(
        tmp_path: Path, counts_header: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    text = PILZ.path.read_bytes().decode("latin-1")
    edited, n = re.subn(r"(\[60C1sub1\][^\[]*?PDOMapping=)1", r"\g<1>0", text)
    assert n == 1
    eds = tmp_path / "ip_not_mappable.dcf"
    eds.write_bytes(edited.encode("latin-1"))
    with _rig(PILZ) as rig:
        rig.spy.drain()
        code, out, err = _cli(rig, PILZ, monkeypatch, eds, str(counts_header))
        assert code == 2 and "Traceback" not in err
        line = err.strip().splitlines()[-1]
        assert "0x60C1:01" in line and "PDOMapping=0" in line
        sent = [m for m in rig.spy.drain() if m.arbitration_id != 0x700 + NODE]
        assert sent == []
