"""``msic-codegen --split``: a header of declarations and a source that defines the tables once."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from msic.errors import TableError
from msic_codegen.cli.main import main
from msic_codegen.header.reader import read_header

CC = shutil.which("cc") or shutil.which("gcc")
FLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Werror"]
USER = """#include "{h}"
int32_t {fn}(uint32_t k);
int32_t {fn}(uint32_t k) {{ return MSIC_POS[k % (uint32_t)(MSIC_TICKS_TOTAL + 1)]; }}
"""


def gen(tmp_path: Path, name: str, *args: str) -> dict:
    r = CliRunner().invoke(main, ["--rate", "1000", "--units", "counts", "--format", "both",
                                  *args, "-o", str(tmp_path / name), "--json"])
    assert r.exit_code == 0, r.output
    return json.loads(r.stdout)


def test_the_split_pair_is_the_same_table_as_the_header(tmp_path: Path) -> None:
    one = gen(tmp_path, "one.h")
    two = gen(tmp_path, "lib.h", "--split")
    assert two["source"] == str(tmp_path / "lib.c") and two["crc32"] == one["crc32"]
    h = (tmp_path / "lib.h").read_text()
    assert "extern const int32_t MSIC_POS[" in h and "= {" not in h
    assert '#define MSIC_TABLES_SOURCE "lib.c"' in h
    a, b = read_header(tmp_path / "one.h"), read_header(tmp_path / "lib.h")
    assert np.array_equal(a.playback().position_counts, b.playback().position_counts)
    assert np.array_equal(a.samples.pos, b.samples.pos)
    r = CliRunner().invoke(main, ["validate", str(tmp_path / "lib.h"), "--json"]
                           + (["--compile"] if CC else []))
    assert r.exit_code == 0, r.output


@pytest.mark.skipif(CC is None, reason="no C compiler")
@pytest.mark.parametrize("split", [False, True], ids=["header-only", "split"])
def test_two_translation_units_share_one_copy_of_the_tables(tmp_path: Path, split: bool) -> None:
    gen(tmp_path, "t.h", *(["--split"] if split else []))
    objs = []
    for fn in ("user_a", "user_b"):
        (tmp_path / f"{fn}.c").write_text(USER.format(h="t.h", fn=fn))
        subprocess.run([CC, *FLAGS, "-c", f"{fn}.c", "-o", f"{fn}.o"], cwd=tmp_path, check=True)
        objs.append(f"{fn}.o")
    if split:
        subprocess.run([CC, *FLAGS, "-c", "t.c", "-o", "t.o"], cwd=tmp_path, check=True)
        objs.append("t.o")
    (tmp_path / "main.c").write_text(
        "#include <stdint.h>\nint32_t user_a(uint32_t k);\nint32_t user_b(uint32_t k);\n"
        "int main(void) { return (int)(user_a(7u) - user_b(7u)); }\n")
    subprocess.run([CC, *FLAGS, "main.c", *objs, "-o", "prog"], cwd=tmp_path, check=True)
    assert subprocess.run([str(tmp_path / "prog")]).returncode == 0
    nm = subprocess.run(["nm", "prog"], cwd=tmp_path, capture_output=True, text=True).stdout
    copies = [ln for ln in nm.splitlines() if ln.endswith(" MSIC_POS")]
    # header-only: a static copy per file that uses it; split: one global definition
    assert len(copies) == (1 if split else 2), copies
    if split:
        assert copies[0].split()[1] == "R"


def test_bad_split_usage_and_a_missing_source_are_named(tmp_path: Path) -> None:
    r = CliRunner().invoke(main, ["--split", "-o", str(tmp_path / "t.c")])
    assert r.exit_code == 2 and "error: output=" in r.stderr and ".h file" in r.stderr
    gen(tmp_path, "lib.h", "--split")
    (tmp_path / "lib.c").unlink()
    with pytest.raises(TableError) as exc:
        read_header(tmp_path / "lib.h")
    assert "cannot read" in exc.value.hint
    r = CliRunner().invoke(main, ["validate", str(tmp_path / "lib.h")])
    assert r.exit_code == 1 and "FAIL" in r.stdout
