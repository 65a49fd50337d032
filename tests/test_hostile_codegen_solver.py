"""Issue 24, codegen's remainder: HiGHS undecided at the edge of a spill bound, the time a
method may take, an optimal table validated without solving it again, the stated schedule
bound, empty mode lists.

The 2000 Hz cases of the issue themselves take 30-60 s each
(``bench/bounded/bench_optimal_issue24.py`` prints them); here the same paths are driven by
stubbed HiGHS answers on small LPs.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner

from msic_codegen.cli.main import main

GOLDEN = Path(__file__).resolve().parent / "golden"


class _Failed:
    """What linprog returns when HiGHS fails numerically (its status 4 or 15)."""

    status = 4
    message = "(HiGHS Status 15: model_status is Unknown; primal_status is None)"
    x = None


def _tiny_lp() -> Any:
    from msic.grid.optimal_lp import build_lp
    from msic.grid.optimal_options import OptimalOptions

    return build_lp(np.array([5.0]), np.array([0.0]), 1000, 1e-3, 1.0, 0.4, 0.4,
                    OptimalOptions())


def _recording(monkeypatch: pytest.MonkeyPatch, answers: list[object]) -> list[dict[str, Any]]:
    """linprog answering ``answers`` in turn (then HiGHS itself); each call's options kept."""
    import msic.grid.optimal_lp as lp

    real, calls = lp.linprog, []

    def linprog(*args: Any, **kw: Any) -> Any:
        calls.append(dict(kw["options"], method=kw["method"]))
        if len(calls) <= len(answers):
            return answers[len(calls) - 1]
        return real(*args, **kw)

    monkeypatch.setattr(lp, "linprog", linprog)
    return calls


def test_the_first_method_has_the_whole_time_left_and_a_retry_a_share(
        monkeypatch: pytest.MonkeyPatch) -> None:
    from msic.grid.optimal_lp import ATTEMPT_SHARE, solve_lp

    calls = _recording(monkeypatch, [])
    assert solve_lp(_tiny_lp(), time.perf_counter() + 100.0) is not None
    # a share would make an LP the first method solves in 60 s fail at a 100 s budget
    assert calls[0]["time_limit"] > 100.0 * ATTEMPT_SHARE + 1.0, calls[0]
    # once it has failed numerically, a retry stuck on the LP may not take all that is left
    calls = _recording(monkeypatch, [_Failed()])
    assert solve_lp(_tiny_lp(), time.perf_counter() + 100.0) is not None
    assert len(calls) == 2 and calls[1]["time_limit"] <= 100.0 * ATTEMPT_SHARE, calls


def test_without_retries_one_numerical_failure_is_reported_at_once(
        monkeypatch: pytest.MonkeyPatch) -> None:
    from msic.grid.optimal_lp import SolverFailedError, solve_lp

    calls = _recording(monkeypatch, [_Failed()] * 50)
    with pytest.raises(SolverFailedError, match="no proof"):
        solve_lp(_tiny_lp(), time.perf_counter() + 100.0, retry=False)
    assert len(calls) == 1


def _bounded_stage() -> tuple[Any, ...]:
    """A stage whose unbounded optimum breaks an eta bound, at a rate with a half-rate hint."""
    from msic.grid.optimal import OptimalOptions, SpillBound, optimal_move
    from msic.plant.model.crane import CraneParams
    from msic.plant.model.simulate import simulate
    from msic.plant.model.slosh_model import modal_model

    sub = modal_model(CraneParams()).first(3)
    free = optimal_move(sub.freqs, 1.0, 1.4, 4.0, 500.0, sub.zetas)
    t = np.arange(round(free.profile.duration * 500) + 1) / 500.0
    eta0 = float(np.max(np.abs(simulate(sub, free.profile, t).eta_rel)))
    opts = OptimalOptions(spill=SpillBound.of(sub, 0.8 * eta0, None))
    return sub.freqs, sub.zetas, opts


def test_the_search_asks_every_count_for_the_tightest_bound(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Issue 24 (2000 Hz, 2403 ticks) and 27 (500 Hz, 717 ticks): one tick below a known
    count the yes-or-no LP was left undecided by HiGHS with every method (status 4, 15, then
    out of time; 8.4 s where the lambda LP takes 0.9 s); every LP of the search is now the
    lambda LP (one more column than the plain one), and the count is still the fewest."""
    import msic.grid.optimal_spill_search as ss
    from msic.grid.optimal import optimal_move

    w, z, opts = _bounded_stage()
    widths: list[tuple[int, int]] = []
    real_solve = ss.solve_lp

    def solve_lp(lp: Any, *args: Any, **kw: Any) -> Any:
        widths.append((lp.n_a, lp.bounds.shape[0]))
        return real_solve(lp, *args, **kw)

    class Model(ss.ShiftedModel):      # the LPs kept in HiGHS between counts, the same way
        def __init__(self, lp: Any) -> None:
            widths.append((lp.n_a, lp.bounds.shape[0]))
            super().__init__(lp)

    monkeypatch.setattr(ss, "solve_lp", solve_lp)
    monkeypatch.setattr(ss, "ShiftedModel", Model)
    got = optimal_move(w, 1.0, 1.4, 4.0, 500.0, z, opts)
    plain = {n: ss.build_lp(w, z, n, 1 / 500.0, 1.0, 1.4, 1.4, opts, None, True).bounds.shape[0]
             for n, _ in widths}
    assert widths and all(width == plain[n] + 1 for n, width in widths)
    assert got.stage is not None
    search = ss.TickSearch(w, z, 1.0, 1.4, 1.4, 500.0, opts)
    lam, a = ss.tightest(search, got.stage.n - 1)
    assert a is None and lam > 1.0


def test_validate_judges_an_optimal_table_without_solving_its_lps_again(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Issue 24's 1 kHz eta case: validate solved the LP again, took 64 s and failed on the
    time limit on a loaded machine; the table's own steps are its design."""
    import msic.grid.quantize as quantize
    from msic_codegen.design.regenerate import regenerated_problem

    def refuse(*args: Any, **kw: Any) -> Any:
        raise AssertionError("the optimal LP solved again")

    monkeypatch.setattr(quantize, "quantize_optimal", refuse)
    for name in ("optimal.h", "optimal_jerk_counts.h"):
        text = (GOLDEN / name).read_text(encoding="utf-8")
        assert regenerated_problem(text, header_name=name) is None, name


def test_an_optimal_table_with_a_step_changed_regenerates_but_fails_the_checks(
        tmp_path: Path) -> None:
    """Its steps are data the checks judge: the text written around a changed step is what
    msic-codegen writes for it (regenerated passes), and validate fails its end state."""
    from msic_codegen.design.regenerate import spec_of
    from msic_codegen.design.service import generate
    from msic_codegen.header.reader import parse_header
    from msic_codegen.spec.table import replace_table

    text = (GOLDEN / "optimal.h").read_text(encoding="utf-8")
    tab, _, problems = parse_header(text)
    assert not problems
    acc = list(tab.accel_table)
    acc[3] *= 0.9
    bad = replace_table(tab, accel_table=tuple(acc))
    out = tmp_path / "o.h"
    out.write_text(generate(spec_of(bad, text), stored=bad).text, encoding="utf-8")
    r = CliRunner().invoke(main, ["validate", "--json", str(out)])
    import json

    verdict = {c["name"].split("[")[0]: c["verdict"] for c in json.loads(r.stdout)["checks"]}
    assert r.exit_code == 1 and verdict["regenerated"] == "pass", r.output
    assert verdict["residual"] == "fail" or verdict["end_position"] == "fail", verdict


@pytest.mark.parametrize("args", [
    ("--schedule", "0.1,0.1,1"),
    ("--schedule-l", "3,3,1"),
])
def test_a_one_point_schedule_states_the_bound_its_integer_stages_hold(
        tmp_path: Path, args: tuple[str, ...]) -> None:
    from msic_codegen.design.schedule import recheck_residual
    from msic_codegen.header.reader import read_header

    out = tmp_path / "s.h"
    r = CliRunner().invoke(main, ["--units", "counts", "--rate", "100", "--distance-range",
                                  "0.2,1.5", *args, "-o", str(out)])
    assert r.exit_code == 0, r.output
    tab = read_header(out)
    assert tab.schedule is not None and tab.stages is not None
    worst, _ = recheck_residual(tab.stages, tab.schedule, tab.rate)
    assert 0 < worst <= tab.schedule.residual <= 2 * worst
    v = CliRunner().invoke(main, ["validate", str(out)])
    assert v.exit_code == 0, v.output


def test_the_stated_schedule_bound_is_rounded_up_but_never_above_the_bound_asked() -> None:
    from msic_codegen.planner.schedule import stated_residual

    assert stated_residual(0.0304, 0.0305) == 0.0305      # 2 digits (0.031) would exceed it
    assert stated_residual(0.0123, 0.05) == pytest.approx(0.013)
    assert stated_residual(3.52e-13, 0.05) == pytest.approx(3.6e-13)
    assert stated_residual(0.05, 0.05) == 0.05


@pytest.mark.parametrize("opt,robust", [("--zvd-modes", "zvd"), ("--ei-modes", "ei"),
                                        ("--zvd-modes", "ei")])
@pytest.mark.parametrize("value", ["", ",", "1,,2", "1,"])
def test_an_empty_or_gapped_mode_list_is_an_error_not_all_modes(
        tmp_path: Path, opt: str, robust: str, value: str) -> None:
    r = CliRunner().invoke(main, ["--rate", "100", "--robust", robust, f"{opt}={value}", "-o",
                                  str(tmp_path / "x.h")])
    name = opt[2:].replace("-", "_")
    assert r.exit_code == 2 and r.stderr.startswith(f"error: {name}={value}: "), r.output
    assert not (tmp_path / "x.h").exists()
