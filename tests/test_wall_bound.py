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
from msic.grid.optimal_spill import WallBound, spill_ok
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
    from msic.grid.optimal_spill import spill_peaks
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
