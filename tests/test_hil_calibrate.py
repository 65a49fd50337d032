"""``msic-hil calibrate``: the cancelling move, the design choice, the excitations, and the
session on a virtual drive whose crane the command is not told."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from msic.baselines.torb import torb
from msic.core.cancel import cancel_move
from msic.core.robust import insensitive_range
from msic.errors import DesignError
from msic.plant.model.crane import CraneParams
from msic.plant.model.slosh_model import modal_model
from msic.studies.calibration import choose_design, select_modes
from msic.studies.excitation import chirp
from msic_hil.cli.hil import main
from msic_hil.run.testing import plain_eds

RATE = 1000


def _per_tick(profile, rate: int) -> np.ndarray:
    """The profile's acceleration on each tick from its start (it is tick-aligned)."""
    n = int(round(profile.duration * rate))
    return profile.accel(profile.t[0] + (np.arange(n) + 0.5) / rate)


@pytest.mark.parametrize("distance", [0.0, -1.5])
def test_cancel_move_brings_every_mode_to_rest_by_an_independent_zoh(distance, zoh_residual):
    rng = np.random.default_rng(7)
    w = np.sort(rng.uniform(3.0, 20.0, 3))
    z = np.array([0.0, 0.01, 0.0])
    hist = torb(1.0, 0.4, 1.5).profile
    t0 = round((hist.t[-1] + 3.217) * RATE) / RATE
    mv = cancel_move(hist, w, z, t0, RATE, 1.0, 0.4, distance)
    p = mv.profile
    # on the tick grid, within the limits, at rest at the end, displaced as asked
    assert abs(p.t[0] * RATE - round(p.t[0] * RATE)) < 1e-9
    assert mv.ticks_per_step == round((p.t[1] - p.t[0]) * RATE)
    assert p.a_peak <= 1.0 and np.max(np.abs(p.v_edges)) <= 0.4 * (1 + 1e-12)
    assert abs(p.v_end) < 1e-12 and abs(p.x_end - distance) < 1e-12
    acc = np.concatenate((_per_tick(hist, RATE), np.zeros(round(t0 * RATE) - round(hist.t[-1]
                                                                                   * RATE)),
                          _per_tick(p, RATE)))
    before = zoh_residual(_per_tick(hist, RATE), RATE, w, z, 0.4)
    after = zoh_residual(acc, RATE, w, z, 0.4)
    assert before > 0.05                           # the load swings after the trapezoid
    assert after < 1e-9                            # and is still after the cancelling move
    assert np.all(mv.after < 1e-9 * mv.before)


def test_cancel_move_refuses_a_moving_jib_and_impossible_limits():
    hist = torb(1.0, 0.4, 1.5).profile
    with pytest.raises(DesignError, match="t0"):
        cancel_move(hist, [4.0], None, 1.0, RATE, 1.0, 0.4)
    with pytest.raises(DesignError, match="max_duration"):
        cancel_move(hist, [4.0], None, 6.0, RATE, 1.0, 0.4, distance=-1.5, max_duration=0.5)


def test_choose_design_zv_when_known_and_robust_when_not():
    w, z = np.array([4.65, 6.47]), np.zeros(2)
    sure = choose_design(w, z, [1e-4, 1e-4], 1.0, 0.4, 1.5)
    assert sure.robust == "zv" and "covers" in sure.reason
    unsure = choose_design(w, z, [0.06, 0.06], 1.0, 0.4, 1.5)
    assert unsure.robust != "zv"
    assert unsure.move.T > sure.move.T              # robustness costs time
    # what was chosen covers the uncertainty, by the paper's insensitive range itself
    for wi in w:
        r = insensitive_range(unsure.move.stage.profile, wi, 0.05)
        assert r.lo <= -0.06 and r.hi >= 0.06
    # ZV's own range is narrower than 6 %: that is why it was not chosen
    assert any(lo > -0.06 or hi < 0.06 for lo, hi in unsure.ranges["zv"])
    forced = choose_design(w, z, [0.06, 0.06], 1.0, 0.4, 1.5, robust="zv")
    assert forced.robust == "zv" and forced.reason == "zv as asked"


def test_select_modes_keeps_the_strong_ones():
    amp = np.array([[1.0, 0.5, 0.01, 0.3], [0.02, 1.0, 0.015, 0.001]])
    assert select_modes(amp, 0.02).tolist() == [0, 1, 3]
    assert select_modes(amp, 0.02, max_modes=2).tolist() == [0, 1]
    with pytest.raises(DesignError, match="max_modes"):
        select_modes(amp, 0.02, max_modes=0)


def _lsim_amplitude(profile, w: float) -> float:
    """The free oscillation (zeta 0, p = 1) a profile leaves, by scipy.signal.lsim on 0.1 ms."""
    from scipy import signal

    grid = np.arange(0.0, profile.t[-1] + 0.2, 1e-4)
    _, q, x = signal.lsim(signal.lti([1.0], [1.0, 0.0, w * w]), profile.accel(grid), grid)
    qd = x[-1, 0]          # the state is (q', q) for 1 / (s^2 + w^2)
    return float(np.hypot(q[-1], qd / w))


def test_a_left_out_mode_the_design_would_excite_is_designed_for():
    """A crane's modes after the trapezoid excitation (a noisy session's identification):
    the third carries 1.9 % of eta's strongest, under the 2 % share, the fourth 2.3 %.  The
    move designed for the other three leaves ~7x the third's excitation residual (checked
    here by lsim): predicted 87 % reduction in eta, so it is designed for too."""
    from msic.studies.calibration import design_for_modes, left_ratio
    from msic.studies.excitation import excitation

    w = np.array([4.9319, 7.7383, 18.1025, 24.6179])
    z = np.zeros(4)
    amp = np.array([[0.0589, 0.00582, 2.4e-5, 4.1e-5], [0.00095, 0.00534, 0.0001, 0.000123]])
    u = np.array([4e-5, 2e-4, 3e-3, 2e-3])
    exc = excitation("trapezoid", 1.0, 0.4, 1.5, 100.0)
    assert select_modes(amp).tolist() == [0, 1, 3]
    without = choose_design(w[[0, 1, 3]], z[[0, 1, 3]], u[[0, 1, 3]], 1.0, 0.4, 1.5)
    ratio = left_ratio(without.move, exc, w, z)
    expect = _lsim_amplitude(without.move.profile, w[2]) / _lsim_amplitude(exc, w[2])
    assert ratio[2] == pytest.approx(expect, rel=2e-3) and ratio[2] > 5
    keep, choice, predicted = design_for_modes(amp, w, z, u, exc, 1.0, 0.4, 1.5)
    assert keep.tolist() == [0, 1, 2, 3] and np.all(predicted.reduction >= 0.95)
    assert choice.freqs.tolist() == w.tolist() and predicted.met
    # capped by max_modes: the three strongest stand, and the prediction says what is left
    keep, _, predicted = design_for_modes(amp, w, z, u, exc, 1.0, 0.4, 1.5, max_modes=3)
    assert keep.tolist() == [0, 1, 3] and predicted.reduction[1] < 0.9 and not predicted.met
    assert predicted.left_out(keep) == [2]
    assert predicted.residual[1] == pytest.approx(predicted.per_mode[1, 2], rel=1e-12)


def test_the_modes_designed_are_those_the_still_rule_asks_for_on_the_crane():
    """The built-in crane's 7 modes after the trapezoid excitation, as the closed-form modal
    state gives them (amplitudes as the sensors see them: swing and wall, from the model's
    output coefficients): the rule designs until the predicted residual of every signal is
    at most STILL_FRACTION of what the rigid-body time-optimal move leaves, and a mode
    left out is the weakest.  Checked against the model's own residual after the designed
    move: the prediction is the closed form's, not a ratio's artefact.  A record whose noise
    is above a mode's predicted share does not design for it."""
    from msic.core.modal import modal_state
    from msic.studies.calibration import design_for_modes
    from msic.studies.excitation import excitation
    from msic.studies.still import STILL_FRACTION

    m = modal_model(CraneParams(), 6)
    w, z = m.freqs, np.zeros(m.freqs.size)
    exc = excitation("trapezoid", 1.0, 0.4, 1.5, 1000.0)
    gains = np.abs(np.vstack([m.theta * m.p, m.eta_rel * m.p]))
    amp = gains * modal_state(exc, w, z).amplitude[None, :]
    u = np.full(w.size, 1e-6)
    keep, choice, pred = design_for_modes(amp, w, z, u, exc, 1.0, 0.4, 1.5)
    assert pred.met and np.all(pred.residual <= STILL_FRACTION * pred.reference)
    # fewer modes would not meet it: the first 3 (the paper's) leave 1-2 % of TORB's wall
    three, _, p3 = design_for_modes(amp, w, z, u, exc, 1.0, 0.4, 1.5, max_modes=3)
    assert three.size == 3 and not p3.met and p3.residual[1] > 100 * STILL_FRACTION * \
        p3.reference[1]
    # the prediction is the modal state after the designed move itself
    after = choice.move.state_after(w, z).amplitude * gains
    assert pred.residual == pytest.approx(after.sum(axis=1), rel=1e-9, abs=1e-15)
    # a noise floor above the left-out share: those modes are not asked for
    noisy, _, pn = design_for_modes(amp, w, z, u, exc, 1.0, 0.4, 1.5, noise=p3.residual * 2)
    assert noisy.size <= 3 and pn.met


def test_a_mode_that_is_not_credible_is_neither_designed_for_nor_predicted():
    """A noisy session's artefact beside the swing (3.96 rad/s, zeta 0.99, +-256 %, 3 % of
    theta's strongest): with it the shaped move's prediction was -11500 % and the cancelling
    move left the load swinging (seen).  It is left out; the others are designed as without it."""
    from msic.studies.calibration import credible_modes, design_for_modes
    from msic.studies.excitation import excitation

    w = np.array([3.3345, 3.9622, 10.6584, 19.3084, 24.8704])
    z = np.array([3e-4, 0.99, 0.0, 8e-5, 1.2e-4])
    u = np.array([3e-4, 2.56, 4e-5, 9e-5, 7e-4])
    amp = np.array([[0.0105, 0.00036, 0.0028, 0.00013, 5e-5],
                    [0.0002, 3e-5, 0.0092, 0.0031, 0.0004]])
    assert credible_modes(z, u).tolist() == [True, False, True, True, True]
    exc = excitation("chirp", 1.0, 0.4, 1.5, 100.0)
    keep, choice, predicted = design_for_modes(amp, w, z, u, exc, 1.0, 0.4, 1.5)
    assert 1 not in keep.tolist() and np.all(predicted.reduction >= 0.95)
    alone = design_for_modes(np.delete(amp, 1, axis=1), np.delete(w, 1), np.delete(z, 1),
                             np.delete(u, 1), exc, 1.0, 0.4, 1.5)
    assert choice.freqs.tolist() == alone[1].freqs.tolist() and choice.robust == "zv"
    with pytest.raises(DesignError, match="none credible"):
        design_for_modes(amp[:, [1]], w[[1]], z[[1]], u[[1]], exc, 1.0, 0.4, 1.5)


def test_chirp_within_limits_and_at_rest():
    p = chirp(1.0, 0.4, RATE)
    assert p.a_peak <= 1.0 + 1e-12 and np.max(np.abs(p.v_edges)) <= 0.4 + 1e-12
    assert abs(p.v_end) < 1e-12
    assert max(p.a_peak, np.max(np.abs(p.v_edges)) / 0.4) > 0.999   # one limit reached


def _random_crane(seed: int) -> tuple[float, float]:
    """A fill level and link length drawn in the paper's ranges: h/W 0.1-0.4, l/H 1-4."""
    rng = np.random.default_rng(seed)
    prm = CraneParams()
    return (float(rng.uniform(0.1, 0.4) * prm.W), float(rng.uniform(1.0, 4.0) * prm.H))


@pytest.mark.parametrize("seed", [2026, 7, 31])
def test_calibrate_an_unknown_crane_in_one_command(seed, tmp_path):
    """The crane (seeded) is passed only to the in-process drive's simulator (--crane); the
    session identifies it through the drive's sensor objects, writes the table, and the shaped
    move's residual sloshing is >= 85 % below the excitation's (the paper's Table 2)."""
    h, length = _random_crane(seed)
    table, png = tmp_path / "t.h", tmp_path / "c.png"
    res = CliRunner().invoke(main, ["calibrate", "--rate", "100", "--crane", f"h={h}",
                                    "--crane", f"l={length}", "-o", str(table), "--plot",
                                    str(png), "--json"])
    assert res.exit_code == 0, res.output
    j = json.loads(res.stdout)
    for key in ("modes", "uncertainty", "design", "table", "residual_before",
                "residual_after", "reduction", "plot"):
        assert key in j
    assert j["reduction"]["eta"] >= 0.85 and j["reduction"]["theta"] >= 0.85
    assert j["residual_after"]["eta"] < 0.15 * j["residual_before"]["eta"]
    assert j["verified"] is True
    # the modes found are the drive's crane's (the truth the command never saw)
    truth = modal_model(CraneParams().with_(h=h, l=length), 6).freqs
    for f in j["design"]["freqs"]:
        assert np.min(np.abs(truth / f - 1)) < 1e-3
    assert j["design"]["robust"] in ("zv", "zvd", "ei")
    assert j["stream"]["stop_reason"] is None and j["stream"]["frames_lost"] == 0
    # the session ends where its last move does: the shaped move's distance past the excitation
    assert j["stream"]["final_position_error_counts"] == 0
    assert j["stream"]["target_position_counts"] == 2 * round(1.5 * 1e6)
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    # the table written is a valid msic-codegen header for the identified modes
    from msic_codegen.cli.main import main as codegen

    v = CliRunner().invoke(codegen, ["validate", str(table)])
    assert v.exit_code == 0, v.output
    text = table.read_text()
    assert f"{j['design']['freqs'][0]:.6g}"[:5] in text


def test_a_drive_without_sensors_is_refused_before_any_motion(tmp_path, monkeypatch):
    import msic_hil.cli.calibrate as cli

    def no_bus(*a, **k):                # reaching the bus would mean moving
        raise AssertionError("the bus was opened")

    monkeypatch.setattr(cli, "choose_bus", no_bus)
    res = CliRunner().invoke(main, ["calibrate", "--eds", str(plain_eds(tmp_path / "p.eds")),
                                    "-o", str(tmp_path / "t.h")])
    assert res.exit_code == 2
    assert "error: signal=theta,eta: a drive with the sensor objects 0x2000" in res.stderr
    assert not (tmp_path / "t.h").exists()


@pytest.mark.parametrize("args, word", [
    (["--record", "0"], "record=0"),
    (["--distance", "-1"], "distance=-1"),
    (["--rate", "100.5"], "rate=100.5"),
    (["--window", "nan"], "window=nan"),
    (["--record", "3"], "record=3 s: at least two periods of fmin=2 rad/s: 6.28 s"),
    (["--fmin", "70"], "fmin=70: below fmax=60"),
    (["--max-modes", "0"], "max-modes=0: at least 1"),
    (["--excitation", "sine"], "excitation=sine"),
])
def test_calibrate_bad_input_exits_2(args, word, tmp_path):
    res = CliRunner().invoke(main, ["calibrate", *args, "-o", str(tmp_path / "t.h")])
    assert res.exit_code == 2 and f"error: {word}" in res.stderr, res.output


@pytest.mark.parametrize("args, message", [
    (["--signal", "0x2123"], "signal=0x2123: an object in the drive's EDS"),
    (["--signal", "0x1000"], "signal=0x1000: an object the EDS marks PDO-mappable"),
    (["--signal", "swing"], "signal=swing: one of theta"),
    (["--signal", "theta", "--signal", "eta", "--signal", "0x2002"], "one or two different"),
])
def test_signals_the_drive_cannot_give_are_refused_before_any_motion(args, message, tmp_path,
                                                                    monkeypatch):
    import msic_hil.cli.calibrate as cli

    def no_bus(*a, **k):
        raise AssertionError("the bus was opened")

    monkeypatch.setattr(cli, "choose_bus", no_bus)
    res = CliRunner().invoke(main, ["calibrate", *args, "-o", str(tmp_path / "t.h")])
    assert res.exit_code == 2 and message in res.stderr, res.output


def test_calibrate_on_one_signal_named_by_its_object_index(tmp_path):
    """Only the wall elevation, named as any object of a vendor's EDS would be (0x2001, mapped
    into TPDO2 by the generic path and decoded by its EDS type)."""
    res = CliRunner().invoke(main, ["calibrate", "--rate", "100", "--signal", "0x2001",
                                    "--crane", "h=0.05", "-o", str(tmp_path / "t.h"), "--json"])
    assert res.exit_code == 0, res.output
    j = json.loads(res.stdout)
    assert j["record"]["signals"] == ["0x2001"] and list(j["noise_rms"]) == ["0x2001"]
    assert j["reduction"]["0x2001"] >= 0.85
    truth = modal_model(CraneParams().with_(h=0.05), 6).freqs
    assert np.min(np.abs(truth / j["design"]["freqs"][1] - 1)) < 1e-3


def test_calibrate_with_noisy_sensors_and_a_chirp(tmp_path):
    """Sensor noise 1 mrad / 0.3 mm (about 10 % / 5 % of the residuals), excited by the chirp:
    the identified modes' part of the residual (fit rms) is >= 85 % lower; the max |y| figure
    is at the noise floor, and the warning says so."""
    res = CliRunner().invoke(main, ["calibrate", "--rate", "100", "--excitation", "chirp",
                                    "--crane", "h=0.07", "--crane", "l=0.9",
                                    "--drive-sensor-noise", "0.001,0.0003",
                                    "-o", str(tmp_path / "t.h"), "--json"])
    assert res.exit_code == 0, res.output
    j = json.loads(res.stdout)
    assert j["excitation"]["name"] == "chirp"
    assert j["reduction"]["eta_fit_rms"] >= 0.85 and j["reduction"]["theta_fit_rms"] >= 0.85
    assert 0.0002 < j["noise_rms"]["eta"] < 0.0004           # the noise the drive was given
    # the designed modes (the noise realization depends on the stream's timing, so which weak
    # modes are found besides them may differ from run to run)
    used = j["design"]["modes_used"]
    # with noise the free fit leaves room: the modes are refined with the excitation known
    assert j["uncertainty"]["fit"] == "output-error" and "output-error" in j["modes"]["method"]
    rel = [j["uncertainty"]["relative_90"][i] for i in used]
    assert all(u is not None and 0 < u < 0.05 for u in rel)
    truth = modal_model(CraneParams().with_(h=0.07, l=0.9), 6).freqs
    u90 = [j["uncertainty"]["freqs_90_rad_s"][i] for i in used]
    for f, u in zip(j["design"]["freqs"], u90, strict=True):
        assert np.min(np.abs(truth - f)) < max(3 * u, 1e-3 * f)


def test_a_session_that_misses_a_mode_leaves_the_swing_and_its_verdict_follows_the_figures(
        tmp_path):
    """--fmin above the swing mode (3.33 rad/s here): the table is designed without it and
    the swing is not brought to rest.  What the missed swing leaves depends on its phase when
    the shaped move starts, and in virtual time the ticks around the design still follow the
    host's speed (the design itself no longer does): seen, the identified part of theta fell
    by -1.8 to 0.65 over runs.  So the verdict is checked against the figures: not verified
    (exit 1, said) exactly when a signal fell by less than half."""
    res = CliRunner().invoke(main, ["calibrate", "--rate", "100", "--fmin", "5", "--crane",
                                    "h=0.07", "--crane", "l=0.9", "-o", str(tmp_path / "t.h"),
                                    "--json"])
    j = json.loads(res.stdout)
    assert min(j["design"]["freqs"]) > 5 and (tmp_path / "t.h").exists()
    # the swing, not designed for, is not brought to rest as a designed mode is (>= 97 %)
    assert j["reduction"]["theta"] < 0.9 and j["reduction"]["theta_rms"] < 0.9
    short = min(j["reduction"]["theta_fit_rms"], j["reduction"]["eta_fit_rms"]) < 0.5
    assert j["verified"] is (not short)
    assert res.exit_code == (1 if short else 0), res.output
    assert ("not verified" in res.stderr) is short


@pytest.mark.parametrize("history, ff", [("position actual", False), ("targets", False),
                                         ("position actual", True)])
def test_a_lagging_drive_is_fitted_on_its_position_actual(history, ff, tmp_path, monkeypatch):
    """The in-process drive's position loop at 100 rad/s: the axis lags its targets by ~10 ms,
    and the load moves with the axis.  The fits take its motion from 0x6064 (TPDO1): the
    output-error fit is taken and every designed mode is near the truth (1.5 u90).  Told
    the targets instead (the motion commanded), the residual check refuses that fit.  The
    moves themselves go through the loop too: the velocity feed-forward (0x60B1) takes most
    of its lag out of them."""
    import msic_hil.calibrate.session as cal
    from msic_hil.sim.residual import axis_profile

    if history == "targets":
        monkeypatch.setattr(cal, "_history", lambda br, o: (axis_profile(
            np.asarray(br.targets[:], float), o.counts_per_m, o.rate), "targets"))
    res = CliRunner().invoke(main, ["calibrate", "--rate", "100", "--drive-bandwidth", "100",
                                    "--crane", "h=0.035", "--crane", "l=0.31",
                                    "--drive-sensor-noise", "0.001,0.0003",
                                    "-o", str(tmp_path / "t.h"), "--json"]
                             + (["--velocity-ff"] if ff else []))
    assert res.exit_code == 0, res.output
    j = json.loads(res.stdout)
    if history == "targets":
        assert j["record"]["history"] == "targets"
        assert j["uncertainty"]["fit"] == "free-response"
        return
    assert j["record"]["history"] == "position actual 0x6064"
    assert j["uncertainty"]["fit"] == "output-error"
    truth = modal_model(CraneParams().with_(h=0.035, l=0.31), 6).freqs
    for i in j["design"]["modes_used"]:
        f, u = j["modes"]["freqs"][i], j["uncertainty"]["freqs_90_rad_s"][i]
        # (measured over 18 runs: at most 0.8 u90; the noise realization follows the timing)
        assert np.min(np.abs(truth - f)) < 1.5 * u, (f, u, truth)
    # measured over 6-8 runs each: eta 0.92-0.95 / theta 0.97 without, 0.94-0.98 / 0.995 with
    assert j["reduction"]["eta_fit_rms"] >= 0.85 and j["reduction"]["theta_fit_rms"] >= 0.85
    if ff:
        assert j["reduction"]["theta_fit_rms"] >= 0.985


def test_a_session_in_virtual_time_is_the_same_on_a_slow_host(tmp_path, monkeypatch):
    """The planner's work between the record and the cancelling move (the modal state
    observed, the move planned ahead of the stream) took host time while the stream ran
    on in virtual time: the state was observed at tick 13172 on an idle host and 13943 on
    a loaded one, and every figure after moved with it.  Here the sensors' gains and the
    observer are made 0.4 s slower each (hundreds of virtual ticks): the session must not
    notice."""
    import time

    import msic.plant.identification.modal_observer as mo

    def run(name: str) -> dict:
        res = CliRunner().invoke(main, ["calibrate", "--rate", "100", "-o",
                                        str(tmp_path / f"{name}.h"), "--json"])
        assert res.exit_code == 0, res.output
        return json.loads(res.stdout)

    fast = run("fast")

    def slowed(real):
        def slow(*args, **kwargs):
            time.sleep(0.4)
            return real(*args, **kwargs)
        return slow

    for name in ("observe_state", "sensor_gains"):
        monkeypatch.setattr(mo, name, slowed(getattr(mo, name)))
    slow_run = run("slow")
    for key in ("reduction", "residual_after", "rest_before_shaped"):
        assert slow_run[key] == fast[key], key
    assert slow_run["design"]["state_observed_at_tick"] == \
        fast["design"]["state_observed_at_tick"]
    assert slow_run["stream"]["ticks_total"] == fast["stream"]["ticks_total"]
    assert (tmp_path / "slow.h").read_text() == (tmp_path / "fast.h").read_text()
