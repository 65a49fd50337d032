"""End to end over CANopen on python-can's virtual bus: the default table, faults, Ctrl-C,
the CLI."""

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

from msic_hil.drive.axis import DriveConfig
from msic_hil.drive.embedded import EmbeddedDrive
from msic_hil.master.commission.options import BridgeOptions
from msic_hil.master.commission.table import load_table
from msic_hil.master.stream.bridge import Bridge
from msic_hil.protocol import cia402
from msic_hil.protocol.cia402 import State
from msic_hil.protocol.faultbus import Fault
from msic_hil.run.testing import (
    default_plant,
    fast,
    held_clock,
    move_table,
    run_embedded,
)

SP = 0x201           # RPDO1 of node 1: controlword + target position
TPDO1, TPDO2, SYNC = 0x181, 0x281, 0x080


@pytest.fixture(scope="module")
def short() -> object:
    return move_table(0.3)


def test_default_table_end_to_end_matches_the_offline_prediction(header: Path) -> None:
    """Whatever the host's speed: the drive's supervision clock is held (it moves by SYNC
    alone), the bridge's timeouts only catch a hang, and a stall of the master longer than
    the drive's SYNC timeout (as a loaded host makes) changes nothing."""
    tab = load_table(header)

    def stall(k: int) -> None:
        if k == tab.ticks_total // 2:
            time.sleep(0.6)

    run = run_embedded(tab, options=fast(BridgeOptions(handshake_timeout_s=600.0,
                                                       feedback_timeout_s=600.0)),
                       on_cycle=stall, drive_clock=held_clock)
    s = run.summary
    assert s.stop_reason is None and s.stopped_at_tick is None
    assert s.frames_lost == 0 and s.frames_rejected == 0
    assert s.final_position_counts == s.target_position_counts == tab.position_counts[-1]
    assert s.final_position_error_counts == 0 and s.final_following_error_counts == 0
    assert s.residual_samples == s.settle_ticks > 0
    assert abs(s.residual_theta - s.predicted_residual_theta) <= 1e-9
    assert abs(s.residual_eta - s.predicted_residual_eta) <= 1e-9
    # a real swing is measured, not zeros: what the modes the table leaves out keep (issue
    # 27: 20x below the three-mode table's 7.5e-6 rad and 0.168 mm on the same crane)
    assert 0 < s.residual_theta <= 7.5e-6 / 20 and 0 < s.residual_eta <= 0.168e-3 / 20
    assert s.emcy == [] and s.drive_nmt_state == "operational" and s.sync_source == "bridge"
    assert s.drive_mode == "csp"
    # every target went out once, in order, and the drive followed each exactly
    follow = [p for _, st, p in run.drive.axis.trace if st == State.OPERATION_ENABLED.value]
    assert follow[-(tab.ticks_total + 1 + s.settle_ticks):][:tab.ticks_total + 1] \
        == list(tab.position_counts.astype(float))


def test_dropped_burst_trips_the_watchdog_and_the_drive_quick_stops(short: object) -> None:
    run = run_embedded(short, downlink=[Fault("drop", SP, 300, 5)], options=fast())
    s, node = run.summary, run.drive.axis
    assert s.drive_fault_reason == "watchdog" and s.drive_fault_tick == 302   # 3rd missing
    assert "0x8250" in s.emcy                          # RPDO timeout
    assert s.stopped_at_tick is not None and s.stopped_at_tick >= 302
    assert "watchdog" in s.stop_reason
    assert s.drive_state == State.FAULT.value and node.state is State.FAULT
    x = np.array([p for _, _, p in node.trace])
    assert np.abs(np.diff(x, 2)).max() <= 1.0 + 2      # 1 m/s^2 = 1 count/tick^2, + rounding
    assert x[-1] == x[-2]                              # at rest
    # the drive counts the cycles it had no target while following (3, then it faulted)
    assert s.frames_lost == s.drive_lost == 3 and s.residual_theta is None


@pytest.mark.parametrize("fault,code", [
    (Fault("truncate", SP, 250), "0x8210"),
    (Fault("replay", SP, 250, lag=0), None),
])
def test_a_wrong_rpdo_length_is_an_emcy_and_stops_the_drive(short: object, fault: Fault,
                                                             code: str | None) -> None:
    s = run_embedded(short, downlink=[fault], options=fast()).summary
    if code is None:               # a repeated RPDO within one SYNC: the later one counts
        assert s.stop_reason is None and s.final_position_error_counts == 0
        return
    assert s.drive_rejected == 1 and s.frames_rejected == 1 and code in s.emcy
    assert s.drive_fault_reason == "pdo_length" and s.drive_fault_tick == 250
    assert s.stopped_at_tick is not None and s.drive_state == State.FAULT.value


def test_bad_feedback_is_rejected_and_counted_by_the_bridge(short: object) -> None:
    s = run_embedded(short, uplink=[Fault("truncate", TPDO2, 100)], options=fast()).summary
    assert s.stop_reason is None and s.bridge_rejected == 1 and s.frames_rejected == 1
    assert s.rejected_by == {"tpdo2:length": 1}
    assert s.final_position_error_counts == 0


def test_a_gap_in_the_settle_window_leaves_the_residual_unmeasured(short: object) -> None:
    # counted from the stream's tick 0 on the bridge, which runs up to 50 cycles ahead
    k = short.ticks_total + 100                              # type: ignore[attr-defined]
    s = run_embedded(short, uplink=[Fault("drop", TPDO2, k)], options=fast()).summary
    assert s.stop_reason is None and s.final_position_error_counts == 0
    assert s.residual_samples == s.settle_ticks - 1 and s.residual_theta is None
    assert s.warnings == [f"residual not measured: 1 of the {s.settle_ticks} settle samples "
                          "were lost"]


def test_a_lost_status_tpdo_is_counted_and_its_cycle_skipped(short: object) -> None:
    s = run_embedded(short, uplink=[Fault("drop", TPDO1, 100)], options=fast()).summary
    assert s.stop_reason is None and s.final_position_error_counts == 0
    # the cycle counter in TPDO1 shows the gap; its sensor TPDOs have no cycle and count too
    assert s.bridge_lost == 1 + 2


def test_a_late_setpoint_is_bridged_by_extrapolation(short: object) -> None:
    run = run_embedded(short, downlink=[Fault("delay", SP, 200, lag=1)], options=fast())
    assert run.summary.stop_reason is None and run.drive.axis.missing_setpoints == 1
    assert run.summary.drive_lost == 1
    assert run.summary.final_position_error_counts == 0


def test_drive_in_fault_refuses_to_stream_until_reset(short: object) -> None:
    plant = default_plant()
    cfg = DriveConfig(a_max=1.0, v_max=0.4)
    with EmbeddedDrive(cfg, plant) as bus:
        from msic_hil.protocol.faultbus import FaultBus

        faulty = FaultBus(bus, [Fault("drop", SP, 150, 4)], armed=False)
        first = Bridge(faulty, short, plant, fast(),
                       on_cycle=lambda k: faulty.arm() if k == 0 else None)
        assert first.run().drive_state == State.FAULT.value
        refused = Bridge(bus, short, plant, fast()).run()
        assert "refuses to stream until reset" in refused.stop_reason
        assert refused.ticks_streamed == 0 and refused.stopped_at_tick == -1
        again = Bridge(bus, short, plant, fast(reset_fault=True, relative=True)).run()
        assert again.stop_reason is None and again.final_position_error_counts == 0
        faulty.shutdown()


def test_ctrl_c_mid_stream_quick_stops_and_leaves_a_complete_log(short: object,
                                                                 tmp_path: Path) -> None:
    def interrupt(k: int) -> None:
        if k == 400:
            raise KeyboardInterrupt

    for suffix in (".blf", ".asc", ".log"):
        path = tmp_path / f"run{suffix}"
        logger = can.Logger(str(path))
        try:
            run = run_embedded(short, options=fast(), logger=logger, on_cycle=interrupt)
        finally:
            logger.stop()
        s = run.summary
        assert s.stopped_at_tick == 399 and "Ctrl-C" in s.stop_reason
        assert run.drive.axis.state is State.SWITCH_ON_DISABLED
        assert run.drive.axis.fault_reason.name == "QUICK_STOP"
        frames = list(can.LogReader(str(path)))
        assert len(frames) == s.frames_sent + s.frames_received
        if suffix in (".blf", ".asc"):                       # formats that keep direction
            assert all(not f.is_rx for f in frames if f.arbitration_id in (SP, SYNC))
            assert all(f.is_rx for f in frames if f.arbitration_id == TPDO1)
        cws = [int.from_bytes(f.data[:2], "little") for f in frames if f.arbitration_id == SP]
        assert cia402.QUICK_STOP in cws and cws[-1] == cia402.DISABLE_VOLTAGE
        last_fb = [f for f in frames if f.arbitration_id == TPDO1][-1]
        sw = int.from_bytes(last_fb.data[:2], "little")
        assert cia402.state_of(sw) is State.SWITCH_ON_DISABLED
        x = np.array([p for _, _, p in run.drive.axis.trace])
        assert np.abs(np.diff(x, 2)).max() <= 1.0 + 2 and x[-1] == x[-2]


def _cli(*args: str, **kw: object) -> subprocess.Popen[str]:
    env = dict(os.environ)
    env.pop("CAN_INTERFACE", None)
    return subprocess.Popen([sys.executable, "-c",
                           "from msic_hil.cli.hil import main; main()", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env, **kw)


def test_cli_streams_the_default_header_and_prints_json(header: Path, tmp_path: Path) -> None:
    log = tmp_path / "run.log"
    plot = tmp_path / "run.png"
    p = _cli("stream", str(header), "--json", "--log", str(log), "--plot", str(plot),
             "--settle", "0.5")
    out, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    s = json.loads(out)
    for key in ("frames_sent", "frames_lost", "frames_rejected", "jitter_p99_s",
                "missed_deadlines", "final_position_error_counts", "residual_theta",
                "residual_eta", "predicted_residual_theta", "predicted_residual_eta",
                "stopped_at_tick"):
        assert key in s
    assert s["stopped_at_tick"] is None and s["frames_lost"] == 0
    assert s["final_position_error_counts"] == 0
    assert abs(s["residual_theta"] - s["predicted_residual_theta"]) <= 1e-9
    assert plot.stat().st_size > 0
    assert s["emcy"] == [] and s["drive_nmt_state"] == "operational"
    assert 0.3 < s["bus_load"] <= s["bus_load_estimate"] < 0.7
    # the candump-format log holds the CANopen start-up in its order
    frames = list(can.LogReader(str(log)))
    assert len(frames) == s["frames_sent"] + s["frames_received"]
    ids = [(f.arbitration_id, bytes(f.data)) for f in frames]
    reset = ids.index((0x000, b"\x82\x01"))          # reset communication, node 1 only
    boot = ids.index((0x701, b"\x00"), reset)          # the boot-up answering the reset
    start, sync = ids.index((0x000, b"\x01\x01")), ids.index((SYNC, b""))
    sdo = [i for i, (cid, _) in enumerate(ids) if cid == 0x601]
    assert reset < boot < sdo[0] < start < sync           # SDO configuration before NMT start
    assert sum(boot < i < start for i in sdo) >= 40       # PDO maps, mode, periods, heartbeat


def test_cli_sigint_stops_at_a_tick_and_closes_the_log(header: Path, tmp_path: Path) -> None:
    log = tmp_path / "run.blf"
    p = _cli("stream", str(header), "--json", "--log", str(log))
    assert p.stderr is not None
    line = p.stderr.readline()          # printed once the bus is up, before the handshake
    assert "streaming" in line
    time.sleep(1.5)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    s = json.loads(out)
    assert isinstance(s["stopped_at_tick"], int) and "Ctrl-C" in s["stop_reason"]
    frames = list(can.LogReader(str(log)))
    assert len(frames) == s["frames_sent"] + s["frames_received"]
    assert frames[-1].arbitration_id in (SP, SYNC, TPDO1, TPDO2, 0x381, 0x601, 0x581,
                                         0x701, 0x77F, 0x081)


def test_cli_bad_input_is_one_line_and_exit_2(header: Path, tmp_path: Path) -> None:
    bad = tmp_path / "drive_table.h"
    bad.write_text("#define NOT_A_TABLE 1\n")
    p = _cli("stream", str(bad))
    out, err = p.communicate(timeout=60)
    assert p.returncode == 2 and err.startswith("error: table=") and "Traceback" not in err
    p = _cli("stream", str(tmp_path / "missing.h"), "--log", "x.txt")
    out, err = p.communicate(timeout=60)
    assert p.returncode == 2 and "error: log=x.txt" in err
    for args, want in ((("--node", "0"), "error: node=0"),
                       (("--sync-period", "0"), "error: sync-period=0"),
                       (("--eds", str(tmp_path / "none.eds")), "error: eds=")):
        p = _cli("stream", str(header), *args)
        out, err = p.communicate(timeout=60)
        assert p.returncode == 2 and err.startswith(want) and "Traceback" not in err, err


@pytest.mark.parametrize("ff", [False, True])
def test_position_loop_with_and_without_feed_forward(short: object, ff: bool) -> None:
    cfg = DriveConfig(a_max=1.0, v_max=0.4, bandwidth=60.0)
    run = run_embedded(short, drive=cfg, options=fast(velocity_ff=ff, settle_s=0.5))
    s = run.summary
    assert s.stop_reason is None and s.final_position_error_counts == 0
    moving = [abs(d - p) for (_, st, p), d in zip(run.drive.axis.trace, _demands(run),
                                                   strict=True)
              if st == State.OPERATION_ENABLED.value]
    lag = max(moving)
    if ff:
        assert lag < 1.0                 # feed-forward removes the lag of a first-order loop
    else:
        assert lag > 1000                # v / bandwidth: 0.4 / 60 m = 6667 counts


def _demands(run: object) -> list[float]:
    # the ideal follower's position is the target; rebuild the targets per traced cycle
    tab = run.bridge.table  # type: ignore[attr-defined]
    c0 = run.bridge.stream_cycle0 + 1  # type: ignore[attr-defined]   # drive counts from 1
    counts = tab.position_counts
    out = []
    for cyc, _, p in run.drive.axis.trace:  # type: ignore[attr-defined]
        k = cyc - c0
        out.append(float(counts[min(max(k, 0), counts.size - 1)]) if k >= 0 else p)
    return out


def test_int32_counts_table_streams_exactly_too(tmp_path: Path) -> None:
    path = tmp_path / "counts.h"
    subprocess.run([sys.executable, "-m", "msic_codegen", "--rate", "1000", "--units", "counts",
                    "--distance", "0.4", "-o", str(path)], check=True, capture_output=True,
                   timeout=120)
    tab = load_table(path)
    s = run_embedded(tab, options=fast(BridgeOptions(settle_s=0.5))).summary
    assert s.stop_reason is None and s.frames_lost == 0 and s.frames_rejected == 0
    assert s.final_position_error_counts == 0
    assert abs(s.residual_theta - s.predicted_residual_theta) <= 1e-9
    assert abs(s.residual_eta - s.predicted_residual_eta) <= 1e-9


@pytest.mark.parametrize("suffix", [".blf", ".asc", ".log"])
def test_every_log_format_takes_the_embedded_buses_frames(tmp_path: Path, suffix: str) -> None:
    """Frames received on the embedded bus carry its channel name; a name ending in digits
    reads as a channel number, and BLF's writer fails past 16 bits (the log would be cut)."""
    channels = [EmbeddedDrive(DriveConfig(), default_plant()).channel for _ in range(20)]
    assert all(can.util.channel2int(c) is None for c in channels)
    log = tmp_path / f"run{suffix}"
    logger = can.Logger(str(log))
    for i, c in enumerate(channels):
        logger(can.Message(arbitration_id=0x100 + i, data=b"\x01", is_extended_id=False,
                           channel=c))
    logger.stop()
    assert [m.arbitration_id for m in can.LogReader(str(log))] == [0x100 + i for i in range(20)]


def test_a_stalled_master_skips_late_sync_periods_never_sending_them_back_to_back() -> None:
    """Bridge SYNC on a loaded host: 656 of 6441 intervals were under 0.5 ms (catch-up
    bursts, minimum 30 us); a drive's CSP interpolator expects a steady period.  A 0.1 s
    stall at 100 Hz now leaves out the periods whose slot went by, and counts them."""
    tab = move_table(0.05, rate=100.0)
    syncs: list[float] = []

    def log(msg: can.Message) -> None:
        if msg.arbitration_id == SYNC and not msg.is_rx:
            syncs.append(msg.timestamp)

    def stall(k: int) -> None:
        if k == 5:
            time.sleep(0.1)

    run = run_embedded(tab, options=BridgeOptions(settle_s=0.1, heartbeat_timeout_s=10.0),
                       logger=log, on_cycle=stall, drive_clock=held_clock)
    s = run.summary
    assert s.stop_reason is None and s.final_position_error_counts == 0
    assert s.sync_periods_skipped >= 9 and s.missed_deadlines >= 1
    gaps = np.diff(syncs)
    assert gaps.min() >= 0.5 * tab.period, f"{gaps.min() * 1e3:.3f} ms"
    assert gaps.max() >= 0.1                        # the stall is a gap, not a burst
