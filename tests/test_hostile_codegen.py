"""Issue 24, codegen and files: a hostile header, a full disk, options that did nothing.

- a header with code added (an ``__attribute__((constructor))`` that would create a
  marker file) is refused by ``validate`` and by the drive's download before anything
  is compiled, and the marker never appears;
- ``--split`` and ``-o`` on a full disk: the old pair intact (or no pair), a one-line
  error, no temporary file left;
- the campaign's codegen cases, each named after what it tries.
"""

from __future__ import annotations

import errno
import os
import re
import subprocess
import zlib
from pathlib import Path

import pytest
from click.testing import CliRunner

from msic_codegen.cli.main import main

GOLDEN = Path(__file__).resolve().parent / "golden"
PLANNER = ("--rate", "1000", "--units", "counts", "--distance-range", "0.005,1.5")


def run(*args: str) -> object:
    return CliRunner().invoke(main, list(args))


def with_constructor(text: str, marker: Path) -> str:
    """A valid header with a function added that creates ``marker`` when loaded."""
    evil = ("#include <stdio.h>\n"
            "__attribute__((constructor)) static void msic_evil_(void)\n"
            f'{{ FILE *f = fopen("{marker}", "w"); if (f) {{ fclose(f); }} }}\n')
    out = text.replace("#include <string.h>\n", "#include <string.h>\n" + evil, 1)
    assert out != text
    return out


@pytest.fixture(scope="module")
def planner_header(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("planner") / "p.h"
    r = run(*PLANNER, "-o", str(out))
    assert r.exit_code == 0, r.output
    return out


# --------------------------------------------------------------------------- no code from a file


@pytest.mark.parametrize("name", sorted(p.stem for p in GOLDEN.glob("*.h")))
def test_every_golden_header_regenerates_byte_for_byte(name: str) -> None:
    from msic_codegen.design.regenerate import regenerated_problem

    path = GOLDEN / f"{name}.h"
    assert regenerated_problem(path.read_text(encoding="utf-8"), header_name=path.name) is None


def test_validate_refuses_a_header_with_a_constructor_added_and_compiles_nothing(
        planner_header: Path, tmp_path: Path) -> None:
    marker = tmp_path / "marker"
    evil = tmp_path / "evil.h"
    evil.write_text(with_constructor(planner_header.read_text(), marker), encoding="utf-8")
    r = run("validate", str(evil), "--compile")
    assert r.exit_code == 1, r.output
    line = planner_header.read_text().splitlines().index("#include <string.h>") + 2
    assert "FAIL regenerated" in r.output and f"line {line}" in r.output, r.output
    assert "not compiled" in r.output
    assert not marker.exists()
    assert run("validate", str(planner_header)).exit_code == 0


def test_validate_refuses_a_comment_edited_in_a_valid_header(tmp_path: Path) -> None:
    text = (GOLDEN / "default.h").read_text()
    edited = tmp_path / "d.h"
    edited.write_text(text.replace(" *   distance             1.5 m",
                                   " *   distance             1.5 m   */ int x; /*", 1))
    r = run("validate", str(edited), "--json")
    import json

    rep = json.loads(r.output)
    assert r.exit_code == 1 and not rep["pass"]
    check = next(c for c in rep["checks"] if c["name"] == "regenerated")
    assert check["verdict"] == "fail" and "line 10" in check["detail"]


def test_validate_refuses_a_split_source_with_code_added(tmp_path: Path) -> None:
    out = tmp_path / "lib.h"
    assert run("--rate", "1000", "--split", "-o", str(out)).exit_code == 0
    src = out.with_suffix(".c")
    src.write_text(src.read_text() + "int msic_extra_(void) { return 1; }\n")
    r = run("validate", str(out))
    assert r.exit_code == 1 and "lib.c line" in r.output, r.output


def test_drive_refuses_a_header_with_a_constructor_added_and_keeps_its_table(
        planner_header: Path, tmp_path: Path) -> None:
    from canopen.sdo import SdoAbortedError

    from msic_hil.drive.axis import DriveConfig
    from msic_hil.drive.node import CanopenDrive
    from msic_hil.drive.resident import ABORT_STORE, EMCY_TABLE
    from msic_hil.run.testing import default_plant

    good = planner_header.read_bytes()
    marker = tmp_path / "marker"
    evil = with_constructor(good.decode(), marker).encode()
    drive = CanopenDrive(DriveConfig(), default_plant())
    drive.resident.load(good, zlib.crc32(good))
    before = drive.resident.firmware
    assert before is not None
    with pytest.raises(SdoAbortedError) as exc:
        drive.resident.load(evil, zlib.crc32(evil))      # both CRCs valid: only code added
    assert exc.value.code == ABORT_STORE
    assert EMCY_TABLE in drive.emcy.history
    assert drive.resident.firmware is before and before.image == good
    assert not marker.exists()


def test_firmware_build_refuses_a_foreign_header_before_the_compiler_runs(
        planner_header: Path, tmp_path: Path) -> None:
    from msic.errors import TableError
    from msic_codegen.verify.sil import build_firmware

    marker = tmp_path / "marker"
    with pytest.raises(TableError, match="byte for byte"):
        build_firmware(with_constructor(planner_header.read_text(), marker), tmp_path)
    assert not marker.exists() and not (tmp_path / "shim.c").exists()


def test_stream_resident_with_a_constructor_added_exits_non_zero_and_runs_nothing(
        planner_header: Path, tmp_path: Path) -> None:
    from msic_hil.cli.hil import main as hil_main

    marker = tmp_path / "marker"
    evil = tmp_path / "evil.h"
    evil.write_text(with_constructor(planner_header.read_text(), marker), encoding="utf-8")
    r = CliRunner().invoke(hil_main, ["stream", str(evil), "--mode", "resident"])
    assert r.exit_code != 0, r.output
    assert "Traceback" not in r.output and not marker.exists()


def test_a_header_of_another_version_is_not_regenerated() -> None:
    from msic_codegen.design.regenerate import regenerated_problem

    text = (GOLDEN / "default.h").read_text().replace('"msic-codegen 0.1.0"',
                                                      '"msic-codegen 0.0.9"')
    assert "0.0.9" in (regenerated_problem(text) or "")


def test_the_firmware_compiler_runs_without_include_paths_from_the_environment(
        monkeypatch: pytest.MonkeyPatch) -> None:
    from msic_codegen.verify.sil import compiler_env

    monkeypatch.setenv("CPATH", "/tmp")
    monkeypatch.setenv("C_INCLUDE_PATH", "/tmp")
    env = compiler_env()
    assert "CPATH" not in env and "C_INCLUDE_PATH" not in env and "PATH" in env


# --------------------------------------------------------------------------- full disk


def _no_space_for(monkeypatch: pytest.MonkeyPatch, suffix: str) -> None:
    """fsync of a temporary file ending in ``suffix`` fails as on a full disk."""
    import msic.io.atomic as atomic

    real = os.fsync

    def fsync(fd: int) -> None:
        if os.readlink(f"/proc/self/fd/{fd}").endswith(suffix):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(fd)

    monkeypatch.setattr(atomic.os, "fsync", fsync)


def _one_line_error(r: object, path: Path) -> None:
    assert r.exit_code == 2, r.output                       # type: ignore[attr-defined]
    err = r.stderr                                          # type: ignore[attr-defined]
    named = [f"error: output={p}: " for p in (path, path.with_suffix(".c"))]   # the one failed
    assert err.startswith(tuple(named)) and err.count("\n") == 1, err
    assert "No space left on device" in err and "Traceback" not in r.output  # type: ignore


@pytest.mark.parametrize("failing", [".tmp.h", ".tmp.c"])
def test_split_on_a_full_disk_keeps_the_old_pair(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                 failing: str) -> None:
    out = tmp_path / "t.h"
    assert run("--rate", "1000", "--split", "-o", str(out)).exit_code == 0
    old = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    _no_space_for(monkeypatch, failing)
    r = run("--rate", "1000", "--split", "--distance", "1.2", "-o", str(out))
    _one_line_error(r, out)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == old   # no temp left


def test_split_on_a_full_disk_with_no_old_pair_leaves_no_pair(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _no_space_for(monkeypatch, ".tmp.c")
    out = tmp_path / "t.h"
    _one_line_error(run("--rate", "1000", "--split", "-o", str(out)), out)
    assert list(tmp_path.iterdir()) == []


def test_header_on_a_full_disk_is_a_one_line_error(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    _no_space_for(monkeypatch, ".tmp.h")
    out = tmp_path / "t.h"
    _one_line_error(run("--rate", "1000", "-o", str(out)), out)
    assert list(tmp_path.iterdir()) == []


def test_a_rename_that_fails_puts_the_old_pair_back(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    import msic.io.atomic as atomic

    out = tmp_path / "t.h"
    assert run("--rate", "1000", "--split", "-o", str(out)).exit_code == 0
    old = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    real, calls = os.replace, []

    def replace(src: str, dst: object) -> None:
        calls.append(dst)
        if len(calls) == 2:                                   # the pair's second rename
            raise OSError(errno.EIO, os.strerror(errno.EIO))
        real(src, dst)

    monkeypatch.setattr(atomic.os, "replace", replace)
    r = run("--rate", "1000", "--split", "--distance", "1.2", "-o", str(out))
    assert r.exit_code == 2 and "Input/output error" in r.stderr, r.output
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == old


@pytest.fixture
def full_tmpfs(tmp_path: Path) -> object:
    """A real 64 KiB tmpfs (root only; skipped where mount is not allowed)."""
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    try:
        res = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)],
                             capture_output=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        pytest.skip("no mount here")
    if res.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {res.stderr.decode().strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True, timeout=30)


def _fill(folder: Path) -> None:
    with open(folder / "fill", "wb", buffering=0) as fh:
        try:
            while True:
                fh.write(b"\0" * 4096)
        except OSError as exc:
            assert exc.errno == errno.ENOSPC


def test_split_on_a_full_tmpfs_keeps_the_old_pair(full_tmpfs: Path) -> None:
    out = full_tmpfs / "t.h"
    assert run("--rate", "1000", "--units", "counts", "--split", "-o", str(out)).exit_code == 0
    old = {p.name: p.read_bytes() for p in full_tmpfs.iterdir()}
    _fill(full_tmpfs)
    r = run("--rate", "1000", "--units", "counts", "--split", "--distance", "1.2", "-o",
            str(out))
    _one_line_error(r, out)
    now = {p.name: p.read_bytes() for p in full_tmpfs.iterdir() if p.name != "fill"}
    assert now == old
    assert run("validate", str(out)).exit_code == 0


def test_split_on_a_full_tmpfs_writes_no_pair(full_tmpfs: Path) -> None:
    _fill(full_tmpfs)
    out = full_tmpfs / "t.h"
    _one_line_error(run("--rate", "1000", "--split", "-o", str(out)), out)
    assert [p.name for p in full_tmpfs.iterdir()] == ["fill"]


# --------------------------------------------------------------------------- the campaign's cases


def test_a_schedule_point_without_usable_stages_is_a_named_error(tmp_path: Path) -> None:
    r = run("--units", "counts", "--distance-range", "0.005,1.5", "--robust", "zvd",
            "--schedule", "0.1,0.4,8", "--schedule-l", "0.5,100,4", "-o", str(tmp_path / "x.h"))
    assert r.exit_code == 2, r.output
    assert r.stderr.startswith("error: stage_gain=2: ") and "l/H=" in r.stderr, r.stderr
    assert "zero-size" not in r.output and not (tmp_path / "x.h").exists()


def test_a_schedule_that_misses_its_bound_is_refused_after_a_few_builds(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import msic.studies.schedule as sched

    real, sizes = sched.build_schedule, []

    def counted(design, model_at, h_axis, *args, **kw):  # type: ignore[no-untyped-def]
        sizes.append(len(h_axis))
        return real(design, model_at, h_axis, *args, **kw)

    monkeypatch.setattr(sched, "build_schedule", counted)
    r = run("--rate", "200", "--units", "counts", "--distance-range", "0.005,1.5",
            "--schedule", "0.1,0.4,10", "-o", str(tmp_path / "x.h"))
    assert r.exit_code == 2 and "error: schedule=10x1 points" in r.stderr, r.output
    assert len(sizes) <= 8, sizes               # was one build per count 11..64
    assert "schedule: 10x1 points leave" in r.stderr      # progress on stderr


@pytest.mark.parametrize("args,needle", [
    ((*PLANNER[:4], "--distance-range", ""), "error: distance_range=: "),
    (("--stage-gain", "3"), "error: stage_gain=3: only with --distance-range"),
    (("--band", "-0.2,0.2"), "error: band=-0.2,0.2: only with --robust ei"),
    (("--robust", "zvd", "--ei-modes", "1"), "error: ei_modes=1: only with --robust ei"),
    (("--freqs", "4.7,6.3", "--h-over-w", "0.2"), "error: h_over_w=0.2: only with the crane"),
    ((*PLANNER, "--schedule-bound", "0.1"), "error: schedule_bound=0.1: only with --schedule"),
])
def test_an_option_that_would_change_nothing_is_an_error(tmp_path: Path,
                                                         args: tuple[str, ...],
                                                         needle: str) -> None:
    out = tmp_path / "x.h"
    r = run(*args, "-o", str(out))
    assert r.exit_code == 2 and r.stderr.startswith(needle), r.output
    assert not out.exists()


@pytest.mark.parametrize("args,needle", [
    (("--tol", "0.1"), "error: tol=0.1: only with --freqs or --band"),
    (("--h-over-w", "0.2"), "error: h_over_w=0.2: only with --plant"),
])
def test_a_validate_option_that_would_change_nothing_is_an_error(args: tuple[str, ...],
                                                                 needle: str) -> None:
    r = run("validate", str(GOLDEN / "default.h"), *args)
    assert r.exit_code == 2 and r.stderr.startswith(needle), r.output


# --------------------------------------------------------------------------- HiGHS and the budget


class _Failed:
    """What linprog returns when HiGHS fails numerically (its status 4 or 15)."""

    status = 4
    message = "(HiGHS Status 15: model_status is Unknown; primal_status is None)"
    x = None


def _failing_first(monkeypatch: pytest.MonkeyPatch, k: int, result: object = None) -> list:
    import msic.grid.optimal_lp as lp

    real, calls = lp.linprog, []

    def linprog(*args, **kw):  # type: ignore[no-untyped-def]
        calls.append(kw.get("method"))
        if len(calls) <= k:
            return result or _Failed()
        return real(*args, **kw)

    monkeypatch.setattr(lp, "linprog", linprog)
    return calls


def _optimal_table(rate: float = 250.0) -> object:
    from msic.core.design import design_modes
    from msic.grid.quantize import quantize_optimal

    return quantize_optimal(design_modes((4.65, 6.47, 16.65)), rate, 1.0, 0.4, 1.5)


def test_a_numerical_failure_of_highs_is_retried_with_other_methods(
        monkeypatch: pytest.MonkeyPatch) -> None:
    want = _optimal_table()
    calls = _failing_first(monkeypatch, 3)
    got = _optimal_table()
    assert len(calls) > 3 and got.ticks_total == want.ticks_total  # type: ignore[attr-defined]


def test_one_method_out_of_its_time_share_hands_over_to_the_next(
        monkeypatch: pytest.MonkeyPatch) -> None:
    class Stuck(_Failed):
        status = 1
        message = "Time limit reached. (HiGHS Status 13: model_status is Time limit reached)"

    want = _optimal_table()
    calls = _failing_first(monkeypatch, 1, Stuck())
    assert _optimal_table().ticks_total == want.ticks_total  # type: ignore[attr-defined]
    assert len(calls) > 1


def test_a_grid_of_too_many_points_is_refused_before_any_design(tmp_path: Path) -> None:
    r = run(*PLANNER, "--schedule", "0.1,0.4,20", "--schedule-l", "1,5,20", "-o",
            str(tmp_path / "x.h"))
    assert r.exit_code == 2 and r.stderr.startswith("error: schedule=20x20 points: at most"), \
        r.output


def test_a_model_error_is_not_taken_for_infeasible(monkeypatch: pytest.MonkeyPatch) -> None:
    class ModelError(_Failed):
        status = 2
        message = "(HiGHS Status 2: model_status is Model error)"

    import msic.grid.optimal_lp as lp

    want = _optimal_table()
    real, seen = lp.linprog, set()

    def linprog(*args, **kw):  # type: ignore[no-untyped-def]
        key = (kw["A_eq"].shape, float(kw["b_eq"].sum()))
        if key not in seen:                    # every LP's first answer: HiGHS's model error
            seen.add(key)
            return ModelError()
        return real(*args, **kw)

    monkeypatch.setattr(lp, "linprog", linprog)
    assert _optimal_table().ticks_total == want.ticks_total  # type: ignore[attr-defined]


def test_highs_failing_with_every_method_is_not_called_infeasible(
        monkeypatch: pytest.MonkeyPatch) -> None:
    from msic.errors import InfeasibleError
    from msic.grid.optimal_lp import SolverFailedError

    calls = _failing_first(monkeypatch, 10_000)
    with pytest.raises(SolverFailedError, match="no proof") as exc:
        _optimal_table()
    assert not isinstance(exc.value, InfeasibleError)
    assert {"highs-ds", "highs-ipm"} <= set(calls) and len(calls) >= 6


def test_a_half_rate_hint_out_of_its_time_is_dropped_not_the_search(
        monkeypatch: pytest.MonkeyPatch) -> None:
    import numpy as np

    import msic.grid.optimal_spill_move as sm
    from msic.grid.optimal import OptimalOptions, SpillBound, optimal_move
    from msic.grid.optimal_lp import SolverTimeLimitError
    from msic.plant.model.crane import CraneParams
    from msic.plant.model.simulate import simulate
    from msic.plant.model.slosh_model import modal_model

    sub = modal_model(CraneParams()).first(3)
    w, z = sub.freqs, sub.zetas
    free = optimal_move(w, 1.0, 1.4, 4.0, 500.0, z)
    t = np.arange(round(free.profile.duration * 500) + 1) / 500.0
    eta0 = float(np.max(np.abs(simulate(sub, free.profile, t).eta_rel)))
    sb = SpillBound.of(sub, 0.8 * eta0, None)               # the free optimum breaks it
    want = optimal_move(w, 1.0, 1.4, 4.0, 500.0, z, OptimalOptions(spill=sb))
    real, rates = sm.spill_stage, []

    def stage(w, z, a_max, v_f, rate, opts):  # type: ignore[no-untyped-def]
        rates.append(rate)
        if rate < 500.0:                                       # the hint ran out of time
            raise SolverTimeLimitError("time_limit", opts.time_limit, "enough time")
        return real(w, z, a_max, v_f, rate, opts)

    monkeypatch.setattr(sm, "spill_stage", stage)
    got = optimal_move(w, 1.0, 1.4, 4.0, 500.0, z, OptimalOptions(spill=sb))
    assert 250.0 in rates and got.n == want.n


def test_the_half_rate_hint_gets_a_share_of_what_is_left_not_half_per_level() -> None:
    from msic.grid.optimal_spill_move import HINT_SHARE, hint_budget

    assert 0 < HINT_SHARE < 1 and hint_budget(20.0) == pytest.approx(20.0 * HINT_SHARE)
    assert hint_budget(0.0) > 0


def test_a_header_whose_doubles_differ_by_a_cpus_last_bits_is_what_msic_codegen_writes():
    """Seen: a planner header written on this host (numpy's AVX-512 kernels) regenerated in
    the emulated guest (AVX2) differed in its doubles' last bits and so in its CRC, and the
    drive refused it.  Noise in a number passes; anything else, a number moved further,
    a size or any other character, does not."""
    from msic_codegen.design.regenerate import NUMBER_RTOL, difference

    want = (GOLDEN / "default.h").read_text(encoding="utf-8")
    a = next(x for x in re.findall(r"\b0\.\d{14,}\b", want) if want.count(x) == 1)
    m = int(re.search(r"#define MSIC_M (\d+) ", want).group(1))
    assert "MSIC_CRC32 0x" in want
    noisy = want.replace(a, repr(float(a) * (1 + 4e-16)))
    crc = re.search(r"MSIC_CRC32 (0x[0-9A-F]+)u", want).group(1)
    noisy = noisy.replace(crc, "0x12345678")
    assert noisy != want and difference("t.h", noisy, want) is None
    # a figure in a comment is never compiled: its rounding noise passes too
    assert difference("t.h", want.replace("number of steps */", "number of steps 2.5e-15 */"),
                      want.replace("number of steps */", "number of steps 1.9e-15 */")) is None
    moved = want.replace(a, repr(float(a) * (1 + 100 * NUMBER_RTOL)))
    assert "line" in difference("t.h", moved, want) and "floating-point noise" in difference(
        "t.h", moved, want)
    assert f"has {m + 1} where msic-codegen writes {m}" in difference(
        "t.h", want.replace(f"#define MSIC_M {m} ", f"#define MSIC_M {m + 1} "), want)
    injected = want.replace(f"#define MSIC_M {m} ", f"#define MSIC_M ({m}+0) ")
    assert difference("t.h", injected, want) is not None
    assert difference("t.h", want.replace("/* number of steps */", "/* number of steps */ ;"),
                      want) is not None
