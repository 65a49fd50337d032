"""The comparison: every row, the paper's section 4.3 ordering, playback, the S-curve, the CLI."""

import json
import os

import numpy as np
import pytest
from click.testing import CliRunner

from msic.baselines.scurve import jerk_from_first_mode, scurve
from msic.baselines.torb import torb
from msic.cli.main import main
from msic.core.modal import normalized_residual
from msic.core.nominal import NOMINAL_FREQS
from msic.core.profile import Profile
from msic.errors import MsicError
from msic.grid.playback import sampled_profile
from msic.plant.model.crane import CraneParams
from msic.plant.model.slosh_model import modal_model
from msic.studies.comparators import CompareSpec
from msic.studies.compare import compare

W3 = NOMINAL_FREQS
RATE = 1000.0
FAST_ROWS = ("TORB", "ZV", "ZVD", "EI", "MMZV", "TOZV", "S-curve", "MSIC-ZV", "MSIC-ZVD",
             "MSIC-ZV@rate", "MSIC-ZVD@rate", "optimal", "optimal-jerk")
ON_GRID = ("MSIC-ZV@rate", "MSIC-ZVD@rate", "optimal", "optimal-jerk")


@pytest.fixture(scope="module")
def plant():
    return modal_model(CraneParams.from_ratios(0.1, 3.0), 6)


@pytest.fixture(scope="module")
def nominal(plant):
    """The paper's nominal case (its FFT frequencies, v_f = 0.4, d = 1.5) on our plant."""
    return compare(CompareSpec(W3, a_max=1.0, v_max=0.4, distance=1.5, rate=RATE, model=plant,
                               rows=FAST_ROWS))


def test_every_row_is_a_rest_to_rest_move(nominal):
    assert [r.name for r in nominal.rows] == list(FAST_ROWS)
    for r in nominal.rows:
        assert r.ok, r.error
        assert r.profile.x_end == pytest.approx(1.5, abs=1e-9), r.name
        assert abs(r.profile.v_end) < 1e-9, r.name
        assert r.a_peak <= 1.0 + 1e-12, r.name
        if r.v_peak > 0.4 * (1 + 1e-9):          # said in the notes, never hidden
            assert "passes v_max" in r.note, r.name
        if r.name != "MSIC-ZVD":                   # the designer checks a_max, not v_max
            assert r.v_peak <= 0.4 * (1 + 1e-3), r.name
        assert r.penalty == pytest.approx(r.T / nominal.T_torb - 1.0)
        assert r.T >= nominal.T_torb - 1e-12               # TORB is the rigid-body optimum
        assert len(r.residual) == len(r.residual_sampled) == 3
        assert r.theta_rms > 0 and r.eta_rms > 0 and r.eta_peak >= r.eta_rms
        assert r.design_time_s >= 0


def test_zero_vibration_flag_is_earned(nominal):
    for r in nominal.rows:
        if r.zero_vibration:
            assert max(r.residual) <= 1e-9, r.name
        else:
            assert r.name in ("TORB", "EI", "S-curve")
            assert max(r.residual) > 1e-6, r.name


def test_commands_designed_on_the_grid_are_at_rest_as_played(nominal):
    for r in nominal.rows:
        if r.name in ON_GRID:
            ticks = r.profile.t * RATE                     # every switch on a tick
            assert np.max(np.abs(ticks - np.round(ticks))) < 1e-6, r.name
            assert r.zero_vibration_sampled and max(r.residual_sampled) <= 1e-9, r.name
            assert r.T_sampled == pytest.approx(r.T, abs=1e-12), r.name
        elif r.zero_vibration:
            # continuous designs: playback moves their off-grid switches, ~1e-7..1e-6 left
            assert not r.zero_vibration_sampled and max(r.residual_sampled) > 1e-9, r.name
        else:
            assert not r.zero_vibration_sampled, r.name


def test_optimal_is_the_shortest_zero_vibration_command_at_the_rate(nominal):
    opt = nominal.row("optimal")
    at_rate = [r for r in nominal.rows if r.zero_vibration_sampled and r.name != "optimal"]
    assert {r.name for r in at_rate} == {"MSIC-ZV@rate", "MSIC-ZVD@rate", "optimal-jerk"}
    for r in at_rate:
        assert opt.T <= r.T, r.name
    for r in nominal.rows:
        if r.zero_vibration and r.name != "optimal":
            # continuous commands can be shorter only by what the grid costs: TOZV, the
            # continuous time-optimal stage, by under a tick of stage and a tick of cruise
            assert opt.T <= r.T + (2 / RATE if r.name == "TOZV" else 0.0), r.name
    tozv = nominal.row("TOZV")
    assert opt.tau_a <= np.ceil(tozv.tau_a * RATE - 1e-9) / RATE + 1e-12
    assert opt.tau_a <= 0.95 * nominal.row("MSIC-ZV").tau_a
    assert opt.tau_a <= 0.95 * nominal.row("MSIC-ZV@rate").tau_a


@pytest.mark.parametrize("seed", range(6))
def test_optimal_beats_the_tick_exact_msic_on_random_modes(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 4))
    w = tuple(np.sort(rng.uniform(2.0, 20.0, n)) * (1 + 0.05 * np.arange(n)))
    z = tuple(rng.uniform(0.0, 0.05, n))
    c = compare(CompareSpec(w, z, a_max=float(rng.uniform(0.5, 2.0)), v_max=0.5, distance=2.0,
                            rate=500.0, rows=("MSIC-ZV@rate", "optimal")))
    msic, opt = c.row("MSIC-ZV@rate"), c.row("optimal")
    assert msic.ok and opt.ok, (msic.error, opt.error)
    assert msic.zero_vibration_sampled and opt.zero_vibration_sampled
    assert opt.T <= msic.T and opt.tau_a <= msic.tau_a


def test_optimal_jerk_keeps_the_s_curves_jerk_and_is_at_rest(nominal):
    oj, sc = nominal.row("optimal-jerk"), nominal.row("S-curve")
    j = jerk_from_first_mode(1.0, min(W3))
    a = np.concatenate(([0.0], oj.played.accel(oj.played.t[:-1] + 0.5 / RATE), [0.0]))
    assert np.max(np.abs(np.diff(a))) * RATE <= j * (1 + 1e-9)
    assert max(oj.residual_sampled) <= 1e-9 and max(sc.residual_sampled) > 0.1
    assert oj.eta_rms < sc.eta_rms and oj.residual_eta < sc.residual_eta
    assert oj.n_switches < 100                       # jerk changes, like the S-curve's count


def test_the_optimal_rows_serve_a_distance_no_stage_fits(plant):
    """Issue 27 item 8, the paper's section 4.3 move (v_max 1.4, d 4): the jerk-limited
    optimal stage covers 4.2 m alone, so the row is built as one LP over the whole move: it
    ends at d at rest, within the S-curve's jerk, every designed mode at rest (the closed
    form of Eq. 3-4 on the played ticks, not the row's own figure), and says how it was
    built; a row that is built claims zero vibration only because it has it."""
    from msic.core.modal import modal_state

    rate = 200.0
    c = compare(CompareSpec(W3, a_max=1.0, v_max=1.4, distance=4.0, rate=rate,
                            rows=("optimal-jerk", "optimal")))
    oj = c.row("optimal-jerk")
    assert oj.ok, oj.error
    assert "whole-move variant" in oj.note and "whole-move" not in c.row("optimal").note
    p = oj.played
    assert p.x_end == pytest.approx(4.0, rel=1e-9) and abs(p.v_end) <= 1e-9
    a = np.concatenate(([0.0], p.accel(p.t[:-1] + 0.5 / rate), [0.0]))
    assert np.max(np.abs(np.diff(a))) * rate <= jerk_from_first_mode(1.0, min(W3)) * (1 + 1e-9)
    st = modal_state(p, np.asarray(W3), np.zeros(3))
    assert np.max(st.amplitude * np.asarray(W3) / 1.4) <= 1e-9
    assert oj.zero_vibration and oj.zero_vibration_sampled
    assert oj.T > c.row("optimal").T


def test_insensitive_ranges_are_reported(nominal):
    zvd, zv = nominal.row("MSIC-ZVD"), nominal.row("MSIC-ZV")
    for (lo_d, hi_d), (lo, hi) in zip(zvd.insensitive, zv.insensitive, strict=True):
        assert lo_d <= lo and hi_d >= hi          # the derivative rows widen every range
    assert nominal.row("S-curve").insensitive is None


def test_json_rows_have_the_contract_keys(nominal):
    rows = json.loads(json.dumps([r.to_dict() for r in nominal.rows]))
    for d in rows:
        for key in ("name", "T", "tau_a", "zero_vibration", "residual_sampled", "eta_rms",
                    "design_time_s", "zero_vibration_sampled"):
            assert key in d
        assert "profile" not in d


@pytest.mark.parametrize("name", ["MMZV", "TOZV"])
def test_switch_counts(nominal, name):
    r = nominal.row(name)
    assert r.n_switches >= 4 and r.min_interval > 0


def test_section_4_3_ordering_on_our_plant(plant):
    """v_f = 1.4 m/s, d = 4 m, four modes as the paper: T(TOZV) < T(MSIC) < T(MMZV)."""
    w4 = tuple(plant.freqs[:4])
    c = compare(CompareSpec(w4, a_max=1.0, v_max=1.4, distance=4.0, rate=RATE, model=plant,
                            rows=("TORB", "MMZV", "TOZV", "MSIC-ZV", "optimal")))
    tozv, msic, mmzv = c.row("TOZV"), c.row("MSIC-ZV"), c.row("MMZV")
    assert tozv.T < msic.T < mmzv.T
    # MMZV does not use the full acceleration: it is at a_max for a small part of its stages,
    # TOZV for all of them
    assert mmzv.t_at_a_max < 0.2 * 2 * mmzv.tau_a
    assert tozv.t_at_a_max == pytest.approx(2 * tozv.tau_a, rel=1e-6)
    # all three and the optimal command cut the sloshing against TORB
    for r in (tozv, msic, mmzv, c.row("optimal")):
        assert r.eta_rms < 0.5 * c.row("TORB").eta_rms


def test_default_rows_and_the_optional_ones():
    assert "optimal-ZVD" not in CompareSpec(W3).wanted()
    assert "optimal-whole" not in CompareSpec(W3).wanted()
    both = CompareSpec(W3, optimal_zvd=True, whole_move=True).wanted()
    assert both[-2:] == ("optimal-ZVD", "optimal-whole")


def test_optimal_zvd_row_is_at_least_as_robust_as_msic_zvd():
    c = compare(CompareSpec(W3, rate=200.0, rows=("MSIC-ZVD", "optimal-ZVD")))
    ref, mine = c.row("MSIC-ZVD"), c.row("optimal-ZVD")
    assert mine.tau_a <= ref.tau_a
    for (lo_r, hi_r), (lo, hi) in zip(ref.insensitive, mine.insensitive, strict=True):
        assert lo <= lo_r + 1e-9 and hi >= min(hi_r, 1.0) - 1e-9
    assert max(mine.residual_sampled) <= 1e-9


def test_failed_rows_are_reported_not_replaced():
    c = compare(CompareSpec(W3, v_max=1.4, distance=1.0, rows=("TOZV", "MSIC-ZV")))
    tz = c.row("TOZV")
    assert not tz.ok and "distance" in tz.error and tz.T is None
    assert c.row("MSIC-ZV").ok
    # a row that was not built claims nothing: TOZV is zero-vibration when it is built
    assert tz.zero_vibration is False and c.row("MSIC-ZV").zero_vibration is True


def test_bad_spec():
    with pytest.raises(MsicError, match="rows"):
        CompareSpec(W3, rows=("nope",))
    with pytest.raises(MsicError, match="a_max"):
        CompareSpec(W3, a_max=-1.0)


# ------------------------------------------------------------------ playback

def test_playback_is_exact_on_the_grid():
    rng = np.random.default_rng(4)
    a = rng.uniform(-1, 1, 300)
    prof = Profile(np.arange(301) / 200.0, a)
    played = sampled_profile(prof, 200.0)
    np.testing.assert_allclose(played.a, a, atol=1e-12)
    np.testing.assert_allclose(played.t, prof.t, atol=1e-15)


def test_playback_off_grid_keeps_velocity_at_every_tick():
    prof = torb(1.0, 0.4, 1.5).profile.then(Profile(np.array([0.0, 0.0123]),
                                                     np.array([0.0])))
    shifted = Profile(prof.t + 0.00037, prof.a, x0=0.0)
    rate = 1000.0
    played = sampled_profile(shifted, rate)
    edges = played.t
    np.testing.assert_allclose(played.velocity(edges), shifted.velocity(edges), atol=1e-12)
    # positions: at most |jump| T_s^2 / 8 per switch off the grid
    t, c = shifted.jumps()
    bound = np.sum(np.abs(c)) / rate**2 / 8
    assert np.max(np.abs(played.position(edges) - shifted.position(edges))) <= bound + 1e-15
    assert played.duration >= shifted.duration


# ------------------------------------------------------------------ S-curve

def test_scurve_rise_time_is_one_period_when_a_max_is_reached():
    w1 = W3[0]
    j = jerk_from_first_mode(1.0, w1)
    sc = scurve(1.0, 1.4, 4.0, j)
    assert sc.durations[0] == pytest.approx(2 * np.pi / w1, rel=1e-9)
    prof = sc.profile
    assert prof.x_end == pytest.approx(4.0, abs=1e-9)
    assert abs(prof.v_end) < 1e-12 and sc.v_peak <= 1.4 * (1 + 1e-12)
    res = normalized_residual(prof, W3, None, 1.4)
    assert res[0] < 1e-6                      # a one-period ramp notches the first mode
    assert res[1] > 1e-3                      # and only it: "smooth it and hope"
    # the 10 kHz representation has converged: a finer grid changes nothing that matters
    fine = normalized_residual(scurve(1.0, 1.4, 4.0, j, 40_000.0).profile, W3, None, 1.4)
    np.testing.assert_allclose(fine, res, rtol=1e-5, atol=1e-9)


def test_scurve_without_reaching_a_max_leaves_the_first_mode_ringing():
    sc = scurve(1.0, 0.4, 1.5, jerk_from_first_mode(1.0, W3[0]))
    assert sc.a_peak < 1.0
    assert normalized_residual(sc.profile, W3, None, 0.4)[0] > 0.1


# ------------------------------------------------------------------ CLI

ROWS = "TORB,MSIC-ZV,optimal"


def test_cli_json():
    res = CliRunner().invoke(main, ["compare", "--rows", ROWS, "--json"])
    assert res.exit_code == 0, res.output
    rows = json.loads(res.output)
    assert [r["name"] for r in rows] == ROWS.split(",")
    assert rows[2]["zero_vibration"] and max(rows[2]["residual_sampled"]) <= 1e-9
    assert rows[0]["eta_rms"] > rows[1]["eta_rms"]


def test_cli_table_and_plot(tmp_path):
    out = tmp_path / "cmp.png"
    res = CliRunner().invoke(main, ["compare", "--rows", ROWS, "--plot", str(out),
                                    "--v-max", "1.4", "--distance", "4"])
    assert res.exit_code == 0, res.output
    for name in ROWS.split(","):
        assert name in res.output
    assert "T_TORB=4.2571" in res.output
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert os.listdir(tmp_path) == ["cmp.png"]           # written atomically, no temp left


def test_cli_freqs_without_simulation():
    res = CliRunner().invoke(main, ["compare", "--freqs", "4.707,6.275,10.98", "--no-sim",
                                    "--rows", "MSIC-ZV", "--json"])
    assert res.exit_code == 0, res.output
    row = json.loads(res.output)[0]
    assert row["eta_rms"] is None and row["tau_a"] == pytest.approx(1.3848, abs=1e-4)


@pytest.mark.parametrize("args,msg", [
    (["--a-max", "-1"], "a_max"),
    (["--freqs", "4,abc"], "freqs"),
    (["--design-modes", "99"], "design_modes"),
    (["--rows", "TORB,nope"], "rows"),
    (["--rate", "0"], "rate"),
    (["--plot", "/nonexistent/dir/x.png"], "plot"),
])
def test_cli_bad_input(args, msg):
    res = CliRunner().invoke(main, ["compare", "--rows", "TORB", *args])
    assert res.exit_code == 2
    assert res.output.startswith("error:") and msg in res.output


def test_cli_row_failure_is_said_and_strict_exits():
    args = ["compare", "--rows", "TOZV,MSIC-ZV", "--v-max", "1.4", "--distance", "1",
            "--no-sim"]
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 0
    assert "warning: TOZV: distance=1" in res.output and "not built" in res.output
    res = CliRunner().invoke(main, [*args, "--strict"])
    assert res.exit_code == 2 and "error: TOZV" in res.output


def test_cli_time_limit_is_said():
    res = CliRunner().invoke(main, ["compare", "--rows", "optimal", "--rate", "50000",
                                    "--time-limit", "0.001", "--no-sim", "--strict"])
    assert res.exit_code == 2
    assert "time_limit" in res.output and "raise --time-limit" in res.output


# ------------------------------------------------------------------ the wall on every mode

def test_every_row_is_judged_on_the_wall_and_swing_of_every_mode(nominal, plant):
    """Designed from 3 modes, judged on all 7: the residual is each mode's envelope summed
    (checked here from the simulator's own modal state), the bound on any later record."""
    from msic.plant.model.simulate import simulate

    for r in nominal.rows:
        assert r.all_modes == 7, r.name
        assert r.wall_peak_all_modes_m == r.eta_peak_move, r.name
        assert r.swing_peak_all_modes_rad == r.theta_peak_move, r.name
        T = r.played.duration
        end = simulate(plant, r.played, [T])
        amp = np.hypot(end.q[:, 0], end.qdot[:, 0] / plant.freqs)      # undamped envelopes
        assert r.wall_residual_all_modes_m == pytest.approx(
            float(np.abs(plant.eta_rel) @ amp), rel=1e-9, abs=1e-15), r.name
        assert r.swing_residual_all_modes_rad == pytest.approx(
            float(np.abs(plant.theta) @ amp), rel=1e-9, abs=1e-15), r.name
        free = simulate(plant, r.played, T + np.arange(1, 20_001) / RATE)
        seen = float(np.max(np.abs(free.eta_rel)))
        assert seen <= r.wall_residual_all_modes_m * (1 + 1e-9) + 1e-15, r.name
        assert seen >= 0.8 * r.wall_residual_all_modes_m, r.name
    for d in (r.to_dict() for r in nominal.rows):
        for key in ("wall_residual_all_modes_m", "swing_residual_all_modes_rad",
                    "wall_peak_all_modes_m", "swing_peak_all_modes_rad", "all_modes",
                    "shaper_freq_rad_s"):
            assert key in d
    for name in ON_GRID:
        r = nominal.row(name)
        # at rest on the designed modes as played, not at the wall: modes 4-7 ring
        assert max(r.residual_sampled) <= 1e-9 and r.wall_residual_all_modes_m > 1e-5, name


def test_cli_judges_on_the_wall_and_names_who_beats_the_firmware():
    res = CliRunner().invoke(main, ["compare", "--rows", "MZV-fw,EI-fw,MSIC-ZV@rate,optimal",
                                    "--design-modes", "5", "--rate", "250"])
    assert res.exit_code == 0, res.output
    assert "on all 7 modes of the crane model" in res.output
    assert "shorter than every firmware shaper and stiller at the wall: MSIC-ZV@rate, " \
           "optimal" in res.output
    section = res.output.split("on all 7 modes of the crane model")[1].split("residual per")[0]
    mzv = next(line for line in section.splitlines() if line.strip().startswith("MZV-fw"))
    assert float(mzv.split()[-1]) == pytest.approx(4.6509, rel=2e-3)     # tuned to (rad/s)
    assert float(mzv.split()[3]) > 0.5                                 # mm left at the wall


def test_compare_designs_from_the_modes_that_leave_the_load_still_by_default(plant):
    """Issue 27 item 6: --design-modes auto (the default) designs every row from the plant's
    lowest modes whose MSIC, as played, leaves at most 0.01 % of TORB's wall and swing
    residual on all 7 modes (6 here); one mode fewer does not (the row's figures from the
    plant simulator). The MSIC and the optimal command are shorter than every firmware
    shaper row and leave less at the wall."""
    rows_ = "TORB,MSIC-ZV,MSIC-ZV@rate,optimal,MZV-fw,EI-fw,2HUMP-EI-fw,3HUMP-EI-fw"
    res = CliRunner().invoke(main, ["compare", "--rows", rows_, "--json"])
    assert res.exit_code == 0, res.output
    rows = {r["name"]: r for r in json.loads(res.output)}
    mc = rows["TORB"]["mode_choice"]
    assert all(r["design_modes"] == 6 and r["mode_choice"] == mc for r in rows.values())
    assert mc["n_modes"] == 6 and mc["n_model"] == 7 and mc["met"]
    assert [m["mode"] for m in mc["left_out"]] == [7]
    torb_wall = rows["TORB"]["wall_residual_all_modes_m"]
    torb_swing = rows["TORB"]["swing_residual_all_modes_rad"]
    at_rate = rows["MSIC-ZV@rate"]
    assert at_rate["wall_residual_all_modes_m"] <= 1e-4 * torb_wall
    assert at_rate["swing_residual_all_modes_rad"] <= 1e-4 * torb_swing
    assert at_rate["wall_residual_all_modes_m"] == pytest.approx(mc["wall_residual_m"],
                                                                 rel=1e-6)
    fewer = compare(CompareSpec(tuple(plant.freqs[:5]), tuple(plant.zetas[:5]), rate=RATE,
                                model=plant, rows=("MSIC-ZV@rate",))).row("MSIC-ZV@rate")
    assert fewer.wall_residual_all_modes_m > 1e-4 * torb_wall
    fw = [rows[n] for n in ("MZV-fw", "EI-fw", "2HUMP-EI-fw", "3HUMP-EI-fw")]
    for name in ("MSIC-ZV", "optimal"):
        r = rows[name]
        assert all(r["T"] < f["T"] for f in fw), name
        assert all(r["wall_residual_all_modes_m"] < f["wall_residual_all_modes_m"]
                   for f in fw), name
    text = CliRunner().invoke(main, ["compare", "--rows", "TORB,MSIC-ZV", "--rate", "250"])
    assert text.exit_code == 0, text.output
    assert text.output.startswith("--design-modes auto: designed from the lowest 6 of the "
                                  "plant's 7 modes")
    assert "not designed from: 36.79" in text.output


@pytest.mark.parametrize("cmd", [["simulate"], ["sweep", "--n", "3"]])
def test_design_modes_auto_is_refused_where_nothing_chooses(cmd):
    res = CliRunner().invoke(main, [*cmd, "--design-modes", "auto"])
    assert res.exit_code == 2, res.output
    assert "design_modes=auto" in res.output and "msic compare" in res.output


def test_firmware_rows_without_a_model_are_tuned_on_the_designed_modes():
    res = CliRunner().invoke(main, ["compare", "--freqs", "4.707,6.275,10.98", "--no-sim",
                                    "--rows", "EI-fw,MSIC-ZV", "--json"])
    assert res.exit_code == 0, res.output
    ei, msic = json.loads(res.output)
    assert "largest normalized residual of the designed modes" in ei["note"]
    assert ei["wall_residual_all_modes_m"] is None and ei["all_modes"] is None
    assert 4.0 < ei["shaper_freq_rad_s"] < 11.0
    # one frequency cannot notch 4.7 and 11 rad/s: the best balances the two worst modes
    worst = sorted(ei["residual_sampled"])
    assert worst[-1] < 0.5 and worst[-1] == pytest.approx(worst[-2], rel=1e-3)
    assert max(msic["residual"]) < 1e-9
    help_ = "".join(CliRunner().invoke(main, ["compare", "--help"]).output.split())
    assert all(name in help_ for name in ("MZV-fw", "EI-fw", "2HUMP-EI-fw", "3HUMP-EI-fw"))
