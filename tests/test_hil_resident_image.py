"""A binary table image into the virtual drive by SDO (issue 28 item 4, in the drive).

``msic-codegen --image`` writes the planner's stages as an image; a CANopen master (the
``canopen`` library's SDO client, segmented) downloads it into 0x2100 with its CRC in 0x2101;
the drive loads it with the firmware's own C ``<p>_load_image`` into the firmware it runs
(its factory firmware when no header was downloaded: nothing is compiled from the image).
A flipped bit, a truncated image and a wrong version are refused (SDO abort 0x08000020,
EMCY 0x6300) and the stages in use kept.  ``msic-hil stream IMAGE --mode resident`` plays
it: on target, the drive's residual equal to the prediction.
"""

from __future__ import annotations

import json
import struct
import threading
import zlib
from pathlib import Path

import canopen
import pytest
from canopen.sdo import SdoAbortedError
from click.testing import CliRunner

from msic_codegen.header.reader import read_header
from msic_codegen.planner.stages import plan_counts
from msic_codegen.verify.image_check import image_cases
from msic_hil.drive.resident import ABORT_STORE, EMCY_TABLE
from msic_hil.protocol import od as O


@pytest.fixture(scope="module")
def images(planner_header: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    """The header's own image (msic-codegen --image) and one of other stages."""
    from msic_codegen.cli.main import main

    out = tmp_path_factory.mktemp("img")
    r = CliRunner().invoke(main, ["--rate", "1000", "--units", "counts", "--distance-range",
                                  "0.005,1.5", "-o", str(out / "t.h"), "--image",
                                  str(out / "t.bin")])
    assert r.exit_code == 0, r.output
    cases = {name: data for name, data, _ in image_cases(read_header(planner_header))}
    return {"own": (out / "t.bin").read_bytes(), "other": cases["other"],
            "path": str(out / "t.bin").encode()}


def _download(node: canopen.RemoteNode, data: bytes) -> None:
    node.sdo[O.TABLE_IMAGE_CRC].raw = zlib.crc32(data)
    node.sdo[O.TABLE_IMAGE].raw = data


def test_an_image_by_sdo_is_loaded_and_a_damaged_one_refused_with_the_stages_kept(
        drive_master, images, planner_header: Path) -> None:
    node, drive, emcys = drive_master
    st = read_header(planner_header).stages
    assert node.sdo[O.TABLE_LOADED].raw == 0
    _download(node, images["other"])                     # into the factory firmware
    assert node.sdo[O.TABLE_LOADED].raw == 1
    d = st.dist_max // 2
    other = next(s for name, _, s in image_cases(read_header(planner_header))
                 if name == "other")
    fw = drive.resident.firmware
    assert fw.plan(d) == 0 and fw.ticks == plan_counts(other, d).ticks != \
        plan_counts(st, d).ticks
    good = images["own"]
    flipped = bytearray(good)
    flipped[len(flipped) - 7] ^= 0x20
    version = bytearray(good)
    version[4] = 2
    version[-4:] = struct.pack("<I", zlib.crc32(bytes(version[:-4])))
    for bad in (bytes(flipped), good[:-9], bytes(version)):
        with pytest.raises(SdoAbortedError) as exc:
            _download(node, bad)
        assert exc.value.code == ABORT_STORE
        assert fw.plan(d) == 0 and fw.ticks == plan_counts(other, d).ticks      # kept
    for _ in range(50):
        if sum(e.code == EMCY_TABLE for e in emcys) >= 3:
            break
        threading.Event().wait(0.02)
    assert sum(e.code == EMCY_TABLE for e in emcys) >= 3
    _download(node, good)                                # the header's own stages back
    assert fw.plan(d) == 0 and fw.ticks == plan_counts(st, d).ticks


def test_cli_resident_stream_of_an_image_ends_on_target_with_the_predicted_residual(
        images) -> None:
    from msic_hil.cli.hil import main

    path = images["path"].decode()
    r = CliRunner().invoke(main, ["stream", path, "--mode", "resident", "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    assert s["drive_mode"] == "resident" and s["stop_reason"] is None
    assert s["final_position_counts"] == s["target_position_counts"] == 1_500_000
    assert s["residual_eta"] == pytest.approx(s["predicted_residual_eta"], rel=1e-8)
    assert s["residual_theta"] == pytest.approx(s["predicted_residual_theta"], rel=1e-8)
