"""The header: rendering, exact read-back, CRC, tampering, determinism (no compiler needed)."""

from __future__ import annotations

import re
import zlib
from pathlib import Path

import numpy as np
import pytest

from msic.core.design import design_modes
from msic.core.move import plan_move
from msic.core.nominal import NOMINAL_FREQS
from msic.errors import TableError
from msic.grid.quantize import quantize_exact, quantize_round
from msic_codegen.encoding.counts import encode_counts, target_counts
from msic_codegen.header.reader import parse_header, read_header
from msic_codegen.header.render import comment_block, render_header, template_text
from msic_codegen.spec.table import build_table

NOMINAL = NOMINAL_FREQS


def float_table(rate=1000, fmt="steps", robust_virtual=None, quantize="exact"):
    dm = design_modes(NOMINAL, virtual=robust_virtual)
    if quantize == "round":
        qd = quantize_round(plan_move(dm), rate, 1.0)
    else:
        qd = quantize_exact(dm, rate)
    return build_table(qd, fmt=fmt, robust="ei" if robust_virtual is not None else "zv")


def int_table(rate=1000, fmt="both", c=1e5, prefix="msic"):
    dm = design_modes(NOMINAL)
    qd = quantize_exact(dm, rate, distance=target_counts(1.5, c) / c)
    return build_table(qd, units="counts", dtype="int32", fmt=fmt, counts_per_m=c,
                       encoding=encode_counts(qd, c), prefix=prefix)


def write(tmp_path: Path, tab, name="t.h", record=None) -> Path:
    p = tmp_path / name
    p.write_text(render_header(tab, comment_block(tab, record or {})), encoding="utf-8")
    return p


def same_playback(a, b):
    pa, pb = a.playback(), b.playback()
    for f in ("position", "velocity", "accel", "position_counts", "raw_position",
              "raw_velocity", "raw_accel"):
        assert np.array_equal(getattr(pa, f), getattr(pb, f)), f


@pytest.mark.parametrize("make", [
    lambda: float_table(fmt="steps"),
    lambda: float_table(rate=100, fmt="both"),
    lambda: float_table(quantize="round"),
    lambda: float_table(robust_virtual=[4.0, 5.5]),
    lambda: int_table(fmt="steps"),
    lambda: int_table(rate=100, fmt="both"),
    lambda: int_table(fmt="samples", prefix="Axis2"),
])
def test_read_back_is_exact(tmp_path, make):
    tab = make()
    back = read_header(write(tmp_path, tab))
    for f in ("rate", "units", "counts_per_m", "dtype", "format", "quantize", "robust", "freqs",
              "zetas", "virtual", "a_max", "v_max", "distance", "v_cruise", "step_lengths",
              "ticks_cruise", "accel_table", "q_scale", "target_counts"):
        assert getattr(back, f) == getattr(tab, f), f
    assert back.prefix == tab.prefix.lower()
    assert back.accel == tab.accel and back.ticks_total == tab.ticks_total
    assert back.crc32() == tab.crc32()
    same_playback(back, tab)
    if tab.samples is not None:
        assert np.array_equal(back.samples.pos, tab.samples.pos)
        assert np.array_equal(back.samples.vel, tab.samples.vel)


def test_crc_is_zlib_crc32_of_the_little_endian_items():
    tab = int_table(fmt="steps")
    blob = b""
    for kind, _n, v in tab.crc_items():
        if kind == "str":
            blob += len(v).to_bytes(8, "little") + v.encode()
        elif kind == "i64":
            blob += int(v).to_bytes(8, "little", signed=True)
        elif kind == "f64":
            blob += np.float64(v).astype("<f8").tobytes()
        elif kind == "a_i32":
            blob += np.asarray(v, "<i4").tobytes()
        else:
            blob += np.asarray(v, "<f8").tobytes()
    assert zlib.crc32(blob) == tab.crc32()


def test_header_content(tmp_path):
    tab = int_table(fmt="steps")
    text = write(tmp_path, tab, record={"tau_a_continuous": 1.3848, "T_continuous": 5.1348,
                                        "cost_ticks": 1.2, "residual": [1e-10, 2e-10, 3e-10]}
                 ).read_text()
    for needle in ("#ifndef MSIC_DRIVE_TABLE_H", "#include <stdint.h>", 'extern "C"',
                   "static const int32_t MSIC_ACCEL_Q[MSIC_M]", "#define MSIC_RATE_HZ 1000",
                   "#define MSIC_TICKS_TOTAL", "#define MSIC_Q_SCALE INT64_C(",
                   "#define MSIC_UNITS \"counts\"", "#define MSIC_CRC32 0x",
                   "static inline int msic_next(", "static inline uint32_t msic_table_crc32(",
                   "modes (rad/s)        4.707, 6.275, 10.98", "damping ratios",
                   "a_max, v_max", "robust variant       MSIC-ZV", "tau_a", "T  ",
                   "Predicted residual per mode", "msic-codegen 0.1.0", "#endif"):
        assert needle in text, needle
    assert text.endswith("/* end of msic drive table */\n")
    assert not re.search(r"20\d\d-\d\d-\d\d|\d\d:\d\d:\d\d", text)     # no timestamps
    # the C routine is integer-only
    player = text[text.index("msic_player_t;"):]
    assert "double" not in player and "float" not in player


def test_same_inputs_same_bytes(tmp_path):
    a = write(tmp_path, int_table(), "a.h").read_bytes()
    b = write(tmp_path, int_table(), "b.h").read_bytes()
    assert a == b
    f1 = write(tmp_path, float_table(fmt="both"), "c.h").read_bytes()
    f2 = write(tmp_path, float_table(fmt="both"), "d.h").read_bytes()
    assert f1 == f2


@pytest.fixture
def header(tmp_path):
    return write(tmp_path, int_table(fmt="both"))


def test_a_changed_table_value_is_caught(header, tmp_path):
    text = header.read_text()
    body = text[text.index("MSIC_ACCEL_Q[MSIC_M] = {"):]
    first = re.search(r"-?\d{6,}", body).group(0)
    bad = tmp_path / "bad.h"
    bad.write_text(text.replace(first, str(int(first) + 1), 1))
    with pytest.raises(TableError, match="CRC mismatch.*a table value or the CRC line was "
                                         "edited"):
        read_header(bad)


def test_a_changed_sample_is_caught(header, tmp_path):
    text = header.read_text()
    i = text.index("MSIC_POS[")
    j = text.index("\n", text.index("{", i) + 2)
    line = text[text.index("{", i) + 2:j]
    vals = line.strip().rstrip(",").split(", ")
    vals[-1] = str(int(vals[-1]) + 1)
    bad = tmp_path / "bad.h"
    bad.write_text(text[:text.index("{", i) + 2] + "    " + ", ".join(vals) + "," + text[j:])
    with pytest.raises(TableError, match="CRC mismatch"):
        read_header(bad)


def test_a_changed_crc_line_is_caught(header, tmp_path):
    text = header.read_text()
    bad = tmp_path / "bad.h"
    bad.write_text(re.sub(r"(#define MSIC_CRC32 0x)[0-9A-F]{8}u", r"\g<1>12345678u", text))
    with pytest.raises(TableError, match="MSIC_CRC32 says 0x12345678 but the table data "
                                         "hashes to 0x"):
        read_header(bad)


@pytest.mark.parametrize("keep", [0.1, 0.5, 0.9, 0.999])
def test_a_truncated_file_is_caught(header, tmp_path, keep):
    data = header.read_bytes()
    bad = tmp_path / "bad.h"
    bad.write_bytes(data[:int(len(data) * keep)])
    with pytest.raises(TableError, match="truncated"):
        read_header(bad)


def test_two_headers_in_one_file_or_text_after_the_end_are_refused(header, tmp_path):
    """A C compiler takes the first table of a concatenation, a stream the last: neither."""
    text = header.read_text()
    both = tmp_path / "both.h"
    both.write_text(text + text.replace("MSIC_", "OTHER_"))
    with pytest.raises(TableError, match="holds 2 tables"):
        read_header(both)
    tail = tmp_path / "tail.h"
    tail.write_text(text + "\nint x;\n")
    with pytest.raises(TableError, match="text after the end-of-table marker"):
        read_header(tail)
    ok = tmp_path / "ok.h"
    ok.write_text(text + "\n\n")                      # whitespace after the end is fine
    assert read_header(ok).rate == read_header(header).rate


@pytest.mark.parametrize("value", ["NAN", "nan", "INFINITY", "inf", "-inf"])
def test_a_non_finite_table_value_is_a_broken_table(tmp_path, value):
    text = write(tmp_path, float_table()).read_text()
    start = text.index("{", text.index("MSIC_ACCEL[MSIC_M] = "))
    first = text.index(",", start)
    bad = tmp_path / "bad.h"
    bad.write_text(text[:start + 1] + " " + value + text[first:])
    with pytest.raises(TableError, match="non-finite value"):
        read_header(bad)


def test_edited_tick_count_is_named(header, tmp_path):
    text = header.read_text()
    bad = tmp_path / "bad.h"
    bad.write_text(re.sub(r"#define MSIC_TICKS_TOTAL \d+", "#define MSIC_TICKS_TOTAL 7", text))
    tab, declared, problems = parse_header(bad.read_text())
    assert any("MSIC_TICKS_TOTAL = 7 but" in p for p in problems)


def test_not_a_header(tmp_path):
    p = tmp_path / "x.h"
    p.write_text("#define FOO 1\n/* end of msic drive table */\n")
    with pytest.raises(TableError, match="not an msic-codegen header"):
        read_header(p)
    with pytest.raises(TableError, match="cannot read"):
        read_header(tmp_path / "missing.h")


def test_templates_load_from_the_source_tree():
    text = template_text("drive_table.h.j2")
    assert "static inline" in text
    assert (Path(__file__).resolve().parent.parent / "templates" / "__init__.py").exists()
