"""Two processes on a real SocketCAN bus: msic-drive and msic-hil stream over vcan0.

Run inside ``../shared/vcan-vm/run`` where this machine's kernel has no
SocketCAN (see .ci/vcan_tests.sh).  Both speak CANopen; the SYNC comes from
the kernel's broadcast manager (``--sync kernel``, the socketcan default) at
a period the emulated guest's two Python processes keep up with: the bridge
sends each target up to 4 SYNCs ahead, naming its SYNC (0x2007), so a stall
of the emulator up to 4 periods costs nothing (sent only after each SYNC, at
25 ms 3 windows of 4438 were missed there, and at 50 ms an RPDO still left
51 ms after its SYNC).  A missed window is bridged by the drive and shows in
missed_deadlines / frames_lost, and the end state then differs.
No wall-clock assertions: the drive steps in virtual time, so the end state
is exact: on the target count, the residual equal to the offline prediction.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from msic_hil.master.commission.table import load_table

CHANNEL = os.environ.get("MSIC_VCAN", "vcan0")
SYNC_PERIOD = os.environ.get("MSIC_VCAN_SYNC_PERIOD", "0.05")


def _vcan_reason() -> str | None:
    if not hasattr(socket, "AF_CAN"):
        return "this Python has no AF_CAN socket support"
    if not Path(f"/sys/class/net/{CHANNEL}").exists():
        return (f"no {CHANNEL} here (modprobe vcan; ip link add dev {CHANNEL} type vcan; "
                f"ip link set up {CHANNEL}), or run .ci/vcan_tests.sh, which uses the "
                "../shared/vcan-vm guest")
    try:
        s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
        s.bind((CHANNEL,))
        s.close()
    except OSError as exc:
        return f"cannot open {CHANNEL}: {exc}"
    return None


pytestmark = [pytest.mark.vcan,
              pytest.mark.skipif(_vcan_reason() is not None, reason=str(_vcan_reason()))]


def _cmd(script: str, module: str) -> list[str]:
    exe = Path(sys.executable).parent / script
    return [str(exe)] if exe.exists() else [sys.executable, "-c",
                                            f"from {module} import main; main()"]


def _with_drive(master_args: list[str], *drive_args: str) -> tuple[dict, dict]:
    """msic-drive (``drive_args`` added) and ``msic-hil MASTER_ARGS`` as two processes on the
    bus: their JSON."""
    drive = subprocess.Popen(
        _cmd("msic-drive", "msic_hil.cli.drive")
        + ["--interface", "socketcan", "--channel", CHANNEL, "--node", "1", "--once", "--json",
           "--sync-timeout", "60", "--timeout", "360", *drive_args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert drive.stderr is not None
        ready = drive.stderr.readline()           # printed once its bus is open
        assert "msic-drive node 1" in ready, ready + drive.stderr.read()
        master = subprocess.run(_cmd("msic-hil", "msic_hil.cli.hil") + master_args,
                                capture_output=True, text=True, timeout=360)
        assert master.returncode == 0, master.stderr + master.stdout
        d_out, d_err = drive.communicate(timeout=120)
    finally:
        if drive.poll() is None:
            drive.kill()
    assert drive.returncode == 0, d_err
    return json.loads(master.stdout), json.loads(d_out)


def _drive_and_bridge(header: Path, *bridge_args: str,
                      drive_args: tuple[str, ...] = ()) -> tuple[dict, dict]:
    """msic-drive and ``msic-hil stream HEADER ...`` as two processes on the bus: their JSON."""
    return _with_drive(["stream", str(header), "--interface", "socketcan", "--channel", CHANNEL,
                        "--json", "--heartbeat-timeout", "5", *bridge_args], *drive_args)


@pytest.fixture(scope="module")
def header(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One table for both tests, made once (numpy and scipy take the guest ~20 s to import):
    100 Hz int32 counts with its run-time planner, so the stream is 508 ticks (the default
    1 kHz table is 5081, and every tick costs the guest a SYNC period)."""
    path = tmp_path_factory.mktemp("vcan") / "drive_table.h"
    # three modes: the protocol is what is proved here; --plant-modes auto's choice is made
    # again wherever the header is regenerated (the drive, the bridge), which the emulator
    # takes minutes for (the resident test 61 s -> 201 s)
    subprocess.run(_cmd("msic-codegen", "msic_codegen.cli.main") + [
        "--rate", "100", "--units", "counts", "--distance-range", "0.005,1.5",
        "--plant-modes", "3", "-o", str(path)], check=True, capture_output=True, timeout=300)
    return path


def test_drive_and_bridge_as_two_processes_on_vcan(header: Path, tmp_path: Path) -> None:
    log = tmp_path / "run.blf"
    # the drive's own watchdog at 10 SYNCs: the emulated guest stalls both processes for
    # 0.1 s and more now and then (a watchdog fault at tick 48 was seen at 25 ms and 3)
    s, d = _drive_and_bridge(header, "--log", str(log), "--response-timeout", "60",
                             "--settle", "0.3", "--sync-period", SYNC_PERIOD,
                             drive_args=("--watchdog", "10"))
    tab = load_table(header)
    assert s["stopped_at_tick"] is None, s
    assert s["sync_source"] == "kernel" and s["emcy"] == [] and s["missed_deadlines"] == 0, s
    assert s["frames_lost"] == 0 and s["frames_rejected"] == 0, (s, d)
    # the end state: on the target count, every settle sample read, residual = prediction
    assert s["final_position_counts"] == s["target_position_counts"] == tab.position_counts[-1]
    assert s["final_position_error_counts"] == 0 and s["final_following_error_counts"] == 0
    assert s["residual_samples"] == s["settle_ticks"] > 0
    assert s["drive_state"] == "switch on disabled" and s["residual_theta"] > 0
    assert abs(s["residual_eta"] - s["predicted_residual_eta"]) <= 1e-9
    assert abs(s["residual_theta"] - s["predicted_residual_theta"]) <= 1e-9
    assert d["state"] == "switch on disabled" and d["frames_rejected"] == 0
    assert d["nmt_state"] == "OPERATIONAL" and d["emcy"] == []
    assert d["frames_lost"] == 0 and d["position_counts"] == s["target_position_counts"]
    import can

    frames = list(can.LogReader(str(log)))
    assert len(frames) == s["frames_sent"] + s["frames_received"]


@pytest.mark.skipif(not os.environ.get("MSIC_VCAN_RESIDENT"), reason=(
    "opt-in (MSIC_VCAN_RESIDENT=1 .ci/vcan_tests.sh): the drive's own tick runs in the "
    "emulator's real time and took 61 s to over 360 s there on the same host (the same "
    "resident protocol over CANopen runs in process, tests/test_hil_resident.py)"))
def test_resident_move_between_two_processes_on_vcan(header: Path) -> None:
    """The drive process loads the table by SDO, builds it with the host's C compiler, and
    plays a move of 0.1 m on its own tick; the bridge process only commands and monitors.
    The table is at 100 Hz: the drive's own tick is real time, and at 1 kHz its catch-up
    takes the emulated guest's CPU from the bridge (the walk then times out)."""
    # SYNC at 10 Hz (it only monitors in mode -1) and 300 s per handshake: in the guest both
    # processes answer a SYNC's frames seconds late when its CPU is short (walk steps of
    # 2.6 s seen, and a 120 s handshake timed out once in three runs)
    s, _ = _drive_and_bridge(header, "--mode", "resident", "--distance", "-100000",
                             "--response-timeout", "300", "--settle", "0.3",
                             "--sync-period", "0.1")
    assert s["stopped_at_tick"] is None and s["emcy"] == [], s
    assert s["final_position_error_counts"] == 0
    assert s["final_position_counts"] == s["target_position_counts"]
    # the drive's own settle-window figure: every tick, whatever the guest's timing did
    assert s["residual_samples"] == s["settle_ticks"] > 0
    assert abs(s["residual_theta"] - s["predicted_residual_theta"]) <= 1e-9 * max(
        s["predicted_residual_theta"], 1e-12) + 1e-15
    assert abs(s["residual_eta"] - s["predicted_residual_eta"]) <= 1e-9 * max(
        s["predicted_residual_eta"], 1e-12) + 1e-15
