"""``msic-codegen validate --target``: the tables played on emulated Cortex-M4F and M0 (qemu).

Needs ``arm-none-eabi-gcc`` (with newlib) and ``qemu-system-arm``; ``.ci/run``
installs them with apt where they are missing, elsewhere these tests skip.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner

from msic.errors import InputError
from msic_codegen.cli.main import main
from msic_codegen.header.reader import read_header
from msic_codegen.verify import target as target_mod
from msic_codegen.verify.compile import compile_check
from msic_codegen.verify.target import TARGETS, TOOLS, check_target, target_check

HAVE = all(shutil.which(t) for t in TOOLS)
needs_toolchain = pytest.mark.skipif(
    not HAVE, reason="no " + ", ".join(t for t in TOOLS if not shutil.which(t))
    + " (apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm)")


def test_ci_has_the_toolchain_when_it_asks_for_it() -> None:
    # .ci/run installs it and sets MSIC_REQUIRE_TARGET: a skip there would hide the proof
    if not os.environ.get("MSIC_REQUIRE_TARGET"):
        pytest.skip("MSIC_REQUIRE_TARGET not set (only .ci/run requires the toolchain)")
    assert HAVE, "missing: " + ", ".join(t for t in TOOLS if not shutil.which(t))


def gen(tmp_path: Path, name: str, *args: str) -> Path:
    out = tmp_path / name
    r = CliRunner().invoke(main, ["--rate", "1000", *args, "-o", str(out)])
    assert r.exit_code == 0, r.output
    return out


@needs_toolchain
@pytest.mark.parametrize("target", list(TARGETS))
@pytest.mark.parametrize("args", [(), ("--units", "counts", "--format", "both"),
                                  ("--units", "counts", "--split")],
                         ids=["double-steps", "int32-both", "int32-split"])
def test_every_setpoint_on_the_emulated_core_equals_the_python_playback(
        tmp_path: Path, target: str, args: tuple[str, ...]) -> None:
    header = gen(tmp_path, "t.h", *args)
    r = CliRunner().invoke(main, ["validate", str(header), "--target", target, "--json"])
    assert r.exit_code == 0, r.output
    rep = json.loads(r.stdout)
    check = {c["name"]: c for c in rep["checks"]}[f"target[{target}]"]
    tab = read_header(header)
    assert check["verdict"] == "pass" and check["value"] == tab.ticks_total + 1
    assert ("exact" if tab.dtype == "int32" else "bitwise") in check["detail"]
    size = rep["design"]["targets"][target]
    assert 0 < size["ram_bytes"] < TARGETS[target].ram
    assert 0 < size["flash_bytes"] < TARGETS[target].flash


@needs_toolchain
def test_the_comparison_sees_a_table_that_is_not_the_one_played(tmp_path: Path) -> None:
    played = gen(tmp_path, "a.h", "--units", "counts")
    other = read_header(gen(tmp_path, "b.h", "--units", "counts", "--distance", "1.0"))
    res = target_check(played, other, "cortex-m0")
    assert not res.ok and res.reason


@needs_toolchain
def test_a_cross_compiler_builds_without_running_and_names_what_fails(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    header = gen(tmp_path, "t.h", "--units", "counts")
    monkeypatch.setenv("CC", "arm-none-eabi-gcc")
    res = compile_check(header, read_header(header))
    assert res.ok and "cross compiler" in " ".join(res.notes)
    broken = tmp_path / "broken.h"
    broken.write_text(header.read_text().replace("#define", "#defne", 1))
    res = compile_check(broken, read_header(header))
    assert not res.ok and res.reason.startswith("the header does not compile")


def test_a_missing_toolchain_or_unknown_board_is_a_clear_error(
        monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(InputError, match="target=cortex-m9: one of cortex-m4, cortex-m0"):
        check_target("cortex-m9")
    monkeypatch.setattr(target_mod.shutil, "which", lambda name: None)
    with pytest.raises(InputError) as exc:
        check_target("cortex-m4")
    assert exc.value.parameter == "target" and "qemu-system-arm" in str(exc.value)


@needs_toolchain
def test_planner_moves_on_both_cores_end_on_target_at_rest(tmp_path: Path) -> None:
    from msic_codegen.verify.planner_check import PLANNER_RESIDUAL_LIMIT, planner_distances
    from msic_codegen.verify.stop_check import STOP_CASES, stop_cases

    header = gen(tmp_path, "p.h", "--units", "counts", "--distance-range", "0.005,1.5")
    r = CliRunner().invoke(main, ["validate", str(header), "--json",
                                  *(a for t in TARGETS for a in ("--target", t))])
    assert r.exit_code == 0, r.output
    rep = json.loads(r.stdout)
    inside, outside = planner_distances(read_header(header).stages)
    for t in TARGETS:
        fig = rep["design"]["targets"][t]["planner"]
        # every setpoint of every move hashed and compared; limits and residual from the
        # accelerations the board printed
        assert fig["ok"] and fig["moves"] == len(inside) >= 1000
        assert fig["refused"] == len(outside)
        assert fig["worst_residual"] <= PLANNER_RESIDUAL_LIMIT
        assert fig["worst_accel_fraction"] <= 1 and fig["worst_velocity_fraction"] <= 1
        # issue 28 item 2: the shaped stops (200 seeded random ticks and every branch's
        # edges) bit for bit as the host's twin, at rest within the limits, modes at rest
        assert fig["stops"] == len(stop_cases(read_header(header).stages)) > STOP_CASES
        # issue 28 item 4: <p>_load_image takes the valid images, refuses the damaged ones
        # (the stages in use kept), and the plans after each are the Python planner's
        assert fig["images"] == 7


@needs_toolchain
def test_scheduled_planner_on_both_cores(tmp_path: Path) -> None:
    header = gen(tmp_path, "s.h", "--units", "counts", "--distance-range", "0.005,1.5",
                 "--robust", "zvd", "--schedule", "0.1,0.4,10")
    r = CliRunner().invoke(main, ["validate", str(header), "--json",
                                  *(a for t in TARGETS for a in ("--target", t))])
    assert r.exit_code == 0, r.output
    rep = json.loads(r.stdout)
    for t in TARGETS:
        # every point's moves, the point selection of every probe, the bad point refused
        assert rep["design"]["targets"][t]["planner"]["ok"]
    assert {c["name"]: c for c in rep["checks"]}["schedule"]["verdict"] == "pass"
