"""Faults over CANopen: each detected, named in the summary, logged; every stop at rest."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
import uuid
from pathlib import Path

import can
import numpy as np
import pytest

from msic_hil.master.commission.options import BridgeOptions
from msic_hil.master.stream.bridge import Bridge
from msic_hil.protocol import od as O
from msic_hil.protocol.cia402 import State
from msic_hil.run.testing import fast, move_table, plain_eds, run_embedded


@pytest.fixture(scope="module")
def short() -> object:
    return move_table(0.3)


def _at_rest_without_jump(trace: list[tuple[int, str, float]]) -> None:
    x = np.array([p for _, _, p in trace])
    assert np.abs(np.diff(x, 2)).max() <= 1.0 + 2      # 1 m/s^2 = 1 count/tick^2, + rounding
    assert x[-1] == x[-2] == x[-3]


class Frames(can.Listener):
    def __init__(self) -> None:
        self.frames: list[can.Message] = []

    def on_message_received(self, msg: can.Message) -> None:
        self.frames.append(msg)


def test_master_heartbeat_lost_mid_move_faults_the_drive_to_rest(short: object) -> None:
    def silence(k: int) -> None:
        if k == 300:
            run_link.close()                             # the master's heartbeat stops

    run_link = None

    def grab(bridge: Bridge) -> None:
        nonlocal run_link
        run_link = bridge.link

    opts = BridgeOptions(settle_s=0.3, heartbeat_timeout_s=0.3)    # real time: 1 kHz
    log = Frames()
    run = run_embedded(short, options=opts, on_cycle=silence, before=grab, logger=log)
    s = run.summary
    assert len(log.frames) == s.frames_sent + s.frames_received    # a complete log
    assert s.drive_fault_reason == "heartbeat" and "0x8130" in s.emcy
    assert 300 < s.drive_fault_tick < 300 + 600          # 0.3 s (+ the host's lag) later
    assert "left operation enabled" in s.stop_reason and s.drive_state == State.FAULT.value
    assert run.drive.axis.state is State.FAULT
    _at_rest_without_jump(run.drive.axis.trace)


def test_nmt_stop_mid_move_ramps_to_rest_and_the_bridge_confirms_it(short: object) -> None:
    log = Frames()

    def stop_node(k: int) -> None:
        if k == 400:   # a third party on the bus stops the node
            bridge.bus.send(can.Message(arbitration_id=0, data=b"\x02\x01",
                                        is_extended_id=False))

    bridge = None

    def grab(b: Bridge) -> None:
        nonlocal bridge
        bridge = b

    run = run_embedded(short, options=fast(ramp_timeout_s=20), on_cycle=stop_node,
                       before=grab, logger=log)
    s = run.summary
    assert "left NMT operational (stopped)" in s.stop_reason
    assert run.drive.axis.fault_reason.name == "NMT_STOPPED"
    assert run.drive.axis.state is State.FAULT
    _at_rest_without_jump(run.drive.axis.trace)
    # confirmed by SDO in pre-operational: the bridge's figures are the drive's end state
    assert s.drive_state == State.FAULT.value and s.drive_nmt_state == "pre-operational"
    assert s.final_position_counts == round(run.drive.axis.position)
    assert any(f.arbitration_id == 0 and bytes(f.data) == b"\x80\x01" for f in log.frames)
    assert len(log.frames) == s.frames_sent + s.frames_received    # a complete log


def test_a_drive_without_the_crane_sensors_streams_and_reports_position_only(
        short: object, tmp_path: Path) -> None:
    """A vendor's CiA 402 drive has no 0x2000-0x2007: the bridge maps the standard 6-byte
    TPDO1 and RPDO1, pairs TPDO1s by order, and leaves the residual unmeasured."""
    eds = plain_eds(tmp_path / "plain402.eds")
    assert not O.has_sensors(O.load_od(1, eds))
    log = Frames()
    run = run_embedded(short, options=fast(), eds=str(eds), logger=log)
    s = run.summary
    assert s.stop_reason is None and s.final_position_error_counts == 0
    assert s.final_position_counts == s.target_position_counts
    assert s.residual_theta is None and s.residual_samples == 0 and s.warnings == []
    assert s.predicted_residual_theta is not None                # the prediction still is
    sizes = {f.arbitration_id: len(f.data) for f in log.frames if f.arbitration_id in
             (0x201, 0x181, 0x281, 0x381)}
    assert sizes == {0x201: 6, 0x181: 6}
    assert s.frames_lost == 0 and s.frames_rejected == 0


def test_a_drive_that_never_boots_is_named_after_a_bounded_time(short: object) -> None:
    channel = f"nobody-{uuid.uuid4().hex[:8]}-virtual"
    bus = can.Bus(interface="virtual", channel=channel)
    spy = can.Bus(interface="virtual", channel=channel)
    try:
        t = time.monotonic()
        s = Bridge(bus, short, options=fast(handshake_timeout_s=0.6, node=3)).run()
        took = time.monotonic() - t
        seen = []
        while (m := spy.recv(timeout=0.05)) is not None:
            seen.append(m)
    finally:
        bus.shutdown()
        spy.shutdown()
    assert "drive node 3 did not boot" in s.stop_reason and s.stopped_at_tick == -1
    assert took < 30.0            # a hang detector: the handshake gives up at 0.6 s
    assert len(seen) == s.frames_sent <= 3            # one NMT reset, one SDO try: no flood
    assert {m.arbitration_id for m in seen} <= {0x000, 0x603}


def test_a_table_beyond_the_drives_own_limits_is_refused_before_it_moves() -> None:
    fast_move = move_table(0.3)
    counts = fast_move.position_counts * 2                 # twice the acceleration
    from msic_hil.master.commission.table import StreamTable

    tab = StreamTable(fast_move.rate, fast_move.counts_per_m, counts)
    s = run_embedded(tab, options=fast()).summary
    assert "exceeds drive 1's limit" in s.stop_reason and s.ticks_streamed == 0


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    env.pop("CAN_INTERFACE", None)
    return subprocess.run([sys.executable, "-c",
                           "from msic_hil.cli.hil import main; main()", *args],
                          capture_output=True, text=True, env=env, timeout=180)


def test_cli_refuses_an_eds_without_an_object_it_needs(header: Path, tmp_path: Path) -> None:
    text = O.eds_path().read_text()
    cut = re.sub(r"\[60C2(sub\d+)?\][^\[]*", "", text)
    eds = tmp_path / "vendor.eds"
    eds.write_text(cut)
    p = _cli("stream", str(header), "--eds", str(eds))
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert p.stderr.startswith("error: eds=0x60C2 missing") and "interpolation" in p.stderr


def test_cli_bitrate_the_stream_exceeds_is_an_error_and_a_tight_one_a_warning(
        header: Path) -> None:
    p = _cli("stream", str(header), "--bitrate", "500000")
    assert p.returncode == 2 and p.stderr.startswith("error: bitrate=500000")
    assert "111%" in p.stderr and "Traceback" not in p.stderr
    p = _cli("stream", str(header), "--bitrate", "700000", "--json", "--settle", "0.2")
    assert p.returncode == 0, p.stderr
    assert "warning: bus load 79%" in p.stderr
    import json

    s = json.loads(p.stdout)
    assert s["warnings"] and s["final_position_error_counts"] == 0
    assert 0.7 < s["bus_load"] <= s["bus_load_estimate"] < 1.0


@pytest.mark.parametrize("args,env,want", [
    (("--interface", "socketcann"), {}, "error: interface=socketcann: one of "),
    ((), {"CAN_INTERFACE": "bogus"}, "error: interface=bogus: one of "),
    (("--bitrate", "0"), {}, "error: bitrate=0"),
    (("--bitrate", "-5"), {}, "error: bitrate=-5"),
    (("--node", "128"), {}, "error: node=128"),
    (("--response-timeout", "nan"), {}, "error: response-timeout=nan"),
    (("--settle", "1e9"), {}, "error: settle=1e+09"),
])
def test_cli_refuses_what_would_stream_wrongly(header: Path, args: tuple[str, ...],
                                               env: dict[str, str], want: str) -> None:
    """A mistyped interface used to stream to the in-process simulation and exit 0."""
    base = dict(os.environ)
    base.pop("CAN_INTERFACE", None)
    base.update(env)
    p = subprocess.run([sys.executable, "-c",
                           "from msic_hil.cli.hil import main; main()", "stream",
                        str(header), *args], capture_output=True, text=True, env=base,
                       timeout=120)
    assert p.returncode == 2 and p.stderr.startswith(want), p.stderr
    assert "Traceback" not in p.stderr and "streaming" not in p.stderr


@pytest.mark.parametrize("args,want", [(("--node", "0"), "error: node=0"),
                                       (("--timeout", "nan"), "error: timeout=nan"),
                                       (("--sync-timeout", "-1"), "error: sync-timeout=-1"),
                                       (("--interface", "socketcann"), "error: interface="),
                                       # a stop floor above a_max, or none: no coasting stop
                                       (("--stop-decel-min", "2"), "error: stop_decel_min=2"),
                                       (("--stop-decel-min", "0"), "error: stop_decel_min=0")])
def test_msic_drive_refuses_bad_options(args: tuple[str, ...], want: str) -> None:
    p = subprocess.run([sys.executable, "-c", "from msic_hil.cli.drive import main; main()", *args],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and p.stderr.startswith(want), p.stderr
    assert "Traceback" not in p.stderr


@pytest.mark.skipif(os.geteuid() != 0, reason="mounting a 200 kB tmpfs needs root")
def test_a_log_on_a_full_filesystem_stops_at_rest_and_what_it_wrote_reads(
        header: Path, tmp_path: Path) -> None:
    mnt = tmp_path / "small"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=200k", "tmpfs", str(mnt)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here")
    try:
        log = mnt / "run.log"
        p = _cli("stream", str(header), "--json", "--log", str(log))
        assert p.returncode == 1 and "Traceback" not in p.stderr, p.stderr
        import json

        s = json.loads(p.stdout)
        assert "the log failed" in s["stop_reason"] and "No space" in s["log_error"]
        assert s["drive_state"] == "switch on disabled"          # quick stop ran to rest
        assert s["final_position_counts"] is not None and s["stopped_at_tick"] > 0
        frames = list(can.LogReader(str(log)))                   # the part written reads
        assert 1000 < len(frames) < s["frames_sent"] + s["frames_received"]
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)


def test_two_ctrl_c_50_ms_apart_still_end_at_rest_with_a_complete_log(
        header: Path, tmp_path: Path) -> None:
    import json
    import signal

    log = tmp_path / "run.log"
    env = dict(os.environ)
    env.pop("CAN_INTERFACE", None)
    p = subprocess.Popen([sys.executable, "-c",
                           "from msic_hil.cli.hil import main; main()", "stream",
                          str(header), "--json", "--log", str(log)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    assert p.stderr is not None and "streaming" in p.stderr.readline()
    time.sleep(2.0)
    p.send_signal(signal.SIGINT)
    time.sleep(0.05)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=120)
    assert p.returncode == 130 and "Traceback" not in err, err
    s = json.loads(out)
    assert "Ctrl-C" in s["stop_reason"] and s["drive_state"] == "switch on disabled"
    frames = list(can.LogReader(str(log)))
    assert len(frames) == s["frames_sent"] + s["frames_received"]
    tpdo1 = [f for f in frames if f.arbitration_id == 0x181][-3:]
    assert len({bytes(f.data)[2:6] for f in tpdo1}) == 1         # at rest: position constant


def test_cli_output_paths_are_checked_before_the_stream(header: Path, tmp_path: Path) -> None:
    """--plot in a missing folder used to fail only after the whole stream, losing it."""
    cases = [("--plot", str(tmp_path / "no" / "run.png"), "error: plot="),
             ("--log", "/proc/run.log", "error: log=/proc/run.log: a path on a real filesystem")]
    ro = tmp_path / "ro"
    ro.mkdir()
    mounted = os.geteuid() == 0 and subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(ro)],
        capture_output=True).returncode == 0
    if mounted:
        cases.append(("--log", str(ro / "run.log"), "error: log="))
    try:
        for opt, path, want in cases:
            t = time.monotonic()
            p = _cli("stream", str(header), opt, path)
            assert p.returncode == 2 and p.stderr.startswith(want), p.stderr
            assert "streaming" not in p.stderr and time.monotonic() - t < 20
    finally:
        if mounted:
            subprocess.run(["umount", str(ro)], capture_output=True)
