"""Issue 24, the bridge's side: stops it watches against the drive's own limits, signals,
refusals before motion, what it prints.  Each test is one of the campaign's failures."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import can
import numpy as np
import pytest

from msic_hil.drive.axis import Axis, DriveConfig
from msic_hil.master.commission.options import BridgeOptions
from msic_hil.master.stream.bridge import Bridge
from msic_hil.master.summary.report import Summary, summary_text
from msic_hil.protocol.cia402 import State
from msic_hil.run.testing import fast, move_table, run_embedded

TPDO1 = 0x181
HB = 60.0
"""The drive's timeout for the master's heartbeat, s: its supervision runs on the wall clock,
and a loaded 2-core host starves the heartbeat thread for a second at times (seen)."""

SLOW_RAMP = """
import msic_hil.drive.axis as _axis
_set = _axis.Axis.set_quick_stop_decel
def _slow(self, counts_per_s2):
    _set(self, counts_per_s2)
    self._ramp_dv = 1.0 * self.period ** 2     # its ramp: 1 count/s^2, whatever 0x6085 says
"""
SLOW_STOP = SLOW_RAMP + "_axis.Axis.set_quick_stop_decel = _slow\n"
"""A drive whose stop does not finish (the campaign's: 4.6 days from 0.4 m/s), its 0x6085
and 0x2014 still reading what a sound drive's do."""

SIGNAL_AT_TICK = """
import os, signal
import msic_hil.master.stream.bridge as _bridge
_stream = _bridge.Bridge.stream
def _stream_and_signal(self):
    user = self.on_cycle
    def at(k):
        if user is not None:
            user(k)
        if k == {tick}:
            os.kill(os.getpid(), signal.{sig})
    self.on_cycle = at
    _stream(self)
_bridge.Bridge.stream = _stream_and_signal
"""


@pytest.fixture(scope="module")
def short() -> object:
    return move_table(0.3)


def _slow_stop(monkeypatch: pytest.MonkeyPatch) -> None:
    ns: dict[str, object] = {}
    exec(SLOW_RAMP, ns)                      # the same drive the subprocess tests use
    monkeypatch.setattr(Axis, "set_quick_stop_decel", ns["_slow"])


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env.pop("CAN_INTERFACE", None)
    return env


def _cli(*args: str, prelude: str = "", py: tuple[str, ...] = ()) -> subprocess.Popen[str]:
    code = prelude + "\nfrom msic_hil.cli.hil import main\nmain()\n"
    return subprocess.Popen([sys.executable, *py, "-c", code, *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=_env())


def _no_nan(text: str) -> dict:
    def refuse(c: str) -> None:
        raise AssertionError(f"{c} in the JSON")
    return json.loads(text, parse_constant=refuse)


# ---- stops the drive does not finish ---------------------------------------------------
def test_a_stop_slower_than_the_drives_own_limits_is_named_and_escalated(
        short: object, monkeypatch: pytest.MonkeyPatch) -> None:
    """Ctrl-C at tick 250 on a drive whose ramp does not decelerate: today the bridge waited
    its ramp timeout and said only "interrupted (Ctrl-C)", the drive still at speed."""
    _slow_stop(monkeypatch)

    def interrupt(k: int) -> None:
        if k == 250:
            raise KeyboardInterrupt

    run = run_embedded(short, options=fast(heartbeat_timeout_s=HB), on_cycle=interrupt)
    s = run.summary
    assert s.stop_failed and "Ctrl-C" in s.stop_reason
    assert "did not reach rest after quick stop within the" in s.stop_reason
    assert "disable voltage sent" in s.stop_reason
    # the budget is the drive's own: 0x6085 (a_max here) from the table's peak velocity
    v_peak = np.abs(np.diff(short.position_counts)).max() * short.rate   # type: ignore[attr-defined]
    assert s.stop_budget_s == pytest.approx(1.25 * v_peak / 1e6 + 1.0)
    assert s.drive_state == State.QUICK_STOP_ACTIVE.value
    assert s.drive_velocity_counts_per_s == pytest.approx(run.drive.axis.velocity, rel=0.01)
    assert s.drive_velocity_counts_per_s > 1000          # still moving, and it says so
    assert "STOP FAILED" in summary_text(s)


def test_an_nmt_stop_whose_ramp_does_not_finish_is_named_not_waited_out(
        short: object, monkeypatch: pytest.MonkeyPatch) -> None:
    """The drive stopped by a third party's NMT mid-move: confirmed by SDO, which today
    gave up after its ramp timeout and returned as if at rest."""
    _slow_stop(monkeypatch)
    bridge: Bridge | None = None

    def grab(b: Bridge) -> None:
        nonlocal bridge
        bridge = b

    def stop_node(k: int) -> None:
        if k == 400:
            bridge.bus.send(can.Message(arbitration_id=0, data=b"\x02\x01",  # type: ignore[union-attr]
                                        is_extended_id=False))

    s = run_embedded(short, options=fast(heartbeat_timeout_s=HB), on_cycle=stop_node,
                     before=grab).summary
    assert "left NMT operational" in s.stop_reason and s.stop_failed
    assert "was not at rest within the" in s.stop_reason and "after leaving NMT" in s.stop_reason
    assert "disable voltage" in s.stop_reason
    assert s.drive_velocity_counts_per_s is not None and s.drive_velocity_counts_per_s > 1000


def test_stream_cli_exits_3_naming_a_stop_that_does_not_finish(header: Path) -> None:
    """The campaign's run: Ctrl-C at tick 250 left the drive in quick stop active at
    0.4 m/s with exit 130, `interrupted (Ctrl-C)` and no warning."""
    p = _cli("stream", str(header), "--json", "--heartbeat-timeout", str(HB),
             prelude=SLOW_STOP + SIGNAL_AT_TICK.format(tick=250, sig="SIGINT"))
    out, err = p.communicate(timeout=180)
    assert p.returncode == 3, err
    assert "Traceback" not in err
    assert "error: drive=1: its stop did not finish within the 1.5 s its limits give" in err
    s = _no_nan(out)
    assert s["stop_failed"] and s["drive_state"] == "quick stop active"
    assert s["drive_velocity_counts_per_s"] > 1000 and s["stopped_at_tick"] == 249
    assert "Ctrl-C" in s["stop_reason"] and "did not reach rest" in s["stop_reason"]


def test_a_quick_stop_lowered_by_another_master_is_refused_before_anything_moves(
        short: object) -> None:
    """0x6085 survives NMT reset communication: a drive configured to allow a gentle stop,
    lowered by an earlier master to 0.02 m/s^2 (20 s from 0.4 m/s), is not streamed to."""
    def lower(bridge: Bridge) -> None:
        with bridge.link.reading():
            bridge.link.node.sdo[0x6085].raw = 20_000

    run = run_embedded(short, options=fast(), before=lower,
                       drive=DriveConfig(stop_decel_min=0.01))
    s = run.summary
    assert s.refused and s.ticks_streamed == 0 and s.stopped_at_tick == -1
    v_peak = np.abs(np.diff(short.position_counts)).max() * short.rate   # type: ignore[attr-defined]
    assert f"quick stop (0x6085 = 20000 counts/s^2) would take {v_peak / 20_000:.3g} s" \
        in s.stop_reason
    assert all(p == 0 for _, _, p in run.drive.axis.trace)        # it never moved


# ---- signals ---------------------------------------------------------------------------
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_sigterm_or_sighup_mid_stream_stop_at_rest_with_a_complete_blf(
        header: Path, tmp_path: Path, sig: signal.Signals) -> None:
    """SIGTERM used to kill the stream outright: exit 143, no stop sequence, no summary,
    a 0-byte .blf."""
    log = tmp_path / "run.blf"
    p = _cli("stream", str(header), "--json", "--log", str(log), "--sync-period", "0.002",
             "--heartbeat-timeout", str(HB))
    # streaming has begun once the BLF writer flushed its first container (~500 cycles
    # in): a file, not a fixed sleep; 60 s only bounds a hang
    end = time.monotonic() + 60
    while not (log.exists() and log.stat().st_size > 144) and p.poll() is None \
            and time.monotonic() < end:
        time.sleep(0.01)
    assert p.poll() is None, p.communicate()[1]
    p.send_signal(sig)
    out, err = p.communicate(timeout=120)
    assert p.returncode == 128 + sig, err
    assert "Traceback" not in err
    s = _no_nan(out)
    assert s["stop_reason"] == f"interrupted ({sig.name})"
    assert 0 < s["stopped_at_tick"] < s["ticks_total"]
    assert s["drive_state"] == "switch on disabled" and s["drive_velocity_counts_per_s"] == 0
    frames = list(can.BLFReader(str(log)))
    assert len(frames) == s["frames_sent"] + s["frames_received"]
    tpdo1 = [bytes(f.data)[2:6] for f in frames if f.arbitration_id == TPDO1][-3:]
    assert len(set(tpdo1)) == 1                                # at rest: position constant


@pytest.mark.parametrize("milestone", ["can", "canopen", "msic_codegen.header.reader"])
def test_sigint_during_start_up_exits_130_without_a_traceback(header: Path,
                                                              milestone: str) -> None:
    """SIGINT within 0.3 s of start (in the imports, before the bus is open) printed a
    KeyboardInterrupt traceback.  The moment is a module's import finishing (-X importtime
    says when), so the test does not race the host's speed."""
    p = _cli("stream", str(header), py=("-X", "importtime"))
    assert p.stderr is not None
    seen = False
    for line in p.stderr:
        if line.startswith("import time:") and line.rsplit("|", 1)[-1].strip() == milestone:
            seen = True
            p.send_signal(signal.SIGINT)
            break
    out, err = p.communicate(timeout=120)
    err = "".join(x for x in err.splitlines(True) if not x.startswith("import time:"))
    assert seen, err
    assert p.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    assert "interrupted (Ctrl-C)" in err + out


# ---- refusals before motion ------------------------------------------------------------
def test_a_table_beyond_the_drives_a_max_is_refused_at_1khz_despite_the_rounding(
        short: object) -> None:
    """At 1 kHz and 1e6 counts/m the one-tick second difference (1 count/tick^2 at 1 m/s^2)
    is under its 2 counts of rounding: a 0.5 m/s^2 drive took the table and faulted at
    tick 15."""
    run = run_embedded(short, options=fast(), drive=DriveConfig(a_max=0.5))
    s = run.summary
    assert s.refused and s.ticks_streamed == 0 and s.emcy == []
    assert "exceeds drive 1's limit 500000 counts/s^2 (0x2010 drive acceleration limit)" \
        in s.stop_reason
    assert all(p == 0 for _, _, p in run.drive.axis.trace)        # it never moved


@pytest.mark.parametrize("case", ["drive-a-max", "wrong-eds"])
def test_a_refusal_before_motion_is_one_error_line_and_exit_2(header: Path, tmp_path: Path,
                                                              case: str) -> None:
    """Refusals before motion exited 1 with a summary showing `bus load nan %`."""
    if case == "drive-a-max":
        args, want = ("--drive-a-max", "0.5"), f"error: table={header}: the table's peak"
    else:
        from msic_hil.protocol import od as O

        eds = tmp_path / "other.eds"
        eds.write_text(O.eds_path().read_text().replace("ProductNumber=0x4D534943",
                                                        "ProductNumber=0x12345678"))
        args, want = ("--eds", str(eds)), f"error: eds={eds}: drive node 1: product code"
    p = _cli("stream", str(header), *args)
    out, err = p.communicate(timeout=120)
    assert p.returncode == 2, err
    assert out == "" and "nan" not in err and "Traceback" not in err
    lines = err.strip().splitlines()
    assert lines[-1].startswith(want) and "nothing moved" in lines[-1]
    p = _cli("stream", str(header), *args, "--json")
    out, err = p.communicate(timeout=120)
    s = _no_nan(out)
    assert p.returncode == 2 and s["refused"] and s["ticks_streamed"] == 0


def test_a_log_format_that_needs_a_missing_package_is_refused_before_the_stream(
        header: Path) -> None:
    """`--log x.mf4` was listed as accepted, then failed with NotImplementedError (asammdf
    missing)."""
    p = _cli("stream", str(header), "--log", "x.mf4")
    out, err = p.communicate(timeout=120)
    assert p.returncode == 2 and err.startswith("error: log=x.mf4: a file ending in .blf")
    assert ".mf4" not in err.split(":", 2)[2] and "streaming" not in err
    assert "Traceback" not in err


def test_a_canopen_library_line_is_not_printed_before_the_error_line(header: Path) -> None:
    """A drive that never answers SDO: canopen's `Transfer aborted by client ...` went to
    stderr, then a traceback (SdoCommunicationError escaped the bridge)."""
    silent = ("import canopen.sdo.server as _s\n"
              "_s.SdoServer.on_request = lambda self, *a, **k: None\n")
    p = _cli("stream", str(header), "--response-timeout", "1", prelude=silent)
    out, err = p.communicate(timeout=120)
    assert p.returncode == 2, err
    lines = err.strip().splitlines()
    assert lines[0].startswith("streaming") and len(lines) == 2, err
    # issue 25: an SDO failure names drive, object and value: `drive N 0xIIII:SS read: ...`
    assert lines[1].startswith("error: drive 1 0x1000:00 read: abort 0x05040000 (Timeout of "
                               "transfer communication detected; no answer within"), err


def test_an_unmeasured_summary_prints_no_nan() -> None:
    """An empty window's bus load is NaN: the text said `bus load nan %`."""
    text = summary_text(Summary(stop_reason="x", stopped_at_tick=-1))
    assert "nan" not in text.lower() and "bus load     n/a" in text


# ---- resident mode ---------------------------------------------------------------------
def test_ctrl_c_during_a_resident_move_reports_the_tick_the_drive_reached(
        tmp_path: Path) -> None:
    """Ctrl-C after 1.19 m of a resident move reported `stopped_at_tick: -1`."""
    from msic_codegen.cli.main import main as codegen
    from msic_hil.master.commission.table import load_table

    path = tmp_path / "p.h"
    with pytest.raises(SystemExit) as done:
        codegen(["--rate", "1000", "--units", "counts", "--distance-range", "0.005,1.5",
                 "-o", str(path)])
    assert done.value.code == 0

    def interrupt(k: int) -> None:
        if k == 600:                      # monitoring cycles at 1 kHz: ~0.6 s into the move
            raise KeyboardInterrupt

    opts = BridgeOptions(settle_s=0.3, handshake_timeout_s=60.0,  # a loaded host compiles
                         heartbeat_timeout_s=HB)
    run = run_embedded(load_table(path), options=opts, image=path.read_bytes(),
                       on_cycle=interrupt)
    s, ref = run.summary, run.bridge.table.position_counts
    assert "Ctrl-C" in s.stop_reason and s.drive_state == State.SWITCH_ON_DISABLED.value
    assert 0 < s.stopped_at_tick < s.ticks_total
    travelled = s.final_position_counts - run.bridge.offset
    # the tick is where the drive was when the stop began; the ramp then went on beyond it
    assert 0 < ref[s.stopped_at_tick] <= travelled


def test_a_resident_stream_of_a_header_without_a_planner_names_the_file(header: Path) -> None:
    """The refusal said `table=image`, not which file."""
    p = _cli("stream", str(header), "--mode", "resident")
    out, err = p.communicate(timeout=120)
    assert p.returncode == 2 and err.startswith(f"error: table={header}: a header with a "
                                                "run-time planner"), err


@pytest.mark.parametrize("args,want", [
    (("--heartbeat-timeout", "100"), "error: heartbeat-timeout=100: a time in (0, 65.535] s"),
    (("--sync-period", "1e9"), "error: sync-period=1e+09: a period in (0, 60] s"),
    (("--bitrate", "2000000"), "error: bitrate=2000000: a bitrate in (0, 1000000] bit/s"),
])
def test_stream_options_with_an_upper_bound_have_one(header: Path, args: tuple[str, ...],
                                                     want: str) -> None:
    """0x1016 holds 16-bit ms: a longer heartbeat timeout was clamped silently; a 1e9 s SYNC
    period and a 2 Mbit/s classic CAN bus were taken as given."""
    p = _cli("stream", str(header), *args)
    out, err = p.communicate(timeout=120)
    assert p.returncode == 2 and err.startswith(want), err
    assert "streaming" not in err
