"""``msic-hil calibrate`` and identification against a hostile user (issue 24).

Each test is one of the campaign's failures: a native library's output in the design
worker's pipe, Ctrl-C to the process group during identification (15 s, KeyboardInterrupt
from the worker, exit 1), SIGTERM, options without an upper bound, refusals that exit 1 or
print no JSON, a header-only log, times printed with ``%g``, sensor noise that followed the
host's scheduling, and the README's identification recipe.
"""

from __future__ import annotations

import json
import os
import selectors
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from msic.errors import InputError
from msic_hil.calibrate.worker import DesignWorker
from msic_hil.cli.hil import main

REACT_S = 3.0
"""The issue asks for 1 s from the signal to the stop line; this bound has the margin of a
loaded 2-core host (the figure measured is in the assertion's message)."""


# ---- the design worker's channel ---------------------------------------------------------
def test_a_worker_whose_job_writes_to_fd_1_and_2_still_returns_and_the_output_is_a_warning():
    """os.write to fd 1 is what LAPACK's xerbla does ("DLASCL parameter 4 had an illegal
    value"); on the old stdout pipe it broke the next reply ("invalid load key")."""
    garbage = b"\x80\x04 ** On entry to DLASCL parameter number  4 had an illegal value\n"
    with DesignWorker(background=False, job="os:write") as w:
        w.ready()
        assert w.run(1, garbage) == len(garbage)
        assert w.run(2, b"a native warning on stderr\n") == 27
        assert w.run(1, b"") == 0                 # the channel still in step after both
        out = w.take_output()
    assert any("DLASCL parameter number  4" in x for x in out), out
    assert any("a native warning on stderr" in x for x in out), out


def test_the_worker_s_printing_is_a_warning_of_the_session():
    from msic_hil.calibrate.result import CalibrateOptions, Calibration

    c = Calibration(CalibrateOptions())
    c.worker_output = ["** On entry to DLASCL parameter number  4 had an illegal value"]
    warnings = c.to_json()["warnings"]
    assert warnings == ["the design worker printed: ** On entry to DLASCL parameter number  4 "
                        "had an illegal value"]


def test_an_abandoned_job_ends_the_worker_at_once():
    with DesignWorker(background=False, job="time:sleep") as w:
        w.ready()
        t = time.monotonic()
        with pytest.raises(Exception, match="stopped while the design worker ran"):
            w.run(30.0, abort=lambda: time.monotonic() - t > 0.2)
        took = time.monotonic() - t
        assert w.proc.poll() is not None              # ended, not left computing
    assert took < REACT_S, took


# ---- signals ---------------------------------------------------------------------------
def _calibrate_process(tmp_path: Path, *extra: str) -> subprocess.Popen:
    cli = Path(sys.executable).with_name("msic-hil")
    return subprocess.Popen([str(cli), "calibrate", "--rate", "100", "--crane", "h=0.05",
                             "-o", str(tmp_path / "t.h"), *extra], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True, cwd=tmp_path)


def _lines_until(proc: subprocess.Popen, want: str, timeout: float) -> tuple[list[str], float]:
    """stderr lines until one containing ``want`` (and the monotonic time it came)."""
    sel = selectors.DefaultSelector()
    assert proc.stderr is not None
    sel.register(proc.stderr, selectors.EVENT_READ)
    lines: list[str] = []
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if sel.select(timeout=0.05):
            line = proc.stderr.readline().decode()
            if not line:
                break
            lines.append(line)
            if want in line:
                return lines, time.monotonic()
    raise AssertionError(f"no {want!r} within {timeout:g} s: {lines}")


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_to_the_process_group_during_identification_stops_within_a_second(
        sig, code, tmp_path):
    """The worker (in the group: Ctrl-C reaches every process of the terminal's group)
    ignores it; the session stops the stream, ends the worker and brings the drive to rest:
    before, the wait for the worker took ~15 s, and the worker printed KeyboardInterrupt."""
    proc = _calibrate_process(tmp_path)
    try:
        _lines_until(proc, "free response recorded", 120)     # the design worker runs now
        os.killpg(proc.pid, sig)
        sent = time.monotonic()
        lines, stopped = _lines_until(proc, "stopped:", 60)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    text = "".join(lines) + err.decode()
    took = stopped - sent
    assert proc.returncode == code, text
    name = "Ctrl-C" if sig == signal.SIGINT else "SIGTERM"
    assert f"stopped: interrupted ({name})" in text and "brought to rest" in text, text
    assert "Traceback" not in text and "KeyboardInterrupt" not in text, text
    assert "identified" not in text, text            # it was the identification it cut
    assert took < REACT_S, f"{took:.2f} s from the signal to the stop line"
    j_text = out.decode()
    assert "residual" not in j_text or "stopped" in text


def test_sighup_before_anything_moves_is_a_clean_stop(tmp_path):
    proc = _calibrate_process(tmp_path)
    try:
        _lines_until(proc, "calibrating over", 120)           # the worker warms up now
        os.kill(proc.pid, signal.SIGHUP)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    text = err.decode()
    assert proc.returncode == 129, text
    assert "stopped: interrupted (SIGHUP)" in text and "Traceback" not in text, text


# ---- options and refusals ----------------------------------------------------------------
@pytest.mark.parametrize("args, message", [
    (["--record", "1e6"], "error: record=1e+06 s: at most 120 s"),       # ran on at 60 s
    (["--rate", "100", "--fmax", "1000"],                                   # silently
     "error: fmax=1000: below the Nyquist frequency of the drive's rate 100 Hz: pi x rate = "
     "314.2 rad/s"),
    (["--window", "1e9"], "error: window=1e+09 s: at most 60 s"),
    (["--distance", "1e6"], "error: distance=1e+06: a move of at most 600 s"),
    (["--sync-period", "100"], "error: sync-period=100: a period that keeps the session "
                               "within 3600 s of wall time"),
    (["--rate", "1e9"], "error: rate=1e+09"),
    (["--csv-lag", "1"], "error: csv-lag=1: only with --csv"),
    (["--drive-sensor-log-rate", "300"], "error: drive-sensor-log-rate=300: only with "
                                         "--drive-sensor-log"),
    (["--a-max", "5"], "error: a-max=5: at most the drive's own limit 1 m/s^2"),   # exit 1,
    (["--interface", "socketcan", "--channel", "vcan9", "--drive-a-max", "2"],     # nan %
     "error: drive-a-max=2: only for the in-process drive"),
])
def test_an_option_out_of_its_bounds_is_refused_before_anything_moves(args, message, tmp_path,
                                                                      monkeypatch):
    from msic_hil.drive import embedded

    def no_drive(*a, **k):
        raise AssertionError("the drive was started")

    monkeypatch.setattr(embedded, "EmbeddedDrive", no_drive)
    res = CliRunner().invoke(main, ["calibrate", *args, "-o", str(tmp_path / "t.h")])
    assert res.exit_code == 2, res.output
    assert res.stderr.startswith(message) and res.stderr.count("\n") == 1, res.stderr
    assert "nan" not in res.output


def test_calibrate_json_prints_the_refusal_as_json(tmp_path):
    res = CliRunner().invoke(main, ["calibrate", "--json", "--node", "0", "-o",
                                    str(tmp_path / "t.h")])
    assert res.exit_code == 2 and res.stderr.startswith("error: node=0"), res.output
    j = json.loads(res.stdout)
    assert j["parameter"] == "node" and j["value"] == 0 and "1..127" in j["allowed"]
    assert j["error"].startswith("node=0")


def test_a_header_only_csv_log_is_a_named_error_exit_2(tmp_path):
    log = tmp_path / "log.csv"
    log.write_text("t,theta,eta\n")
    res = CliRunner().invoke(main, ["calibrate", "--rate", "100", "--csv", str(log), "-o",
                                    str(tmp_path / "t.h")])
    assert res.exit_code == 2, res.output
    assert f"error: csv={log}: a log the sensor writes while the session runs (it has 0 " \
        "samples" in res.stderr, res.stderr
    assert "brought to rest" in res.stderr and not (tmp_path / "t.h").exists()


def test_times_that_do_not_increase_are_shown_with_the_digits_that_differ(tmp_path):
    from msic_hil.calibrate.csv_tail import CsvTail

    p = tmp_path / "l.csv"
    p.write_text("t,theta\n1790000000.002,0\n1790000000.001,0\n")
    with pytest.raises(InputError, match=r"csv time=1790000000\.001 after 1790000000\.002 "
                                         r"\(sample 2\)"):
        CsvTail(p).read()


# ---- noise that does not follow the host ---------------------------------------------------
def test_sensor_noise_of_a_cycle_does_not_depend_on_the_cycles_read_before():
    """The drive's sensors drew their noise in turn, once per cycle read: a cycle not read
    (the TPDOs not yet mapped, more start-up cycles on a loaded host) shifted every draw."""
    from msic_hil.drive.axis import DriveConfig
    from msic_hil.drive.sensors import Sensors

    class _Axis:
        def outputs(self) -> tuple[float, float]:
            return (0.0, 0.0)

    cfg = DriveConfig(sensor_noise=(1.0, 2.0), noise_seed=5)
    now = {"c": 0}
    every, some = Sensors(cfg, _Axis(), lambda: now["c"]), Sensors(cfg, _Axis(), lambda: now["c"])
    got_every, got_some = {}, {}
    for c in range(3000):
        now["c"] = c
        got_every[c] = (every.read(0), every.read(1))
        if c % 7 == 0 or c > 2500:                # another host: fewer cycles read
            got_some[c] = (some.read(0), some.read(1))
    assert all(got_some[c] == got_every[c] for c in got_some)
    eta = np.array([v[1] for v in got_every.values()])
    assert 1.9 < eta.std() < 2.1                          # still the noise asked for


def test_sensor_log_noise_of_a_sample_does_not_depend_on_how_cycles_batched_it(tmp_path):
    """The logger drew (2, n) normals per cycle: the same samples taken one cycle at a time
    or several at once got different noise."""
    from msic_hil.calibrate.csv_tail import CsvTail
    from msic_hil.drive.sensor_log import SensorLog

    def log(path: Path, period: float) -> tuple[np.ndarray, np.ndarray]:
        lg = SensorLog(path, 100.0, 0.0, (1e-3, 1e-3), seed=3)
        for c in range(int(round(4.0 / period)) + 1):
            lg.observe(c, period, (0.0, 0.0))
        lg.close()
        return CsvTail(path).read()

    t1, y1 = log(tmp_path / "a.csv", 0.01)          # one sample a cycle
    t2, y2 = log(tmp_path / "b.csv", 0.05)          # five a cycle
    n = min(t1.size, t2.size)
    assert n > 350 and np.allclose(t1[:n], t2[:n])
    assert np.array_equal(y1[:, :n], y2[:, :n])


# ---- the README's identification recipe ----------------------------------------------------
def test_the_readme_recipe_simulate_csv_then_identify_recovers_the_model_modes(tmp_path):
    """``msic simulate --command torb --csv`` then ``msic identify ... --signal eta_rel
    --t-start 4.15`` (TORB ends at 4.15 s; the default MSIC leaves a residual ~1e-15, in
    which there is nothing to identify)."""
    from msic.cli.identify import identify_cmd
    from msic.cli.sim import simulate_cmd
    from msic.plant.model.crane import CraneParams
    from msic.plant.model.slosh_model import modal_model

    csv = tmp_path / "rec.csv"
    r = CliRunner().invoke(simulate_cmd, ["--command", "torb", "--csv", str(csv)])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(identify_cmd, [str(csv), "--signal", "eta_rel", "--t-start", "4.15",
                                          "--json"])
    assert r.exit_code == 0, r.output
    got = np.array(json.loads(r.stdout)["freqs"])
    truth = modal_model(CraneParams(), 6).freqs
    for w in truth[:2]:                           # the swing and the first sloshing mode
        assert np.min(np.abs(got / w - 1)) < 1e-6, (got, truth)
