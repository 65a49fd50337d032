"""Bounds on sloshing and swing during the move: the optimal digital command with --eta-max.

Every check plays the command through the crane model's own simulator
(msic.plant.model.simulate, the closed-form modal response), not the LP's rows.
"""

import numpy as np
import pytest
from click.testing import CliRunner

from msic.cli.main import main
from msic.core.modal import normalized_residual
from msic.errors import DesignError, InputError, MsicError
from msic.grid.optimal import OptimalOptions, SpillBound, optimal_move
from msic.grid.optimal_spill import spill_ok
from msic.grid.playback import sampled_profile
from msic.plant.model.crane import CraneParams
from msic.plant.model.simulate import simulate
from msic.studies.comparators import CompareSpec
from msic.studies.compare import compare

N_MODES = 3


@pytest.fixture(scope="module")
def crane():
    """The default crane (the paper's Table 1) and its modal model, 3 lowest modes designed."""
    from msic.plant.model.slosh_model import modal_model

    return modal_model(CraneParams())


def peaks(model, profile, rate):
    """|eta| and |theta| at every tick of the move, simulated (not the LP's rows)."""
    t = np.arange(round(profile.duration * rate) + 1) / rate
    r = simulate(model, profile, t)
    return float(np.max(np.abs(r.eta_rel))), float(np.max(np.abs(r.theta)))


def bounded(crane, v_max, d, rate, frac, whole=False, theta=True):
    sub = crane.first(N_MODES)
    w, z = sub.freqs, sub.zetas
    free = optimal_move(w, 1.0, v_max, d, rate, z, whole=whole)
    eta0, th0 = peaks(sub, free.profile, rate)
    sb = SpillBound.of(sub, frac * eta0, frac * th0 if theta else None)
    mv = optimal_move(w, 1.0, v_max, d, rate, z, OptimalOptions(spill=sb), whole=whole)
    return sub, free, sb, mv


@pytest.mark.parametrize("v_max,d,rate,whole", [(0.4, 1.5, 1000.0, False),
                                                (1.4, 4.0, 250.0, False),
                                                (0.4, 1.5, 100.0, True)])
def test_within_bounds_and_at_rest(crane, v_max, d, rate, whole):
    sub, free, sb, mv = bounded(crane, v_max, d, rate, 0.8, whole)
    eta, th = peaks(sub, mv.profile, rate)
    assert eta <= sb.eta_max * (1 + 1e-9)
    assert th <= sb.theta_max * (1 + 1e-9)
    # the unbounded optimum breaks a bound, so the bound costs ticks
    e0, t0 = peaks(sub, free.profile, rate)
    assert e0 > sb.eta_max and mv.n > free.n
    played = sampled_profile(mv.profile, rate)
    assert np.max(normalized_residual(played, sub.freqs, sub.zetas, mv.v_cruise)) <= 1e-9
    assert played.v_end == pytest.approx(0.0, abs=1e-12)
    assert played.x_end == pytest.approx(d, rel=1e-9)
    assert np.max(np.abs(mv.a)) <= 1.0 + 1e-12
    assert np.max(np.abs(played.velocity(played.t))) <= v_max * (1 + 1e-9)


def test_damped_modes_and_json_keys():
    """With modal damping (the pole's decay and the 1 - i zeta / beta gain) the simulated
    peaks still meet the bounds; compare's JSON rows carry the peaks during the move."""
    import json

    from msic.plant.model.slosh_model import modal_model

    sub = modal_model(CraneParams(), zetas=0.03).first(N_MODES)
    free = optimal_move(sub.freqs, 1.0, 0.4, 1.5, 100.0, sub.zetas)
    e0, t0 = peaks(sub, free.profile, 100.0)
    sb = SpillBound.of(sub, 0.6 * e0, 0.9 * t0)
    mv = optimal_move(sub.freqs, 1.0, 0.4, 1.5, 100.0, sub.zetas, OptimalOptions(spill=sb))
    e, t = peaks(sub, mv.profile, 100.0)
    assert e <= sb.eta_max * (1 + 1e-9) and t <= sb.theta_max * (1 + 1e-9)
    played = sampled_profile(mv.profile, 100.0)
    assert np.max(normalized_residual(played, sub.freqs, sub.zetas, mv.v_cruise)) <= 1e-9
    res = CliRunner().invoke(main, ["compare", "--rows", "TORB", "--rate", "100",
                                    "--eta-max", "0.002", "--json"])
    assert res.exit_code == 0, res.output
    rows = {r["name"]: r for r in json.loads(res.stdout)}
    assert set(rows) == {"TORB", "optimal-spill"}
    assert rows["TORB"]["eta_peak_move"] > 0.002 and rows["TORB"]["theta_peak_move"] > 0
    assert rows["optimal-spill"]["error"] is None


def test_fewest_ticks(crane):
    """One tick fewer cannot meet the bound: the tightest bound there is above it."""
    from msic.grid.optimal_search import TickSearch
    from msic.grid.optimal_spill_search import tightest

    sub, _, sb, mv = bounded(crane, 0.4, 1.5, 200.0, 0.7)
    st = mv.stage
    s = TickSearch(sub.freqs, sub.zetas, 1.0, 0.4, 0.4, 200.0, OptimalOptions(spill=sb))
    lam, a = tightest(s, st.n - 1)
    assert a is None and lam > 1.0
    lam, a = tightest(s, st.n)
    assert a is not None and lam <= 1.0


def test_fewest_ticks_through_the_half_rate_answer(crane):
    """At 500 Hz the search starts from the 250 Hz answer (its ticks played twice taken as
    feasible with no LP, the count below it asked yes-or-no): still the fewest ticks, as
    the lambda LP says one tick fewer is out of bounds."""
    from msic.grid.optimal_search import TickSearch
    from msic.grid.optimal_spill_search import tightest

    sub, _, sb, mv = bounded(crane, 1.4, 4.0, 500.0, 0.8)
    st = mv.stage
    s = TickSearch(sub.freqs, sub.zetas, 1.0, 1.4, 1.4, 500.0, OptimalOptions(spill=sb))
    lam, a = tightest(s, st.n - 1)
    assert a is None and lam > 1.0
    lam, a = tightest(s, st.n)
    assert a is not None and lam <= 1.0 and spill_ok(sub.freqs, sub.zetas, sb, a, 1 / 500.0)


def test_fewest_ticks_of_the_whole_move_through_the_half_rate_answer(crane):
    """The whole-move variant at 250 Hz starts from its 125 Hz answer the same way: within
    the bounds at every tick (simulated), and one tick fewer is out of bounds."""
    from msic.grid.optimal_search import TickSearch
    from msic.grid.optimal_spill_search import tightest

    sub, free, sb, mv = bounded(crane, 0.4, 1.5, 250.0, 0.8, whole=True)
    assert free.n >= 500                           # the half-rate start is taken
    eta, th = peaks(sub, mv.profile, 250.0)
    assert eta <= sb.eta_max * (1 + 1e-9) and th <= sb.theta_max * (1 + 1e-9)
    s = TickSearch(sub.freqs, sub.zetas, 1.0, 0.4, 0.4, 250.0, OptimalOptions(spill=sb), 1.5)
    lam, a = tightest(s, mv.n - 1)
    assert a is None and lam > 1.0
    assert tightest(s, mv.n)[1] is not None


@pytest.mark.parametrize("v_max,d,rate", [(0.4, 1.5, 500.0), (1.4, 4.0, 250.0)])
def test_no_longer_than_any_command_within_the_bounds(crane, v_max, d, rate):
    """In msic compare, on the paper's nominal move and on its section 4.3 move (v_max 1.4,
    d 4): every row whose peaks during the move are within the bounds is no shorter than
    optimal-spill (designed on all the model's modes: the rows' peaks are on the same
    model)."""
    sub = crane.first(N_MODES)
    rows = ("TORB", "ZV", "ZVD", "EI", "S-curve", "MSIC-ZV", "MSIC-ZVD", "MSIC-ZV@rate",
            "MSIC-ZVD@rate", "optimal", "optimal-jerk", "optimal-spill")
    cmp = compare(CompareSpec(tuple(sub.freqs), a_max=1.0, v_max=v_max, distance=d,
                              rate=rate, model=sub, rows=rows, spill=True))
    sp = cmp.row("optimal-spill")
    assert sp.ok, sp.error
    eta_b, th_b = float(sp.note.split("|eta| <= ")[1].split(" mm")[0]) * 1e-3, None
    th_b = np.radians(float(sp.note.split("|theta| <= ")[1].split(" deg")[0]))
    # the bounds printed to 4 digits: the row meets them to that
    assert sp.eta_peak_move <= eta_b * (1 + 1e-3) and sp.theta_peak_move <= th_b * (1 + 1e-3)
    within = [r for r in cmp.rows if r.ok and r.name != "optimal-spill"
              and r.eta_peak_move <= eta_b * (1 - 1e-3) and r.theta_peak_move <= th_b * (1 - 1e-3)]
    assert within, "no other command within MSIC-ZV's peaks"
    for r in within:
        assert sp.T <= r.T + 1e-12, r.name
    assert sp.T < cmp.row("MSIC-ZV").T


def test_too_tight_names_the_tightest(crane):
    sub = crane.first(N_MODES)
    sb = SpillBound.of(sub, 1e-5, None)
    with pytest.raises(DesignError) as exc:
        optimal_move(sub.freqs, 1.0, 0.4, 1.5, 100.0, sub.zetas, OptimalOptions(spill=sb))
    msg = str(exc.value)
    assert "eta_max" in msg and "tightest bound found" in msg
    tight = float(msg.split("eta_max >= ")[1].split(" m")[0])
    assert tight > 1e-5
    # the bound it names is met (to its printed digits)
    sb2 = SpillBound.of(sub, tight * 1.0001, None)
    mv = optimal_move(sub.freqs, 1.0, 0.4, 1.5, 100.0, sub.zetas, OptimalOptions(spill=sb2))
    assert peaks(sub, mv.profile, 100.0)[0] <= tight * 1.0001 * (1 + 1e-9)


def test_bad_bounds(crane):
    sub = crane.first(2)
    with pytest.raises(InputError):
        SpillBound((1.0,), (1.0,), (1.0,))
    with pytest.raises(InputError):
        SpillBound.of(sub, -1.0)
    with pytest.raises(DesignError):
        SpillBound((1.0, 2.0), None, (1.0, 1.0), eta_max=1e-3)
    with pytest.raises(MsicError):       # coefficients for 2 modes, 3 designed
        optimal_move(crane.freqs[:3], 1.0, 0.4, 1.5, 100.0,
                     options=OptimalOptions(spill=SpillBound.of(sub, 1e-3)))


@pytest.mark.parametrize("args", [["--freqs", "4.7,6.3", "--eta-max", "0.001"],
                                  ["--no-sim", "--theta-max", "0.05"]])
def test_cli_needs_a_crane_model(args):
    res = CliRunner().invoke(main, ["compare", "--rows", "TORB", *args])
    assert res.exit_code == 2
    assert "error:" in res.output and "crane model" in res.output


# ------------------------------------------------------------------ msic-codegen

def codegen(*args):
    from msic_codegen.cli.main import main as cg_main

    return CliRunner().invoke(cg_main, list(args), catch_exceptions=False)


@pytest.mark.parametrize("units", ["si", "counts"])
def test_drive_table_records_and_keeps_the_bounds(tmp_path, units):
    import json

    from msic_codegen.header.reader import parse_header
    from msic_codegen.spec.table import replace_table
    from msic_codegen.verify.checking import ValidateSpec, validate_header
    from msic_codegen.verify.validate import validate_table

    extra = ("--units", "counts") if units == "counts" else ()
    out = tmp_path / "spill.h"
    # the paper's three modes: a bound their free table's wall exceeds (designed from more
    # modes, as --plant-modes auto does, the free table is within it already)
    base = ("--rate", "200", "--quantize", "optimal", "--plant-modes", "3", *extra)
    res = codegen("-o", str(out), *base, "--eta-max", "0.0009", "--theta-max", "0.06",
                  "--json")
    assert res.exit_code == 0, res.output
    s = json.loads(res.stdout)
    assert s["eta_max"] == 0.0009 and s["theta_max"] == 0.06
    free = codegen("-o", str(tmp_path / "free.h"), *base, "--json")
    assert s["ticks_total"] > json.loads(free.stdout)["ticks_total"]    # the bound costs time
    text = out.read_text()
    assert "#define MSIC_ETA_MAX 0.0009" in text and "MSIC_PLANT_H_OVER_W 0.1" in text
    assert "ETA_MAX" not in (tmp_path / "free.h").read_text()
    rep = validate_header(out, ValidateSpec())
    checks = {c.name: c for c in rep.checks}
    assert rep.passed, rep.failures
    assert checks["eta_max"].value <= 0.0009 * (1 + 1e-9)
    assert checks["theta_max"].value <= 0.06 * (1 + 1e-9)
    # the bound is checked data: editing it breaks the CRC ...
    bad = tmp_path / "edited.h"
    bad.write_text(text.replace("#define MSIC_ETA_MAX 0.0009", "#define MSIC_ETA_MAX 0.0001"))
    assert not validate_header(bad, ValidateSpec()).passed
    # ... and a table that does not keep its bound fails the crane-model check
    tab, declared, problems = parse_header(text)
    tight = replace_table(tab, eta_max=0.5 * checks["eta_max"].value)
    rep2 = validate_table(tight, tight.crc32(), problems)
    # on the model and on its guard (two more sloshing modes), the swing's bound still held
    assert [c.name for c in rep2.failures] == ["eta_max", "eta_max_guard"]
    assert checks["theta_max_guard"].verdict == "pass"


@pytest.mark.parametrize("args,needle", [
    (["--freqs", "4.7,6.3,11", "--quantize", "optimal", "--eta-max", "0.001"], "crane model"),
    (["--eta-max", "0.001"], "--quantize optimal"),
    (["--quantize", "optimal", "--theta-max", "-1"], "theta_max=-1"),
    (["--rate", "100", "--quantize", "optimal", "--eta-max", "1e-6"], "tightest bound found"),
])
def test_drive_table_refuses(tmp_path, args, needle):
    res = codegen("-o", str(tmp_path / "x.h"), *args)
    assert res.exit_code == 2 and needle in res.stderr, res.stderr
    assert res.stderr.startswith("error: ")
    assert not (tmp_path / "x.h").exists()


# ------------------------------------------------------------------ the T-versus-bound curve

def test_curve_is_a_staircase_of_attainable_points(crane, tmp_path):
    from msic.studies.spill import spill_curve

    sub = crane.first(N_MODES)
    c = spill_curve(sub, 1.0, 0.4, 1.5, 100.0, points=5)
    assert np.all(np.diff(c.eta_bound) < 0) and np.all(np.diff(c.T) > 0)
    free = optimal_move(sub.freqs, 1.0, 0.4, 1.5, 100.0, sub.zetas)
    assert c.T[0] == pytest.approx(free.T) and c.ticks[0] == free.stage.n
    # a point of the curve is what the bounded search finds at that bound
    k = 2
    sb = SpillBound.of(sub, c.eta_bound[k] * (1 + 1e-6), None)
    mv = optimal_move(sub.freqs, 1.0, 0.4, 1.5, 100.0, sub.zetas, OptimalOptions(spill=sb))
    assert mv.T <= c.T[k] + 1e-12 and mv.T > c.T[k - 1]
    names = [o[0] for o in c.others]
    assert names == ["TORB", "MSIC-ZV", "MSIC-ZVD"]
    res = CliRunner().invoke(main, ["compare", "--rows", "TORB", "--rate", "100",
                                    "--spill-curve", str(tmp_path / "c.png")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "c.png").stat().st_size > 10_000 and "MSIC-ZVD" in res.output
    assert "|eta| on all 7 modes of the crane model, the wall, and on the 9" in res.output


def test_curve_on_the_wall(crane):
    """Issue 27 item 5: the curve's bound and every point's peak on all the crane model's
    modes (and on the crane with two more sloshing modes, the guard), the peaks from the
    closed-form simulator on each model's own modes."""
    from msic.grid.optimal_spill import WallBound
    from msic.plant.model.slosh_model import modal_model
    from msic.plant.model.wall import wall_figures
    from msic.studies.spill import spill_curve

    guard = modal_model(CraneParams(), n_slosh=8)
    sub, rate = crane.first(N_MODES), 100.0
    c = spill_curve(sub, 1.0, 0.4, 1.5, rate, points=4, plant=crane, guard=guard)
    assert (c.n_modes, c.guard_modes) == (7, 9)
    assert np.all(np.diff(c.eta_bound) < 0) and np.all(np.diff(c.T) > 0)

    def wall(profile):
        return max(wall_figures(m, profile, rate).wall_peak for m in (crane, guard))

    free = optimal_move(sub.freqs, 1.0, 0.4, 1.5, rate, sub.zetas)
    assert c.eta_bound[0] == pytest.approx(wall(free.profile), rel=1e-9)
    k = 2
    sb = WallBound.of_model(crane, c.eta_bound[k] * (1 + 1e-6), None, guard=guard)
    mv = optimal_move(sub.freqs, 1.0, 0.4, 1.5, rate, sub.zetas, OptimalOptions(spill=sb))
    assert mv.T <= c.T[k] + 1e-12 and mv.T > c.T[k - 1]
    # the model itself to rounding, the guard as the LP holds it (its coefficients on the
    # model's frequencies: msic_codegen.spec.choices.GUARD_TOL)
    assert wall_figures(crane, mv.profile, rate).wall_peak <= c.eta_bound[k] * (1 + 1e-9)
    assert wall(mv.profile) <= c.eta_bound[k] * (1 + 1e-3)
    from msic.core.move import plan_move

    msic = plan_move(sub.freqs, 1.0, 0.4, 1.5, sub.zetas).profile
    peak = dict((name, p) for name, p, _ in c.others)["MSIC-ZV"]
    assert peak == pytest.approx(wall(sampled_profile(msic, rate)), rel=1e-9)
