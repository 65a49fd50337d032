"""The bound is on the wall (issue 27): --eta-max holds on every mode of the crane model.

The command's table is played through the crane model with all its modes (swing + the 6
sloshing modes of ``PLANT_SLOSH_MODES``) by :func:`msic.plant.model.wall.wall_figures` -- the
closed-form simulator, not the LP's rows -- at every tick of the whole move.
"""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from msic.grid.optimal import OptimalOptions, SpillBound, optimal_move
from msic.grid.optimal_spill import WallBound, spill_ok, spill_peaks
from msic.plant.model.crane import CraneParams
from msic.plant.model.slosh_model import modal_model
from msic.plant.model.wall import wall_figures
from msic_codegen.spec.choices import GUARD_TOL

N_DESIGNED = 3


@pytest.fixture(scope="module")
def full():
    """The default crane with all the modes codegen's model has (swing + 6)."""
    return modal_model(CraneParams.from_ratios(0.1, 3.0), n_slosh=6)


@pytest.mark.parametrize("bound", [0.4e-3, 1.0e-3])
def test_stage_bounds_every_mode_through_the_cruise(full, bound):
    w, z = full.freqs[:N_DESIGNED], full.zetas[:N_DESIGNED]
    rate = 200
    mv = optimal_move(w, 1.0, 0.4, 1.5, rate, z,
                      OptimalOptions(time_limit=60, spill=WallBound.of_model(full, bound)))
    f = wall_figures(full, mv.profile, rate)
    assert f.wall_peak <= bound * (1 + 1e-9)
    assert f.n_modes == 7
    designed = wall_figures(full.first(N_DESIGNED), mv.profile, rate)
    assert designed.wall_residual <= 1e-9 * bound          # the designed modes at rest
    # the bound on the designed modes only lets the wall over it (the table)
    old = optimal_move(w, 1.0, 0.4, 1.5, rate, z, OptimalOptions(
        time_limit=60, spill=SpillBound.of(full, bound, None, N_DESIGNED)))
    assert wall_figures(full.first(N_DESIGNED), old.profile, rate).wall_peak <= bound * 1.000001


@pytest.mark.parametrize("whole", [False, True])
def test_the_guard_holds_the_bound_with_two_more_sloshing_modes(full, whole):
    """On the model alone the time-optimal command meets the bound exactly and two more
    sloshing modes exceed it by 10-30 %; with the guard (the model with two more modes
    bounded too) both hold: the model to 1e-9, the two more modes to GUARD_TOL, played by
    the closed-form simulator on the bigger model itself (its own frequencies)."""
    crane = CraneParams.from_ratios(0.1, 3.0)
    more = modal_model(crane, n_slosh=8)
    w, z = full.freqs[:N_DESIGNED], full.zetas[:N_DESIGNED]
    rate, bound = 250, 0.5e-3
    bare = optimal_move(w, 1.0, 0.4, 1.5, rate, z, OptimalOptions(
        time_limit=120, spill=WallBound.of_model(full, bound)), whole=whole)
    assert wall_figures(more, bare.profile, rate).wall_peak > 1.05 * bound
    mv = optimal_move(w, 1.0, 0.4, 1.5, rate, z, OptimalOptions(
        time_limit=120, spill=WallBound.of_model(full, bound, guard=more)), whole=whole)
    assert wall_figures(full, mv.profile, rate).wall_peak <= bound * (1 + 1e-9)
    assert wall_figures(more, mv.profile, rate).wall_peak <= bound * (1 + GUARD_TOL)
    assert wall_figures(full.first(N_DESIGNED), mv.profile, rate).wall_residual < 1e-9 * bound
    assert mv.n >= bare.n


def test_the_stage_lp_bounds_the_free_swing_as_it_is(full):
    """The stage's rows bound |output_k| + A, A the undesigned modes' free swing after it
    (sum_i |kappa_i G_in|, by an inscribed polygon): the LP's lambda is the exact peak of its
    own command (direct convolution plus the closed-form free swing) up to what the polygon
    gives away (1 / cos(pi / 32) - 1 of A). It was A / rho_i, 5-60x too much, so bounded
    tables were longer than their bound needed."""
    from dataclasses import replace

    from scipy import sparse
    from scipy.optimize import linprog

    from msic.grid.optimal_lp import build_lp
    from msic.grid.optimal_spill import POLYGON_SIDES, free_swing, tightest_program

    crane = CraneParams.from_ratios(0.1, 3.0)
    w, z = full.freqs[:N_DESIGNED], full.zetas[:N_DESIGNED]
    sp = replace(WallBound.of_model(full, 0.3e-3, guard=modal_model(crane, n_slosh=8)),
                 through_cruise=True)
    n, ts = 400, 1 / 250
    lp = build_lp(w, z, n, ts, 1.0, 0.4, 0.4, OptimalOptions(spill=sp), None, True)
    c, A_ub, b_ub, bounds = tightest_program(lp.c, lp.A_ub, lp.b_ub, lp.bounds, lp.outputs)
    A_eq = sparse.hstack([lp.A_eq, sparse.csr_array((lp.A_eq.shape[0], 1))])
    res = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=lp.b_eq, bounds=bounds,
                  method="highs-ipm")
    assert res.status == 0, res.message
    a = res.x[:n]
    exact = max(v / sp.eta_max for v in spill_peaks(w, z, sp, a, ts).values())
    swing = max(free_swing(w, z, sp, a, ts).values()) / sp.eta_max
    assert swing > 0.02                       # the free swing is a real part of the peak
    assert exact <= res.x[-1] * (1 + 1e-6) + 1e-9
    assert res.x[-1] - exact <= (1 / np.cos(np.pi / POLYGON_SIDES) - 1) * swing + 1e-6


def test_a_guard_without_more_modes_is_refused(full):
    from msic.errors import DesignError

    with pytest.raises(DesignError, match="guard"):
        WallBound.of_model(full, 1e-3, guard=full)


def test_whole_move_bounds_every_mode(full):
    w, z = full.freqs[:N_DESIGNED], full.zetas[:N_DESIGNED]
    rate, bound = 100, 0.6e-3
    mv = optimal_move(w, 1.0, 0.4, 1.5, rate, z,
                      OptimalOptions(time_limit=60, spill=WallBound.of_model(full, bound)),
                      whole=True)
    assert wall_figures(full, mv.profile, rate).wall_peak <= bound * (1 + 1e-9)
    assert wall_figures(full.first(N_DESIGNED), mv.profile, rate).wall_residual < 1e-9 * bound


def test_wall_bound_check_sees_the_undesigned_modes(full):
    w, z = full.freqs[:N_DESIGNED], full.zetas[:N_DESIGNED]
    a = np.r_[np.ones(100), -np.ones(100)]
    wb = WallBound.of_model(full, 1e-3)
    sb = SpillBound.of(full, 1e-3, None, N_DESIGNED)
    p_all = spill_peaks(w, z, wb, a, 0.01)["eta"]
    p_des = spill_peaks(w, z, sb, a, 0.01)["eta"]
    assert p_all != p_des
    assert spill_ok(w, z, wb, a, 0.01) == (p_all <= 1e-3)


def test_codegen_default_bounds_the_wall_and_reports_convergence(tmp_path):
    from msic_codegen.cli.main import main as cg
    from msic_codegen.verify.checking import ValidateSpec, validate_header

    out = tmp_path / "t.h"
    res = CliRunner().invoke(cg, ["-o", str(out), "--rate", "200", "--quantize", "optimal",
                                  "--eta-max", "0.0008", "--json"], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    s = json.loads(res.stdout)
    assert s["bound_modes"] == "all" and s["n_modes_all"] == 7
    assert s["wall_peak_all_modes_m"] <= 0.0008 * (1 + 1e-9)
    for key in ("wall_peak_plus1_m", "wall_peak_plus2_m", "wall_peak_plus3_m",
                "wall_peak_plus4_m"):
        assert s[key] > 0
    # the default bounds the crane with two more sloshing modes too (the guard)
    assert s["wall_peak_plus2_m"] <= 0.0008 * (1 + GUARD_TOL)
    assert "--bound-modes" not in out.read_text()
    rep = validate_header(out, ValidateSpec())
    assert rep.passed, rep.failures
    checks = {c.name: c for c in rep.checks}
    check = checks["eta_max"]
    assert check.value == pytest.approx(s["wall_peak_all_modes_m"], rel=1e-9)
    assert "on all 7 modes (the wall" in check.detail
    assert checks["eta_max_guard"].value == pytest.approx(s["wall_peak_plus2_m"], rel=1e-9)

    old = tmp_path / "d.h"
    res = CliRunner().invoke(cg, ["-o", str(old), "--rate", "200", "--quantize", "optimal",
                                  "--eta-max", "0.0008", "--bound-modes", "designed",
                                  "--json"], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["bound_modes"] == "designed"
    assert "--bound-modes designed" in old.read_text()


def test_compare_bounds_the_wall_in_its_optimal_spill_row(full):
    """msic compare's optimal-spill row holds MSIC-ZV's own wall peak (every plant mode) on
    every plant mode and on the plant with two more sloshing modes, as msic-codegen does."""
    from msic.studies.comparators import CompareSpec
    from msic.studies.compare import compare

    rate = 100.0
    cmp = compare(CompareSpec(tuple(full.freqs[:N_DESIGNED]), tuple(full.zetas[:N_DESIGNED]),
                              rate=rate, model=full, rows=("MSIC-ZV", "optimal-spill"),
                              spill=True))
    sp, msic = cmp.row("optimal-spill"), cmp.row("MSIC-ZV")
    assert sp.ok, sp.error
    assert "on the wall (all 7 plant modes and the 9" in sp.note
    bound = msic.wall_peak_all_modes_m
    assert sp.wall_peak_all_modes_m <= bound * (1 + 1e-9)
    guard = full.with_more_slosh(2)
    assert guard.n_modes == 9
    assert wall_figures(guard, sp.played, rate).wall_peak <= bound * (1 + GUARD_TOL)
    assert sp.T < msic.T


def test_a_distance_no_stage_fits_is_the_distance_error_not_a_bound(full):
    """A move whose unbounded optimal stage alone covers more than d (v_max 1.47, d 1.03): no
    bounded stage fits either, so the error names the distance and the whole-move variant
    (it named a 'tightest bound' at a stage length that cannot cruise); the whole-move
    variant then meets the bound."""
    from msic.errors import InfeasibleError

    w, z = full.freqs[:N_DESIGNED], full.zetas[:N_DESIGNED]
    spill = WallBound.of_model(full, 0.8857e-3)
    with pytest.raises(InfeasibleError) as exc:
        optimal_move(w, 1.0, 1.47, 1.03, 110.0, z, OptimalOptions(spill=spill))
    assert exc.value.parameter == "distance" and exc.value.value == 1.03
    assert "whole-move variant" in str(exc.value)
    mv = optimal_move(w, 1.0, 1.47, 1.03, 110.0, z, OptimalOptions(spill=spill), whole=True)
    assert wall_figures(full, mv.profile, 110.0).wall_peak <= 0.8857e-3 * (1 + 1e-9)


@pytest.mark.parametrize("n", [37, 48, 50])
def test_the_lp_outputs_from_the_knots_are_the_convolution(full, n):
    """The LP keeps the modal states every STATE_STRIDE ticks only (and at the end): its
    output rows (the knot's states carried on, plus the pulse response since) give the
    same outputs at every tick as the direct convolution of the check."""
    from scipy import sparse

    from msic.grid.optimal_spill import STATE_STRIDE, output_kernels, spill_rows, state_ticks

    crane = CraneParams.from_ratios(0.1, 3.0)
    sp = WallBound.of_model(full, 0.5e-3, guard=modal_model(crane, n_slosh=8))
    w, z = full.freqs[:N_DESIGNED], full.zetas[:N_DESIGNED]
    ts = 1 / 200
    x = np.random.default_rng(n).uniform(-1.0, 1.0, n)
    S, _, outputs = spill_rows(w, z, sp, n, ts, 1.0, n)
    knots = state_ticks(n)
    assert knots[-1] == n and np.all(np.diff(knots) <= STATE_STRIDE)
    n_s = 2 * len(sp.freqs) * knots.size
    # the states solve their rows given x; the outputs then follow from theirs
    A = sparse.csr_array(S)
    states = sparse.linalg.spsolve(A[:n_s, n: n + n_s].tocsc(), -(A[:n_s, :n] @ x))
    e = A[n_s: n_s + 2 * n, :n] @ x + A[n_s: n_s + 2 * n, n: n + n_s] @ states
    assert outputs.stop - outputs.start == 2 * n
    for o, (_, kern, bound) in enumerate(output_kernels(w, z, sp, n, ts)):
        want = np.convolve(x, kern)[:n] / (bound * (1 - 1e-6))
        np.testing.assert_allclose(e[o * n:(o + 1) * n], want, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("whole,n0", [(False, 130), (True, 520)])
def test_a_kept_model_with_idle_first_ticks_is_the_lp_of_fewer_ticks(full, whole, n0):
    """The search keeps one LP in HiGHS and asks it for fewer ticks by fixing its first
    ticks to zero (the same command, delayed): down and back up, its vertex's peak is that
    of the LP built for the count (the optimum: the smallest peak any command of n ticks
    has), by the dual simplex from the last basis."""
    from dataclasses import replace

    from msic.grid.lp_warm import ShiftedModel
    from msic.grid.optimal_lp import polish, solve_lp
    from msic.grid.optimal_search import TickSearch
    from msic.grid.optimal_spill_search import lambda_program

    w, z = full.freqs[:N_DESIGNED], full.zetas[:N_DESIGNED]
    rate = 100.0
    sp = replace(WallBound.of_model(full, 0.6e-3), through_cruise=not whole)
    search = TickSearch(w, z, 1.0, 0.4, 0.4, rate, OptimalOptions(spill=sp),
                        1.5 if whole else None)

    def peak(lp, x):
        a = polish(lp, x)
        return max(v / sp.eta_max for v in spill_peaks(w, z, sp, a, 1 / rate).values())

    model = ShiftedModel(lambda_program(search, n0))
    for n in (n0 - 1, n0 - 6, n0, n0 - 2):
        lp = lambda_program(search, n)
        x, ref = model.solve(n, search.deadline), solve_lp(lp, search.deadline)
        assert x is not None and ref is not None and x.size == n
        assert peak(lp, x) == pytest.approx(peak(lp, ref), rel=1e-7)
