"""The planner's binary table image (issue 28 item 4, its first part): written, read, validated.

``msic-codegen --image`` writes the planner's stages as a versioned little-endian image
with a CRC-32 (``codegen/planner/image.py``); read back it is the header's own stages,
field for field; a flipped bit, a truncated image, a wrong magic word or version and a
field out of range are refused by name; ``msic-codegen validate`` reads images, and the
image and the header are written all or nothing.  (The C loader, ``<p>_load_image``, and
the virtual drive's download of an image are not written yet.)
"""

from __future__ import annotations

import json
import struct
import zlib
from pathlib import Path

import pytest
from click.testing import CliRunner

from msic.errors import TableError
from msic_codegen.cli.main import main
from msic_codegen.header.reader import read_header
from msic_codegen.planner.image import (
    FIXED_BYTES,
    IMAGE_MAGIC,
    prefix_hash,
    read_image,
    table_image,
)


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, dict]:
    d = tmp_path_factory.mktemp("image")
    r = CliRunner().invoke(main, ["--rate", "1000", "--units", "counts", "--distance-range",
                                  "0.005,1.5", "-o", str(d / "t.h"), "--image",
                                  str(d / "t.bin"), "--json"])
    assert r.exit_code == 0, r.output
    return d / "t.h", d / "t.bin", json.loads(r.stdout)


def test_the_image_is_the_headers_stages_field_for_field(written) -> None:
    header, image, summary = written
    data = image.read_bytes()
    assert summary["image"] == str(image) and summary["image_bytes"] == len(data) < 1024
    tab = read_header(header)
    img = read_image(data)
    assert img.stages == tab.stages
    assert (img.rate, img.counts_per_m, img.a_max, img.v_max) == \
        (tab.rate, tab.counts_per_m, tab.a_max, tab.v_max)
    assert img.freqs == (*tab.freqs, *tab.virtual) and img.prefix_hash == prefix_hash("msic")
    # the layout as documented, read with struct alone (not the reader's own code)
    magic, version, fixed = struct.unpack_from("<IHH", data)
    assert (magic, version, fixed) == (IMAGE_MAGIC, 1, FIXED_BYTES) and data[:4] == b"MSTB"
    m, k = struct.unpack_from("<II", data, 40)
    assert (m, k) == (tab.stages.m, len(tab.stages.ns))
    assert struct.unpack_from(f"<{k}I", data, FIXED_BYTES) == tab.stages.ns
    assert struct.unpack_from("<I", data, len(data) - 4)[0] == zlib.crc32(data[:-4])
    assert table_image(tab.stages, "msic", tab.rate, tab.counts_per_m, tab.a_max, tab.v_max,
                       img.freqs, img.zetas) == data          # deterministic


@pytest.mark.parametrize("how,field", [
    ("flip", "crc32"), ("truncate", "total"), ("short", "image"), ("magic", "magic"),
    ("version", "version"), ("stage", "stage")])
def test_a_damaged_image_is_refused_by_name(written, how: str, field: str) -> None:
    data = bytearray(written[1].read_bytes())
    if how == "flip":
        data[FIXED_BYTES + 9] ^= 0x10
    elif how == "truncate":
        data = data[:-9]
    elif how == "short":
        data = data[:20]
    elif how == "magic":
        data[0] ^= 1
    elif how == "version":
        data[4] = 2
    else:                                              # a stage of 0 ticks per step, CRC redone
        data[FIXED_BYTES:FIXED_BYTES + 4] = b"\0\0\0\0"
        data[-4:] = struct.pack("<I", zlib.crc32(bytes(data[:-4])))
    with pytest.raises(TableError) as e:
        read_image(bytes(data))
    assert e.value.parameter == field


def test_validate_reads_images(written, tmp_path: Path) -> None:
    _, image, _ = written
    r = CliRunner().invoke(main, ["validate", str(image), "--json"])
    assert r.exit_code == 0, r.output
    rep = json.loads(r.stdout)
    names = {c["name"]: c["verdict"] for c in rep["checks"]}
    assert names == {"image": "pass", "planner": "pass"}
    assert rep["design"]["planner"]["planner"]["stops"] > 200
    bad = tmp_path / "bad.bin"
    data = bytearray(image.read_bytes())
    data[200] ^= 1
    bad.write_bytes(bytes(data))
    r = CliRunner().invoke(main, ["validate", str(bad)])
    assert r.exit_code == 1 and "crc32" in r.output
    r = CliRunner().invoke(main, ["validate", str(image), "--compile"])
    assert r.exit_code == 2 and "compile=" in r.output


def test_image_options_and_all_or_nothing(tmp_path: Path) -> None:
    base = ["--rate", "1000", "--units", "counts", "-o", str(tmp_path / "t.h")]
    r = CliRunner().invoke(main, [*base, "--image", str(tmp_path / "t.bin")])
    assert r.exit_code == 2 and "image=" in r.output and "--distance-range" in r.output
    r = CliRunner().invoke(main, [*base, "--distance-range", "0.01,1", "--schedule",
                                  "0.1,0.4,3", "--image", str(tmp_path / "t.bin")])
    assert r.exit_code == 2 and "image=" in r.output
    # an image that cannot be written: no header either
    r = CliRunner().invoke(main, [*base, "--distance-range", "0.01,1", "--image",
                                  str(tmp_path / "no" / "such" / "t.bin")])
    assert r.exit_code == 2 and not (tmp_path / "t.h").exists()


def test_the_c_loader_takes_valid_images_and_keeps_the_stages_on_a_refused_one(
        planner_header: Path, tmp_path: Path) -> None:
    """``<p>_load_image`` in the host build of the harness (``codegen/verify/image_check.py``):
    an image of other stages is taken (the plans after it are the Python planner's on those
    stages, bit for bit), a flipped bit, a truncated image, version 2, another prefix and a
    stage of 0 ticks per step are refused with ERR_IMAGE and the stages in use kept, the
    header's own image puts its stages back; a move planned before a load plays as planned.
    A loader that skips the CRC takes the flipped image, and the check says so."""
    from msic_codegen.verify.compile import compile_check
    from msic_codegen.verify.image_check import image_cases

    tab = read_header(planner_header)
    # the good header's host build: test_codegen_planner.py (images == 7, every line equal)
    assert len(image_cases(tab)) == 7
    text = planner_header.read_text()
    needle = "            || {{ p }}_rd32_(b + len - 4u) != (crc ^ 0xFFFFFFFFu)) {".replace(
        "{{ p }}", "msic")
    assert text.count(needle) == 1
    bad = tmp_path / "p.h"
    bad.write_text(text.replace(needle, "            || 0) {"))
    res = compile_check(bad, tab)
    assert not res.ok and "image flipped" in res.reason
