"""``msic-hil calibrate --csv``: a drive without the crane's sensors, an external sensor's log.

The in-process drive's crane is drawn at random (seeded) and passed only to it; its
sensor log (hil/drive/sensor_log.py: the crane sampled at the logger's own instants, 173 Hz,
its own noise, a clock that reads 1.7e9 + 0.123456 s at the drive's first cycle) is
all the session reads: TPDO2/3 carry no sensor objects.  The log's clock is found from
the data; it is checked against the only thing the test knows of it: stream tick 0 is a
drive cycle, so its time on the log's clock is clock0 plus a whole number of periods.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from msic.plant.model.crane import CraneParams
from msic.plant.model.slosh_model import modal_model
from msic_hil.calibrate.csv_tail import CsvTail
from msic_hil.cli.hil import main
from msic_hil.drive.sensor_log import SensorLog

CLOCK0 = 1.7e9 + 0.123456


def _crane(seed: int) -> tuple[float, float]:
    rng = np.random.default_rng(seed)
    prm = CraneParams()
    return (float(rng.uniform(0.1, 0.4) * prm.W), float(rng.uniform(1.0, 4.0) * prm.H))


def _log_args(log) -> list[str]:
    return ["--drive-sensor-log", str(log), "--drive-sensor-log-rate", "173",
            "--drive-sensor-log-clock", repr(CLOCK0), "--drive-sensor-log-noise",
            "0.0005,0.0002", "--csv", str(log)]


@pytest.mark.parametrize("seed, jitter, drift", [(11, 0.0, 0.0), (2026, 0.0, 0.0),
                                                 (7, 0.6, 0.0), (8, 0.0, 250.0)])
def test_calibrate_from_an_external_log_on_its_own_clock(seed, jitter, drift, tmp_path):
    """jitter: each sample late by up to 0.6 of its period, stamped as taken (an irregular
    log: its free response is resampled for the free fit, the other fits take its stamps).
    drift: the log's clock runs 250 ppm fast (found with the delay; unfound, it cost 5-10 %
    of the reduction at 100-300 ppm)."""
    h, length = _crane(seed)
    table, log = tmp_path / "t.h", tmp_path / "log.csv"
    res = CliRunner().invoke(main, ["calibrate", "--rate", "100", "--crane", f"h={h}",
                                    "--crane", f"l={length}", *_log_args(log), "-o",
                                    str(table), "--plot", str(tmp_path / "c.png"), "--json",
                                    "--drive-sensor-log-jitter", str(jitter),
                                    "--drive-sensor-log-drift", str(drift)])
    assert res.exit_code == 0, res.output
    j = json.loads(res.stdout)
    src = j["signal_source"]
    assert src["source"] == "csv" and src["columns"] == ["theta", "eta"]
    assert abs(src["log_rate_hz"] - 173) < (1e-3 if not jitter else 0.2)   # its own clock
    assert src["resampled"] is (jitter > 0)
    # the delay, to a fraction of a tick: clock0 + a whole number of 10 ms periods (on the
    # log's clock: 1 + drift its seconds per drive second)
    ticks = (src["delay_s"] - CLOCK0) * 100 / (1 + drift * 1e-6)
    assert abs(ticks - round(ticks)) < 0.05, ticks
    assert abs(src["clock_rate_ppm"] - drift) < 4 * src["clock_rate_std_ppm"] + 1
    assert src["clock_rate_std_ppm"] < 50
    assert src["delay_std_s"] is not None and src["delay_std_s"] < 1e-3
    lo, hi = src["delay_range_s"]
    assert lo <= src["delay_s"] <= hi
    # (the jittered log's refinement is refused by the 1.25x residual check in about a third
    # of runs: its modes are then the free fit's, its clock the joint fit's all the same)
    assert j["uncertainty"]["fit"] == "output-error" or jitter > 0
    # the log is noisy (0.5 mrad / 0.2 mm): the identified modes' part of the residual is
    # the figure (max |y| after the shaped move is the noise floor's, as with noisy objects)
    assert j["reduction"]["eta_fit_rms"] >= 0.85 and j["reduction"]["theta_fit_rms"] >= 0.85
    assert 0.00015 < j["noise_rms"]["eta"] < 0.00025       # the noise the log was given
    assert j["verified"] is True
    truth = modal_model(CraneParams().with_(h=h, l=length), 6).freqs
    # each designed mode within its uncertainty (a weak one, added because the shaped move
    # would excite it, is known only to its u90: seen 2 % off for a 36.8 rad/s mode)
    for i in j["design"]["modes_used"]:
        f, u = j["modes"]["freqs"][i], j["uncertainty"]["freqs_90_rad_s"][i]
        assert np.min(np.abs(truth - f)) < max(1.5 * (u or 0.0), 2e-3 * f), (f, u, truth)
    assert j["stream"]["stop_reason"] is None
    # the log holds every sample the logger took, through the end of the session
    t, y = CsvTail(log).read()
    assert np.allclose(np.diff(t), 1 / 173, atol=2e-6 + jitter / 173) and y.shape == (2, t.size)
    # (log seconds: its last sample is past the session's last tick on its own clock)
    assert t[-1] > src["delay_s"] + j["stream"]["ticks_streamed"] / 100 * (1 + drift * 1e-6) - 0.05


def test_a_plain_cia402_drive_is_calibrated_from_the_log(tmp_path):
    """The user's case: a vendor's plain CiA 402 drive (an EDS without the sensor objects and
    the SYNC counter), refused without a signal, calibrated from the external log."""
    from msic_hil.run.testing import plain_eds

    eds, log = plain_eds(tmp_path / "p.eds"), tmp_path / "log.csv"
    res = CliRunner().invoke(main, ["calibrate", "--rate", "100", "--eds", str(eds),
                                    "--crane", "h=0.05", "--crane", "l=0.4", *_log_args(log),
                                    "-o", str(tmp_path / "t.h"), "--json"])
    assert res.exit_code == 0, res.output
    j = json.loads(res.stdout)
    assert j["signal_source"]["source"] == "csv" and j["verified"] is True
    assert j["reduction"]["eta_fit_rms"] >= 0.85 and j["reduction"]["theta_fit_rms"] >= 0.85


@pytest.mark.parametrize("swinging, message", [
    (True, "error: csv="),                 # a response, but not to this session's moves
    (False, "error: record=no oscillation found"),            # noise alone
])
def test_a_log_that_is_not_this_sessions_is_refused_and_the_drive_stops_at_rest(
        swinging, message, tmp_path):
    old = tmp_path / "old.csv"
    lg = SensorLog(old, 173.0, 5.0, (1e-4, 1e-4))
    for c in range(6000):                      # a finished log (another session's)
        s = c * 0.01
        lg.observe(c, 0.01, (0.01 * np.sin(4.1 * s) * swinging, 0.002 * np.sin(9.3 * s)
                             * swinging))
    lg.close()
    res = CliRunner().invoke(main, ["calibrate", "--rate", "100", "--csv", str(old), "-o",
                                    str(tmp_path / "t.h")])
    assert res.exit_code == 2, res.output
    assert message in res.stderr
    assert "brought to rest" in res.stderr and "no table written" in res.stderr
    assert not (tmp_path / "t.h").exists()


def test_a_latency_that_leaves_too_little_record_names_csv_lag(tmp_path):
    log = tmp_path / "log.csv"
    res = CliRunner().invoke(main, ["calibrate", "--rate", "100", *_log_args(log),
                                    "--csv-lag", "7", "-o", str(tmp_path / "t.h")])
    assert res.exit_code == 2, res.output
    assert "error: csv-lag=7 s: a latency that leaves at least half the record" in res.stderr
    assert not (tmp_path / "t.h").exists()


@pytest.mark.parametrize("args, message", [
    (["--csv", "{tmp}/none.csv"], "csv={tmp}/none.csv: a readable CSV log"),
    (["--csv", "{tmp}/log.csv", "--signal", "phi"],
     "csv column=phi: one of the log's columns ['t', 'theta', 'eta']"),
    (["--csv", "{tmp}/log.csv", "--csv-time", "time"],
     "csv column=time: one of the log's columns"),
    (["--csv", "{tmp}/log.csv", "--csv-lag", "0"], "csv-lag=0"),
    (["--drive-sensor-log", "{tmp}/x.csv", "--interface", "socketcan", "--channel", "vcan9"],
     "drive-sensor-log={tmp}/x.csv: the in-process drive's"),
    (["--drive-sensor-log", "{tmp}/x.csv", "--drive-sensor-log-rate", "-5"],
     "sensor-log-rate=-5"),
])
def test_bad_log_options_are_refused_before_any_motion(args, message, tmp_path, monkeypatch):
    from msic_hil.drive import embedded

    (tmp_path / "log.csv").write_text("t,theta,eta\n0.0,0,0\n")
    real = embedded.EmbeddedDrive

    def no_drive(*a, **k):                  # starting the drive would mean moving
        raise AssertionError("the drive was started")

    monkeypatch.setattr(embedded, "EmbeddedDrive", no_drive)
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    res = CliRunner().invoke(main, ["calibrate", *args, "-o", str(tmp_path / "t.h")])
    assert res.exit_code == 2, res.output
    assert "error: " + message.replace("{tmp}", str(tmp_path)) in res.stderr
    assert real is not None and not (tmp_path / "t.h").exists()


def test_the_tail_reads_complete_lines_as_they_come(tmp_path):
    p = tmp_path / "l.csv"
    p.write_text("t, theta ,eta\n0.0,1,2\n0.5,3,")
    tail = CsvTail(p, columns=("eta",))
    t, y = tail.read()
    assert t.tolist() == [0.0] and y.tolist() == [[2.0]]      # the partial line waits
    with open(p, "a") as f:
        f.write("4\n1.0,5,6\n")
    t, y = tail.read()
    assert t.tolist() == [0.0, 0.5, 1.0] and y.tolist() == [[2.0, 4.0, 6.0]]
    assert tail.wait_until(1.0, 0.1)[0].size == 3
    with pytest.raises(TimeoutError, match=r"did not reach t=2\.000000 s within 0\.05 s "
                                           r"\(its last sample: 1\.000000\)"):
        tail.wait_until(2.0, 0.05)


@pytest.mark.parametrize("body, message", [
    ("0.0,1,2\n0.1,x,3\n", r"csv=.*lines 2\.\.3: 3 comma-separated numbers a line"),
    ("0.0,1,2\n0.0,1,2\n", r"csv time=0 after 0 \(sample 2\): strictly increasing"),
    ("0.0,1,nan\n", "finite numbers"),
])
def test_a_bad_line_is_named(body, message, tmp_path):
    from msic.errors import InputError

    p = tmp_path / "l.csv"
    p.write_text("t,theta,eta\n" + body)
    with pytest.raises(InputError, match=message):
        CsvTail(p).read()


def test_a_jittered_log_is_stamped_as_taken(tmp_path):
    p = tmp_path / "l.csv"
    lg = SensorLog(p, 50.0, 1.7e9, jitter=0.9)
    for c in range(300):
        lg.observe(c, 0.01, (0.25 * c * 0.01, 0.0))
    lg.close()
    t, y = CsvTail(p).read()
    late = (t - 1.7e9) * 50 - np.round((t - 1.7e9) * 50 - 0.45)
    assert np.all((late > -1e-3) & (late < 0.9 + 1e-3)) and np.ptp(late) > 0.5   # irregular
    assert np.allclose(y[0], 0.25 * (t - 1.7e9), atol=2e-6)       # each at its own instant


def test_the_sensor_log_samples_between_cycles_on_its_own_clock(tmp_path):
    # a ramp in theta: the logger's linear samples between cycles are exact on it
    p = tmp_path / "l.csv"
    lg = SensorLog(p, 30.0, 100.01, drift_ppm=50.0)
    for c in range(200):
        lg.observe(c, 0.01, (0.5 * c * 0.01, -1.0))
    lg.close()
    t, y = CsvTail(p).read()
    drive_t = (t - 100.01) / (1 + 50e-6)
    # (to the stamps' microseconds)
    assert np.allclose(y[0], 0.5 * drive_t, atol=1e-6) and np.all(y[1] == -1.0)
    assert np.allclose(np.diff(t), 1 / 30, atol=1e-6) and t[0] >= 100.01
    assert t[-1] <= 100.01 + 1.99 * (1 + 50e-6) + 1e-9
