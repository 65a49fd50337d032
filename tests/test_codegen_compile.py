"""The header with a real compiler: strict C99 and C++17, and C playback == Python playback.

Runs wherever gcc/g++ exist (CI has them); skipped otherwise.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from msic.core.design import design_modes
from msic.core.move import plan_move
from msic.core.nominal import NOMINAL_FREQS
from msic.grid.quantize import quantize_exact, quantize_round
from msic_codegen.encoding.counts import encode_counts, target_counts
from msic_codegen.header.render import comment_block, render_header
from msic_codegen.spec.table import build_table
from msic_codegen.verify.compile import compile_check

NOMINAL = NOMINAL_FREQS
GCC, GXX = shutil.which("gcc"), shutil.which("g++")
needs_gcc = pytest.mark.skipif(GCC is None, reason="gcc not on PATH")
needs_gxx = pytest.mark.skipif(GXX is None, reason="g++ not on PATH")

C_STRICT = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Werror"]
CXX_STRICT = ["-std=c++17", "-Wall", "-Wextra", "-Werror"]


def int_table(dm, rate, c=1e6, fmt="steps", prefix="msic", a_max=1.0, v_max=0.4, d=1.5):
    qd = quantize_exact(dm, rate, a_max, v_max, target_counts(d, c) / c)
    return build_table(qd, units="counts", dtype="int32", fmt=fmt, counts_per_m=c,
                       encoding=encode_counts(qd, c), prefix=prefix)


def variants():
    dm = design_modes(NOMINAL)
    ref = plan_move(dm)
    return {
        "float_steps": build_table(quantize_exact(dm, 1000)),
        "float_both_counts": build_table(quantize_exact(dm, 100), fmt="both", units="counts",
                                         counts_per_m=1e5),
        "float_round": build_table(quantize_round(ref, 1000, 1.0)),
        "int_both": int_table(dm, 1000, fmt="both"),
        "int_samples": int_table(dm, 200, fmt="samples", prefix="axis_y"),
        "int_round": build_table(quantize_round(plan_move(dm, distance=1.5), 1000, 1.0),
                                 units="counts", dtype="int32", counts_per_m=1e6,
                                 encoding=encode_counts(quantize_round(ref, 1000, 1.0), 1e6)),
        "ei": build_table(quantize_exact(design_modes(NOMINAL, virtual=[3.9, 5.2]), 500),
                          robust="ei", prefix="EI"),
    }


@pytest.fixture(scope="module")
def headers(tmp_path_factory):
    d = tmp_path_factory.mktemp("hdr")
    out = {}
    for name, tab in variants().items():
        p = d / f"{name}.h"
        p.write_text(render_header(tab, comment_block(tab, {})))
        out[name] = (p, tab)
    return out


def _build(cmd: list[str], src: Path, tmp: Path) -> None:
    res = subprocess.run([*cmd, "-c", str(src), "-o", str(tmp / "x.o")], capture_output=True,
                         text=True)
    assert res.returncode == 0, res.stderr


@needs_gcc
def test_every_variant_compiles_as_strict_c99(headers, tmp_path):
    for name, (p, _tab) in headers.items():
        src = tmp_path / f"use_{name}.c"
        src.write_text(f'#include "{p}"\n#include "{p}"\nint use(void);\n'
                       "int use(void) { return 0; }\n")
        _build([GCC, *C_STRICT], src, tmp_path)


@needs_gxx
def test_every_variant_compiles_as_cxx17(headers, tmp_path):
    for name, (p, _tab) in headers.items():
        src = tmp_path / f"use_{name}.cpp"
        src.write_text(f'#include "{p}"\nint use();\nint use() {{ return 0; }}\n')
        _build([GXX, *CXX_STRICT, "-Wconversion"], src, tmp_path)


@needs_gcc
def test_two_tables_with_different_prefixes_share_a_translation_unit(headers, tmp_path):
    a, b = headers["int_both"][0], headers["int_samples"][0]
    src = tmp_path / "two.c"
    src.write_text(f'#include "{a}"\n#include "{b}"\n'
                   "int both(void);\nint both(void) {\n"
                   "    msic_player_t p; msic_setpoint_t s; axis_y_sample_t t;\n"
                   "    msic_init(&p); (void)msic_next(&p, &s); axis_y_sample(3u, &t);\n"
                   "    return (int)(msic_table_crc32() == MSIC_CRC32) + t.pos;\n}\n")
    _build([GCC, *C_STRICT], src, tmp_path)


@needs_gcc
def test_c_playback_equals_python_playback_for_every_variant(headers):
    for name, (p, tab) in headers.items():
        res = compile_check(p, tab)
        assert res.ok, (name, res.reason)
        assert res.crc_c == res.crc_declared == tab.crc32()
        assert res.ticks_compared == tab.ticks_total + 1
        if tab.format != "samples":
            assert res.steps_identical, name     # bitwise, float tables included


@needs_gcc
def test_default_int_table_in_c_ends_on_the_target_count(headers):
    p, tab = headers["int_both"]
    res = compile_check(p, tab)
    assert res.ok and res.steps_identical and res.samples_identical
    pb = tab.playback()
    assert pb.position_counts[-1] == tab.target_counts == 1_500_000
    assert pb.raw_velocity[-1] == 0


@st.composite
def int_designs(draw):
    n = draw(st.integers(1, 4))
    w = [draw(st.floats(2.0, 8.0))]
    for _ in range(n - 1):
        w.append(w[-1] * draw(st.floats(1.25, 2.0)))
    rate = draw(st.integers(100, 10_000))
    c = 10 ** draw(st.floats(4.5, 6.5))
    return tuple(w), rate, c, draw(st.floats(0.5, 2.5)), draw(st.floats(0.2, 0.8)), \
        draw(st.floats(0.2, 3.0))


@needs_gcc
@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(int_designs())
def test_randomized_int32_tables_play_identically_in_c(tmp_path, case):
    w, rate, c, a_max, v_max, d = case
    tab = int_table(design_modes(w), rate, c=c, a_max=a_max, v_max=v_max, d=d)
    p = tmp_path / "r.h"
    p.write_text(render_header(tab, comment_block(tab, {})))
    res = compile_check(p, tab)
    assert res.ok, res.reason
    assert res.steps_identical and res.ticks_compared == tab.ticks_total + 1
    pb = tab.playback()
    assert pb.position_counts[-1] == tab.target_counts == round(d * c)
    assert pb.raw_velocity[-1] == 0
    assert np.max(np.abs(pb.accel)) <= a_max * (1 + 1e-12)


@needs_gcc
def test_negative_positions_round_alike_in_c_and_python(tmp_path):
    """floor((x2 + Q) / 2Q) for x2 < 0: C's truncating division is corrected the same way."""
    from msic_codegen.spec.table import DriveTable

    tab = DriveTable("neg", 1000, "counts", 1e3, "int32", "steps", "round", "zv", (5.0,), (0.0,),
                     (), (), 1.0, 1.0, 0.01, 0.01, (3, 5, 2), 4, (-7, 11, -2), 3, 10)
    pb = tab.playback()
    assert pb.raw_position.min() < 0 and pb.position_counts.min() < 0
    p = tmp_path / "neg.h"
    p.write_text(render_header(tab))
    res = compile_check(p, tab)
    assert res.ok and res.steps_identical, res.reason
