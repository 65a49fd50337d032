"""msic-codegen and msic-codegen validate, end to end (click's runner; one real subprocess)."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from msic_codegen.cli.main import main

ROOT = Path(__file__).resolve().parent.parent
PAPER = ("--freqs", "4.707,6.275,10.98")
"""The paper's identified frequencies (section 4.2.1), for checks against its figures."""


def run(*args: str):
    return CliRunner().invoke(main, list(args), catch_exceptions=False)


def gen(tmp_path: Path, *args: str, name: str = "drive_table.h"):
    out = tmp_path / name
    res = run("-o", str(out), *args, "--json")
    assert res.exit_code == 0, res.stderr
    return out, json.loads(res.stdout)


def validate(path: Path, *args: str):
    res = run("validate", str(path), "--json", *args)
    return res.exit_code, json.loads(res.stdout)


def test_help_on_both_spellings():
    r = run("--help")
    assert r.exit_code == 0 and "--rate" in r.stdout and "validate" in r.stdout
    assert "amplitude * w / v_cruise" in r.stdout
    r = run("validate", "--help")
    assert r.exit_code == 0 and "--compile" in r.stdout and "--band" in r.stdout
    assert "amplitude * w / v_cruise" in r.stdout


def test_generate_json_has_the_design(tmp_path):
    out, s = gen(tmp_path, "--rate", "1000")
    for key in ("rate", "freqs", "step_ticks", "accel", "ticks_accel", "ticks_cruise",
                "ticks_total", "v_cruise", "distance", "residual"):
        assert key in s, key
    assert s["rate"] == 1000
    # default source: the crane model's lowest modes at the paper's nominal geometry, as
    # many as --plant-modes auto chose
    from msic.plant.model.crane import CraneParams
    from msic.plant.model.slosh_model import modal_model

    n = s["mode_choice"]["n_modes"]
    plant = modal_model(CraneParams()).first(n).freqs
    assert s["freqs"] == pytest.approx(list(plant), rel=1e-12)
    _, s2 = gen(tmp_path, "--rate", "1000", "--freqs", "4.707,6.275,10.98", name="paper.h")
    assert s2["freqs"] == [4.707, 6.275, 10.98] and "mode_choice" not in s2
    assert len(s2["accel"]) == s2["m"] == 7 and len(s2["residual"]) == 3
    assert len(s["accel"]) == s["m"] == 2 * n + 1 and len(s["residual"]) == n
    assert s["ticks_accel"] == s["m"] * s["step_ticks"]
    assert s["ticks_total"] == 2 * s["ticks_accel"] + s["ticks_cruise"]
    assert s["bytes"] == out.stat().st_size
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_a_table_that_misses_the_distance_says_so(tmp_path):
    """--quantize round used to end 17-39 mm off with warnings [] and distance 0.3."""
    _, s = gen(tmp_path, "--rate", "100", "--quantize", "round", "--distance", "0.3")
    off = s["distance_played"] - 0.3
    assert abs(off) > 1e-3 and s["distance"] == 0.3
    assert any(f"{1e3 * abs(off):.4g} mm" in w for w in s["warnings"]), s["warnings"]
    _, e = gen(tmp_path, "--rate", "100", "--distance", "0.3", name="exact.h")
    assert abs(e["distance_played"] - 0.3) < 1e-9 and not any("ends at" in w
                                                                for w in e["warnings"])


@pytest.mark.parametrize("rate", ["1000", "100"])
def test_validate_exact_vs_round_residuals(tmp_path, rate):
    exact, s = gen(tmp_path, *PAPER, "--rate", rate, name="exact.h")
    rnd, _ = gen(tmp_path, *PAPER, "--rate", rate, "--quantize", "round", name="round.h")
    code, rep = validate(exact)
    assert code == 0 and rep["pass"]
    for row in rep["residual"]:
        assert row["table"] <= 1e-9                     # floating-point level, of v/w
        assert row["round"] > 1e4 * max(row["table"], 1e-16)
        assert row["round"] > 1e-4
    checks = {c["name"]: c for c in rep["checks"]}
    assert checks["time_cost"]["verdict"] == "pass"
    assert 0 <= checks["time_cost"]["value"] <= s["m"]   # nominal: at most m ticks longer
    # the human output prints both figures side by side
    text = run("validate", str(exact)).stdout
    assert re.search(r"this table\s+continuous\s+round", text)
    code_r, rep_r = validate(rnd)
    assert code_r == 1 and not rep_r["pass"]
    assert any(c["name"].startswith("residual") and c["verdict"] == "fail"
               for c in rep_r["checks"])


def test_validate_int32_counts_table(tmp_path):
    out, s = gen(tmp_path, "--units", "counts", "--counts-per-m", "200000", "--format", "both")
    assert s["type"] == "int32" and s["target_counts"] == 300_000
    code, rep = validate(out)
    assert code == 0, [c for c in rep["checks"] if c["verdict"] == "fail"]
    checks = {c["name"]: c for c in rep["checks"]}
    assert checks["end_position"]["value"] == 300_000
    assert checks["end_velocity"]["value"] == 0
    assert checks["samples"]["verdict"] == "pass"


@pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None,
                    reason="no C compiler")
def test_validate_compile(tmp_path):
    out, _ = gen(tmp_path, "--units", "counts", "--format", "both")
    code, rep = validate(out, "--compile")
    c = {c["name"]: c for c in rep["checks"]}["compile"]
    assert code == 0 and c["verdict"] == "pass" and "identical" in c["detail"]


def test_validate_band_freqs_and_plant(tmp_path):
    out, _ = gen(tmp_path, *PAPER, "--robust", "zvd", "--rate", "500")
    code, rep = validate(out, "--band", "-0.05,0.05", "--freqs", "4.8", "--plant",
                         "--tol", "0.5")
    names = [c["name"] for c in rep["checks"]]
    assert "band[4.707]" in names and "freqs[4.8]" in names and "plant" in names
    assert all("band_worst" in row for row in rep["residual"])
    assert code == 0


def test_from_identify_json_equals_freqs(tmp_path):
    ident = tmp_path / "identify.json"
    ident.write_text(json.dumps({"freqs": [3.0, 8.0], "zeta": [0.02, 0.05]}))
    a, _ = gen(tmp_path, "--from", str(ident), name="a.h")
    b, _ = gen(tmp_path, "--freqs", "3,8", "--zeta", "0.02,0.05", name="b.h")
    assert a.read_bytes() == b.read_bytes()
    assert validate(a)[0] == 0


def test_output_is_deterministic(tmp_path):
    a, _ = gen(tmp_path, "--format", "both", "--units", "counts", name="a.h")
    b, _ = gen(tmp_path, "--format", "both", "--units", "counts", name="b.h")
    assert a.read_bytes() == b.read_bytes()


def test_tampered_headers_fail_validate_with_the_reason(tmp_path):
    out, _ = gen(tmp_path, "--units", "counts")
    text = out.read_text()
    cases = {
        "value": re.sub(r"(MSIC_ACCEL_Q\[MSIC_M\] = \{\n\s+)(-?\d+)",
                        lambda m: m.group(1) + str(int(m.group(2)) - 3), text),
        "crc": re.sub(r"(#define MSIC_CRC32 0x)[0-9A-F]{8}", r"\g<1>0BADC0DE", text),
        "truncated": text[: len(text) // 2],
    }
    expect = {"value": "CRC mismatch", "crc": "MSIC_CRC32 says 0x0BADC0DE", "truncated":
              "truncated"}
    for name, body in cases.items():
        bad = tmp_path / f"{name}.h"
        bad.write_text(body)
        assert body != text
        res = run("validate", str(bad))
        assert res.exit_code == 1, name
        assert "FAIL" in res.stdout and expect[name] in res.stdout, (name, res.stdout)


@pytest.mark.parametrize("args, needle", [
    ([*PAPER, "--rate", "3"], "rate=3: a sample rate above twice every frequency: at least 4 Hz"),
    (["--rate", "1000.5"], "rate=1000.5: a positive whole number of Hz"),
    (["--rate", "fast"], "rate=fast: a positive whole number of Hz"),
    (["--rate", "0"], "rate=0: a positive whole number"),
    ([*PAPER, "--units", "counts", "--counts-per-m", "100"],
     "counts_per_m=100: at least 1373 counts/m"),
    (["--type", "int32"], "type=int32: float with --units si"),
    (["--a-max", "-1"], "a_max=-1"),
    (["--freqs", "4,4"], "distinct frequencies"),
    (["--prefix", "1abc"], "prefix=1abc: a C identifier"),
    (["--freqs", "3", "--plant"], "one source of frequencies"),
    (["--j-max", "5"], "j_max=5: a jerk limit only with --quantize optimal"),
    (["--quantize", "optimal", "--j-max", "-1"], "j_max=-1: a positive"),
])
def test_bad_input_exits_2_with_a_message_and_writes_nothing(tmp_path, args, needle):
    out = tmp_path / "drive_table.h"
    out.write_text("previous contents\n")
    res = run("-o", str(out), *args)
    assert res.exit_code == 2
    assert res.stderr.startswith("error: ") and needle in res.stderr, res.stderr
    assert out.read_text() == "previous contents\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["drive_table.h"]


def test_counts_resolution_error_says_by_how_much(tmp_path):
    res = run("-o", str(tmp_path / "x.h"), *PAPER, "--units", "counts", "--counts-per-m", "100")
    assert "13.7 % of the smallest unshaped residual" in res.stderr
    assert "13.7 times over the 1 % allowed" in res.stderr


def test_missing_output_folder_is_a_usage_error(tmp_path):
    res = run("-o", str(tmp_path / "nope" / "drive_table.h"))
    assert res.exit_code == 2 and "nope does not exist" in res.stderr
    assert not (tmp_path / "nope").exists()


def test_validate_usage_errors(tmp_path):
    res = run("validate", str(tmp_path / "missing.h"))
    assert res.exit_code == 2 and res.stderr.startswith("error: header=")
    out, _ = gen(tmp_path, "--rate", "10")
    res = run("validate", str(out), "--freqs", "40")
    assert res.exit_code == 2 and "above the Nyquist frequency 5 Hz" in res.stderr
    res = run("validate", str(out), "--band", "0.3")
    assert res.exit_code == 2 and "band=0.3" in res.stderr
    # and the few-samples warning for the table's own 10.98 rad/s at 10 Hz
    code, rep = validate(out)
    nyq = {c["name"]: c for c in rep["checks"]}["nyquist"]
    assert nyq["verdict"] == "warn" and "samples/period" in nyq["detail"]


def test_console_entry_point_runs_without_traceback(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = tmp_path / "drive_table.h"
    ok = subprocess.run([sys.executable, "-m", "msic_codegen", "--rate", "1000", "-o", str(out)],
                        capture_output=True, text=True, cwd=ROOT, env=env)
    assert ok.returncode == 0 and out.exists(), ok.stderr
    bad = subprocess.run([sys.executable, "-m", "msic_codegen", "--rate", "2.5", "-o", str(out)],
                         capture_output=True, text=True, cwd=ROOT, env=env)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert bad.stderr.startswith("error: rate=2.5")


@pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None,
                    reason="no C compiler")
@pytest.mark.parametrize("units", ["si", "counts"])
def test_optimal_table_is_exact_shorter_than_the_msic_and_compiles(tmp_path, units):
    extra = ("--units", "counts", "--counts-per-m", "200000") if units == "counts" else ()
    out, s = gen(tmp_path, *PAPER, *extra, "--quantize", "optimal", name="opt.h")
    _, ex = gen(tmp_path, *PAPER, *extra, name="exact.h")
    assert s["quantize"] == "optimal" and "residual_exact" in s
    assert s["ticks_total"] < ex["ticks_total"]
    assert s["tau_a"] <= 0.95 * ex["tau_a"]              # the LP's stage: >= 5 % shorter
    assert s["ticks_total"] == 2 * s["ticks_accel"] + s["ticks_cruise"]
    assert sum(s["step_lengths"]) == s["ticks_accel"] and 1 in s["step_lengths"]
    assert max(abs(a) for a in s["accel"]) <= 1.0 * (1 + 1e-12)
    code, rep = validate(out, "--compile")
    checks = {c["name"]: c for c in rep["checks"]}
    assert code == 0, [c for c in rep["checks"] if c["verdict"] == "fail"]
    assert checks["optimal"]["verdict"] == "pass"
    assert checks["compile"]["verdict"] == "pass"
    if units == "counts":
        assert checks["end_position"]["value"] == 300_000 and checks["end_velocity"]["value"] == 0
    for row in rep["residual"]:
        assert row["table"] <= row["limit"]
    text = out.read_text()
    assert 'QUANTIZE "optimal"' in text and "optimal digital command" in text


def test_optimal_refuses_what_its_lp_does_not_model(tmp_path):
    for args, needle in ((["--robust", "ei"], "robust=ei: zv or zvd with quantize=optimal"),
                         (["--robust", "zvd", "--zvd-modes", "1"], "zvd_modes=[1]: every mode"),
                         (["--v-max", "1.4", "--distance", "1"], "distance=1"),
                         (["--robust", "zvd", "--time-limit", "0.01"],
                          "time_limit=0.01: enough time for "),
                         (["--time-limit", "0"], "time_limit=0: a positive")):
        res = run("-o", str(tmp_path / "x.h"), *PAPER, "--quantize", "optimal", *args)
        assert res.exit_code == 2 and needle in res.stderr, res.stderr
        assert not (tmp_path / "x.h").exists()


@pytest.mark.parametrize("units", ["si", "counts"])
def test_jerk_limited_optimal_table_keeps_j_max_at_every_tick(tmp_path, units):
    from msic_codegen.header.reader import parse_header
    from msic_codegen.spec.bounds import table_jerk

    extra = ("--units", "counts") if units == "counts" else ()
    out, s = gen(tmp_path, *extra, "--quantize", "optimal", "--j-max", "5", name="j.h")
    _, free = gen(tmp_path, *extra, "--quantize", "optimal", name="free.h")
    assert s["j_max"] == 5.0 and s["ticks_total"] > free["ticks_total"]   # the limit costs time
    tab, _, problems = parse_header(out.read_text())
    assert not problems and tab.j_max == 5.0
    jerk = table_jerk(tab)
    assert jerk == pytest.approx(s["jerk_peak"])
    assert jerk <= 5.0 * (1 + 1e-9) if units == "si" else jerk <= 5.0 * (1 + 1e-6)
    assert table_jerk(parse_header((tmp_path / "free.h").read_text())[0]) > 50  # bang-bang
    code, rep = validate(out)
    checks = {c["name"]: c for c in rep["checks"]}
    assert code == 0 and checks["j_max"]["verdict"] == "pass"
    assert "optimal" not in checks                    # an MSIC's steps jump: not comparable
    assert max(r["table"] for r in rep["residual"]) <= rep["residual"][0]["limit"]
    # the limit is part of the checked data: editing it breaks the CRC
    bad = tmp_path / "edited.h"
    bad.write_text(out.read_text().replace("#define MSIC_J_MAX 5.0", "#define MSIC_J_MAX 50.0"))
    assert validate(bad)[0] == 1


def test_the_readme_default_table_validates(default_header):
    # the table the README's main job writes and streams, through every check
    code, rep = validate(default_header, "--plant")
    verdicts = {c["name"]: c["verdict"] for c in rep["checks"]}
    assert code == 0 and "fail" not in verdicts.values(), verdicts
    assert default_header.read_text().count("MSIC_CRC32") >= 1
