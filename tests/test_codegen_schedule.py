"""The planner's gain schedule over the fill level (``--schedule``, issue 13 item 2).

A move planned at a measured h/W between grid points, played exactly and run through the
crane model's modes at that h/W (and, for one, scipy's zero-order hold), stays under the
residual bound the header states; ``validate`` recomputes the bound from the header's own
integers; the host C selects the same points and plans the same moves.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from msic.core.modal import modal_state
from msic.core.profile import Profile
from msic.studies.schedule import Q16, nearest
from msic_codegen.cli.main import main
from msic_codegen.header.reader import read_header
from msic_codegen.planner.stages import plan_counts, play_counts
from msic_codegen.spec.table import replace_table
from msic_codegen.spec.table_spec import PlantModes
from msic_codegen.verify.planner_check import planner_checks
from msic_codegen.verify.report import ValidationReport

ARGS = ("--rate", "1000", "--units", "counts", "--distance-range", "0.005,1.5",
        "--robust", "zvd", "--schedule", "0.1,0.4,10")


@pytest.fixture(scope="module")
def sched_header(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("sched") / "s.h"
    r = CliRunner().invoke(main, [*ARGS, "-o", str(out), "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)["schedule"]
    assert s["points"] == 10 and s["residual_bound"] <= s["bound_asked"] == 0.05
    return out


def test_moves_between_grid_points_stay_under_the_stated_bound(sched_header: Path,
                                                               zoh_residual) -> None:
    tab = read_header(sched_header)
    st, sc = tab.stages, tab.schedule
    bound = sc.residual
    h_axis = sc.h_axis
    rng = np.random.default_rng(3)
    mids = [0.5 * (a + b) for a, b in zip(h_axis[:-1], h_axis[1:], strict=True)]
    hs = [*mids, *rng.uniform(0.1, 0.4, 6)]
    worst = 0.0
    for k, h in enumerate(hs):
        point = nearest(h_axis, h)
        assert abs(h_axis[point] - h) <= 0.5 * (h_axis[1] - h_axis[0]) + 1 / Q16
        model = PlantModes(float(h), 3.0, sc.n_modes).model()
        for d in (st.dist_min, -int(rng.integers(st.dist_min, st.dist_max)), st.dist_max):
            p = plan_counts(st, d, point)
            pb = play_counts(p)
            assert pb.pos[-1] == d
            a = pb.acc[:-1].astype(float) / p.q * tab.rate**2 / tab.counts_per_m
            v = abs(d) / p.N * tab.rate / tab.counts_per_m
            prof = Profile(np.arange(a.size + 1) / tab.rate, a)
            amp = modal_state(prof, model.freqs, model.zetas).amplitude
            r = float(np.max(amp * model.freqs / v))
            worst = max(worst, r)
            assert r <= bound, (h, d, r, bound)
            if k == 0 and d == st.dist_max:      # an independent integration of one
                assert zoh_residual(a, tab.rate, model.freqs, model.zetas, v) == \
                    pytest.approx(r, rel=1e-6, abs=1e-9)
    # between points the residual is really there (the bound is not vacuous)
    assert worst > 1e-4


def test_validate_recomputes_the_bound(sched_header: Path) -> None:
    tab = read_header(sched_header)
    rep = ValidationReport(str(sched_header))
    planner_checks(rep, tab)
    checks = {c.name: c for c in rep.checks}
    assert checks["schedule"].verdict == "pass" and checks["planner"].verdict == "pass"
    assert checks["schedule"].value <= tab.schedule.residual
    # a header that claimed less than its stages leave fails
    lying = replace_table(tab, schedule=replace(tab.schedule,
                                                residual=checks["schedule"].value / 2))
    rep2 = ValidationReport("x")
    planner_checks(rep2, lying)
    assert {c.name: c for c in rep2.checks}["schedule"].verdict == "fail"


def test_host_c_selects_and_plans_like_python(sched_header: Path) -> None:
    r = CliRunner().invoke(main, ["validate", str(sched_header), "--compile", "--json"])
    assert r.exit_code == 0, r.output
    fig = json.loads(r.stdout)["design"]["planner"]["compile"]
    assert fig["ok"] and fig["moves"] >= 1000


def test_default_point_is_the_nominal_fill(sched_header: Path) -> None:
    tab = read_header(sched_header)
    assert tab.schedule.default == nearest(tab.schedule.h_axis, 0.1)


@pytest.mark.parametrize("extra,needle", [
    (("--robust", "zvd", "--schedule", "0.1,0.4,3"), "points over h/W 0.1..0.4 leave"),
    (("--schedule", "0.1,0.4"), "LO,HI,POINTS"),
    (("--schedule", "0.0,0.6,5"), "0.01 <= LO"),
    (("--schedule", "0.2,0.1,5"), "LO <= HI"),
    (("--schedule", "0.1,0.4,1"), "POINTS from 2"),
])
def test_bad_schedule(tmp_path: Path, extra: tuple[str, ...], needle: str) -> None:
    r = CliRunner().invoke(main, ["--rate", "1000", "--units", "counts", "--distance-range",
                                  "0.005,1.5", *extra, "-o", str(tmp_path / "x.h")])
    assert r.exit_code == 2, r.output
    assert "schedule" in r.output and needle in r.output, r.output
    assert not (tmp_path / "x.h").exists()


@pytest.mark.parametrize("extra,needle", [
    (("--units", "counts", "--schedule", "0.1,0.4,4"), "--distance-range"),
    (("--units", "counts", "--distance-range", "0.005,1.5", "--freqs", "4.7,6.3",
      "--schedule", "0.1,0.4,4"), "crane model"),
])
def test_schedule_needs_a_planner_and_the_plant(tmp_path: Path, extra: tuple[str, ...],
                                               needle: str) -> None:
    r = CliRunner().invoke(main, ["--rate", "1000", *extra, "-o", str(tmp_path / "x.h")])
    assert r.exit_code == 2 and "schedule" in r.output and needle in r.output, r.output


def test_a_fill_outside_the_grid_is_refused_not_snapped(sched_header: Path,
                                                        tmp_path: Path) -> None:
    """Issue 28 item 5: a measured h/W (or l/H) outside the grid selects no point, so the plan
    is refused with ERR_POINT and nothing is played; on the grid's own edges it plans. The
    drive's calls, compiled by the host's C compiler against the header."""
    import subprocess

    sc = read_header(sched_header).schedule
    h0, h1, lq = sc.h_q16[0], sc.h_q16[-1], sc.l_q16[0]
    cases = [(h0 - 1, lq), (h0, lq), ((h0 + h1) // 2, lq), (h1, lq), (h1 + 1, lq),
             (0, lq), (65536, lq), (h0, lq + 1), (h0, lq - 1)]
    src = tmp_path / "fill.c"
    src.write_text(
        f'#include <stdio.h>\n#include "{sched_header.name}"\n'
        "static const int32_t hs[] = {" + ", ".join(str(h) for h, _ in cases) + "};\n"
        "static const int32_t ls[] = {" + ", ".join(str(x) for _, x in cases) + "};\n"
        "int main(void) {\n"
        f"    for (unsigned i = 0; i < {len(cases)}u; ++i) {{\n"
        "        msic_move_t mv; msic_move_sp_t sp; unsigned k = 0;\n"
        "        int rc = msic_plan_at(&mv, MSIC_DIST_MIN, msic_schedule_point(hs[i], ls[i]));\n"
        "        while (msic_move_next(&mv, &sp) > 0) ++k;\n"
        "        printf(\"%d %u\\n\", rc, k);\n    }\n    return 0;\n}\n", encoding="utf-8")
    exe = tmp_path / "fill"
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-O1", "-I",
                    str(sched_header.parent), str(src), "-o", str(exe)], check=True)
    got = [tuple(int(x) for x in ln.split())
           for ln in subprocess.run([str(exe)], check=True, capture_output=True,
                                    text=True).stdout.splitlines()]
    inside = {1, 2, 3}
    for i, (rc, played) in enumerate(got):
        if i in inside:
            assert rc == 0 and played > 0, cases[i]
        else:
            assert rc == 2 and played == 0, cases[i]           # MSIC_ERR_POINT, no motion
