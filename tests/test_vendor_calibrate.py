"""The whole user loop on a drive that is not ours (issue 25): ``msic-hil calibrate --csv
LOG --eds VENDOR.eds`` through a shelf slave with a crane behind its axis.

The drive is ``tests/vendor_slave.py``'s slave serving a published EDS, unedited: no
sensor objects, no 0x2000 objects of ours, no 0x1006, no RTR, its own quick-stop option,
bit 12 low after enabling, a following lag.  Behind its axis hangs a crane (a seeded
random rope length and fill level, known to the test alone), driven by the axis' actual
position, stepped here with scipy's zero-order hold (not the virtual drive's stepper).
An external logger samples the crane at its own rate on its own clock (a Unix time),
with its own noise, into the CSV the session reads: the only view of the load it has.

The verdict is checked against the load itself: the crane's true modal state after the
session (every mode it has, identified or not) against the free response the excitation
left.
"""

from __future__ import annotations

import json
import sys
import uuid
from pathlib import Path

import can
import numpy as np
import pytest
from click.testing import CliRunner
from scipy.signal import cont2discrete

from msic.plant.model.crane import CraneParams
from msic.plant.model.slosh_model import modal_model
from msic_hil.cli import calibrate as calibrate_cli
from msic_hil.cli import hil as cli
from msic_hil.drive.sensor_log import SensorLog
from msic_hil.protocol.busopen import BusChoice

sys.path.insert(0, str(Path(__file__).parent))
from vendor_slave import SHELF, ShelfEds, SlaveConfig, VendorSlave  # noqa: E402

NODE = 3
RATE = 100.0                 # the ROS-I EDS's own 0x60C2 default is 10 ms
COUNTS_PER_M = 1e6
CLOCK0 = 1.7e9 + 0.4321      # the logger's clock at the slave's first cycle
NOISE = (5e-4, 2e-4)         # the logger's: rad, m


class Crane:
    """Swing and 6 sloshing modes (``modal_model``), one zero-order-hold step per period
    with the axis' acceleration over it; the true wall elevation bound from the state."""

    def __init__(self, h: float, length: float, period: float) -> None:
        m = modal_model(CraneParams().with_(h=h, l=length), 6)
        self.freqs, self.theta_c, self.eta_c = m.freqs, m.theta, m.eta_rel
        n = m.freqs.size
        a = np.zeros((2 * n, 2 * n))
        a[::2, 1::2] = np.eye(n)
        a[1::2, ::2] = -np.diag(m.freqs ** 2)
        b = np.zeros((2 * n, 1))
        b[1::2, 0] = m.p
        ad, bd, *_ = cont2discrete((a, b, np.eye(2 * n), np.zeros((2 * n, 1))), period,
                                   method="zoh")
        self.ad, self.bd = ad, bd[:, 0]
        self.x = np.zeros(2 * n)
        self.envelope: list[float] = []
        """Per step: the sum over modes of each one's wall elevation amplitude (m)."""

    def step(self, accel: float) -> tuple[float, float]:
        self.x = self.ad @ self.x + self.bd * accel
        q, qd = self.x[::2], self.x[1::2]
        amp = np.hypot(q, qd / self.freqs)
        self.envelope.append(float(np.abs(self.eta_c) @ amp))
        return float(self.theta_c @ q), float(self.eta_c @ q)


class CraneSlave(VendorSlave):
    """The vendor slave with the crane behind its axis and the logger watching the crane."""

    def __init__(self, eds: Path, bus: can.BusABC, crane: Crane, log: SensorLog) -> None:
        self.crane: Crane | None = None        # the slave's power-on steps nothing
        super().__init__(eds, bus, SlaveConfig(node=NODE))
        self.crane, self.log, self.cycles = crane, log, 0

    def _step(self, demand: float) -> None:
        before = self.p[1]
        super()._step(demand)
        if self.crane is None:
            return
        accel = (self.p[0] - 2 * self.p[1] + before) / self.period ** 2 / COUNTS_PER_M
        outputs = self.crane.step(accel)
        self.cycles += 1
        self.log.observe(self.cycles, self.period, outputs)


class Spy:
    def __init__(self, channel: str) -> None:
        self.bus = can.Bus(interface="virtual", channel=channel)
        self.frames: list[can.Message] = []

    def sdo_objects(self) -> set[int]:
        while (m := self.bus.recv(timeout=0.0)) is not None:
            self.frames.append(m)
        return {m.data[1] | m.data[2] << 8 for m in self.frames
                if m.arbitration_id == 0x600 + NODE and len(m.data) == 8}


@pytest.mark.parametrize("entry, seed", [(SHELF[0], 11), (SHELF[1], 2026)],
                         ids=["ros-industrial-csp", "technosoft-ip"])
def test_calibrate_through_a_vendor_drive_from_an_external_log_ends_verified(
        entry: ShelfEds, seed: int, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(seed)
    prm = CraneParams()
    h, length = float(rng.uniform(0.1, 0.4) * prm.W), float(rng.uniform(1.0, 4.0) * prm.H)
    channel = f"vcal-{uuid.uuid4().hex[:8]}"
    crane = Crane(h, length, 1.0 / RATE)
    log = SensorLog(tmp_path / "log.csv", rate=173.0, clock0=CLOCK0, noise=NOISE, seed=seed)
    slave = CraneSlave(entry.path, can.Bus(interface="virtual", channel=channel), crane, log)
    spy = Spy(channel)
    slave.boot()
    monkeypatch.setattr(calibrate_cli, "choose_bus",
                        lambda *a: BusChoice("virtual", channel, None, False))
    try:
        r = CliRunner().invoke(cli.main, [
            "calibrate", "--node", str(NODE), "--eds", str(entry.path), "--rate", f"{RATE:g}",
            "--counts-per-m", f"{COUNTS_PER_M:g}", "--csv", str(tmp_path / "log.csv"),
            "--sync-period", "0.002", "-o", str(tmp_path / "table.h"), "--json"])
        objects = spy.sdo_objects()
    finally:
        slave.close()
        log.close()
        spy.bus.shutdown()
    assert r.exception is None or isinstance(r.exception, SystemExit), r.exception
    assert r.exit_code == 0, r.stderr[-3000:]
    j = json.loads(r.stdout)
    assert "Traceback" not in r.stderr
    assert j["verified"] is True and j["signal_source"]["source"] == "csv"
    assert j["stream"]["drive_mode"] == ("csp" if entry is SHELF[0] else "ip")
    assert j["stream"]["stop_reason"] is None and j["stream"]["drive_state"] \
        == "switch on disabled"
    # the slave was left at rest and disabled, and nothing of ours was asked of it
    assert slave.state == "switch on disabled" and slave.p[0] == slave.p[1]
    assert not [i for i in objects if 0x2000 <= i < 0x6000], sorted(objects)
    # the session's own figures: sloshing and swing 85 % below the excitation's
    red = j["reduction"]
    assert red["eta_fit_rms"] >= 0.85 and red["eta_rms"] >= 0.85, red
    assert red["theta_fit_rms"] >= 0.85, red
    # the load's own: every mode of the crane (7; the session saw what the log showed),
    # after the shaped move against the largest the excitation left
    env = np.array(crane.envelope)
    before, after = env.max(), env[-1]
    assert after <= 0.15 * before, (after, before)
    # the designed modes are the crane's: each within 1 % of a true mode
    for w in j["design"]["freqs"]:
        assert np.min(np.abs(crane.freqs - w) / w) < 0.01, (w, crane.freqs)
